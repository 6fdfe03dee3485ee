"""The analytic 2-link model: physical identities."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.errors import ControllerParameterError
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
