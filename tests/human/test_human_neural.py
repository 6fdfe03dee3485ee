"""Least-effort activation allocation and delay lines."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from human_models.neural import ALLOCATION_WEIGHT, DelayLine, allocate_activations

# torque per unit activation [N.m] for a typical posture: F_max * signed arm
ARMS_HIP = np.array([0.08, -0.08, -0.08, 0.08, 0, 0, 0]) * np.array([2000, 1500, 3000, 1200, 6000, 350, 1500])
ARMS_KNEE = np.array([0, 0, 0.05, -0.055, -0.055, 0.04, 0.045]) * np.array([2000, 1500, 3000, 1200, 6000, 350, 1500])


def _reference(a_hip, a_knee, b, lo, hi):
    """Exact solve of the same box-constrained QP by enumerating its KKT conditions.

    min a'a + w |A a - b|^2 on lo <= a <= hi is strictly convex: exactly one split
    of the variables into free / at lower / at upper bound satisfies the KKT
    conditions (free variables inside the box, the gradient pushing outward at
    the bounds). An iterative bounded least-squares solver was not accurate
    enough here near saturation (errors of 6e-3 in an activation).
    """
    import itertools

    a_mat, b = np.vstack([a_hip, a_knee]), np.asarray(b, dtype=float)
    q = 2.0 * (np.eye(len(a_hip)) + ALLOCATION_WEIGHT * a_mat.T @ a_mat)
    c = 2.0 * ALLOCATION_WEIGHT * a_mat.T @ b
    n = len(a_hip)
    for pattern in itertools.product((0, 1, 2), repeat=n):  # 0 free, 1 lower, 2 upper
        a = np.where(np.array(pattern) == 1, lo, hi).astype(float)
        free = np.array([k == 0 for k in pattern])
        if free.any():
            fixed = ~free
            a[free] = np.linalg.solve(q[np.ix_(free, free)], c[free] - q[np.ix_(free, fixed)] @ a[fixed])
            if np.any(a[free] < lo[free] - 1e-12) or np.any(a[free] > hi[free] + 1e-12):
                continue
        g = q @ a - c
        at_lo, at_hi = np.array(pattern) == 1, np.array(pattern) == 2
        if np.all(g[at_lo] >= -1e-9) and np.all(g[at_hi] <= 1e-9):
            return a
    raise AssertionError("no KKT point found")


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

    # never worse than the exact solve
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
