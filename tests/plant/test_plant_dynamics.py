"""The Exudyn robot plant against independent models: hand-derived EOM, Pinocchio, energy."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from controllers.rigid_model import PinocchioRobotModel
from fmus.plant import GRAVITY, LegPlant, LegPlantConfig, LLRR2Plant
from fmus.robots import load_robot

# Zhou 2021, Table I, inertia read about the proximal joint (see llrr2.urdf)
M1, L1, D1, IJ1 = 2.582, 0.390, 0.328, 0.307
M2, L2, D2, IJ2 = 3.192, 0.464, 0.355, 0.446


def _hand_eom(t, s):
    """Double pendulum in absolute angles phi1 (thigh), phi2 (shank) from the downward vertical.

    Lagrangian of two rigid links about a fixed hip, written out by hand
    (independent of Exudyn, Pinocchio and controllers.twolink):
    M(phi) phi'' + h(phi, phi') + g(phi) = 0 with
    M = [[IJ1 + M2 L1^2, M2 L1 D2 cos(phi1 - phi2)], [same, Ic2 + M2 D2^2]].
    """
    p1, p2, w1, w2 = s
    ic2 = IJ2 - M2 * D2**2
    a = IJ1 + M2 * L1**2
    b = M2 * L1 * D2 * math.cos(p1 - p2)
    d = ic2 + M2 * D2**2
    h1 = M2 * L1 * D2 * math.sin(p1 - p2) * w2**2 + (M1 * D1 + M2 * L1) * GRAVITY * math.sin(p1)
    h2 = -M2 * L1 * D2 * math.sin(p1 - p2) * w1**2 + M2 * D2 * GRAVITY * math.sin(p2)
    det = a * d - b * b
    return [w1, w2, (-d * h1 + b * h2) / det, (b * h1 - a * h2) / det]


def _free_plant(**kw) -> LegPlant:
    cfg = dict(robot=load_robot("llrr2"), coulomb_friction=(0.0, 0.0), viscous_friction=(0.0, 0.0), limit_stops=False)
    cfg.update(kw)
    return LegPlant(LegPlantConfig(**cfg))


def test_plant_free_swing_matches_hand_derived_equations():
    q0 = np.array([0.6, 0.9])  # hip, knee [rad]
    plant = _free_plant(q0=tuple(q0))
    n_steps = 4000  # 5 s at 800 Hz
    t = np.arange(1, n_steps + 1) * 1.25e-3
    qs = np.empty((n_steps, 2))
    for k in range(n_steps):
        plant.advance(1.25e-3)
        x = plant.coordinates()[0]
        qs[k] = plant.sign * x
    # knee q2 = phi1 - phi2 (conventions: shank absolute angle is q_hip - q_knee)
    sol = solve_ivp(_hand_eom, (0.0, 5.0), [q0[0], q0[0] - q0[1], 0.0, 0.0], t_eval=t, rtol=1e-11, atol=1e-12,
                    method="DOP853")
    ref = np.column_stack([sol.y[0], sol.y[0] - sol.y[1]])
    assert np.ptp(ref[:, 1]) > 0.5  # a real swing of both joints, not a rest state
    assert_allclose(qs, ref, atol=1e-6, rtol=0)


def test_plant_mass_matrix_and_accelerations_match_pinocchio():
    robot = load_robot("llrr2")
    plant = _free_plant()
    model = PinocchioRobotModel(robot.urdf)
    pm = pin.buildModelFromXML(robot.urdf)
    pm.gravity.linear = np.array([0.0, -GRAVITY, 0.0])
    pd = pm.createData()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-1.5, 2.5, 2)
        qd = rng.uniform(-6.0, 6.0, 2)
        tau = rng.uniform(-40.0, 40.0, 2)
        plant.set_torques(tau)
        m, qdd = plant.evaluate(q, qd)
        m_pin = pin.crba(pm, pd, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        assert_allclose(m, m_pin, atol=1e-10, rtol=0)
        assert_allclose(qdd, pin.aba(pm, pd, q, qd, tau), atol=1e-10, rtol=0)
        assert_allclose(model.forward_dynamics(q, qd, tau), qdd, atol=1e-10, rtol=0)


def _energy(model: PinocchioRobotModel, q, qd) -> float:
    kinetic = 0.5 * qd @ model.mass_matrix(q) @ qd
    return float(kinetic + pin.computePotentialEnergy(model.model, model.data, q))


def test_plant_energy_conserved_without_friction():
    robot = load_robot("llrr2")
    model = PinocchioRobotModel(robot.urdf)
    plant = _free_plant(q0=(1.0, 0.5), qd0=(2.0, -1.0))
    e0 = _energy(model, np.array([1.0, 0.5]), np.array([2.0, -1.0]))
    drift = []
    for _ in range(4000):
        plant.advance(1.25e-3)
        x, v, _ = plant.coordinates()
        drift.append(_energy(model, plant.sign * x, plant.sign * v) - e0)
    # RK4 at h = 625 us: stated bound 1e-8 J over 5 s (measured 2e-9 J; energy scale ~15 J)
    assert abs(e0) > 1.0
    assert_allclose(drift, 0.0, atol=1e-8)


def test_plant_energy_dissipated_with_friction():
    robot = load_robot("llrr2")
    model = PinocchioRobotModel(robot.urdf)
    plant = LegPlant(LegPlantConfig(robot=robot, q0=(1.0, 0.5), qd0=(2.0, -1.0), limit_stops=False))
    e = [_energy(model, np.array([1.0, 0.5]), np.array([2.0, -1.0]))]
    for _ in range(2400):
        plant.advance(1.25e-3)
        x, v, _ = plant.coordinates()
        e.append(_energy(model, plant.sign * x, plant.sign * v))
    e = np.array(e)
    # never gains energy (tolerance: integration error), and loses most of it
    assert np.max(np.diff(e)) < 1e-7
    e_rest = _energy(model, np.zeros(2), np.zeros(2))
    assert (e[-1] - e_rest) < 0.5 * (e[0] - e_rest)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_plant_joints_stay_within_one_degree_of_limits_under_max_torque(sign):
    c = LLRR2Plant()
    c.initialize(0)
    c.set_input("tau_hip", sign * 1e3)  # saturated at the URDF effort
    c.set_input("tau_knee", sign * 1e3)
    robot = load_robot("llrr2")
    hip, knee = robot.joint("hip"), robot.joint("knee")
    qh, qk = [], []
    t = 0
    for _ in range(1600):
        c.do_step(t, c.period_ns)
        t += c.period_ns
        qh.append(c.get("q_hip"))
        qk.append(c.get("q_knee"))
    assert_allclose(c.get("tau_applied_hip"), sign * hip.effort)
    assert_allclose(c.get("tau_applied_knee"), sign * knee.effort)
    one_deg = math.radians(1.0)
    for q, j in ((np.array(qh), hip), (np.array(qk), knee)):
        assert q.min() >= j.lower - one_deg
        assert q.max() <= j.upper + one_deg
        # it does reach the stop it is pushed against
        target = j.upper if sign > 0 else j.lower
        assert_allclose(q[-1], target, atol=one_deg)
