"""The hybrid force-field / velocity-field controller (Yang 2024, eqs 15-19) as an 800 Hz component."""

from __future__ import annotations

import math

import numpy as np

from controllers.errors import ControllerParameterError
from controllers.hybrid import HybridController as HybridCore
from controllers.hybrid import HybridParameters, nearest_point, swing_gate
from controllers.twolink import RobotModel, TwoLinkModel
from cosim.component import Component
from cosim.ports import PortType, inp, out, par

from .common import (
    _JOINT_STATE,
    _LINKS,
    ASSISTANCE_PERIOD_NS,
    SWING_PORTS,
    _core_error,
    _link_parameters,
    reference_ankle_path,
    swing_edges,
)

__all__ = ["HybridController"]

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
        inp("tau_a_hip", "N.m", 0.0, "assistive torque tau_a at the hip (eq. 19)", group="tau_a"),
        inp("tau_a_knee", "N.m", 0.0, "assistive torque tau_a at the knee (eq. 19)", group="tau_a"),
        out("tau_hip", "N.m", 0.0, "hip torque command", group="tau"),
        out("tau_knee", "N.m", 0.0, "knee torque command", group="tau"),
        out("F_n_x", "N", 0.0, "force-field force x (eq. 15)", group="F_n"),
        out("F_n_y", "N", 0.0, "force-field force y (eq. 15)", group="F_n"),
        out("F_t_x", "N", 0.0, "velocity-field force x (eq. 16)", group="F_t"),
        out("F_t_y", "N", 0.0, "velocity-field force y (eq. 16)", group="F_t"),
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
        par("gait_period", "s", 1.2, "duration of the reference gait cycle", min=1e-3, fact="gait.period"),
        par("path_samples", "1", 200, "samples of the reference path", min=3, type=PortType.INTEGER),
        par("search_window", "1", 10, "half-width of the local nearest-point search", min=1, type=PortType.INTEGER),
        par("fallback_distance", "m", 0.05, "local results farther than this search globally", min=1e-9),
        par("trajectory_window", "1", True, "search the ankle's nearest point around the desired point",
            type=PortType.BOOLEAN),
    ) + _LINKS
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = dict.fromkeys(
        ("tau", "F_n", "F_t", "path_distance", "path_phase", "nearest_index", "field_gate"),
        ("q", "qd", "des_x", "des_y", "des_vx", "des_vy", "tau_a"),
    )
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
        self._state = self._core.initial_state()  # with the acceleration estimate if eq. 17 uses one
        self._q = np.zeros(2)
        self._qd = np.zeros(2)
        # joint acceleration estimate for eq. 17's M(q) qdd: filtered backward difference
        self._acc_dt = self.period_ns * 1e-9
        self._acc_alpha = 1.0 - math.exp(-2.0 * math.pi * float(p["acceleration_cutoff"]) * self._acc_dt)
        saved = self._state.copy()
        self._compute()
        self._state = saved

    def _compute(self) -> None:
        u, y, U, Y = self.u, self.y, self.U, self.Y
        st = self._state
        q, qd = self._q, self._qd
        q[0], q[1], qd[0], qd[1] = u[U.q_hip], u[U.q_knee], u[U.qd_hip], u[U.qd_knee]
        des_x, des_y, des_vx, des_vy = u[U.des_x], u[U.des_y], u[U.des_vx], u[U.des_vy]
        # where the desired point sits on the reference path: the path offset
        last = st.last_desired
        if des_x == last[0] and des_y == last[1]:
            d = last[2]  # the interaction layer holds its output between its (slower) steps
        else:
            d = nearest_point(self._path, des_x, des_y, st.desired_index, self._window, self._fallback)
            st.desired_index = d.index
            st.last_desired = (des_x, des_y, d)
        center = d.index if self._trajectory_window else None
        gate = 1.0 if self._swing is None else swing_gate(d.parameter, *self._swing)
        # the core's update without its output arrays (same numbers)
        res = self._core.update_scalars(st, q, qd, des_x - d.x, des_y - d.y, des_vx - d.vx, des_vy - d.vy,
                                        st.qdd, (float(u[U.tau_a_hip]), float(u[U.tau_a_knee])), center, gate)
        y[Y.tau_hip], y[Y.tau_knee], y[Y.F_n_x], y[Y.F_n_y], y[Y.F_t_x], y[Y.F_t_y] = res[:6]
        near = res[9]
        y[Y.path_distance] = res[8]
        y[Y.path_phase] = near.parameter
        y[Y.nearest_index] = near.index
        y[Y.field_gate] = gate

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        st = self._state
        if st.qdd is not None:
            u, U = self.u, self.U
            self._core.estimate_acceleration(st, u[U.qd_hip], u[U.qd_knee], self._acc_dt, self._acc_alpha)
        self._compute()
