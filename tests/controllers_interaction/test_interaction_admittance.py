"""Admittance model: Zhou 2021 eq. 7 and Yang 2024 eq. 24."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.admittance import AdmittanceModel, AdmittanceParameters
from controllers.errors import ControllerParameterError


def _step(model, tau, n):
    s = model.initial_state()
    out = np.empty((n, 2, model.params.n_channels))
    for k in range(n):
        e, v = model.update(s, np.asarray(tau, dtype=float))
        out[k, 0], out[k, 1] = e, v
    return out


def _second_order_step(m, b, k, tau, t):
    """Closed-form response of m e'' + b e' + k e = tau (step at t=0, rest)."""
    wn, zeta = np.sqrt(k / m), b / (2 * np.sqrt(k * m))
    e_inf = tau / k
    if zeta < 1:
        wd = wn * np.sqrt(1 - zeta**2)
        env = np.exp(-zeta * wn * t)
        e = e_inf * (1 - env * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
        v = e_inf * env * (wn**2 / wd) * np.sin(wd * t)
    else:
        r1 = -wn * (zeta - np.sqrt(zeta**2 - 1))
        r2 = -wn * (zeta + np.sqrt(zeta**2 - 1))
        e = e_inf * (1 + (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r1 - r2))
        v = e_inf * r1 * r2 * (np.exp(r1 * t) - np.exp(r2 * t)) / (r1 - r2)
    return e, v


@pytest.mark.parametrize("method", ["zoh", "euler", "semi_implicit"])
def test_interaction_am_steady_state_is_torque_over_stiffness(method):
    p = AdmittanceParameters(inertia=(0.2, 0.0), damping=(30.0, 5.0), stiffness=(100.0, 100.0),
                             sample_period=0.001, discretisation=method)
    out = _step(AdmittanceModel(p), (20.0, -12.0), 20000)
    assert_allclose(out[-1, 0], [0.2, -0.12], rtol=1e-9)
    assert_allclose(out[-1, 1], 0.0, atol=1e-9)


@pytest.mark.parametrize("m, b, k", [(0.2, 30.0, 100.0), (0.2, 3.0, 100.0), (1.0, 25.0, 100.0)])
def test_interaction_am_zoh_step_matches_closed_form(m, b, k):
    T = 0.0125
    model = AdmittanceModel(AdmittanceParameters(inertia=(m,), damping=(b,), stiffness=(k,), sample_period=T))
    out = _step(model, (15.0,), 300)
    t = T * np.arange(1, 301)
    e, v = _second_order_step(m, b, k, 15.0, t)
    assert_allclose(out[:, 0, 0], e, rtol=1e-9, atol=1e-12)
    assert_allclose(out[:, 1, 0], v, rtol=1e-9, atol=1e-10)


def test_interaction_am_first_order_zoh_matches_closed_form():
    T, b, k = 0.0125, 5.0, 100.0
    model = AdmittanceModel(AdmittanceParameters(inertia=(0.0,), damping=(b,), stiffness=(k,), sample_period=T))
    out = _step(model, (10.0,), 100)
    t = T * np.arange(1, 101)
    assert_allclose(out[:, 0, 0], 10.0 / k * (1 - np.exp(-k / b * t)), rtol=1e-12)
    assert_allclose(out[:, 1, 0], 10.0 / b * np.exp(-k / b * t), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["euler", "semi_implicit"])
def test_interaction_am_euler_variants_converge_to_exact(method):
    m, b, k, T = 0.2, 30.0, 100.0, 1e-4
    model = AdmittanceModel(AdmittanceParameters(inertia=(m,), damping=(b,), stiffness=(k,), sample_period=T,
                                                 discretisation=method))
    out = _step(model, (15.0,), 5000)
    e, _ = _second_order_step(m, b, k, 15.0, T * np.arange(1, 5001))
    err = np.abs(out[:, 0, 0] - e).max()
    assert_allclose(err / 0.15, 0.0, atol=5e-3)
    assert err > 1e-9  # they are approximations, not the exact map


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"stiffness": (-1.0, 100.0)}, "stiffness"),
        ({"damping": (30.0,)}, "damping"),
        ({"inertia": (0.0, 0.2), "damping": (0.0, 30.0)}, "damping must be > 0"),
        ({"sample_period": 0.0}, "sample_period"),
        ({"discretisation": "tustin"}, "zoh, euler, semi_implicit"),
    ],
)
def test_interaction_am_bad_parameters(kwargs, match):
    with pytest.raises(ControllerParameterError, match=match):
        AdmittanceParameters(**kwargs)
