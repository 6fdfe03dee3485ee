"""The TD-MACCS TDA predictor: TDA whose deformation factor is an input (Zhou 2024, eqs 10-14)."""

import numpy as np
from numpy.testing import assert_allclose

from fmus.interaction import TDAJoint, TDAPredictor

P = 12_500_000


def run(comp, torques, u=None, ref=0.2):
    comp.set("prediction_time", 0.5)
    comp.initialize(0)
    out = []
    for k, tau in enumerate(torques):
        comp.set_input("tau_int_hip", tau)
        comp.set_input("tau_int_knee", -tau)
        comp.set_input("q_ref_hip", ref)
        if u is not None:
            comp.set_input("u_hip", u[k])
            comp.set_input("u_knee", u[k])
        comp.do_step(k * P, P)
        out.append((comp.get("q_d_hip"), comp.get("deformation_hip"), comp.get("deformation_knee")))
    return np.array(out)


def test_constant_factor_equals_the_2021_tda():
    taus = [5.0] * 40 + [0.0] * 60
    tda = TDAJoint(name="t")
    tda.set("deformation_factor_hip", 0.01)
    tda.set("deformation_factor_knee", 0.01)
    tda.set("prediction_time", 0.5)
    a = run(tda, taus)
    b = run(TDAPredictor(name="p"), taus, u=[0.01] * 100)
    assert_allclose(b, a, rtol=1e-13, atol=1e-16)
    assert_allclose(a[:, 0] - a[:, 1], 0.2, atol=1e-15)  # desired = reference + deviation


def test_zero_factor_gives_no_deformation_and_deformation_returns_to_reference():
    taus = [8.0] * 30 + [0.0] * 70
    u = [0.0] * 10 + [0.02] * 20 + [0.0] * 70
    d = run(TDAPredictor(name="p"), taus, u=u)
    assert_allclose(d[:10, 1], 0.0, atol=0)
    assert np.max(d[:, 1]) > 0.01
    # the torque stops at update 30; the window (p = 0.5 s = 40 samples) has flushed by then
    assert_allclose(d[30 + 40:, 1], 0.0, atol=1e-15)
    assert_allclose(d[:, 2], -d[:, 1], rtol=1e-12)
