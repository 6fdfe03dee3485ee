"""Assistance/tracking-layer components (800 Hz), TD-MACCS parts and the safety supervisor.

Each component wraps a pure core of ``controllers/``:

=====================  ==========================================  ===========================
component              core                                        paper
=====================  ==========================================  ===========================
HybridController       controllers.hybrid.HybridController         Yang 2024, eqs 15-19
PDJointController      controllers.pd.PDController                 Zhou 2021, Fig. 4
LADRCController        controllers.ladrc.LADRCController           Zhou 2024, eqs 19-25
SafetySupervisor       controllers.supervisor.SafetySupervisor     (product requirement)
DMPGaitGenerator       controllers.dmp.RhythmicDMP                 Zhou 2024, eqs 1-5
Regulator              controllers.regulator.MultiModalRegulator   Zhou 2024, eqs 9, 15-18
=====================  ==========================================  ===========================

Port names follow docs/conventions.md. Every component has the period
1 250 000 ns (800 Hz). A core's parameter error is raised as
:class:`cosim.errors.ParameterError` naming the component.

Timing: inputs are held over a step; ``do_step(t, dt)`` computes the outputs
from the inputs set before the call (direct feedthrough where FEEDTHROUGH
says so) and the state advanced to ``t + dt``. The values after
``initialize`` are those the first step would produce from the same inputs,
computed without advancing any state.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.dmp import ReferenceGait, RhythmicDMP, RhythmicDMPParameters, dead_zone
from controllers.errors import ControllerParameterError
from controllers.hybrid import HybridController as HybridCore
from controllers.hybrid import HybridParameters, SampledPath, nearest_point, swing_gate
from controllers.ladrc import LADRCController as LADRCCore
from controllers.ladrc import LADRCParameters
from controllers.pd import PDController, PDParameters
from controllers.regulator import MultiModalRegulator, RegulatorParameters
from controllers.supervisor import SafetySupervisor as SupervisorCore
from controllers.supervisor import SupervisorParameters
from controllers.twolink import RobotModel, TwoLinkModel, TwoLinkParameters
from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import PortType, inp, out, par

__all__ = [
    "HybridController",
    "PDJointController",
    "LADRCController",
    "SafetySupervisor",
    "DMPGaitGenerator",
    "DMPTorqueEstimator",
    "Regulator",
    "ASSISTANCE_PERIOD_NS",
    "SWING_PORTS",
    "swing_edges",
]

ASSISTANCE_PERIOD_NS = 1_250_000  # 800 Hz
_DEG = math.pi / 180.0

_JOINT_STATE = (
    inp("q_hip", "rad", 0.0, "measured hip angle"),
    inp("q_knee", "rad", 0.0, "measured knee angle"),
    inp("qd_hip", "rad/s", 0.0, "measured hip velocity"),
    inp("qd_knee", "rad/s", 0.0, "measured knee velocity"),
)

# Zhou 2021, Table I; inertias about the proximal joints as in the llrr2 URDF
# (see controllers.twolink for why)
_LINKS = (
    par("thigh_mass", "kg", 2.582, "thigh link mass", min=1e-6),
    par("thigh_length", "m", 0.390, "thigh length (hip to knee)", min=1e-6),
    par("thigh_com", "m", 0.328, "thigh COM distance from the hip", min=0.0),
    par("thigh_inertia", "kg.m2", 0.307, "thigh inertia (about the hip unless inertia_about_joint is off)", min=0.0),
    par("shank_mass", "kg", 3.192, "shank (calf) link mass", min=1e-6),
    par("shank_length", "m", 0.464, "shank length (knee to ankle)", min=1e-6),
    par("shank_com", "m", 0.355, "shank COM distance from the knee", min=0.0),
    par("shank_inertia", "kg.m2", 0.446, "shank inertia (about the knee unless inertia_about_joint is off)", min=0.0),
    par("inertia_about_joint", "1", True, "link inertias are about the proximal joints (else the COMs)",
        type=PortType.BOOLEAN),
)


def _core_error(component: Component, exc: Exception) -> ParameterError:
    return ParameterError(f"component {component.name}: {exc}")


def _link_parameters(p) -> TwoLinkParameters:
    return TwoLinkParameters(
        m1=p["thigh_mass"], L1=p["thigh_length"], lc1=p["thigh_com"], I1=p["thigh_inertia"],
        m2=p["shank_mass"], L2=p["shank_length"], lc2=p["shank_com"], I2=p["shank_inertia"],
        inertia_about="joint" if p["inertia_about_joint"] else "com",
    )



def reference_ankle_path(model: RobotModel, gait_period: float, n_samples: int) -> SampledPath:
    """Closed ankle path of :class:`controllers.dmp.ReferenceGait` through ``model`` [m, m/s].

    Parameters
    ----------
    model : RobotModel
    gait_period : float
        Duration of one gait cycle [s].
    n_samples : int
        Samples along the cycle.
    """
    gait = ReferenceGait()
    s = np.arange(n_samples) / n_samples
    q = gait.angles(s)
    qd = gait.derivative(s, 1) / gait_period
    pts = np.array([model.ankle_position(qi) for qi in q])
    vel = np.array([model.ankle_jacobian(qi) @ vi for qi, vi in zip(q, qd)])
    return SampledPath(pts, vel, closed=True)


# ======================================================================= hybrid
#: The swing window of :func:`controllers.hybrid.swing_gate` as parameters (the hybrid's
#: swing_only fields, fmus.scenario_helpers_htda.SwingForceGate).
SWING_PORTS = (
    par("swing_start", "1", 0.6, "gait phase where the swing window starts (toe-off: 0.6)", min=0.0, max=1.0),
    par("swing_end", "1", 1.0, "gait phase where it ends (heel strike: 1.0)", min=0.0, max=1.0),
    par("swing_blend", "1", 0.05, "width of the stance/swing switch (fraction of the cycle)", min=0.0, max=0.5),
)


def swing_edges(component: Component) -> tuple[float, float, float]:
    """(start, end, blend) of ``component``'s SWING_PORTS parameters, for swing_gate; an empty window is an error."""
    p = component.p
    edges = (float(p["swing_start"]), float(p["swing_end"]), float(p["swing_blend"]))
    if edges[0] == edges[1]:
        raise ParameterError(f"{component.name}: swing_start = swing_end = {edges[0]!r}: the swing phase is empty")
    return edges


class HybridController(Component):
    """Hybrid force-field / velocity-field controller (Yang 2024, eqs 15-19) at 800 Hz.

    The reference path is the closed ankle path of the normative gait
    (controllers.dmp.ReferenceGait) through the robot's kinematics, sampled
    ``path_samples`` times over a cycle of ``gait_period``. The desired point
    from the interaction layer (``des_x``, ``des_y``) places it: the path is
    translated so that it passes through the desired point (the translation
    is the desired point minus its own nearest point on the reference path),
    and the reference velocity at the ankle's nearest point is corrected by
    the difference between ``des_v`` and the path velocity at the desired
    point, so that ``V_Q = des_v`` when the ankle is on the desired point.
    A subclass can plug another :class:`controllers.twolink.RobotModel` in by
    overriding :meth:`build_model`.

    Ports
    -----
    q_hip, q_knee : input [rad]
        Measured joint angles.
    qd_hip, qd_knee : input [rad/s]
        Measured joint velocities.
    des_x, des_y : input [m]
        Desired ankle position in H (interaction layer).
    des_vx, des_vy : input [m/s]
        Desired ankle velocity in H.
    tau_a_hip, tau_a_knee : input [N.m]
        Assistive torque tau_a of eq. 19 (0 if unconnected).
    tau_hip, tau_knee : output [N.m]
        Joint torque command tau_out (eq. 19).
    F_n_x, F_n_y : output [N]
        Force-field force at the ankle (eq. 15).
    F_t_x, F_t_y : output [N]
        Velocity-field force at the ankle (eq. 16).
    path_distance : output [m]
        Distance s from the ankle to the (translated) path.
    path_phase : output [1]
        Path parameter of the nearest point, gait phase in [0, 1).
    nearest_index : output [1]
        Nearest segment index (Integer).
    K_n : parameter [N]
        Force-field gain (both axes; Table I 150).
    K_nd : parameter [N.s/m]
        Force-field damping (Table I 10).
    K_t : parameter [N.s/m]
        Velocity-field gain (Table I 50).
    K_d : parameter [N.s/m]
        End damping (Table I 100).
    s0 : parameter [m]
        Dead-band half-width.
    s_n : parameter [m]
        Force-field shape length.
    k_decay : parameter [1]
        Velocity-field decay rate k.
    weight_n, weight_t, weight_d : parameter [1]
        Weights of F_n, F_t, F_d.
    friction_static_hip, friction_static_knee : parameter [N.m]
        tau_s of eq. 18.
    friction_viscous_hip, friction_viscous_knee : parameter [N.m.s/rad]
        gamma of eq. 18.
    friction_velocity_band : parameter [rad/s]
        Smoothing band of sgn(qd) (0: exact sign).
    gravity_compensation, coriolis_compensation : parameter [1]
        Weights of G and C qd in eq. 17.
    inertia_compensation : parameter [1]
        Weight of M(q) qdd in eq. 17 (default 0: off). ``qdd`` is the robot's
        own joint acceleration, estimated from the measured velocities: the
        backward difference of the last two samples through a first-order
        low-pass of cut-off ``acceleration_cutoff``. Eq. 17 compensates the
        robot's dynamics "to prevent the motion of the LLRR itself from
        affecting pHRI"; without the inertia term the person carries the
        links' inertia, which its own internal model does not know. Weights
        below 1 leave a margin for the estimate's lag (one sample plus the
        filter): a weight of 1 with a lagging estimate cancels more than the
        inertia at high frequencies.
    acceleration_cutoff : parameter [Hz]
        Cut-off of the acceleration estimate's low-pass.
    swing_only : parameter [1]
        False (default): the fields act over the whole gait cycle. True: they
        act in the swing phase only and the robot just compensates its own
        dynamics in stance (Yang 2024, Sec. III-C: "during the stance phase,
        the LLRR only follows the movement of the subject"); the phase is the
        desired point's place on the reference path.
    swing_start, swing_end : parameter [1]
        Gait phases of toe-off and heel strike (reference gait: 0.6 and 1.0).
    swing_blend : parameter [1]
        Width of the smooth switch at each edge (fraction of the cycle).
    field_gate : output [1]
        The weight of the fields now (1 in swing, 0 in stance; always 1 unless swing_only).
    gait_period : parameter [s]
        Duration of the reference gait cycle.
    path_samples : parameter [1]
        Samples of the reference path.
    search_window : parameter [1]
        Half-width of the local nearest-point search [segments].
    fallback_distance : parameter [m]
        Local results farther than this use the global search.
    trajectory_window : parameter [1]
        True (default): the ankle's nearest point is searched within
        +-search_window segments of the desired point's place on the path
        (the reference trajectory's window, so the field moves on with the
        reference in time and cannot stall at the sharp turn near heel
        strike); false: pure path following (previous nearest point, global
        fallback).
    thigh_mass, shank_mass : parameter [kg]
        Link masses (Zhou 2021, Table I).
    thigh_length, shank_length : parameter [m]
        Link lengths.
    thigh_com, shank_com : parameter [m]
        COM distances from the proximal joints.
    thigh_inertia, shank_inertia : parameter [kg.m2]
        Link inertias (about the proximal joints by default, as the llrr2 URDF).
    inertia_about_joint : parameter [1]
        Link inertias are about the proximal joints (True) or the COMs (False).
    """

    PORTS = _JOINT_STATE + (
        inp("des_x", "m", 0.0, "desired ankle position x in H"),
        inp("des_y", "m", -0.8, "desired ankle position y in H"),
        inp("des_vx", "m/s", 0.0, "desired ankle velocity x in H"),
        inp("des_vy", "m/s", 0.0, "desired ankle velocity y in H"),
        inp("tau_a_hip", "N.m", 0.0, "assistive torque tau_a at the hip (eq. 19)"),
        inp("tau_a_knee", "N.m", 0.0, "assistive torque tau_a at the knee (eq. 19)"),
        out("tau_hip", "N.m", 0.0, "hip torque command"),
        out("tau_knee", "N.m", 0.0, "knee torque command"),
        out("F_n_x", "N", 0.0, "force-field force x (eq. 15)"),
        out("F_n_y", "N", 0.0, "force-field force y (eq. 15)"),
        out("F_t_x", "N", 0.0, "velocity-field force x (eq. 16)"),
        out("F_t_y", "N", 0.0, "velocity-field force y (eq. 16)"),
        out("path_distance", "m", 0.0, "distance s from the ankle to the path"),
        out("path_phase", "1", 0.0, "path parameter (gait phase) of the nearest point"),
        out("nearest_index", "1", 0, "nearest path segment", type=PortType.INTEGER),
        out("field_gate", "1", 1.0, "weight of the fields (swing phase gate)"),
        par("K_n", "N", 150.0, "force-field gain", min=0.0),
        par("K_nd", "N.s/m", 10.0, "force-field damping", min=0.0),
        par("K_t", "N.s/m", 50.0, "velocity-field gain", min=0.0),
        par("K_d", "N.s/m", 100.0, "end damping", min=0.0),
        par("s0", "m", 0.01, "dead-band half-width", min=0.0),
        par("s_n", "m", 0.05, "force-field shape length", min=1e-9),
        par("k_decay", "1", 1.0, "velocity-field decay rate k", min=0.0),
        par("weight_n", "1", 1.0, "weight of F_n", min=0.0),
        par("weight_t", "1", 1.0, "weight of F_t", min=0.0),
        par("weight_d", "1", 1.0, "weight of F_d", min=0.0),
        par("friction_static_hip", "N.m", 0.0, "static friction tau_s, hip (eq. 18)", min=0.0),
        par("friction_static_knee", "N.m", 0.0, "static friction tau_s, knee (eq. 18)", min=0.0),
        par("friction_viscous_hip", "N.m.s/rad", 0.0, "viscous friction gamma, hip (eq. 18)", min=0.0),
        par("friction_viscous_knee", "N.m.s/rad", 0.0, "viscous friction gamma, knee (eq. 18)", min=0.0),
        par("friction_velocity_band", "rad/s", 0.01, "smoothing band of sgn(qd)", min=0.0),
        par("gravity_compensation", "1", 1.0, "weight of G(q) in eq. 17", min=0.0),
        par("coriolis_compensation", "1", 1.0, "weight of C(q, qd) qd in eq. 17", min=0.0),
        par("inertia_compensation", "1", 0.0, "weight of M(q) qdd in eq. 17 (qdd estimated)", min=0.0, max=1.0),
        par("acceleration_cutoff", "Hz", 20.0, "low-pass cut-off of the joint acceleration estimate", min=0.1),
        par("swing_only", "1", False, "fields in the swing phase only (robot follows in stance)",
            type=PortType.BOOLEAN),
        *SWING_PORTS,
        par("gait_period", "s", 1.2, "duration of the reference gait cycle", min=1e-3),
        par("path_samples", "1", 200, "samples of the reference path", min=3, type=PortType.INTEGER),
        par("search_window", "1", 10, "half-width of the local nearest-point search", min=1, type=PortType.INTEGER),
        par("fallback_distance", "m", 0.05, "local results farther than this search globally", min=1e-9),
        par("trajectory_window", "1", True, "search the ankle's nearest point around the desired point",
            type=PortType.BOOLEAN),
    ) + _LINKS
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = {
        name: ("q_hip", "q_knee", "qd_hip", "qd_knee", "des_x", "des_y", "des_vx", "des_vy", "tau_a_hip", "tau_a_knee")
        for name in ("tau_hip", "tau_knee", "F_n_x", "F_n_y", "F_t_x", "F_t_y", "path_distance", "path_phase",
                     "nearest_index", "field_gate")
    }
    CAN_SAVE_STATE = True

    def build_model(self) -> RobotModel:
        """The robot model used by the controller (override to plug in another RobotModel)."""
        return TwoLinkModel(_link_parameters(self.p))

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        try:
            model = self.build_model()
            params = HybridParameters(
                K_n=p["K_n"], K_nd=p["K_nd"], K_t=p["K_t"], K_d=p["K_d"], s0=p["s0"], s_n=p["s_n"], k=p["k_decay"],
                weight_n=p["weight_n"], weight_t=p["weight_t"], weight_d=p["weight_d"],
                friction_static=(p["friction_static_hip"], p["friction_static_knee"]),
                friction_viscous=(p["friction_viscous_hip"], p["friction_viscous_knee"]),
                friction_velocity_band=p["friction_velocity_band"],
                gravity_compensation=p["gravity_compensation"], coriolis_compensation=p["coriolis_compensation"],
                inertia_compensation=p["inertia_compensation"],
                search_window=int(p["search_window"]), fallback_distance=p["fallback_distance"],
            )
            path = reference_ankle_path(model, p["gait_period"], int(p["path_samples"]))
            self._core = HybridCore(params, model, path)
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        self._path = path
        self._window = int(p["search_window"])
        self._fallback = float(p["fallback_distance"])
        self._trajectory_window = bool(p["trajectory_window"])
        self._swing = swing_edges(self) if p["swing_only"] else None
        self._state = self._core.initial_state()
        self._desired_index = -1
        self._last_des = (math.nan, math.nan, None)
        self._q = np.zeros(2)
        self._qd = np.zeros(2)
        self._tau_a = np.zeros(2)
        # joint acceleration estimate for eq. 17's M(q) qdd: filtered backward difference
        self._acc_dt = self.period_ns * 1e-9
        self._acc_alpha = 1.0 - math.exp(-2.0 * math.pi * float(p["acceleration_cutoff"]) * self._acc_dt)
        self._qdd = np.zeros(2) if p["inertia_compensation"] > 0.0 else None  # None: no estimate, no M(q) qdd
        self._qd_prev = None
        saved = (self._state.copy(), self._desired_index, self._last_des)
        self._compute()
        self._state, self._desired_index, self._last_des = saved

    def _compute(self) -> None:
        u, y = self.u, self.y
        q, qd, tau_a = self._q, self._qd, self._tau_a
        q[0], q[1], qd[0], qd[1] = u[0], u[1], u[2], u[3]
        des_x, des_y, des_vx, des_vy = u[4], u[5], u[6], u[7]
        tau_a[0], tau_a[1] = u[8], u[9]
        # where the desired point sits on the reference path: the path offset
        if des_x == self._last_des[0] and des_y == self._last_des[1]:
            d = self._last_des[2]  # the interaction layer holds its output between its (slower) steps
        else:
            d = nearest_point(self._path, des_x, des_y, self._desired_index, self._window, self._fallback)
            self._desired_index = d.index
            self._last_des = (des_x, des_y, d)
        center = d.index if self._trajectory_window else None
        gate = 1.0 if self._swing is None else swing_gate(d.parameter, *self._swing)
        # the core's update without its output arrays (same numbers)
        res = self._core.update_scalars(self._state, q, qd, des_x - d.x, des_y - d.y, des_vx - d.vx, des_vy - d.vy,
                                        self._qdd, (float(tau_a[0]), float(tau_a[1])), center, gate)
        y[0], y[1], y[2], y[3], y[4], y[5] = res[:6]
        y[6] = res[8]
        y[7] = res[9].parameter
        y[8] = res[9].index
        y[9] = gate

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        if self._qdd is not None:
            self._estimate_acceleration()
        self._compute()

    def _estimate_acceleration(self) -> None:
        """qdd from the measured qd: backward difference, first-order low-pass (for eq. 17)."""
        u, a, qdd = self.u, self._acc_alpha, self._qdd
        h, k = u[2], u[3]
        prev = self._qd_prev
        if prev is not None:
            qdd[0] += a * ((h - prev[0]) / self._acc_dt - qdd[0])
            qdd[1] += a * ((k - prev[1]) / self._acc_dt - qdd[1])
        self._qd_prev = (h, k)

    def _get_state(self):
        acc = None if self._qdd is None else (self._qdd.copy(), self._qd_prev)
        return (self._state.copy(), self._desired_index, self._last_des, acc)

    def _set_state(self, s) -> None:
        self._state, self._desired_index, self._last_des = s[0].copy(), s[1], s[2]
        if s[3] is not None:
            self._qdd[:] = s[3][0]
            self._qd_prev = s[3][1]


# ========================================================================== PD
class PDJointController(Component):
    """PD joint position control (Zhou 2021, Fig. 4; gains of Table II) at 800 Hz.

    ``tau = kp (q_d - q) + kd (qd_d - qd) + tau_ff``, clamped to +-tau_max.

    Ports
    -----
    q_d_hip, q_d_knee : input [rad]
        Desired joint angles.
    qd_d_hip, qd_d_knee : input [rad/s]
        Desired joint velocities.
    q_hip, q_knee : input [rad]
        Measured joint angles.
    qd_hip, qd_knee : input [rad/s]
        Measured joint velocities.
    tau_ff_hip, tau_ff_knee : input [N.m]
        Feed-forward torque (0 if unconnected).
    tau_hip, tau_knee : output [N.m]
        Joint torque command.
    kp_hip, kp_knee : parameter [N.m/rad]
        Proportional gains (Table II: 4000).
    kd_hip, kd_knee : parameter [N.m.s/rad]
        Derivative gains (Table II: 90).
    tau_max : parameter [N.m]
        Output clamp.
    """

    PORTS = (
        inp("q_d_hip", "rad", 0.0, "desired hip angle"),
        inp("q_d_knee", "rad", 0.0, "desired knee angle"),
        inp("qd_d_hip", "rad/s", 0.0, "desired hip velocity"),
        inp("qd_d_knee", "rad/s", 0.0, "desired knee velocity"),
    ) + _JOINT_STATE + (
        inp("tau_ff_hip", "N.m", 0.0, "feed-forward hip torque"),
        inp("tau_ff_knee", "N.m", 0.0, "feed-forward knee torque"),
        out("tau_hip", "N.m", 0.0, "hip torque command"),
        out("tau_knee", "N.m", 0.0, "knee torque command"),
        par("kp_hip", "N.m/rad", 4000.0, "proportional gain, hip", min=0.0),
        par("kp_knee", "N.m/rad", 4000.0, "proportional gain, knee", min=0.0),
        par("kd_hip", "N.m.s/rad", 90.0, "derivative gain, hip", min=0.0),
        par("kd_knee", "N.m.s/rad", 90.0, "derivative gain, knee", min=0.0),
        par("tau_max", "N.m", 1e6, "symmetric output clamp", min=1e-9),
    )
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = dict.fromkeys(("tau_hip", "tau_knee"), tuple(p.name for p in PORTS[:10]))
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        try:
            PDController(PDParameters(kp=(p["kp_hip"], p["kp_knee"]), kd=(p["kd_hip"], p["kd_knee"]),
                                      tau_max=p["tau_max"]))
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        # scalar hot path (the core's formula, per joint)
        self._g = (p["kp_hip"], p["kp_knee"], p["kd_hip"], p["kd_knee"], p["tau_max"])
        self._compute()

    def _compute(self) -> None:
        u, y = self.u, self.y
        kp0, kp1, kd0, kd1, tmax = self._g
        t0 = kp0 * (u[0] - u[4]) + kd0 * (u[2] - u[6]) + u[8]  # Zhou 2021, Fig. 4
        t1 = kp1 * (u[1] - u[5]) + kd1 * (u[3] - u[7]) + u[9]
        y[0] = -tmax if t0 < -tmax else (tmax if t0 > tmax else t0)
        y[1] = -tmax if t1 < -tmax else (tmax if t1 > tmax else t1)

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()


# ======================================================================= LADRC
class LADRCController(Component):
    """LADRC per joint (Zhou 2024, eqs 20-25) at its period.

    Ports
    -----
    q_d_hip, q_d_knee : input [rad]
        Desired joint angles.
    q_hip, q_knee : input [rad]
        Measured joint angles.
    tau_hip, tau_knee : output [N.m]
        Joint torque command (eq. 25).
    f_hat_hip, f_hat_knee : output [rad/s2]
        Estimated total disturbance z3.
    b_hip, b_knee : parameter [rad/(N.m.s2)]
        Compensation factors: about the diagonal of M(q)^-1 of the leg (see
        controllers.ladrc; defaults for the llrr2 robot without a human).
    observer_bandwidth_hip, observer_bandwidth_knee : parameter [rad/s]
        Observer bandwidth omega (poles at -omega).
    kp_hip, kp_knee : parameter [1/s2]
        Error feedback proportional gains.
    kd_hip, kd_knee : parameter [1/s]
        Error feedback derivative gains.
    tau_max : parameter [N.m]
        Output clamp (the observer sees the clamped torque).
    """

    PORTS = (
        inp("q_d_hip", "rad", 0.0, "desired hip angle"),
        inp("q_d_knee", "rad", 0.0, "desired knee angle"),
        inp("q_hip", "rad", 0.0, "measured hip angle"),
        inp("q_knee", "rad", 0.0, "measured knee angle"),
        out("tau_hip", "N.m", 0.0, "hip torque command"),
        out("tau_knee", "N.m", 0.0, "knee torque command"),
        out("f_hat_hip", "rad/s2", 0.0, "estimated total disturbance, hip"),
        out("f_hat_knee", "rad/s2", 0.0, "estimated total disturbance, knee"),
        par("b_hip", "rad/(N.m.s2)", 1.5, "compensation factor b, hip (about (M^-1)_11)", min=1e-9),
        par("b_knee", "rad/(N.m.s2)", 6.0, "compensation factor b, knee (about (M^-1)_22)", min=1e-9),
        par("observer_bandwidth_hip", "rad/s", 150.0, "observer bandwidth, hip", min=1e-9),
        par("observer_bandwidth_knee", "rad/s", 150.0, "observer bandwidth, knee", min=1e-9),
        par("kp_hip", "1/s2", 900.0, "error feedback kp, hip", min=0.0),
        par("kp_knee", "1/s2", 900.0, "error feedback kp, knee", min=0.0),
        par("kd_hip", "1/s", 60.0, "error feedback kd, hip", min=0.0),
        par("kd_knee", "1/s", 60.0, "error feedback kd, knee", min=0.0),
        par("tau_max", "N.m", 1e6, "symmetric output clamp", min=1e-9),
    )
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = {n: ("q_d_hip", "q_d_knee", "q_hip", "q_knee") for n in ("tau_hip", "tau_knee", "f_hat_hip",
                                                                           "f_hat_knee")}
    CAN_SAVE_STATE = True
    FIXED_STEP = True  # a discrete controller runs at its own rate

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        try:
            self._core = LADRCCore(LADRCParameters(
                b=(p["b_hip"], p["b_knee"]),
                observer_bandwidth=(p["observer_bandwidth_hip"], p["observer_bandwidth_knee"]),
                kp=(p["kp_hip"], p["kp_knee"]), kd=(p["kd_hip"], p["kd_knee"]),
                sample_period=self.period_ns * 1e-9, tau_max=p["tau_max"],
            ))
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        self._qd = np.zeros(2)
        self._q = np.zeros(2)
        u = self.u
        self._state = self._core.initial_state(np.array([u[2] - u[0], u[3] - u[1]]))
        saved = self._state.copy()
        self._compute()
        self._state = saved

    def _compute(self) -> None:
        u, y = self.u, self.y
        self._qd[0], self._qd[1], self._q[0], self._q[1] = u[0], u[1], u[2], u[3]
        tau = self._core.update(self._state, self._qd, self._q)
        y[0], y[1] = float(tau[0]), float(tau[1])
        y[2], y[3] = float(self._state.z[0, 2]), float(self._state.z[1, 2])

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()



# ================================================================== supervisor
class SafetySupervisor(Component):
    """Safety supervisor in front of the actuators (controllers.supervisor) at 800 Hz.

    Reason bitmask (output ``reasons``): 1 torque clamped, 2 joint range,
    4 joint velocity, 8 interaction-force soft stop, 16 e-stop, 32 watchdog
    (stale inputs), 64 invalid (non-finite) input. The heartbeat watchdog is
    off unless ``use_heartbeat`` is set (an unconnected heartbeat never changes).

    Ports
    -----
    tau_cmd_hip, tau_cmd_knee : input [N.m]
        Torque commands from the controller.
    q_hip, q_knee : input [rad]
        Measured joint angles.
    qd_hip, qd_knee : input [rad/s]
        Measured joint velocities.
    F_int : input [N]
        Interaction-force magnitude.
    estop : input [1]
        Emergency stop (Boolean).
    heartbeat : input [1]
        Counter that the command source changes every update.
    input_age : input [s]
        Age of the newest inputs (0 if unknown).
    tau_hip, tau_knee : output [N.m]
        Supervised torque commands.
    reasons : output [1]
        Reason bitmask (Integer).
    active : output [1]
        Whether the supervisor intervened (Boolean).
    fader : output [1]
        Soft-stop fader in [0, 1].
    q_min_hip, q_max_hip, q_min_knee, q_max_knee : parameter [rad]
        Joint ranges (HTDA robot: hip -15..75 deg, knee 0..135 deg).
    limit_margin : parameter [rad]
        Restoring zone width inside each limit.
    limit_stiffness : parameter [N.m/rad]
    limit_damping : parameter [N.m.s/rad]
    qd_max_hip, qd_max_knee : parameter [rad/s]
    velocity_damping : parameter [N.m.s/rad]
    tau_max_hip, tau_max_knee : parameter [N.m]
    force_limit : parameter [N]
    ramp_time, hold_time : parameter [s]
    stop_damping, brake_damping : parameter [N.m.s/rad]
    watchdog_timeout : parameter [s]
    use_heartbeat : parameter [1]
        Watch the heartbeat input (Boolean).
    """

    PORTS = (
        inp("tau_cmd_hip", "N.m", 0.0, "hip torque command"),
        inp("tau_cmd_knee", "N.m", 0.0, "knee torque command"),
    ) + _JOINT_STATE + (
        inp("F_int", "N", 0.0, "interaction-force magnitude"),
        inp("estop", "1", False, "emergency stop", type=PortType.BOOLEAN),
        inp("heartbeat", "1", 0.0, "heartbeat counter of the command source"),
        inp("input_age", "s", 0.0, "age of the newest inputs"),
        out("tau_hip", "N.m", 0.0, "supervised hip torque"),
        out("tau_knee", "N.m", 0.0, "supervised knee torque"),
        out("reasons", "1", 0, "reason bitmask", type=PortType.INTEGER),
        out("active", "1", False, "supervisor intervened", type=PortType.BOOLEAN),
        out("fader", "1", 1.0, "soft-stop fader"),
        par("q_min_hip", "rad", -15.0 * _DEG, "hip lower limit"),
        par("q_max_hip", "rad", 75.0 * _DEG, "hip upper limit"),
        par("q_min_knee", "rad", 0.0, "knee lower limit"),
        par("q_max_knee", "rad", 135.0 * _DEG, "knee upper limit"),
        par("limit_margin", "rad", 5.0 * _DEG, "restoring zone width", min=0.0),
        par("limit_stiffness", "N.m/rad", 200.0, "restoring stiffness", min=0.0),
        par("limit_damping", "N.m.s/rad", 5.0, "restoring damping", min=0.0),
        par("qd_max_hip", "rad/s", 6.0, "hip velocity limit", min=1e-9),
        par("qd_max_knee", "rad/s", 8.0, "knee velocity limit", min=1e-9),
        par("velocity_damping", "N.m.s/rad", 5.0, "braking gain above the velocity limit", min=0.0),
        par("tau_max_hip", "N.m", 60.0, "hip torque limit", min=1e-9),
        par("tau_max_knee", "N.m", 40.0, "knee torque limit", min=1e-9),
        par("force_limit", "N", 150.0, "interaction force that triggers the soft stop", min=1e-9),
        par("ramp_time", "s", 0.2, "soft-stop fade time", min=1e-9),
        par("hold_time", "s", 1.0, "soft-stop hold after the last exceedance", min=0.0),
        par("stop_damping", "N.m.s/rad", 2.0, "damping blended in during the soft stop", min=0.0),
        par("brake_damping", "N.m.s/rad", 0.0, "damping during e-stop / watchdog (0: torque off)", min=0.0),
        par("watchdog_timeout", "s", 0.01, "stale-input timeout", min=1e-9),
        par("use_heartbeat", "1", False, "watch the heartbeat input", type=PortType.BOOLEAN),
    )
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = dict.fromkeys(
        ("tau_hip", "tau_knee", "reasons", "active", "fader"), tuple(p.name for p in PORTS[:10])
    )
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        try:
            self._core = SupervisorCore(SupervisorParameters(
                q_min=(p["q_min_hip"], p["q_min_knee"]), q_max=(p["q_max_hip"], p["q_max_knee"]),
                limit_margin=p["limit_margin"], limit_stiffness=p["limit_stiffness"], limit_damping=p["limit_damping"],
                qd_max=(p["qd_max_hip"], p["qd_max_knee"]), velocity_damping=p["velocity_damping"],
                tau_max=(p["tau_max_hip"], p["tau_max_knee"]), force_limit=p["force_limit"],
                ramp_time=p["ramp_time"], hold_time=p["hold_time"], stop_damping=p["stop_damping"],
                brake_damping=p["brake_damping"], watchdog_timeout=p["watchdog_timeout"],
            ))
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        self._use_heartbeat = bool(p["use_heartbeat"])
        self._state = self._core.initial_state()
        saved = self._state.copy()
        self._compute(0.0)
        self._state = saved

    def _compute(self, dt: float) -> None:
        u, y = self.u, self.y
        res = self._core.update(
            self._state, dt, (u[0], u[1]), (u[2], u[3]), (u[4], u[5]), u[6], bool(u[7]),
            u[8] if self._use_heartbeat else None, u[9],
        )
        y[0], y[1] = res.tau[0], res.tau[1]
        y[2] = res.reasons
        y[3] = res.reasons != 0
        y[4] = self._state.fader

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute(dt_ns * 1e-9)



# ========================================================================= DMP
class DMPGaitGenerator(Component):
    """Rhythmic DMP gait generator (Zhou 2024, eqs 1-5) learned from the reference gait.

    The DMP is learned at initialisation from controllers.dmp.ReferenceGait
    (Schwartz et al. 2008, 6-harmonic Fourier fit). Its goal (the soft-stop
    target, and the centre the amplitude factor scales about) is the mean of
    the gait unless ``goal_is_mean`` is false. The task-space reference is
    the ankle of the joint reference through the 2-link kinematics.

    Ports
    -----
    r0 : input [1]
        Desired amplitude modulation factor (eq. 3; from the Regulator; 1 if unconnected).
    q_ref_hip, q_ref_knee : output [rad]
        Reference joint angles.
    qd_ref_hip, qd_ref_knee : output [rad/s]
        Reference joint velocities.
    qdd_ref_hip, qdd_ref_knee : output [rad/s2]
        Reference joint accelerations.
    ref_x, ref_y : output [m]
        Reference ankle position in H.
    ref_vx, ref_vy : output [m/s]
        Reference ankle velocity in H.
    phase : output [rad]
        DMP phase phi in [0, 2 pi).
    amplitude : output [1]
        Amplitude state r.
    kappa : parameter [s]
        Temporal scaling (s/rad); the period is 2 pi kappa.
    n_kernels : parameter [1]
    alpha : parameter [1]
        alpha_q; beta_q = alpha / 4.
    alpha_r : parameter [1]
    learning : parameter [1]
        0 locally weighted regression (paper), 1 least squares.
    goal_is_mean : parameter [1]
        Use the gait mean as the goal (Boolean).
    goal_hip, goal_knee : parameter [rad]
        Goal when goal_is_mean is false.
    phase0 : parameter [rad]
        Initial phase.
    thigh_length, shank_length : parameter [m]
        Link lengths for the ankle reference.
    """

    PORTS = (
        inp("r0", "1", 1.0, "desired amplitude modulation factor", min=0.0),
        out("q_ref_hip", "rad", 0.0, "reference hip angle"),
        out("q_ref_knee", "rad", 0.0, "reference knee angle"),
        out("qd_ref_hip", "rad/s", 0.0, "reference hip velocity"),
        out("qd_ref_knee", "rad/s", 0.0, "reference knee velocity"),
        out("qdd_ref_hip", "rad/s2", 0.0, "reference hip acceleration"),
        out("qdd_ref_knee", "rad/s2", 0.0, "reference knee acceleration"),
        out("ref_x", "m", 0.0, "reference ankle x in H"),
        out("ref_y", "m", -0.8, "reference ankle y in H"),
        out("ref_vx", "m/s", 0.0, "reference ankle velocity x"),
        out("ref_vy", "m/s", 0.0, "reference ankle velocity y"),
        out("phase", "rad", 0.0, "DMP phase"),
        out("amplitude", "1", 1.0, "amplitude state r"),
        par("kappa", "s", 0.3, "temporal scaling (period 2 pi kappa)", min=1e-6),
        par("n_kernels", "1", 50, "number of kernels", min=2, type=PortType.INTEGER),
        par("alpha", "1", 25.0, "alpha_q (beta_q = alpha / 4)", min=1e-9),
        par("alpha_r", "1", 2.0, "amplitude rate constant", min=1e-9),
        par("learning", "1", 0, "0 = locally weighted regression, 1 = least squares", min=0, max=1,
            type=PortType.INTEGER),
        par("goal_is_mean", "1", True, "goal = mean of the gait", type=PortType.BOOLEAN),
        par("goal_hip", "rad", 0.0, "goal hip angle (if not the mean)"),
        par("goal_knee", "rad", 0.0, "goal knee angle (if not the mean)"),
        par("phase0", "rad", 0.0, "initial phase", min=0.0, max=2 * math.pi),
        par("thigh_length", "m", 0.390, "thigh length", min=1e-6),
        par("shank_length", "m", 0.464, "shank length", min=1e-6),
    )
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        gait = ReferenceGait()
        try:
            params = RhythmicDMPParameters(n_kernels=int(p["n_kernels"]), alpha=p["alpha"], alpha_r=p["alpha_r"],
                                           kappa=p["kappa"])
            goal = None if p["goal_is_mean"] else np.array([p["goal_hip"], p["goal_knee"]])
            self._dmp = RhythmicDMP.from_demonstration(
                params, gait.derivative, goal=goal, method=("lwr", "least_squares")[int(p["learning"])]
            )
            self._model = TwoLinkModel(TwoLinkParameters(L1=p["thigh_length"], L2=p["shank_length"]))
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        self._state = self._dmp.initial_state(p["phase0"], float(self.u[0]), gait.derivative)
        self._kappa = float(p["kappa"])
        self._links = (self._model.params.L1, self._model.params.L2)
        self._write()

    def _write(self) -> None:
        y, st, dmp = self.y, self._state, self._dmp
        q = st.q
        qd = st.z / self._kappa
        y[0], y[1] = q0, q1 = q.tolist()
        y[2], y[3] = qd.tolist()
        y[4], y[5] = dmp.acceleration_floats(st)
        # TwoLinkModel.ankle_position in Python floats (the same expressions); the Jacobian
        # product stays a numpy matmul (BLAS may fuse its multiply-adds)
        L1, L2 = self._links
        t2 = q0 - q1
        c1, s1, c2, s2 = math.cos(q0), math.sin(q0), math.cos(t2), math.sin(t2)
        y[6], y[7] = L1 * s1 + L2 * s2, -L1 * c1 - L2 * c2
        jac = np.array([[L1 * c1 + L2 * c2, -L2 * c2], [L1 * s1 + L2 * s2, -L2 * s2]])  # TwoLinkModel.ankle_jacobian
        y[8], y[9] = (jac @ qd).tolist()
        y[10] = st.phi
        y[11] = st.r

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._dmp.step(self._state, dt_ns * 1e-9, float(self.u[0]))
        self._write()



# ===================================================== interaction-torque estimator
def interaction_free_torque(model: TwoLinkModel, period: float, harmonics: int = 24, n: int = 512):
    """The robot's joint torque along the reference gait without a person: ``func(s, order)``.

    tau(s) = M(q) qdd + C(q, qd) qd + G(q) on the reference gait (Schwartz et al.
    2008) walked with stride period ``period`` [s], as a Fourier series in the
    phase s with ``harmonics`` terms, so it and its s-derivatives are exact
    for the DMP learning of :meth:`RhythmicDMP.from_demonstration`.
    """
    gait = ReferenceGait()
    s = np.arange(n) / n
    q, dq, ddq = gait.derivative(s, 0), gait.derivative(s, 1) / period, gait.derivative(s, 2) / period**2
    tau = np.array([model.mass_matrix(a) @ c + model.coriolis(a, b) @ b + model.gravity(a) for a, b, c in zip(q, dq, ddq)])
    coef = np.fft.rfft(tau, axis=0)[: harmonics + 1] / n  # tau(s) = sum_k c_k e^{2 pi i k s} + conj
    k = np.arange(harmonics + 1)

    def func(s_eval, order: int = 0) -> np.ndarray:
        s_arr = np.atleast_1d(np.asarray(s_eval, dtype=float))
        w = (2j * np.pi * k) ** order
        e = np.exp(2j * np.pi * np.outer(s_arr, k)) * w
        scale = np.where(k == 0, 1.0, 2.0)[:, None]  # the conjugate half of the spectrum
        return np.real(e @ (coef * scale))

    return func


class DMPTorqueEstimator(Component):
    """Interaction-torque estimator of TD-MACCS (Zhou 2024, eqs 6-8) with dead-zone truncation (eq. 9).

    A rhythmic DMP (the gait generator's kappa, phase and amplitude factor)
    reproduces the interaction-free joint torque tau_nts; the interaction
    torque is the measured joint torque minus it (eq. 8). The paper learns
    tau_nts from a walk without the person; here it is the robot's inverse
    dynamics along the reference gait (:func:`interaction_free_torque`,
    friction left out), what the drives measure when no person acts.

    Ports
    -----
    tau_meas_hip, tau_meas_knee : input [N.m]
        Measured joint torque (the drives' torque estimate).
    r0 : input [1]
        Desired amplitude modulation factor (the gait generator's).
    tau_int_hip, tau_int_knee : output [N.m]
        Estimated interaction torque tau_I (eq. 8).
    tau_nts_hip, tau_nts_knee : output [N.m]
        The DMP's interaction-free torque (eqs 6-7).
    kappa : parameter [s]
        Temporal scaling, the gait generator's (period 2 pi kappa).
    n_kernels, alpha, alpha_r : parameter [1]
        DMP of the torque (eqs 6-7).
    phase0 : parameter [rad]
        Initial phase (the gait generator's).
    harmonics : parameter [1]
        Fourier terms of the learned torque template.
    thigh_mass, thigh_length, thigh_com, thigh_inertia, shank_mass, shank_length, shank_com, shank_inertia : parameter
        Robot links [kg, m, m, kg.m2] for the inverse dynamics.
    inertia_about_joint : parameter [1]
        Link inertias about the proximal joints.
    """

    PORTS = (
        inp("tau_meas_hip", "N.m", 0.0, "measured hip joint torque"),
        inp("tau_meas_knee", "N.m", 0.0, "measured knee joint torque"),
        inp("r0", "1", 1.0, "desired amplitude modulation factor", min=0.0),
        out("tau_int_hip", "N.m", 0.0, "estimated hip interaction torque (eq. 8)"),
        out("tau_int_knee", "N.m", 0.0, "estimated knee interaction torque (eq. 8)"),
        out("tau_nts_hip", "N.m", 0.0, "interaction-free hip torque from the DMP"),
        out("tau_nts_knee", "N.m", 0.0, "interaction-free knee torque from the DMP"),
        par("kappa", "s", 0.3, "temporal scaling (period 2 pi kappa)", min=1e-6),
        par("n_kernels", "1", 50, "number of kernels", min=2, type=PortType.INTEGER),
        par("alpha", "1", 25.0, "alpha_q of the torque DMP", min=1e-9),
        par("alpha_r", "1", 2.0, "amplitude rate constant", min=1e-9),
        par("phase0", "rad", 0.0, "initial phase", min=0.0, max=2 * math.pi),
        par("harmonics", "1", 24, "Fourier terms of the torque template", min=1, max=200, type=PortType.INTEGER),
    ) + _LINKS
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = {"tau_int_hip": ("tau_meas_hip",), "tau_int_knee": ("tau_meas_knee",)}
    CAN_SAVE_STATE = True
    FIXED_STEP = True  # a discrete controller runs at its own rate

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        try:
            params = RhythmicDMPParameters(n_kernels=int(p["n_kernels"]), alpha=p["alpha"], alpha_r=p["alpha_r"],
                                           kappa=p["kappa"])
            template = interaction_free_torque(TwoLinkModel(_link_parameters(p)), 2 * math.pi * p["kappa"], int(p["harmonics"]))
            self._dmp = RhythmicDMP.from_demonstration(params, template)
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        self._state = self._dmp.initial_state(p["phase0"], float(self.u[2]), template)
        self._write()

    def _write(self) -> None:
        y, u = self.y, self.u
        nts0, nts1 = self._state.q.tolist()
        y[0], y[1] = u[0] - nts0, u[1] - nts1  # Zhou 2024, eq. 8: tau_I = tau - tau_nts
        y[2], y[3] = nts0, nts1

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._dmp.step(self._state, dt_ns * 1e-9, float(self.u[2]))  # Zhou 2024, eqs 6-7
        self._write()



# =================================================================== regulator
class Regulator(Component):
    """Multi-modal adaptive regulator and dead-zone truncation (Zhou 2024, eqs 9, 15-18).

    Ports
    -----
    tau_int_hip, tau_int_knee : input [N.m]
        Estimated interaction torque tau_I (eq. 8).
    u_hip, u_knee : output [rad/(N.m)]
        Deformation factor u (eq. 16), in the unit of the joint-space TDA's factor.
    tau_int_trunc_hip, tau_int_trunc_knee : output [N.m]
        Dead-zone truncated torque tau_IA (eq. 9).
    r0 : output [1]
        Desired amplitude factor (eq. 18), to the DMPGaitGenerator.
    soft_stop : output [1]
        Soft stop active (Boolean).
    mode_hip, mode_knee : output [1]
        0 human-dominant, 1 transition, 2 robot-dominant, 3 soft stop (Integer).
    tau_n_hip, tau_n_knee : parameter [N.m]
        Nominal interaction torque.
    k_tau : parameter [1]
        Transition start as a fraction of tau_n, in (0, 1).
    u_upper, u_lower : parameter [rad/(N.m)]
        Deformation factor bounds u_u >= u_d.
    tau_safe_hip, tau_safe_knee : parameter [N.m]
        Safe interaction torque tau_s.
    protection_time : parameter [s]
        L_s.
    r0_star : parameter [1]
        Amplitude factor outside the soft stop.
    threshold_hip, threshold_knee : parameter [N.m]
        Dead-zone thresholds (eq. 9; hip > knee in the paper).
    """

    PORTS = (
        inp("tau_int_hip", "N.m", 0.0, "estimated interaction torque, hip"),
        inp("tau_int_knee", "N.m", 0.0, "estimated interaction torque, knee"),
        out("u_hip", "rad/(N.m)", 0.0, "deformation factor, hip"),
        out("u_knee", "rad/(N.m)", 0.0, "deformation factor, knee"),
        out("tau_int_trunc_hip", "N.m", 0.0, "dead-zone truncated interaction torque, hip"),
        out("tau_int_trunc_knee", "N.m", 0.0, "dead-zone truncated interaction torque, knee"),
        out("r0", "1", 1.0, "desired amplitude factor"),
        out("soft_stop", "1", False, "soft stop active", type=PortType.BOOLEAN),
        out("mode_hip", "1", 0, "mode at the hip", type=PortType.INTEGER),
        out("mode_knee", "1", 0, "mode at the knee", type=PortType.INTEGER),
        par("tau_n_hip", "N.m", 10.0, "nominal interaction torque, hip", min=1e-9),
        par("tau_n_knee", "N.m", 8.0, "nominal interaction torque, knee", min=1e-9),
        par("k_tau", "1", 0.5, "transition start fraction", min=1e-9, max=1.0),
        par("u_upper", "rad/(N.m)", 0.0125, "deformation factor in the human-dominant mode", min=0.0),
        par("u_lower", "rad/(N.m)", 0.0, "deformation factor in the robot-dominant mode", min=0.0),
        par("tau_safe_hip", "N.m", 30.0, "safe interaction torque, hip", min=1e-9),
        par("tau_safe_knee", "N.m", 25.0, "safe interaction torque, knee", min=1e-9),
        par("protection_time", "s", 2.0, "protection time L_s", min=0.0),
        par("r0_star", "1", 1.0, "amplitude factor outside the soft stop", min=1e-9),
        par("threshold_hip", "N.m", 2.0, "dead-zone threshold, hip", min=0.0),
        par("threshold_knee", "N.m", 1.5, "dead-zone threshold, knee", min=0.0),
    )
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = {n: ("tau_int_hip", "tau_int_knee") for n in ("u_hip", "u_knee", "tau_int_trunc_hip",
                                                                 "tau_int_trunc_knee", "r0", "soft_stop",
                                                                 "mode_hip", "mode_knee")}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        try:
            self._core = MultiModalRegulator(RegulatorParameters(
                tau_n=(p["tau_n_hip"], p["tau_n_knee"]), k_tau=p["k_tau"], u_upper=p["u_upper"],
                u_lower=p["u_lower"], tau_safe=(p["tau_safe_hip"], p["tau_safe_knee"]),
                protection_time=p["protection_time"], r0_star=p["r0_star"], n_joints=2,
            ))
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        try:
            dead_zone(0.0, [p["threshold_hip"], p["threshold_knee"]])  # validates the thresholds
        except ControllerParameterError as exc:
            raise _core_error(self, exc) from exc
        self._thresholds = (float(p["threshold_hip"]), float(p["threshold_knee"]))
        self._tau = np.zeros(2)
        self._state = self._core.initial_state()
        saved = self._state.copy()
        self._compute(start_ns)
        self._state = saved

    def _compute(self, t_ns: int) -> None:
        u, y = self.u, self.y
        tau = self._tau
        tau[0], tau[1] = u[0], u[1]
        res = self._core.update(self._state, t_ns * 1e-9, tau)
        thr0, thr1 = self._thresholds
        t0, t1 = u[0], u[1]
        y[0], y[1] = float(res.u[0]), float(res.u[1])
        # Zhou 2024, eq. 9 (controllers.dmp.dead_zone, inlined for the 800 Hz path)
        y[2] = t0 if abs(t0) > thr0 else 0.0
        y[3] = t1 if abs(t1) > thr1 else 0.0
        y[4] = res.r0
        y[5] = res.soft_stop
        y[6], y[7] = int(res.mode[0]), int(res.mode[1])

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute(t_ns)

