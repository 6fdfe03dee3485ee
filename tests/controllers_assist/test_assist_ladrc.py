"""LADRC (Zhou 2024, eqs 19-25) against PD (Zhou 2021)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.errors import ControllerParameterError
from controllers.ladrc import LADRCController, LADRCParameters, continuous_observer_matrix
from controllers.pd import PDController, PDParameters

DT = 1.25e-3
J_NOMINAL = 0.5  # kg.m2
DAMPING = 0.5  # N.m.s/rad


@pytest.mark.parametrize("w", [20.0, 150.0, 400.0])
def test_observer_poles_at_minus_w(w):
    a_lc, gain = continuous_observer_matrix(w)
    assert_allclose(gain, [3 * w, 3 * w**2, w**3], rtol=1e-15)
    # characteristic polynomial (s + w)^3: exact, unlike the eigenvalues of a triple root
    assert_allclose(np.poly(a_lc), [1.0, 3 * w, 3 * w**2, w**3], rtol=1e-12)
    ctrl = LADRCController(LADRCParameters(b=1.0, observer_bandwidth=w, kp=100.0, kd=20.0))
    beta = math.exp(-w * DT)
    assert_allclose(np.poly(ctrl.discrete_observer_matrix(0)), np.poly([beta] * 3), atol=1e-12)


def simulate(controller, inertia, t_end=4.0, sub=10):
    """1-DoF joint J q'' + B q' = tau + d(t) with d unknown; RK4 substeps, torque held."""
    q, qd = 0.0, 0.0
    n = int(round(t_end / DT))
    err = np.empty(n)
    torques = np.empty(n)
    for k in range(n):
        t = k * DT
        q_d = 0.4 * math.sin(2 * math.pi * 0.5 * t)
        qd_d = 0.4 * 2 * math.pi * 0.5 * math.cos(2 * math.pi * 0.5 * t)
        tau = controller(q_d, qd_d, q, qd)
        torques[k] = tau
        err[k] = q - q_d  # the error the controller saw
        h = DT / sub

        def f(s, x):
            d = 3.0 + 2.0 * math.sin(2 * math.pi * 1.5 * s)  # N.m, constant plus sine
            return np.array([x[1], (tau + d - DAMPING * x[1]) / inertia])

        x = np.array([q, qd])
        s = t
        for _ in range(sub):
            k1 = f(s, x)
            k2 = f(s + h / 2, x + h / 2 * k1)
            k3 = f(s + h / 2, x + h / 2 * k2)
            k4 = f(s + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            s += h
        q, qd = x
    return err, torques


def make_ladrc(wc=30.0, wo=300.0):
    ctrl = LADRCController(LADRCParameters(b=1.0 / J_NOMINAL, observer_bandwidth=wo, kp=wc * wc, kd=2 * wc))
    state = ctrl.initial_state()
    return lambda q_d, qd_d, q, qd: float(ctrl.update(state, np.array([q_d]), np.array([q]))[0])


def make_pd(wc=30.0):
    # the same closed-loop bandwidth as the LADRC's state feedback, scaled by the nominal inertia
    pd = PDController(PDParameters(kp=(J_NOMINAL * wc * wc,), kd=(J_NOMINAL * 2 * wc,)))
    return lambda q_d, qd_d, q, qd: float(pd.torque([q_d], [qd_d], np.array([q]), np.array([qd]))[0])


def test_ladrc_rejects_disturbance_much_better_than_pd():
    err_l, _ = simulate(make_ladrc(), J_NOMINAL)
    err_p, _ = simulate(make_pd(), J_NOMINAL)
    late = slice(int(1.0 / DT), None)
    rms_l = np.sqrt(np.mean(err_l[late] ** 2))
    rms_p = np.sqrt(np.mean(err_p[late] ** 2))
    assert rms_l < 0.1 * rms_p, (rms_l, rms_p)
    assert rms_l < 1e-3  # rad


def test_ladrc_stable_with_twice_the_inertia():
    err, tau = simulate(make_ladrc(), 2.0 * J_NOMINAL, t_end=6.0)
    late = slice(int(2.0 / DT), None)
    assert np.all(np.isfinite(err))
    assert np.abs(err[late]).max() < 0.01  # rad: bounded and small
    # no growing oscillation: the last second is no worse than the one before
    last = np.abs(err[-int(1 / DT):]).max()
    before = np.abs(err[-int(2 / DT):-int(1 / DT)]).max()
    assert last <= 1.5 * before + 1e-6


def test_pd_torque_and_clamp():
    pd = PDController(PDParameters(kp=(100.0, 50.0), kd=(10.0, 5.0), tau_max=20.0))
    tau = pd.torque([0.1, 1.0], [0.0, 0.0], np.array([0.0, 0.0]), np.array([0.5, 0.0]))
    assert_allclose(tau, [100 * 0.1 - 10 * 0.5, 20.0], rtol=1e-12)


@pytest.mark.parametrize(
    "cls, kwargs, word",
    [(PDParameters, {"kp": (-1.0, 1.0)}, "kp"), (PDParameters, {"kd": (1.0,)}, "joints"),
     (PDParameters, {"tau_max": 0.0}, "tau_max"), (LADRCParameters, {"b": (0.0, 1.0)}, "b"),
     (LADRCParameters, {"observer_bandwidth": (-5.0, 5.0)}, "observer_bandwidth"),
     (LADRCParameters, {"kd": (-1.0, 1.0)}, "kd"), (LADRCParameters, {"sample_period": 0.0}, "sample_period"),
     (LADRCParameters, {"kp": (1.0, 2.0, 3.0)}, "sizes")],
)
def test_bad_parameters(cls, kwargs, word):
    with pytest.raises(ControllerParameterError, match=word):
        cls(**kwargs)
