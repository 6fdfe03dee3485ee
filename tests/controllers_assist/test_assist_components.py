"""The assistance-layer components: contract, state save/restore, closed loop."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers.dmp import ReferenceGait
from controllers.twolink import TwoLinkModel
from cosim.errors import ParameterError, StepError
from cosim.ports import Causality
from fmus.assistance import (
    DMPGaitGenerator,
    HybridController,
    LADRCController,
    PDJointController,
    Regulator,
    SafetySupervisor,
)

ALL = [HybridController, PDJointController, LADRCController, SafetySupervisor, DMPGaitGenerator, Regulator]
P_NS = 1_250_000
CONVENTION_UNITS = {"rad", "rad/s", "rad/s2", "N.m", "N", "m", "m/s", "s", "kg", "kg.m2", "1"}
OTHER_UNITS = {"rad/(N.m)"}  # the TDA deformation factor (Regulator.u_*), not a quantity of the conventions


@pytest.mark.parametrize("cls", ALL)
def test_contract_ports_units_and_no_argument_construction(cls):
    c = cls()
    assert c.period_ns == P_NS
    for port in cls.PORTS:
        assert port.description, port.name
        if port.causality is not Causality.PARAMETER:
            assert port.unit in CONVENTION_UNITS | OTHER_UNITS, (port.name, port.unit)
        assert port.name in (cls.__doc__ or ""), f"{cls.__name__} docstring lacks port {port.name}"
    c.initialize(0)
    for k in range(5):
        c.do_step(k * P_NS, P_NS)
    c.check_outputs_finite()
    c.terminate()
    c.terminate()


def _drive(cls, setup, n=40):
    c = cls()
    c.initialize(0)
    for name, value in setup.items():
        c.set_input(name, value)
    for k in range(n // 2):
        c.do_step(k * P_NS, P_NS)
    saved = c.save_state()
    first = []
    for k in range(n // 2, n):
        c.do_step(k * P_NS, P_NS)
        first.append(list(c.y))
    c.restore_state(saved)
    again = []
    for k in range(n // 2, n):
        c.do_step(k * P_NS, P_NS)
        again.append(list(c.y))
    return first, again


@pytest.mark.parametrize(
    "cls, setup",
    [
        (HybridController, {"q_hip": 0.3, "q_knee": 0.4, "qd_hip": 0.5, "des_x": 0.2, "des_y": -0.8, "des_vx": 0.3}),
        (LADRCController, {"q_d_hip": 0.2, "q_hip": 0.1}),
        (SafetySupervisor, {"tau_cmd_hip": 100.0, "F_int": 200.0, "q_hip": 0.2, "q_knee": 0.5}),
        (DMPGaitGenerator, {"r0": 0.5}),
        (Regulator, {"tau_int_hip": 40.0}),
    ],
)
def test_save_restore_reproduces_bit_for_bit(cls, setup):
    first, again = _drive(cls, setup)
    assert first == again


@pytest.mark.parametrize(
    "cls, name, value, match",
    [
        (SafetySupervisor, "q_min_hip", 2.0, "lb > ub"),
        (Regulator, "u_lower", 2.0, "lb > ub"),
        (HybridController, "thigh_inertia", 0.01, "thigh_inertia|I1"),
    ],
)
def test_bad_parameters_raise_parameter_error(cls, name, value, match):
    c = cls()
    c.set(name, value)
    with pytest.raises(ParameterError, match=match):
        c.initialize(0)


def test_bad_parameter_rejected_by_port_range():
    with pytest.raises(ParameterError, match="kp_hip"):
        PDJointController().set("kp_hip", -1.0)


def test_ladrc_rejects_a_foreign_step():
    c = LADRCController()
    c.initialize(0)
    with pytest.raises(StepError, match="period"):
        c.do_step(0, 2 * P_NS)


def test_pd_component_matches_formula():
    c = PDJointController()
    c.set("tau_max", 50.0)
    c.initialize(0)
    for n, v in {"q_d_hip": 0.01, "q_hip": 0.0, "qd_d_hip": 0.0, "qd_hip": 0.1, "q_d_knee": 1.0}.items():
        c.set_input(n, v)
    c.do_step(0, P_NS)
    assert_allclose([c.get("tau_hip"), c.get("tau_knee")], [4000 * 0.01 - 90 * 0.1, 50.0], rtol=1e-12)


def test_regulator_soft_stop_drives_dmp_to_goal_and_back():
    reg, gen = Regulator(), DMPGaitGenerator()
    reg.set("protection_time", 0.5)
    reg.initialize(0)
    gen.initialize(0)
    hip = []
    for k in range(int(6.0 / 1.25e-3)):
        t = k * P_NS
        reg.set_input("tau_int_hip", 40.0 if k == 800 else 0.0)
        reg.do_step(t, P_NS)
        gen.set_input("r0", reg.get("r0"))
        gen.do_step(t, P_NS)
        hip.append(gen.get("q_ref_hip"))
    hip = np.array(hip)
    goal = ReferenceGait().mean[0]
    stopped = hip[800 + 400 - 1]  # end of the 0.5 s protection
    assert abs(stopped - goal) < abs(np.ptp(hip[:800])) * 0.3
    assert np.ptp(hip[-1500:]) > 0.9 * np.ptp(hip[:800])  # gait recovered


def _hybrid_closed_loop(settings, cycles=2.0, period=1.2):
    model = TwoLinkModel()
    gait = ReferenceGait()
    ctrl = HybridController()
    ctrl.set("gait_period", period)
    for name, value in settings.items():
        ctrl.set(name, value)
    ctrl.initialize(0)
    q = gait.angles([0.0])[0]
    qd = gait.derivative([0.0], 1)[0] / period
    dt = 1.25e-3
    distances, phases = [], []
    for k in range(int(cycles * period / dt)):
        s = (k * dt / period) % 1.0
        qr = gait.angles([s])[0]
        qdr = gait.derivative([s], 1)[0] / period
        des = model.ankle_position(qr)
        des_v = model.ankle_jacobian(qr) @ qdr
        for name, v in zip(("q_hip", "q_knee", "qd_hip", "qd_knee", "des_x", "des_y", "des_vx", "des_vy"),
                           (*q, *qd, *des, *des_v)):
            ctrl.set_input(name, float(v))
        ctrl.do_step(k * P_NS, P_NS)
        tau = np.array([ctrl.get("tau_hip"), ctrl.get("tau_knee")])
        for _ in range(4):  # semi-implicit Euler substeps of the plant
            qdd = model.forward_dynamics(q, qd, tau)
            qd = qd + qdd * dt / 4
            q = q + qd * dt / 4
        distances.append(ctrl.get("path_distance"))
        phases.append(ctrl.get("path_phase"))
    # cycles travelled along the path (phase unwrapped)
    progress = np.unwrap(2 * np.pi * np.array(phases)) / (2 * np.pi)
    return np.array(distances), progress[-1] - progress[0]


def test_hybrid_closed_loop_path_following_mode():
    """Paper gains (Table I), no human, pure path following (trajectory_window off).

    A path controller has no timing: the ankle lags the desired point along
    the path and, alone, stalls at the sharp turn near heel strike; what it
    must do is stay near the path.
    """
    distances, progress = _hybrid_closed_loop({"trajectory_window": False})
    assert np.all(np.isfinite(distances))
    assert distances.max() < 0.05  # m
    assert np.median(distances) < 0.03
    assert 0.5 < progress < 1.0, progress


def test_hybrid_closed_loop_trajectory_window_mode():
    """Default mode: the field's nearest point moves on with the desired point, so the ankle goes round."""
    with_fields, progress = _hybrid_closed_loop({})
    without, _ = _hybrid_closed_loop({"weight_n": 0.0, "weight_t": 0.0})
    assert np.all(np.isfinite(with_fields))
    assert 1.9 < progress < 2.1, progress
    assert with_fields.max() < 0.15  # m, robot alone with the paper's assist-as-needed gains
    assert np.median(with_fields) < 0.25 * np.median(without)


def _joint_tracking(controller_cls, cycles=3.0):
    """DMP gait reference -> joint controller -> analytic 2-link plant (gravity unknown to the controller)."""
    model = TwoLinkModel()
    gen, ctrl = DMPGaitGenerator(), controller_cls()
    gen.initialize(0)
    ctrl.initialize(0)
    q = np.array([gen.get("q_ref_hip"), gen.get("q_ref_knee")])
    qd = np.array([gen.get("qd_ref_hip"), gen.get("qd_ref_knee")])
    dt = 1.25e-3
    n = int(cycles * 2 * math.pi * 0.3 / dt)
    err = np.empty((n, 2))
    has_velocity = "qd_d_hip" in ctrl.input_index
    for k in range(n):
        q_ref = (gen.get("q_ref_hip"), gen.get("q_ref_knee"))
        for name, v in zip(("q_d_hip", "q_d_knee", "q_hip", "q_knee"), (*q_ref, *q)):
            ctrl.set_input(name, float(v))
        if has_velocity:
            qd_ref = (gen.get("qd_ref_hip"), gen.get("qd_ref_knee"))
            for name, v in zip(("qd_d_hip", "qd_d_knee", "qd_hip", "qd_knee"), (*qd_ref, *qd)):
                ctrl.set_input(name, float(v))
        err[k] = q - np.array(q_ref)
        ctrl.do_step(k * P_NS, P_NS)
        gen.do_step(k * P_NS, P_NS)
        tau = np.array([ctrl.get("tau_hip"), ctrl.get("tau_knee")])
        for _ in range(4):
            qdd = model.forward_dynamics(q, qd, tau)
            qd = qd + qdd * dt / 4
            q = q + qd * dt / 4
    return np.degrees(np.abs(err[n // 3:]).max(axis=0))


@pytest.mark.parametrize("cls, bound_deg", [(LADRCController, 1.0), (PDJointController, 0.5)])
def test_joint_controllers_track_the_dmp_gait_on_the_two_link_plant(cls, bound_deg):
    """Default gains; the LADRC's b defaults to the leg's diag(M^-1) range, the PD has Table II's gains."""
    worst = _joint_tracking(cls)
    assert np.all(worst < bound_deg), worst


def _ramp_run(weight, accel=(2.0, -3.0), n=240, save_at=None):
    """Hybrid torques with qd ramping at a constant acceleration [rad/s2]; q held."""
    c = HybridController()
    c.set("inertia_compensation", weight)
    c.initialize(0)
    for name, value in {"q_hip": 0.3, "q_knee": 0.6, "des_x": 0.2, "des_y": -0.8}.items():
        c.set_input(name, value)
    out, saved = [], None
    for k in range(n):
        t = k * P_NS * 1e-9
        c.set_input("qd_hip", 0.1 + accel[0] * t)
        c.set_input("qd_knee", -0.2 + accel[1] * t)
        if k == save_at:
            saved = c.save_state()
        c.do_step(k * P_NS, P_NS)
        out.append((c.get("tau_hip"), c.get("tau_knee")))
    return np.array(out), c, saved


def test_inertia_compensation_adds_m_of_q_times_the_estimated_acceleration():
    # Yang 2024 eq. 17: tau_r = M(q) qdd + C qd + G; qdd estimated from the measured qd.
    # With qd a ramp the filtered backward difference converges to the ramp's slope, so the
    # torque with weight w minus the torque with weight 0 is w M(q) qdd.
    accel = np.array([2.0, -3.0])
    base, _, _ = _ramp_run(0.0, accel)
    comp, c, _ = _ramp_run(0.6, accel)
    m = c._core.model.mass_matrix(np.array([0.3, 0.6]))
    assert_allclose(comp[-1] - base[-1], 0.6 * (m @ accel), rtol=1e-9, atol=1e-9)
    # the estimate starts from zero: no kick at the first step
    assert_allclose(comp[0], base[0], rtol=0, atol=1e-12)


def test_inertia_compensation_state_is_saved_and_restored():
    first, c, saved = _ramp_run(0.6, save_at=120)
    # restore at step 120 and replay the same inputs: the same torques bit for bit
    c.restore_state(saved)
    again = []
    for k in range(120, 240):
        t = k * P_NS * 1e-9
        c.set_input("qd_hip", 0.1 + 2.0 * t)
        c.set_input("qd_knee", -0.2 - 3.0 * t)
        c.do_step(k * P_NS, P_NS)
        again.append((c.get("tau_hip"), c.get("tau_knee")))
    assert_allclose(np.array(again), first[120:], rtol=0, atol=0)


def test_swing_gate_is_one_in_swing_zero_in_stance_and_continuous():
    from controllers.hybrid import swing_gate

    phases = np.linspace(0.0, 1.0, 20001)
    g = np.array([swing_gate(s, 0.6, 1.0, 0.05) for s in phases])
    assert_allclose(g[(phases > 0.63) & (phases < 0.97)], 1.0, rtol=0, atol=0)
    assert_allclose(g[(phases > 0.03) & (phases < 0.57)], 0.0, rtol=0, atol=0)
    # half way at each edge (smoothstep centred on toe-off and heel strike), wrapping at 1
    assert_allclose([swing_gate(0.6, 0.6, 1.0, 0.05), swing_gate(0.0, 0.6, 1.0, 0.05),
                     swing_gate(1.0, 0.6, 1.0, 0.05)], 0.5, rtol=0, atol=1e-12)
    # continuous: the largest step between neighbouring phases is the smoothstep's slope
    assert np.max(np.abs(np.diff(g))) < 1.5 / 0.05 * (phases[1] - phases[0]) + 1e-12
    # no blend: a hard switch
    assert_allclose([swing_gate(0.59, 0.6, 1.0, 0.0), swing_gate(0.61, 0.6, 1.0, 0.0)], [0.0, 1.0])


def _hybrid_torques(settings, des, n=30):
    c = HybridController()
    for k, v in settings.items():
        c.set(k, v)
    c.initialize(0)
    for name, value in {"q_hip": 0.3, "q_knee": 0.5, "qd_hip": 0.4, "qd_knee": -0.2}.items():
        c.set_input(name, value)
    c.set_input("des_x", des[0])
    c.set_input("des_y", des[1])
    for k in range(n):
        c.do_step(k * P_NS, P_NS)
    return np.array([c.get("tau_hip"), c.get("tau_knee")]), c.get("field_gate")


@pytest.mark.parametrize("phase, gate", [(0.3, 0.0), (0.8, 1.0)])
def test_swing_only_hybrid_leaves_only_dynamics_compensation_in_stance(phase, gate):
    # Yang 2024 Sec. III-C: in stance the robot only follows (eq. 17-18 compensation), in swing
    # the fields act. The desired point is the reference path's point at `phase`.
    c = HybridController()
    c.set("gait_period", 1.2)
    c.initialize(0)
    pts = c._path.points
    des = pts[int(phase * (len(pts) - 1))] + np.array([0.03, 0.02])  # off the path: the fields act
    common = {"gait_period": 1.2}
    gated, g = _hybrid_torques({**common, "swing_only": True}, des)
    fields = _hybrid_torques(common, des)[0]
    none = _hybrid_torques({**common, "weight_n": 0.0, "weight_t": 0.0, "weight_d": 0.0}, des)[0]
    assert_allclose(g, gate, rtol=0, atol=1e-12)
    assert_allclose(gated, none if gate == 0.0 else fields, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(fields - none)) > 1.0  # the fields matter here, so the test can tell


def test_swing_only_rejects_an_empty_swing_phase():
    c = HybridController()
    c.set("swing_only", True)
    c.set("swing_start", 0.5)
    c.set("swing_end", 0.5)
    with pytest.raises(ParameterError, match="swing_start = swing_end"):
        c.initialize(0)


def test_hybrid_shell_keeps_no_algorithm_state_of_its_own():
    # the nearest points, the desired point's lookup and the acceleration estimate live in the
    # core's HybridState: save/restore are the Component defaults (a copy of self._state)
    assert "_get_state" not in vars(HybridController) and "_set_state" not in vars(HybridController)
    c = HybridController()
    c.set("inertia_compensation", 0.5)
    c.initialize(0)
    c.do_step(0, P_NS)
    state = c.save_state()[-1]
    assert state is not c._state
    assert_allclose(state.qdd, c._state.qdd, rtol=0, atol=0)
    c.terminate()
