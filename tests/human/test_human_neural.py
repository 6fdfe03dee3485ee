"""Least-effort activation allocation and delay lines."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.optimize import lsq_linear

from human_models.neural import ALLOCATION_WEIGHT, DelayLine, allocate_activations

# torque per unit activation [N.m] for a typical posture: F_max * signed arm
ARMS_HIP = np.array([0.08, -0.08, -0.08, 0.08, 0, 0, 0]) * np.array([2000, 1500, 3000, 1200, 6000, 350, 1500])
ARMS_KNEE = np.array([0, 0, 0.05, -0.055, -0.055, 0.04, 0.045]) * np.array([2000, 1500, 3000, 1200, 6000, 350, 1500])


def _reference(a_hip, a_knee, b, lo, hi):
    """Direct solve of the same problem as a bounded least-squares problem."""
    sw = np.sqrt(ALLOCATION_WEIGHT)
    m = np.vstack([np.eye(len(a_hip)), sw * np.vstack([a_hip, a_knee])])
    rhs = np.concatenate([np.zeros(len(a_hip)), sw * np.asarray(b)])
    return lsq_linear(m, rhs, bounds=(lo, hi), tol=1e-14, lsmr_tol="auto").x


@settings(max_examples=60, deadline=None)
@given(st.floats(-150, 150), st.floats(-100, 100), st.floats(0.1, 1.0))
def test_allocation_matches_a_direct_solve(tau_h, tau_k, ceiling):
    lo, hi = np.full(7, 0.01), np.full(7, ceiling)
    out = [0.0] * 7
    allocate_activations(list(ARMS_HIP), list(ARMS_KNEE), tau_h, tau_k, list(lo), list(hi), out, [0.0, 0.0], max_iterations=60)
    ref = _reference(ARMS_HIP, ARMS_KNEE, (tau_h, tau_k), lo, hi)
    a_mat, b = np.vstack([ARMS_HIP, ARMS_KNEE]), np.array([tau_h, tau_k])

    def cost(a):
        return a @ a + ALLOCATION_WEIGHT * np.sum((a_mat @ a - b) ** 2)

    # never worse than the direct solve (which is itself only accurate to ~1e-5 when saturated)
    assert cost(np.array(out)) <= cost(ref) * (1 + 1e-9) + 1e-12
    assert_allclose(out, ref, atol=1e-4)


def test_feasible_torques_are_met_exactly_and_bounds_hold():
    out = [0.0] * 7
    allocate_activations(list(ARMS_HIP), list(ARMS_KNEE), 40.0, -25.0, [0.0] * 7, [1.0] * 7, out)
    a = np.array(out)
    assert_allclose([ARMS_HIP @ a, ARMS_KNEE @ a], [40.0, -25.0], atol=1e-2)
    assert np.all(a >= 0.0) and np.all(a <= 1.0)
    # least effort: no co-contraction of antagonists at the hip for a pure flexion torque
    allocate_activations(list(ARMS_HIP), list(ARMS_KNEE), 50.0, 0.0, [0.0] * 7, [1.0] * 7, out)
    assert_allclose(out[1], 0.0, atol=1e-12)  # GLU silent


def test_infeasible_torque_saturates_at_the_ceiling():
    out = [0.0] * 7
    allocate_activations(list(ARMS_HIP), list(ARMS_KNEE), 2000.0, 0.0, [0.0] * 7, [0.3] * 7, out, max_iterations=60)
    assert_allclose([out[0], out[3]], [0.3, 0.3], atol=1e-9)  # HFL, RF at the drive ceiling


def test_warm_start_needs_few_iterations():
    warm = [0.0, 0.0]
    out = [0.0] * 7
    iterations = []
    for k in range(800):
        t = k / 800.0
        iterations.append(
            allocate_activations(list(ARMS_HIP), list(ARMS_KNEE), 80 * np.sin(5 * t), 40 * np.cos(5 * t),
                                 [0.01] * 7, [1.0] * 7, out, warm)
        )
    assert max(iterations[1:]) <= 4


def test_delay_line_returns_the_sample_lag_steps_back():
    line = DelayLine(5, -1.0)
    for k in range(10):
        line.push(float(k))
    assert [line.read(lag) for lag in range(5)] == [9.0, 8.0, 7.0, 6.0, 5.0]
    fresh = DelayLine(3, 0.5)
    fresh.push(1.0)
    assert fresh.read(2) == 0.5
    with pytest.raises(ValueError, match="capacity"):
        DelayLine(0, 0.0)
