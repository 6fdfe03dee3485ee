"""Joint tracking controllers at 800 Hz: PD (Zhou 2021, Fig. 4) and LADRC (Zhou 2024, eqs 19-25)."""

from __future__ import annotations

import numpy as np

from controllers.errors import ControllerParameterError
from controllers.ladrc import LADRCController as LADRCCore
from controllers.ladrc import LADRCParameters
from controllers.pd import PDController, PDParameters
from cosim.component import Component
from cosim.ports import inp, out, par

from .common import _JOINT_STATE, ASSISTANCE_PERIOD_NS, _core_error

__all__ = ["PDJointController", "LADRCController"]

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
        inp("q_d_hip", "rad", 0.0, "desired hip angle", group="q_d"),
        inp("q_d_knee", "rad", 0.0, "desired knee angle", group="q_d"),
        inp("qd_d_hip", "rad/s", 0.0, "desired hip velocity", group="qd_d"),
        inp("qd_d_knee", "rad/s", 0.0, "desired knee velocity", group="qd_d"),
    ) + _JOINT_STATE + (
        inp("tau_ff_hip", "N.m", 0.0, "feed-forward hip torque", group="tau_ff"),
        inp("tau_ff_knee", "N.m", 0.0, "feed-forward knee torque", group="tau_ff"),
        out("tau_hip", "N.m", 0.0, "hip torque command", group="tau"),
        out("tau_knee", "N.m", 0.0, "knee torque command", group="tau"),
        par("kp_hip", "N.m/rad", 4000.0, "proportional gain, hip", min=0.0),
        par("kp_knee", "N.m/rad", 4000.0, "proportional gain, knee", min=0.0),
        par("kd_hip", "N.m.s/rad", 90.0, "derivative gain, hip", min=0.0),
        par("kd_knee", "N.m.s/rad", 90.0, "derivative gain, knee", min=0.0),
        par("tau_max", "N.m", 1e6, "symmetric output clamp", min=1e-9),
    )
    PERIOD_NS = ASSISTANCE_PERIOD_NS
    FEEDTHROUGH = {"tau": ("q_d", "qd_d", "q", "qd", "tau_ff")}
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
        u, y, U, Y = self.u, self.y, self.U, self.Y
        kp0, kp1, kd0, kd1, tmax = self._g
        # Zhou 2021, Fig. 4
        t0 = kp0 * (u[U.q_d_hip] - u[U.q_hip]) + kd0 * (u[U.qd_d_hip] - u[U.qd_hip]) + u[U.tau_ff_hip]
        t1 = kp1 * (u[U.q_d_knee] - u[U.q_knee]) + kd1 * (u[U.qd_d_knee] - u[U.qd_knee]) + u[U.tau_ff_knee]
        y[Y.tau_hip] = -tmax if t0 < -tmax else (tmax if t0 > tmax else t0)
        y[Y.tau_knee] = -tmax if t1 < -tmax else (tmax if t1 > tmax else t1)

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
        inp("q_d_hip", "rad", 0.0, "desired hip angle", group="q_d"),
        inp("q_d_knee", "rad", 0.0, "desired knee angle", group="q_d"),
        inp("q_hip", "rad", 0.0, "measured hip angle", group="q"),
        inp("q_knee", "rad", 0.0, "measured knee angle", group="q"),
        out("tau_hip", "N.m", 0.0, "hip torque command", group="tau"),
        out("tau_knee", "N.m", 0.0, "knee torque command", group="tau"),
        out("f_hat_hip", "rad/s2", 0.0, "estimated total disturbance, hip", group="f_hat"),
        out("f_hat_knee", "rad/s2", 0.0, "estimated total disturbance, knee", group="f_hat"),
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
    FEEDTHROUGH = {"tau": ("q_d", "q"), "f_hat": ("q_d", "q")}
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
        self._q_d = np.zeros(2)
        self._q = np.zeros(2)
        u, U = self.u, self.U
        self._state = self._core.initial_state(np.array([u[U.q_hip] - u[U.q_d_hip], u[U.q_knee] - u[U.q_d_knee]]))
        saved = self._state.copy()
        self._compute()
        self._state = saved

    def _compute(self) -> None:
        u, y, U, Y = self.u, self.y, self.U, self.Y
        q_d, q = self._q_d, self._q
        q_d[0], q_d[1], q[0], q[1] = u[U.q_d_hip], u[U.q_d_knee], u[U.q_hip], u[U.q_knee]
        tau = self._core.update(self._state, q_d, q)
        y[Y.tau_hip], y[Y.tau_knee] = float(tau[0]), float(tau[1])
        z = self._state.z
        y[Y.f_hat_hip], y[Y.f_hat_knee] = float(z[0, 2]), float(z[1, 2])

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()
