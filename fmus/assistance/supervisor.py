"""The safety supervisor in front of every actuator command (joint, velocity, torque limits, soft stop, watchdog)."""

from __future__ import annotations

from controllers.errors import ControllerParameterError
from controllers.supervisor import SafetySupervisor as SupervisorCore
from controllers.supervisor import SupervisorParameters
from cosim.component import Component
from cosim.ports import PortType, inp, out, par

from .common import _DEG, _JOINT_STATE, ASSISTANCE_PERIOD_NS, _core_error

__all__ = ["SafetySupervisor"]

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
        inp("tau_cmd_hip", "N.m", 0.0, "hip torque command", group="tau_cmd"),
        inp("tau_cmd_knee", "N.m", 0.0, "knee torque command", group="tau_cmd"),
    ) + _JOINT_STATE + (
        inp("F_int", "N", 0.0, "interaction-force magnitude"),
        inp("estop", "1", False, "emergency stop", type=PortType.BOOLEAN),
        inp("heartbeat", "1", 0.0, "heartbeat counter of the command source"),
        inp("input_age", "s", 0.0, "age of the newest inputs"),
        out("tau_hip", "N.m", 0.0, "supervised hip torque", group="tau"),
        out("tau_knee", "N.m", 0.0, "supervised knee torque", group="tau"),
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
        ("tau", "reasons", "active", "fader"), ("tau_cmd", "q", "qd", "F_int", "estop", "heartbeat", "input_age")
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
        u, y, U, Y = self.u, self.y, self.U, self.Y
        res = self._core.update(
            self._state, dt, (u[U.tau_cmd_hip], u[U.tau_cmd_knee]), (u[U.q_hip], u[U.q_knee]),
            (u[U.qd_hip], u[U.qd_knee]), u[U.F_int], bool(u[U.estop]),
            u[U.heartbeat] if self._use_heartbeat else None, u[U.input_age],
        )
        y[Y.tau_hip], y[Y.tau_knee] = res.tau[0], res.tau[1]
        y[Y.reasons] = res.reasons
        y[Y.active] = res.reasons != 0
        y[Y.fader] = self._state.fader

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute(dt_ns * 1e-9)
