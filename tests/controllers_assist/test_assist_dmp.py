"""Rhythmic DMP gait generator, torque estimator and dead zone (Zhou 2024, eqs 1-9)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.dmp import DMPTorqueEstimator, ReferenceGait, RhythmicDMP, RhythmicDMPParameters, dead_zone
from controllers.errors import ControllerParameterError

DT = 1.25e-3
GAIT = ReferenceGait()


def run(dmp, state, seconds, r0=1.0, kappa=None):
    n = int(round(seconds / DT))
    out = np.empty((n, dmp.n))
    for i in range(n):
        dmp.step(state, DT, r0, kappa)
        out[i] = state.q
    return out


def test_reference_gait_matches_check_values():
    check_hip = [35.8, 32.8, 22.5, 11.4, 1.6, -5.3, -0.9, 17.9, 32.0, 36.7, 35.5]
    check_knee = [5.6, 18.6, 16.5, 10.1, 6.2, 11.6, 33.9, 58.2, 49.8, 18.7, 5.4]
    q = np.degrees(GAIT.angles(np.linspace(0, 1, 11)))
    # the check values are the data (rounded to 0.1 deg); the 6-harmonic fit is 0.06/0.09 deg RMS
    # away from them, 0.31 deg at worst (knee at 0 %)
    assert_allclose(q[:, 0], check_hip, atol=0.3)
    assert_allclose(q[:, 1], check_knee, atol=0.35)


@pytest.mark.parametrize("kappa", [0.2, 0.3, 0.45])
def test_gait_period_is_two_pi_kappa(kappa):
    params = RhythmicDMPParameters(kappa=kappa, n_kernels=30)
    dmp = RhythmicDMP.from_reference_gait(params)
    state = dmp.initial_state(0.0, 1.0, GAIT.derivative)
    q = run(dmp, state, 3 * params.period)[:, 1] - dmp.goal[1]
    t = DT * np.arange(1, q.size + 1)
    # upward zero crossings of the knee, linearly interpolated
    idx = np.where((q[:-1] < 0) & (q[1:] >= 0))[0]
    crossings = t[idx] + DT * (-q[idx]) / (q[idx + 1] - q[idx])
    # the knee crosses its mean upwards once per cycle
    periods = np.diff(crossings)
    assert periods.size >= 2
    assert_allclose(periods, 2 * math.pi * kappa, rtol=1e-4)


def test_reproduction_error_of_learned_gait():
    """Stated bounds: LWR with 50 kernels <= 1.5 deg; least squares <= 0.01 deg (max over a cycle)."""
    for method, bound_deg in (("lwr", 1.5), ("least_squares", 0.01)):
        params = RhythmicDMPParameters(n_kernels=50, kappa=0.3)
        dmp = RhythmicDMP.from_reference_gait(params, method=method)
        state = dmp.initial_state(0.0, 1.0, GAIT.derivative)
        q = run(dmp, state, 2 * params.period)
        t = DT * np.arange(1, q.shape[0] + 1)
        ref = GAIT.angles((t / params.period) % 1.0)
        err = np.degrees(np.abs(q - ref)[t > params.period]).max()
        assert err <= bound_deg, (method, err)
        assert err > 0.0  # compared against something that is not the output itself


@pytest.mark.parametrize("r", [0.5, 0.8, 1.3])
def test_amplitude_scales_with_r(r):
    params = RhythmicDMPParameters(n_kernels=50)
    dmp = RhythmicDMP.from_reference_gait(params, method="least_squares")
    s1 = dmp.initial_state(0.0, 1.0, GAIT.derivative)
    s2 = dmp.initial_state(0.0, r, GAIT.derivative)
    T = params.period
    q1 = run(dmp, s1, 6 * T, r0=1.0)
    q2 = run(dmp, s2, 6 * T, r0=r)
    last = slice(-int(round(T / DT)), None)  # the last cycle, transients gone
    # (q - g) scales with r: the system is linear in f
    assert_allclose(q2[last] - dmp.goal, r * (q1[last] - dmp.goal), atol=1e-4 * np.ptp(q1[last]))
    assert_allclose(np.ptp(q2[last], axis=0), r * np.ptp(q1[last], axis=0), rtol=1e-3)


def test_soft_stop_goes_smoothly_to_goal_and_recovery_returns_to_gait():
    params = RhythmicDMPParameters(n_kernels=50, alpha_r=4.0)
    dmp = RhythmicDMP.from_reference_gait(params, method="least_squares")
    state = dmp.initial_state(0.0, 1.0, GAIT.derivative)
    T = params.period
    run(dmp, state, 1.3 * T)
    stop = run(dmp, state, 4.0, r0=0.0)
    # converges to the goal
    assert_allclose(stop[-1], dmp.goal, atol=math.radians(0.05))
    # smooth: bounded second difference (no step in position or velocity)
    acc = np.diff(stop, 2, axis=0) / DT**2
    assert np.abs(acc).max() < 200.0  # rad/s2, the gait itself peaks near 100
    assert np.abs(np.diff(stop, axis=0)).max() < 0.01  # rad per step
    # recovery: back onto the gait at the current phase
    phase0 = state.phi
    back = run(dmp, state, 6 * T, r0=1.0)
    t = DT * np.arange(1, back.shape[0] + 1)
    ref = GAIT.angles(((phase0 / (2 * math.pi)) + t / T) % 1.0)
    last = t > 5 * T
    assert_allclose(back[last], ref[last], atol=math.radians(0.05))


def test_torque_estimator_and_dead_zone():
    params = RhythmicDMPParameters(n_kernels=40)

    def torque_template(s, order):
        w = 2 * math.pi
        base = [np.sin(w * s) * 5.0, np.cos(w * s) * 3.0]
        if order == 0:
            return np.column_stack(base) + [1.0, -0.5]
        if order == 1:
            return np.column_stack([w * 5.0 * np.cos(w * s), -w * 3.0 * np.sin(w * s)])
        return np.column_stack([-w * w * 5.0 * np.sin(w * s), -w * w * 3.0 * np.cos(w * s)])

    est = DMPTorqueEstimator(RhythmicDMP.from_demonstration(params, torque_template, method="least_squares"))
    state = est.initial_state(0.0, 1.0, torque_template)
    for _ in range(400):
        est.step(state, DT, 1.0)
    s = (400 * DT / params.period) % 1.0
    measured = torque_template(np.array([s]), 0)[0] + np.array([4.0, -0.2])  # interaction added
    tau_i = est.estimate(state, measured)
    assert_allclose(tau_i, [4.0, -0.2], atol=1e-3)
    truncated = dead_zone(tau_i, [2.0, 1.0])
    assert_allclose(truncated, [tau_i[0], 0.0], rtol=0, atol=0)
    # dead zone without offset: jumps by the threshold
    assert dead_zone(2.0, 2.0) == 0.0
    assert_allclose(dead_zone(2.0 + 1e-9, 2.0), 2.0 + 1e-9, rtol=0)
    assert_allclose(dead_zone(-3.0, 2.0), -3.0, rtol=0)
    with pytest.raises(ControllerParameterError, match="threshold"):
        dead_zone(1.0, -1.0)


@pytest.mark.parametrize(
    "kwargs, word",
    [({"kappa": 0.0}, "kappa"), ({"alpha": -1.0}, "alpha"), ({"n_kernels": 1}, "n_kernels"),
     ({"kernel_width": -2.0}, "kernel_width"), ({"alpha_r": 0.0}, "alpha_r")],
)
def test_bad_parameters(kwargs, word):
    with pytest.raises(ControllerParameterError, match=word):
        RhythmicDMPParameters(**kwargs)


def test_bad_weights_and_method():
    with pytest.raises(ControllerParameterError, match="weights shape"):
        RhythmicDMP(RhythmicDMPParameters(n_kernels=10), np.zeros((9, 2)), np.zeros(2))
    with pytest.raises(ControllerParameterError, match="method"):
        RhythmicDMP.from_reference_gait(RhythmicDMPParameters(n_kernels=10), method="gmm")
