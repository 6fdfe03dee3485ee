"""DMP interaction-torque estimator (Zhou 2024, eqs 6-8) as a component."""

import math

import numpy as np
from numpy.testing import assert_allclose

from controllers.dmp import ReferenceGait
from controllers.twolink import TwoLinkModel
from fmus.assistance import DMPTorqueEstimator, interaction_free_torque

P = 1_250_000


def test_template_is_the_inverse_dynamics_along_the_gait():
    model = TwoLinkModel()
    period = 2 * math.pi * 0.3
    f = interaction_free_torque(model, period)
    gait = ReferenceGait()
    s = np.array([0.1, 0.37, 0.8])
    q, dq, ddq = gait.derivative(s, 0), gait.derivative(s, 1) / period, gait.derivative(s, 2) / period**2
    direct = np.array([model.mass_matrix(a) @ c + model.coriolis(a, b) @ b + model.gravity(a) for a, b, c in zip(q, dq, ddq)])
    assert_allclose(f(s), direct, atol=0.02)  # 24 harmonics of a smooth periodic torque
    # derivative consistency: d/ds by the series equals a central difference
    h = 1e-6
    assert_allclose(f(s, 1), (f(s + h) - f(s - h)) / (2 * h), rtol=1e-5, atol=1e-4)


def _run(extra):
    """Feed the estimator the robot's own torque along the gait (plus ``extra``) for one stride."""
    model = TwoLinkModel()
    period = 2 * math.pi * 0.3
    f = interaction_free_torque(model, period)
    est = DMPTorqueEstimator(name="e")
    est.initialize(0)
    n = int(round(period / 1.25e-3))
    out = []
    for k in range(2 * n):
        s = ((k + 1) * 1.25e-3 / period) % 1.0
        tau = f(s)[0]
        est.set_input("tau_meas_hip", float(tau[0] + extra[0]))
        est.set_input("tau_meas_knee", float(tau[1] + extra[1]))
        est.do_step(k * P, P)
        out.append((est.get("tau_int_hip"), est.get("tau_int_knee")))
    return np.array(out), f


def test_no_person_gives_no_interaction_and_a_push_is_recovered():
    free, f = _run((0.0, 0.0))
    peak = np.max(np.abs(f(np.linspace(0, 1, 200))), axis=0)
    # reproduction bound of the learned torque DMP (50 kernels, locally weighted regression
    # as in the paper): 8 % of the peak joint torque (measured 5.7 % hip, 6.8 % knee)
    assert np.all(np.max(np.abs(free), axis=0) < 0.08 * peak)
    pushed, _ = _run((5.0, -3.0))
    assert_allclose(pushed - free, np.tile([5.0, -3.0], (len(free), 1)), atol=1e-9)
