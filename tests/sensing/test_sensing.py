"""Cuff forces -> interaction torque and ankle force: virtual work and the exact solve."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.errors import ControllerParameterError
from controllers.interaction_sensing import CuffGeometry, interaction_from_cuffs
from controllers.twolink import TwoLinkModel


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
