"""Cuff forces -> interaction torque and ankle force: virtual work and the exact solve."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.errors import ControllerParameterError
from controllers.interaction_sensing import CuffGeometry, interaction_from_cuff_forces, interaction_from_cuffs
from controllers.twolink import TwoLinkModel
from fmus.sensing import CuffInteraction


def point(geo, q, link, d):
    q1, q2 = q
    if link == "thigh":
        return d * np.array([np.sin(q1), -np.cos(q1)])
    return geo.thigh_length * np.array([np.sin(q1), -np.cos(q1)]) + d * np.array([np.sin(q1 - q2), -np.cos(q1 - q2)])


@pytest.mark.parametrize("q", [(0.3, 0.6), (-0.2, 1.2), (1.0, 0.1)])
def test_torque_is_the_virtual_work_of_the_cuff_forces(q):
    geo = CuffGeometry(cuff_thigh=0.25, cuff_calf=0.18)
    ft, fc = np.array([12.0, -3.0]), np.array([-5.0, 7.0])
    tau, _ = interaction_from_cuffs(geo, *q, ft, fc)
    eps = 1e-7
    for i in range(2):
        dq = np.zeros(2)
        dq[i] = eps
        work = ft @ (point(geo, np.add(q, dq), "thigh", 0.25) - point(geo, np.subtract(q, dq), "thigh", 0.25)) / (2 * eps)
        work += fc @ (point(geo, np.add(q, dq), "calf", 0.18) - point(geo, np.subtract(q, dq), "calf", 0.18)) / (2 * eps)
        assert_allclose(tau[i], work, rtol=1e-7, atol=1e-9)


def test_ankle_force_reproduces_the_torque_away_from_the_singularity():
    geo = CuffGeometry(damping=0.0)
    q = (0.4, 0.9)
    tau, f = interaction_from_cuffs(geo, *q, np.array([10.0, 2.0]), np.array([-4.0, 6.0]))
    j = TwoLinkModel().ankle_jacobian(np.array(q))
    assert_allclose(j.T @ f, tau, rtol=1e-12, atol=1e-12)


def test_straight_knee_stays_bounded():
    tau, f = interaction_from_cuffs(CuffGeometry(), 0.2, 0.0, np.array([10.0, 0.0]), np.array([10.0, 0.0]))
    assert np.all(np.isfinite(f)) and np.linalg.norm(f) < 1e4


def test_cuff_outside_link_is_an_error():
    with pytest.raises(ControllerParameterError, match="cuff_calf = 0.6 m is outside the shank"):
        CuffGeometry(cuff_calf=0.6)


def _random_cases(n=50):
    rng = np.random.default_rng(8)
    q = rng.uniform([-0.5, 0.0], [1.2, 1.6], size=(n, 2))
    q[0, 1] = 0.0  # the straight knee, where the damped solve matters
    f = rng.uniform(-80.0, 80.0, size=(n, 4))
    return q, f


def test_scalar_path_equals_the_array_path_bit_for_bit():
    geo = CuffGeometry(cuff_thigh=0.22, cuff_calf=0.25)
    q, f = _random_cases()
    for (q1, q2), (ftx, fty, fcx, fcy) in zip(q, f):
        tau, force = interaction_from_cuffs(geo, q1, q2, np.array([ftx, fty]), np.array([fcx, fcy]))
        scalar = interaction_from_cuff_forces(geo, float(q1), float(q2), float(ftx), float(fty), float(fcx), float(fcy))
        assert_allclose(scalar, np.concatenate([tau, force]), rtol=0.0, atol=0.0)


def test_component_outputs_are_the_array_path_and_the_magnitude():
    c = CuffInteraction()
    c.set_many({"cuff_thigh_position": 0.22, "cuff_calf_position": 0.25})
    c.initialize(0)
    geo = CuffGeometry(cuff_thigh=0.22, cuff_calf=0.25)
    q, f = _random_cases(20)
    t = 0
    for (q1, q2), (ftx, fty, fcx, fcy) in zip(q, f):
        c.set_many({"q_hip": q1, "q_knee": q2, "F_cuff_thigh_x": ftx, "F_cuff_thigh_y": fty,
                    "F_cuff_calf_x": fcx, "F_cuff_calf_y": fcy})
        c.do_step(t, c.period_ns)
        t += c.period_ns
        tau, force = interaction_from_cuffs(geo, q1, q2, np.array([ftx, fty]), np.array([fcx, fcy]))
        expected = [*tau, *force, np.hypot(*force)]
        assert_allclose([c.get(n) for n in ("tau_int_hip", "tau_int_knee", "F_int_x", "F_int_y", "F_int")],
                        expected, rtol=0.0, atol=0.0)
        assert all(type(v) is float for v in c.y), [type(v) for v in c.y]
    c.terminate()
