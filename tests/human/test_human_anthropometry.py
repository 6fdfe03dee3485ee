"""Winter anthropometry and the leg's own two-link dynamics."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from human_models.anthropometry import force_scale, leg_segments, length_scale
from human_models.dynamics import LegDynamics
from human_models.errors import AnthropometryError


def test_winter_fractions_for_the_reference_body():
    seg = leg_segments(1.80, 80.0)
    th, sh = seg.thigh, seg.shank_foot
    assert_allclose([th.mass, th.length, th.com], [8.0, 0.245 * 1.8, 0.433 * 0.245 * 1.8], rtol=1e-12)
    assert_allclose(th.inertia, 8.0 * (0.323 * 0.245 * 1.8) ** 2, rtol=1e-12)
    assert_allclose([sh.mass, sh.length, sh.com], [0.061 * 80, 0.246 * 1.8, 0.606 * 0.246 * 1.8], rtol=1e-12)
    assert_allclose(sh.inertia, 0.061 * 80 * (0.416 * 0.246 * 1.8) ** 2, rtol=1e-12)


def test_ankle_height_and_given_segment_lengths():
    seg = leg_segments(1.75, 75.0, thigh_length=0.39, shank_length=0.464)
    assert seg.ankle_height == 0.039 * 1.75
    th, sh = seg.thigh, seg.shank_foot
    # the lengths given, the masses from body mass, COM and gyration from the lengths (Winter 2009, Table 4.1)
    assert (th.length, sh.length, th.mass, sh.mass) == (0.39, 0.464, 0.100 * 75.0, 0.061 * 75.0)
    assert (th.com, sh.com) == (0.433 * 0.39, 0.606 * 0.464)
    assert (th.inertia, sh.inertia) == (7.5 * (0.323 * 0.39) ** 2, 0.061 * 75.0 * (0.416 * 0.464) ** 2)
    only_thigh = leg_segments(1.75, 75.0, thigh_length=0.39)
    assert only_thigh.shank_foot == leg_segments(1.75, 75.0).shank_foot
    assert only_thigh.thigh == th


@pytest.mark.parametrize("key,value", [("thigh_length", 0.0), ("shank_length", -0.4), ("shank_length", float("nan"))])
def test_bad_segment_length_is_rejected(key, value):
    with pytest.raises(AnthropometryError, match=f"leg segments: {key} = {value!r} m must be positive"):
        leg_segments(1.75, 75.0, **{key: value})


def test_scales():
    assert_allclose(length_scale(1.62), 0.9, rtol=1e-12)
    assert_allclose(force_scale(60.0), 0.75, rtol=1e-12)


@pytest.mark.parametrize("height,mass,match", [(0.9, 70.0, "height = 0.9 m"), (2.5, 70.0, "height"), (1.7, 10.0, "mass = 10.0 kg"),
                                               (1.7, 250.0, "mass"), (float("nan"), 70.0, "height")])
def test_out_of_human_range_is_rejected(height, mass, match):
    with pytest.raises(AnthropometryError, match=match):
        leg_segments(height, mass)


def _rk4(dyn, x, dt, steps, tau=(0.0, 0.0)):
    def f(y):
        a = dyn.forward(y[0], y[1], y[2], y[3], *tau)
        return np.array([y[2], y[3], a[0], a[1]])

    x = np.array(x, dtype=float)
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_free_double_pendulum_conserves_energy():
    dyn = LegDynamics(leg_segments(1.7, 65.0))
    x0 = [0.6, 0.9, 0.0, 1.0]
    x1 = _rk4(dyn, x0, 1e-3, 3000)
    assert_allclose(dyn.energy(*x1), dyn.energy(*x0), rtol=1e-8)


def test_inverse_and_forward_dynamics_agree():
    dyn = LegDynamics(leg_segments(1.7, 65.0))
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-1, 1, 4)
        qdd = rng.uniform(-10, 10, 2)
        tau = dyn.inverse(*q, *qdd)
        assert_allclose(dyn.forward(*q, *tau), qdd, rtol=1e-10, atol=1e-10)


def test_static_gravity_torque_by_hand():
    """Straight leg held horizontal (hip 90 deg): the gravity torques by hand."""
    seg = leg_segments(1.75, 70.0)
    th, sh = seg.thigh, seg.shank_foot
    dyn = LegDynamics(seg)
    tau_h, tau_k = dyn.inverse(math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0)
    g = 9.81
    assert_allclose(tau_h, g * (th.mass * th.com + sh.mass * (th.length + sh.com)), rtol=1e-12)
    # gravity pulls the horizontal shank down = towards knee flexion; holding it needs extension torque
    assert_allclose(tau_k, -g * sh.mass * sh.com, rtol=1e-12)


def test_dynamics_match_pinocchio():
    """Cross-check against an independent rigid-body implementation (Pinocchio RNEA)."""
    pin = pytest.importorskip("pinocchio")
    seg = leg_segments(1.72, 68.0)
    th, sh = seg.thigh, seg.shank_foot
    model = pin.Model()
    model.gravity.linear = np.array([0.0, -9.81, 0.0])
    hip = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "hip")
    model.appendBodyToJoint(hip, pin.Inertia(th.mass, np.array([0.0, -th.com, 0.0]), np.diag([1e-9, 1e-9, th.inertia])),
                            pin.SE3.Identity())
    knee_at = pin.SE3(np.eye(3), np.array([0.0, -th.length, 0.0]))
    knee = model.addJoint(hip, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, -1.0])), knee_at, "knee")
    model.appendBodyToJoint(knee, pin.Inertia(sh.mass, np.array([0.0, -sh.com, 0.0]), np.diag([1e-9, 1e-9, sh.inertia])),
                            pin.SE3.Identity())
    data = model.createData()
    dyn = LegDynamics(seg)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, v, a = rng.uniform(-1.0, 1.0, 2), rng.uniform(-3.0, 3.0, 2), rng.uniform(-20.0, 20.0, 2)
        assert_allclose(dyn.inverse(*q, *v, *a), pin.rnea(model, data, q, v, a), rtol=1e-9, atol=1e-9)
