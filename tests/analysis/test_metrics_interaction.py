"""Metrics on analytic signals with known values."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.analysis.metrics import aws, cfp, dsj_amplitude, dsj_range, epud, jerk, nrmsd, nrmste, rmstd, sat
from cosim.errors import ParameterError


def _min_jerk(d, duration, n):
    t = np.linspace(0.0, duration, n)
    s = t / duration
    return d * (10 * s**3 - 15 * s**4 + 6 * s**5), t[1] - t[0]


def test_metrics_dsj_min_jerk_is_720():
    x, dt = _min_jerk(0.6, 1.5, 3001)
    assert_allclose(dsj_amplitude(x, dt), 720.0, rtol=1e-4)
    assert_allclose(dsj_range(x, dt), 720.0, rtol=1e-4)
    # dimensionless: independent of amplitude and duration
    x2, dt2 = _min_jerk(-2.0, 0.4, 3001)
    assert_allclose(dsj_amplitude(x2, dt2), 720.0, rtol=1e-4)


def test_metrics_dsj_sine_amplitude_vs_range():
    period, a = 2.0, 0.3
    t = np.linspace(0, period, 4001)
    x = a * np.sin(2 * np.pi * t / period)
    dt = t[1] - t[0]
    assert_allclose(dsj_amplitude(x, dt), (2 * np.pi) ** 6 / 2, rtol=1e-4)
    assert_allclose(dsj_range(x, dt), (2 * np.pi) ** 6 / 8, rtol=1e-4)
    both = dsj_range(np.stack([x, 2 * x], axis=1), dt)
    assert_allclose(both, [(2 * np.pi) ** 6 / 8] * 2, rtol=1e-4)


def test_metrics_jerk_of_cubic():
    t = np.linspace(0, 1, 101)
    assert_allclose(jerk(2.0 * t**3, t[1] - t[0]), 12.0, rtol=1e-8)


def test_metrics_epud_constant_force_over_known_deviation():
    dev = 0.05 * np.sin(np.linspace(0, 3, 300)) ** 2
    assert_allclose(epud(np.full(300, 7.5), dev), 7.5, rtol=1e-12)
    # force 10 over deviation 0.1 (100 samples) and force 2 over deviation 0.3 (100 samples)
    f = np.r_[np.full(100, 10.0), np.full(100, -2.0)]
    d = np.r_[np.full(100, 0.1), np.full(100, 0.3)]
    assert_allclose(epud(f, d), (100 * 1.0 + 100 * 0.6) / (100 * 0.4), rtol=1e-12)
    # vector form: |f . d| / ||d||
    fv = np.tile([3.0, 4.0], (50, 1))
    dv = np.tile([0.03, 0.04], (50, 1))
    assert_allclose(epud(fv, dv), 5.0, rtol=1e-12)
    assert_allclose(epud(np.ones(10), np.zeros(10)), 0.0)


def test_metrics_sat_and_cfp():
    n, dt = 201, 0.01  # 2 s
    tau = np.tile([3.0, 4.0], (n, 1))
    assert_allclose(sat(tau, dt), 10.0, rtol=1e-12)
    fn = np.tile([1.0, 2.0], (n, 1))
    j = np.array([[0.5, 0.0], [0.2, 0.4]])
    expected = np.linalg.norm(j.T @ [1.0, 2.0]) * 2.0 / 10.0
    assert_allclose(cfp(fn, j, tau, dt), expected, rtol=1e-12)
    assert_allclose(cfp(fn, np.broadcast_to(j, (n, 2, 2)), tau, dt), expected, rtol=1e-12)


def test_metrics_nrmsd_nrmste_rmstd_aws():
    t = np.linspace(0, 2, 2001)
    qd = np.sin(2 * np.pi * t)  # range 2
    q = qd - 0.1
    assert_allclose(nrmsd(qd, q), 0.05, rtol=1e-9)
    assert_allclose(nrmste(np.stack([qd, 2 * qd], 1), np.stack([q, 2 * qd - 0.4], 1)), [0.05, 0.1], rtol=1e-9)
    assert_allclose(rmstd(qd, qd + 0.2), 0.2, rtol=1e-12)
    dev = 0.3 * np.sin(2 * np.pi * t[:-1])  # whole periods: RMS = A/sqrt(2)
    assert_allclose(rmstd(np.zeros_like(dev), dev), 0.3 / np.sqrt(2), rtol=1e-9)
    assert_allclose(aws(10.0, 80.0), 0.125)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: dsj_amplitude(np.ones(10), 0.0), "dt"),
        (lambda: dsj_range(np.ones(4), 0.01), "at least 5"),
        (lambda: epud(np.ones(3), np.ones(4)), "shape"),
        (lambda: aws(1.0, 0.0), "T_w"),
        (lambda: nrmsd(np.ones(5), np.ones(5)), "zero range"),
        (lambda: sat(np.array([1.0, np.nan]), 0.1), "NaN"),
    ],
)
def test_metrics_bad_inputs(call, match):
    with pytest.raises(ParameterError, match=match):
        call()
