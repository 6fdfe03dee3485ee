"""TDA (Zhou 2021 eqs 1-6, 15-36; Losey & O'Malley 2018 normalisation)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from controllers.errors import ControllerParameterError
from controllers.tda import (
    TDAParameters,
    TrajectoryDeformation,
    constrained_inverse,
    constraint_matrix,
    finite_difference_matrix,
    tda_shape,
    waypoint_count,
)


def _literal_w(n):
    # Zhou 2021, eq. 33 as printed.
    z = finite_difference_matrix(n)
    c = constraint_matrix(n)
    r_inv = np.linalg.inv(z.T @ z)
    return (np.eye(n) - r_inv @ c.T @ np.linalg.inv(c @ r_inv @ c.T) @ c) @ r_inv


@pytest.mark.parametrize("n", [5, 9, 15])
def test_interaction_stable_w_equals_eq33(n):
    w, w_norm = constrained_inverse(n)
    assert_allclose(w, _literal_w(n), rtol=1e-7, atol=1e-9 * np.abs(w).max())
    assert_allclose(w_norm, np.linalg.norm(_literal_w(n), 2), rtol=1e-7)


@pytest.mark.parametrize("n", [11, 41, 81])
def test_interaction_tda_closed_form_equals_kkt_solve(n):
    delta, u, tau = 0.0125, 0.3, 7.0
    p = (n - 1) * delta
    beta = np.linspace(0.5, 1.5, n)
    w, w_norm = constrained_inverse(n)
    alpha = delta / ((p + delta) * w_norm)  # Zhou 2021, eq. 35
    closed = u * alpha * w @ beta * tau  # eq. 32
    # Direct KKT solve of problem (29): grad of (26) + C^T lambda = 0, C x = 0.
    z, c = finite_difference_matrix(n), constraint_matrix(n)
    kkt = np.block([[z.T @ z / (alpha * u), c.T], [c, np.zeros((4, 4))]])
    rhs = np.concatenate([beta * tau, np.zeros(4)])
    direct = np.linalg.solve(kkt, rhs)[:n]
    assert_allclose(closed, direct, rtol=1e-6, atol=1e-9 * np.abs(direct).max())
    # And eq. 3 (V = delta H tau, H = W beta / ((p+delta)||W||)) is the same thing.
    h = tda_shape(n, delta, "zhou2021", beta)
    assert_allclose(u * delta * h * tau, closed, rtol=1e-12)


@pytest.mark.parametrize("norm", ["zhou2021", "losey2018"])
def test_interaction_tda_shape_zero_value_and_slope_at_ends(norm):
    h = tda_shape(81, 0.0125, norm)
    assert_array_equal(h[[0, 1, -2, -1]], 0.0)
    assert np.all(h[2:-2] > 0.0)
    assert_allclose(h, h[::-1], rtol=1e-9, atol=1e-12 * h.max())  # symmetric bell for beta = 1
    assert int(np.argmax(h)) == 40


def test_interaction_losey_shape_norm_is_sqrt_n():
    h = tda_shape(61, 0.01, "losey2018")
    assert_allclose(np.linalg.norm(h), np.sqrt(61), rtol=1e-12)


def _run(tda, torques):
    state = tda.initial_state()
    out = np.empty_like(torques)
    for k, tau in enumerate(torques):
        out[k] = tda.update(state, tau)[0]
    return out


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), norm=st.sampled_from(["zhou2021", "losey2018"]))
def test_interaction_receding_window_equals_fir(seed, norm):
    rng = np.random.default_rng(seed)
    tda = TrajectoryDeformation(
        TDAParameters(prediction_time=0.5, sample_period=0.0125, deformation_factor=(0.02, 0.05), normalisation=norm)
    )
    torques = rng.normal(0.0, 10.0, size=(150, 2))
    receding = _run(tda, torques)
    taps = tda.fir_taps()
    fir = np.stack([np.convolve(torques[:, j], taps[:, j])[: len(torques)] for j in range(2)], axis=1)
    assert_allclose(receding, fir, rtol=1e-10, atol=1e-14)


def test_interaction_returns_exactly_to_reference_within_prediction_time():
    delta, p = 0.0125, 1.0
    tda = TrajectoryDeformation(TDAParameters(prediction_time=p, sample_period=delta, deformation_factor=(0.0125, 0.02)))
    n_steps, stop = 400, 160  # torque on for samples 40..159
    torques = np.zeros((n_steps, 2))
    torques[40:stop] = (20.0, -15.0)
    dev = _run(tda, torques)  # dev[k] is the deviation at t_{k+1}
    n = tda.params.n_waypoints
    k_back = stop + n - 4  # deviation at t_{k+1} with k+1 - stop = N - 3 samples < p
    assert (k_back + 1 - stop) * delta < p
    assert_array_equal(dev[k_back:], 0.0)
    assert np.all(np.abs(dev[k_back - 1]) > 0.0)
    assert np.all(np.abs(dev[stop]) > 1e-3)


def _peak(norm, p):
    delta = 0.01
    tda = TrajectoryDeformation(
        TDAParameters(prediction_time=p, sample_period=delta, deformation_factor=(0.0125,), normalisation=norm)
    )
    t = np.arange(int(10 / delta)) * delta
    f = ((t >= 2) & (t <= 5)).astype(float)[:, None]  # Zhou 2021, eq. 11
    return np.abs(_run(tda, f)).max()


def test_interaction_peak_levels_off_zhou_and_grows_losey():
    zhou = [_peak("zhou2021", p) for p in (1.0, 2.0, 3.0)]
    losey = [_peak("losey2018", p) for p in (1.0, 2.0, 3.0)]
    assert_allclose(zhou[1] / zhou[0], 1.0, atol=0.03)
    assert_allclose(zhou[2] / zhou[0], 1.0, atol=0.03)
    assert_allclose(losey[1] / losey[0], 2.0, rtol=0.05)
    assert_allclose(losey[2] / losey[0], 3.0, rtol=0.05)


def test_interaction_multi_update_shift_returns_within_prediction_time():
    tda = TrajectoryDeformation(TDAParameters(prediction_time=0.5, sample_period=0.00125, deformation_factor=(0.1,), shift=10))
    torques = np.zeros((200, 1))
    torques[10:50] = 5.0
    dev = _run(tda, torques)
    # 0.5 s = 40 updates of 12.5 ms
    assert np.abs(dev[50]).max() > 0.0
    assert_array_equal(dev[50 + 40 :], 0.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"deformation_factor": (-0.1, 0.1)}, "deformation_factor"),
        ({"prediction_time": 0.03, "sample_period": 0.01}, "N >= 5"),
        ({"prediction_time": 1.005, "sample_period": 0.01}, "whole number"),
        ({"prediction_time": -1.0}, "prediction time"),
        ({"sample_period": 0.0}, "sample period"),
        ({"normalisation": "bogus"}, "zhou2021, losey2018"),
        ({"shift": 0}, "shift"),
        ({"prediction_vector": (1.0, 1.0)}, "prediction vector"),
    ],
)
def test_interaction_tda_bad_parameters(kwargs, match):
    with pytest.raises(ControllerParameterError, match=match):
        TDAParameters(**kwargs)


def test_interaction_waypoint_count():
    assert waypoint_count(1.0, 0.0125) == 81
    assert waypoint_count(0.75, 0.0125) == 61
