"""The analytic 2-link model: physical identities; the scalar kinematics every caller shares."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.errors import ControllerParameterError
from controllers import twolink
from controllers.htda import PlanarLegModel
from controllers.twolink import RobotModel, TwoLinkModel, TwoLinkParameters

RNG = np.random.default_rng(7)


def rk4(model, x, dt):
    def f(x):
        return np.concatenate([x[2:], model.forward_dynamics(x[:2], x[2:], np.zeros(2))])

    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_is_a_robot_model():
    assert isinstance(TwoLinkModel(), RobotModel)


def test_free_double_pendulum_conserves_energy():
    model = TwoLinkModel()
    x = np.array([1.2, 0.8, 0.0, 2.0])
    e0 = model.energy(x[:2], x[2:])
    energies = []
    for _ in range(4000):  # 4 s at 1 ms
        x = rk4(model, x, 1e-3)
        energies.append(model.energy(x[:2], x[2:]))
    # the motion is far from the rest energy (so the check is meaningful)
    assert np.ptp(x) > 0.1
    assert_allclose(energies, e0, atol=1e-6 * (abs(e0) + 1.0))


@pytest.mark.parametrize("inertia_about", ["com", "joint"])
def test_mass_matrix_symmetric_positive_definite(inertia_about):
    model = TwoLinkModel(TwoLinkParameters(inertia_about=inertia_about))
    for q in RNG.uniform(-3, 3, size=(50, 2)):
        m = model.mass_matrix(q)
        assert_allclose(m, m.T, rtol=0, atol=0)
        assert np.linalg.eigvalsh(m).min() > 1e-3


def test_mdot_minus_2c_is_skew_symmetric():
    model = TwoLinkModel()
    h = 1e-6
    for _ in range(30):
        q, qd = RNG.uniform(-2, 2, 2), RNG.uniform(-5, 5, 2)
        mdot = (model.mass_matrix(q + h * qd) - model.mass_matrix(q - h * qd)) / (2 * h)
        s = mdot - 2 * model.coriolis(q, qd)
        assert_allclose(s + s.T, 0.0, atol=1e-7)
        # and it is not trivially zero
        assert np.abs(s).max() > 1e-3 or abs(qd[0]) < 0.1


def test_gravity_is_gradient_of_potential():
    model = TwoLinkModel()
    h = 1e-6
    for q in RNG.uniform(-2, 2, size=(10, 2)):
        grad = [
            (model.energy(q + h * e, np.zeros(2)) - model.energy(q - h * e, np.zeros(2))) / (2 * h) for e in np.eye(2)
        ]
        assert_allclose(model.gravity(q), grad, atol=1e-6)


def test_kinematics_conventions_and_derivatives():
    model = TwoLinkModel()
    p = model.params
    assert_allclose(model.ankle_position(np.zeros(2)), [0.0, -(p.L1 + p.L2)], atol=1e-15)
    # hip flexion moves the ankle forward, knee flexion moves it backward
    assert model.ankle_position(np.array([0.1, 0.0]))[0] > 0
    assert model.ankle_position(np.array([0.0, 0.1]))[0] < 0
    h = 1e-6
    for _ in range(10):
        q, qd = RNG.uniform(-1, 1, 2), RNG.uniform(-3, 3, 2)
        jac = np.column_stack(
            [(model.ankle_position(q + h * e) - model.ankle_position(q - h * e)) / (2 * h) for e in np.eye(2)]
        )
        assert_allclose(model.ankle_jacobian(q), jac, atol=1e-8)
        jdot = (model.ankle_jacobian(q + h * qd) - model.ankle_jacobian(q - h * qd)) / (2 * h)
        assert_allclose(model.ankle_jacobian_dot(q, qd), jdot, atol=1e-7)
        qk = np.array([q[0], abs(q[1]) + 0.05])
        assert_allclose(model.inverse_kinematics(model.ankle_position(qk)), qk, atol=1e-10)


@pytest.mark.parametrize(
    "kwargs, word",
    [({"m1": -1.0}, "m1"), ({"L2": 0.0}, "L2"), ({"I1": -0.1}, "I1"), ({"inertia_about": "hip"}, "inertia_about"),
     ({"I2": 0.1, "inertia_about": "joint"}, "I2")],
)
def test_bad_parameters(kwargs, word):
    with pytest.raises(ControllerParameterError, match=word):
        TwoLinkParameters(**kwargs)


def test_cross_check_against_pinocchio_model_of_the_llrr2_urdf():
    """Independent implementation: the plant's URDF through Pinocchio (controllers.rigid_model)."""
    from pathlib import Path

    rigid_model = pytest.importorskip("controllers.rigid_model")
    urdf = Path(__file__).resolve().parents[2] / "fmus" / "robots" / "llrr2.urdf"
    pin_model = rigid_model.PinocchioRobotModel(urdf.read_text())
    ours = TwoLinkModel()
    assert isinstance(pin_model, RobotModel)
    for _ in range(20):
        q, qd = RNG.uniform(-1.5, 1.5, 2), RNG.uniform(-4, 4, 2)
        assert_allclose(ours.mass_matrix(q), pin_model.mass_matrix(q), atol=1e-6)
        assert_allclose(ours.coriolis(q, qd) @ qd, pin_model.coriolis(q, qd) @ qd, atol=1e-6)
        assert_allclose(ours.gravity(q), pin_model.gravity(q), atol=1e-6)
        assert_allclose(ours.ankle_position(q), pin_model.ankle_position(q), atol=1e-9)
        assert_allclose(ours.ankle_jacobian(q), pin_model.ankle_jacobian(q), atol=1e-9)
        assert_allclose(ours.ankle_jacobian_dot(q, qd), pin_model.ankle_jacobian_dot(q, qd), atol=1e-8)


# ----------------------------------------------- the scalar fast path (floats)
def _angles(n=200):
    return [tuple(float(v) for v in row) for row in RNG.uniform(-2.5, 2.5, size=(n, 6))]


def test_scalar_kinematics_keep_the_operation_order_of_the_formulas():
    # bit for bit: the expressions every former copy used (golden results depend on them)
    l1, l2 = 0.390, 0.464
    for qh, qk, _, _, _, _ in _angles():
        t2 = qh - qk
        c1, s1, c2, s2 = math.cos(qh), math.sin(qh), math.cos(t2), math.sin(t2)
        point = (l1 * s1 + l2 * s2, -l1 * c1 - l2 * c2)
        jac = (l1 * c1 + l2 * c2, -l2 * c2, l1 * s1 + l2 * s2, -l2 * s2)
        assert twolink.ankle_point(l1, l2, qh, qk) == point
        assert twolink.ankle_jacobian(l1, l2, qh, qk) == jac
        assert twolink.ankle_point_jacobian(l1, l2, qh, qk) == point + jac
        assert twolink.ankle_from_trig(l1, l2, c1, s1, c2, s2) == point + jac
        assert twolink.ankle_jacobian_from_trig(l1, l2, c1, s1, c2, s2) == jac


def test_scalar_kinematics_signs_of_zero_match_the_formulas():
    for qh, qk in ((0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (math.pi / 2, math.pi / 2)):
        t2 = qh - qk
        ref = (0.39 * math.cos(qh) + 0.464 * math.cos(t2), -0.464 * math.cos(t2), 0.39 * math.sin(qh) + 0.464 * math.sin(t2),
               -0.464 * math.sin(t2))
        got = twolink.ankle_point_jacobian(0.39, 0.464, qh, qk)[2:]
        assert [math.copysign(1.0, v) for v in got] == [math.copysign(1.0, v) for v in ref]


def test_model_methods_are_the_scalar_functions():
    model = TwoLinkModel()
    leg = PlanarLegModel()
    p = model.params
    for qh, qk, wh, wk, _, _ in _angles(50):
        q, qd = np.array([qh, qk]), np.array([wh, wk])
        for m in (model.ankle_position, leg.ankle_position):
            assert m(q).tolist() == list(twolink.ankle_point(p.L1, p.L2, qh, qk))
        for m in (model.ankle_jacobian, leg.jacobian):
            assert m(q).ravel().tolist() == list(twolink.ankle_jacobian(p.L1, p.L2, qh, qk))
        for m in (model.ankle_jacobian_dot, leg.jacobian_derivative):
            assert m(q, qd).ravel().tolist() == list(twolink.ankle_jacobian_dot(p.L1, p.L2, qh, qk, wh, wk))


def test_planar_leg_model_defaults_are_table_i():
    leg, p = PlanarLegModel(), TwoLinkParameters()
    assert (leg.thigh_length, leg.shank_length, leg.thigh_mass, leg.shank_mass, leg.thigh_com, leg.shank_com) == (
        p.L1, p.L2, p.m1, p.m2, p.lc1, p.lc2)
    assert (leg.thigh_inertia, leg.shank_inertia) == p.inertia_com
    assert_allclose((leg.thigh_inertia, leg.shank_inertia), (0.307 - 2.582 * 0.328**2, 0.446 - 3.192 * 0.355**2),
                    rtol=0, atol=0)


@pytest.mark.parametrize("flexed", [True, False])
def test_scalar_inverse_kinematics_round_trip(flexed):
    l1, l2 = 0.390, 0.464
    for qh, qk, _, _, _, _ in _angles(100):
        qk = abs(qk) % 2.8 + 0.1
        qk = qk if flexed else -qk
        x, y = twolink.ankle_point(l1, l2, qh, qk)
        assert abs(twolink.knee_cosine(l1, l2, x, y) - math.cos(qk)) < 1e-12
        got = twolink.inverse_kinematics(l1, l2, x, y, knee_flexed=flexed)
        assert_allclose(twolink.ankle_point(l1, l2, *got), (x, y), atol=1e-12)
        assert_allclose(got[1], qk, atol=1e-7)


def test_scalar_inverse_kinematics_clamps_out_of_reach():
    # beyond reach: the straight leg pointing at the point; too near: the folded leg
    assert twolink.knee_cosine(0.39, 0.464, 0.0, -1.0) > 1.0
    assert_allclose(twolink.inverse_kinematics(0.39, 0.464, 1.0, 0.0), (math.pi / 2, 0.0), atol=1e-15)
    assert twolink.inverse_kinematics(0.39, 0.464, 0.0, -0.01)[1] == math.pi
    with pytest.raises(ValueError, match=r"ankle \(0, -1\) m is out of reach"):
        TwoLinkModel().inverse_kinematics(np.array([0.0, -1.0]))


def test_ankle_motion_and_joint_motion_are_inverse():
    l1, l2 = 0.390, 0.464
    for qh, qk, wh, wk, ah, ak in _angles(100):
        qk = abs(qk) % 2.0 + 0.2  # flexed, away from the straight-knee singularity
        motion = twolink.ankle_motion(l1, l2, qh, qk, wh, wk, ah, ak)
        assert motion[:2] == twolink.ankle_point(l1, l2, qh, qk)
        joints = twolink.joint_motion(l1, l2, *motion)
        assert_allclose(joints, (qh, qk, wh, wk, ah, ak), rtol=1e-9, atol=1e-9)
        assert joints[:2] == twolink.inverse_kinematics(l1, l2, motion[0], motion[1])  # its IK is inverse_kinematics
    for x, y in ((0.0, -0.01), (0.01, 0.0)):  # nearer than |L1 - L2|: clamped alike (folded leg)
        assert twolink.joint_motion(l1, l2, x, y, 0.0, 0.0, 0.0, 0.0)[:2] == twolink.inverse_kinematics(l1, l2, x, y)


def test_ankle_motion_is_the_derivative_of_the_point():
    l1, l2, h = 0.390, 0.464, 1e-5
    for qh, qk, wh, wk, ah, ak in _angles(30):
        def at(t):
            return twolink.ankle_motion(l1, l2, qh + wh * t + 0.5 * ah * t * t, qk + wk * t + 0.5 * ak * t * t,
                                        wh + ah * t, wk + ak * t, ah, ak)

        x0, xp, xm = at(0.0), at(h), at(-h)
        assert_allclose(x0[2:4], [(xp[i] - xm[i]) / (2 * h) for i in (0, 1)], atol=1e-7)
        assert_allclose(x0[4:6], [(xp[i] - xm[i]) / (2 * h) for i in (2, 3)], atol=1e-6)
        jd = twolink.ankle_jacobian_dot(l1, l2, qh, qk, wh, wk)
        j = twolink.ankle_jacobian(l1, l2, qh, qk)
        acc = (j[0] * ah + j[1] * ak + jd[0] * wh + jd[1] * wk, j[2] * ah + j[3] * ak + jd[2] * wh + jd[3] * wk)
        assert_allclose(x0[4:6], acc, atol=1e-12)
