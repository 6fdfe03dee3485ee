"""Multi-modal regulator (Zhou 2024, eqs 15-18)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.errors import ControllerParameterError
from controllers.regulator import (
    HUMAN_DOMINANT,
    ROBOT_DOMINANT,
    SOFT_STOP,
    TRANSITION,
    MultiModalRegulator,
    RegulatorParameters,
    deformation_factor,
)

TAU_N, K_TAU, U_U, U_D = 10.0, 0.5, 0.02, 0.005


def test_deformation_factor_exact_at_mode_boundaries():
    assert deformation_factor(0.0, TAU_N, K_TAU, U_U, U_D) == U_U
    assert deformation_factor(K_TAU * TAU_N, TAU_N, K_TAU, U_U, U_D) == U_U
    assert_allclose(deformation_factor(TAU_N, TAU_N, K_TAU, U_U, U_D), U_D, rtol=1e-14)
    assert deformation_factor(TAU_N * 1.5, TAU_N, K_TAU, U_U, U_D) == U_D
    # symmetric in the sign of the torque
    assert deformation_factor(-7.0, TAU_N, K_TAU, U_U, U_D) == deformation_factor(7.0, TAU_N, K_TAU, U_U, U_D)


def test_deformation_factor_continuous_flat_and_monotone():
    tau = np.linspace(0.0, 2.0 * TAU_N, 20001)
    u = deformation_factor(tau, TAU_N, K_TAU, U_U, U_D)
    assert np.all(np.diff(u) <= 0.0)  # monotone non-increasing
    assert np.ptp(u) == pytest.approx(U_U - U_D, rel=1e-12)
    # continuity: no jump larger than the slope allows on this grid
    step = tau[1] - tau[0]
    slope = np.abs(np.diff(u)) / step
    assert slope.max() < 5 * (U_U - U_D) / ((1 - K_TAU) * TAU_N)
    # flat at both edges: one-sided difference quotients vanish
    for edge in (K_TAU * TAU_N, TAU_N):
        for h in (1e-4, -1e-4):
            d = (deformation_factor(edge + h, TAU_N, K_TAU, U_U, U_D) - deformation_factor(edge, TAU_N, K_TAU, U_U, U_D)) / h
            assert abs(d) < 1e-6


def test_modes_and_soft_stop_held_for_protection_time_after_last_exceedance():
    params = RegulatorParameters(tau_n=(10.0, 8.0), k_tau=0.5, u_upper=0.02, u_lower=0.0, tau_safe=(30.0, 25.0),
                                 protection_time=0.5)
    reg = MultiModalRegulator(params)
    state = reg.initial_state()
    dt = 1.25e-3
    out = reg.update(state, 0.0, [1.0, 1.0])
    assert out.mode.tolist() == [HUMAN_DOMINANT, HUMAN_DOMINANT] and out.r0 == 1.0
    out = reg.update(state, dt, [7.0, 20.0])
    assert out.mode.tolist() == [TRANSITION, ROBOT_DOMINANT] and not out.soft_stop
    # exceed on the knee at ticks 10 and 100 (re-arm), then never again
    r0 = []
    for k in range(2, 2000):
        tau = [5.0, 26.0] if k in (10, 100) else [5.0, 5.0]
        out = reg.update(state, k * dt, tau)
        r0.append(out.r0)
        if k in (10, 100):
            assert out.mode.tolist() == [SOFT_STOP, SOFT_STOP]
    r0 = np.array(r0)
    ticks = np.arange(2, 2000)
    protection_ticks = 400  # 0.5 s / 1.25 ms
    assert np.all(r0[ticks < 10] == 1.0)
    assert np.all(r0[(ticks >= 10) & (ticks <= 100 + protection_ticks)] == 0.0)
    assert np.all(r0[ticks > 100 + protection_ticks] == 1.0)


def test_regulator_update_equals_vectorised_formula():
    params = RegulatorParameters(tau_n=(10.0, 8.0), k_tau=(0.5, 0.3), u_upper=(0.02, 0.01), u_lower=(0.005, 0.0),
                                 tau_safe=(1e3, 1e3))
    reg = MultiModalRegulator(params)
    state = reg.initial_state()
    for tau in np.linspace(-12.0, 12.0, 401):
        out = reg.update(state, 0.0, [tau, 0.8 * tau])
        expected = [deformation_factor(tau, 10.0, 0.5, 0.02, 0.005), deformation_factor(0.8 * tau, 8.0, 0.3, 0.01, 0.0)]
        assert_allclose(out.u, expected, rtol=1e-12, atol=1e-18)


def test_r0_is_min_over_joints():
    params = RegulatorParameters(n_joints=4, tau_n=10.0, k_tau=0.5, u_upper=0.01, u_lower=0.0, tau_safe=20.0,
                                 protection_time=1.0, r0_star=0.8)
    reg = MultiModalRegulator(params)
    state = reg.initial_state()
    out = reg.update(state, 0.0, [0.0, 0.0, 21.0, 0.0])
    assert out.r_hat.tolist() == [0.8, 0.8, 0.0, 0.8]
    assert out.r0 == 0.0


@pytest.mark.parametrize(
    "kwargs, word",
    [({"tau_n": -1.0}, "tau_n"), ({"k_tau": 1.0}, "k_tau"), ({"u_upper": 0.01, "u_lower": 0.02}, "lb > ub"),
     ({"protection_time": -1.0}, "protection_time"), ({"tau_safe": (1.0, 2.0, 3.0)}, "tau_safe")],
)
def test_bad_parameters(kwargs, word):
    with pytest.raises(ControllerParameterError, match=word):
        RegulatorParameters(**kwargs)
