"""Master correctness against a closed-form solution.

Two integrator components coupled into a harmonic oscillator,
x1' = x2, x2' = -x1, x1(0) = 1, x2(0) = 0, so x1 = cos t, x2 = -sin t.
Each integrator is exact for its held input, so all error comes from the
co-simulation coupling (zero-order hold of the exchanged values): the global
error must shrink at first order in the communication step, for Jacobi and
Gauss-Seidel, and Gauss-Seidel's error constant is smaller (it uses the newer
value on one of the two connections).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.master import Master, System
from fmus.examples import Integrator

T_END_NS = 2_000_000_000


def oscillator_error(period_ns: int, method: str) -> float:
    s = System("oscillator")
    a = s.add(Integrator(name="a", period_ns=period_ns))
    b = s.add(Integrator(name="b", period_ns=period_ns))
    a.set("k", 1.0)
    a.set("y0", 1.0)
    b.set("k", -1.0)
    b.set("y0", 0.0)
    s.connect("b.y", "a.u")
    s.connect("a.y", "b.u")
    m = Master(s, method=method, record=["a.y", "b.y"])
    m.run(T_END_NS)
    t = np.array([r[0] for r in m.rows]) / 1e9
    y = np.array([r[1] for r in m.rows])
    return float(np.max(np.hypot(y[:, 0] - np.cos(t), y[:, 1] + np.sin(t))))


@pytest.mark.parametrize("method", ["jacobi", "gauss-seidel"])
def test_global_error_is_first_order(method):
    periods = [8_000_000, 4_000_000, 2_000_000, 1_000_000]
    errors = [oscillator_error(p, method) for p in periods]
    orders = [math.log2(e1 / e2) for e1, e2 in zip(errors, errors[1:])]
    assert_allclose(orders, 1.0, atol=0.08)
    assert errors[-1] < 2.5e-3


def test_gauss_seidel_is_more_accurate_than_jacobi():
    gs, jac = oscillator_error(2_000_000, "gauss-seidel"), oscillator_error(2_000_000, "jacobi")
    # Jacobi's one-step map has spectral radius sqrt(1+h^2) > 1 (the energy grows),
    # Gauss-Seidel's is exactly 1 (a symplectic-Euler-like scheme)
    assert gs < 0.6 * jac


def test_gauss_seidel_conserves_the_oscillator_amplitude():
    """GS on this pair is symplectic Euler: the amplitude stays within O(h) of 1."""
    s = System("oscillator")
    a = s.add(Integrator(name="a", period_ns=1_000_000))
    b = s.add(Integrator(name="b", period_ns=1_000_000))
    a.set("y0", 1.0)
    b.set("k", -1.0)
    s.connect("b.y", "a.u")
    s.connect("a.y", "b.u")
    m = Master(s, record=["a.y", "b.y"])
    m.run(20_000_000_000)
    y = np.array([r[1] for r in m.rows])
    assert_allclose(np.hypot(y[:, 0], y[:, 1]), 1.0, atol=1.5e-3)
