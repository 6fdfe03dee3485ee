"""Safety supervisor in front of the actuators.

Every torque command passes through :meth:`SafetySupervisor.update`, which
applies, in this order (per joint):

1. **Invalid input**: a non-finite command, angle, velocity or force is
   treated as a fault: the command is replaced by 0 (reason ``INVALID``).
2. **Emergency stop / watchdog**: while the e-stop input is set, or the
   inputs are stale (the heartbeat counter has not changed for longer than
   ``watchdog_timeout``, or the reported input age exceeds it), the command
   is replaced by the brake torque ``-brake_damping * qd`` (0 by default), and
   the soft-stop fader is reset to 0 so that torque ramps back in afterwards.
3. **Interaction-force soft stop**: when ``|F_int| > force_limit`` the fader
   ramps from 1 to 0 over ``ramp_time``; every exceedance re-arms a hold of
   ``hold_time``, after which the fader ramps back to 1. The command is
   ``fader * command + (1 - fader) * (-stop_damping * qd)``.
4. **Joint range**: within ``limit_margin`` of a limit a restoring
   spring-damper torque is added (``-limit_stiffness * penetration`` and
   damping of the motion towards the limit); at or beyond a limit any torque
   that pushes further past it is removed (``tau <= 0`` at the upper limit,
   ``tau >= 0`` at the lower).
5. **Joint velocity**: above ``qd_max`` torque that would accelerate further
   in the direction of motion is removed and a braking torque
   ``-velocity_damping * (qd - qd_max sgn(qd))`` is added.
6. **Torque limit**: the result is clamped to ``+-tau_max``.

Guarantee (pinned by property tests): for any inputs, the output is finite,
``|tau| <= tau_max``, ``tau <= 0`` when ``q >= q_max`` or ``qd > qd_max``,
``tau >= 0`` when ``q <= q_min`` or ``qd < -qd_max``, and, with the default
zero brake damping, exactly 0 during an e-stop or a watchdog fault. Steps 5
and 6 never conflict: the admissible set always contains 0.

Reason bitmask (``SupervisorOutput.reasons``; the union over the joints and
the steps that changed the command or are active):

=====  ================  ==============================================
bit    value             meaning
=====  ================  ==============================================
0      1  TORQUE_LIMIT   a command exceeded tau_max and was clamped
1      2  JOINT_RANGE    restoring torque near a limit, or torque past a limit removed
2      4  VELOCITY       joint velocity above qd_max
3      8  FORCE_STOP     interaction-force soft stop active (fader < 1)
4      16 ESTOP          emergency stop input set
5      32 WATCHDOG       stale inputs (heartbeat frozen or input age too large)
6      64 INVALID        a non-finite input was replaced
=====  ================  ==============================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ControllerParameterError

__all__ = [
    "SupervisorParameters",
    "SupervisorState",
    "SupervisorOutput",
    "SafetySupervisor",
    "TORQUE_LIMIT",
    "JOINT_RANGE",
    "VELOCITY",
    "FORCE_STOP",
    "ESTOP",
    "WATCHDOG",
    "INVALID",
    "REASON_NAMES",
]

TORQUE_LIMIT = 1
JOINT_RANGE = 2
VELOCITY = 4
FORCE_STOP = 8
ESTOP = 16
WATCHDOG = 32
INVALID = 64
REASON_NAMES = {
    TORQUE_LIMIT: "torque_limit",
    JOINT_RANGE: "joint_range",
    VELOCITY: "velocity",
    FORCE_STOP: "force_stop",
    ESTOP: "estop",
    WATCHDOG: "watchdog",
    INVALID: "invalid",
}

_DEG = math.pi / 180.0


def _tuple(name: str, value, n: int | None = None) -> tuple:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or (n is not None and arr.size not in (1, n)):
        raise ControllerParameterError(f"SupervisorParameters.{name} = {value!r} must be a scalar or {n}-vector")
    if n is not None and arr.size == 1:
        arr = np.repeat(arr, n)
    if np.any(np.isnan(arr)):
        raise ControllerParameterError(f"SupervisorParameters.{name} = {value!r} must not be NaN")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class SupervisorParameters:
    """Limits of the safety supervisor (defaults: HTDA paper's robot, hip -15..75 deg, knee 0..135 deg).

    Parameters
    ----------
    q_min, q_max : tuple of float
        Joint range per joint [rad] (q_min < q_max).
    limit_margin : tuple of float
        Width of the restoring zone inside each limit [rad] (>= 0).
    limit_stiffness : float
        Restoring stiffness in the zone [N.m/rad] (>= 0).
    limit_damping : float
        Damping of motion towards a limit in the zone [N.m.s/rad] (>= 0).
    qd_max : tuple of float
        Joint velocity limit [rad/s] (> 0).
    velocity_damping : float
        Braking gain above qd_max [N.m.s/rad] (>= 0).
    tau_max : tuple of float
        Torque limit per joint [N.m] (> 0, finite).
    force_limit : float
        Interaction-force magnitude that triggers the soft stop [N] (> 0; inf disables).
    ramp_time : float
        Fade-out and fade-in time of the soft stop [s] (> 0).
    hold_time : float
        Time the soft stop is held after the last exceedance [s] (>= 0).
    stop_damping : float
        Damping torque gain blended in during the soft stop [N.m.s/rad] (>= 0).
    brake_damping : float
        Damping torque gain during an e-stop or watchdog fault [N.m.s/rad] (>= 0; 0 = torque off).
    watchdog_timeout : float
        Heartbeat freeze or input age that counts as stale [s] (> 0; inf disables).
    """

    q_min: tuple = (-15.0 * _DEG, 0.0)
    q_max: tuple = (75.0 * _DEG, 135.0 * _DEG)
    limit_margin: tuple = (5.0 * _DEG, 5.0 * _DEG)
    limit_stiffness: float = 200.0
    limit_damping: float = 5.0
    qd_max: tuple = (6.0, 8.0)
    velocity_damping: float = 5.0
    tau_max: tuple = (60.0, 40.0)
    force_limit: float = 150.0
    ramp_time: float = 0.2
    hold_time: float = 1.0
    stop_damping: float = 2.0
    brake_damping: float = 0.0
    watchdog_timeout: float = 0.01

    def __post_init__(self) -> None:
        q_min = _tuple("q_min", self.q_min)
        n = len(q_min)
        q_max = _tuple("q_max", self.q_max, n)
        margin = _tuple("limit_margin", self.limit_margin, n)
        qd_max = _tuple("qd_max", self.qd_max, n)
        tau_max = _tuple("tau_max", self.tau_max, n)
        for i in range(n):
            if not (math.isfinite(q_min[i]) and math.isfinite(q_max[i]) and q_min[i] < q_max[i]):
                raise ControllerParameterError(
                    f"SupervisorParameters: joint {i}: q_min = {q_min[i]!r} rad must be below q_max = {q_max[i]!r} rad"
                    " (lb > ub)"
                )
            if not (0.0 <= margin[i] <= 0.5 * (q_max[i] - q_min[i])):
                raise ControllerParameterError(
                    f"SupervisorParameters.limit_margin = {margin[i]!r} rad (joint {i}) must be in [0, half the range]"
                )
            if not (qd_max[i] > 0):
                raise ControllerParameterError(f"SupervisorParameters.qd_max = {qd_max[i]!r} rad/s must be positive")
            if not (math.isfinite(tau_max[i]) and tau_max[i] > 0):
                raise ControllerParameterError(
                    f"SupervisorParameters.tau_max = {tau_max[i]!r} N.m must be positive and finite"
                )
        for name in ("limit_stiffness", "limit_damping", "velocity_damping", "stop_damping", "brake_damping"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ControllerParameterError(f"SupervisorParameters.{name} = {v!r} must be finite and >= 0")
        for name in ("force_limit", "ramp_time", "watchdog_timeout"):
            v = getattr(self, name)
            if not (v > 0):
                raise ControllerParameterError(f"SupervisorParameters.{name} = {v!r} must be positive")
        if not (math.isfinite(self.hold_time) and self.hold_time >= 0):
            raise ControllerParameterError(f"SupervisorParameters.hold_time = {self.hold_time!r} s must be >= 0")
        for name, val in (("q_min", q_min), ("q_max", q_max), ("limit_margin", margin), ("qd_max", qd_max),
                          ("tau_max", tau_max)):
            object.__setattr__(self, name, val)

    @property
    def n_joints(self) -> int:
        return len(self.q_min)


@dataclass
class SupervisorState:
    """Mutable state of the supervisor.

    Attributes
    ----------
    fader : float
        Soft-stop fader in [0, 1] [1].
    since_force_exceedance : float
        Time since the interaction force last exceeded its limit [s] (inf: never).
    last_heartbeat : float or None
        Heartbeat value seen last.
    heartbeat_age : float
        Time the heartbeat has not changed [s].
    """

    fader: float = 1.0
    since_force_exceedance: float = math.inf
    last_heartbeat: float | None = None
    heartbeat_age: float = 0.0

    def copy(self) -> "SupervisorState":
        return SupervisorState(self.fader, self.since_force_exceedance, self.last_heartbeat, self.heartbeat_age)


@dataclass
class SupervisorOutput:
    """Supervised torque [N.m] per joint and the reason bitmask (module docstring)."""

    tau: list
    reasons: int

    @property
    def active(self) -> bool:
        """Whether the supervisor intervened or a protective mode is active."""
        return self.reasons != 0


class SafetySupervisor:
    """The safety supervisor (see the module docstring for the rules and the bitmask).

    Parameters
    ----------
    params : SupervisorParameters
    """

    def __init__(self, params: SupervisorParameters | None = None):
        self.params = params if params is not None else SupervisorParameters()
        p = self.params
        self._n = p.n_joints
        self._zone_hi = [p.q_max[i] - p.limit_margin[i] for i in range(self._n)]
        self._zone_lo = [p.q_min[i] + p.limit_margin[i] for i in range(self._n)]

    def initial_state(self) -> SupervisorState:
        return SupervisorState()

    def update(
        self,
        state: SupervisorState,
        dt: float,
        tau_cmd,
        q,
        qd,
        force: float = 0.0,
        estop: bool = False,
        heartbeat: float | None = None,
        input_age: float = 0.0,
    ) -> SupervisorOutput:
        """Supervise one command over a step of ``dt`` [s]; advances ``state``.

        Parameters
        ----------
        state : SupervisorState
        dt : float
            Time since the previous update [s].
        tau_cmd : sequence of float
            Commanded joint torques [N.m].
        q : sequence of float
            Measured joint angles [rad].
        qd : sequence of float
            Measured joint velocities [rad/s].
        force : float
            Interaction-force magnitude [N].
        estop : bool
            Emergency-stop input.
        heartbeat : float, optional
            A counter the command source changes every update; None disables that check.
        input_age : float
            Age of the newest inputs [s].
        """
        p = self.params
        reasons = 0
        # ---------------------------------------------------------- watchdog
        stale = False
        if heartbeat is not None and not math.isfinite(heartbeat):
            stale = True
            reasons |= INVALID
        elif heartbeat is not None:
            if state.last_heartbeat is None or heartbeat != state.last_heartbeat:
                state.last_heartbeat = heartbeat
                state.heartbeat_age = 0.0
            else:
                state.heartbeat_age += dt
            stale = state.heartbeat_age > p.watchdog_timeout + 1e-12
        if not (input_age <= p.watchdog_timeout):  # also catches NaN
            stale = True
        if stale:
            reasons |= WATCHDOG
        if estop:
            reasons |= ESTOP
        # -------------------------------------------------- force soft stop
        force_ok = math.isfinite(force)
        if not force_ok:
            reasons |= INVALID
        if not force_ok or abs(force) > p.force_limit:
            state.since_force_exceedance = 0.0
        else:
            state.since_force_exceedance += dt
        if stale or estop:
            state.fader = 0.0
        elif state.since_force_exceedance <= p.hold_time:
            state.fader = max(0.0, state.fader - dt / p.ramp_time)
        else:
            state.fader = min(1.0, state.fader + dt / p.ramp_time)
        fader = state.fader
        if fader < 1.0 and not (stale or estop):
            reasons |= FORCE_STOP

        out = [0.0] * self._n
        for i in range(self._n):
            qi, vi, ci = float(q[i]), float(qd[i]), float(tau_cmd[i])
            valid = math.isfinite(qi) and math.isfinite(vi)
            if not (valid and math.isfinite(ci)):
                reasons |= INVALID
                ci = 0.0
            if not valid:
                # without a trustworthy state nothing but zero torque is safe
                out[i] = 0.0
                continue
            if stale or estop:
                tau = -p.brake_damping * vi
            else:
                tau = fader * ci + (1.0 - fader) * (-p.stop_damping * vi)
                # restoring zone near the limits
                pen_hi = qi - self._zone_hi[i]
                pen_lo = self._zone_lo[i] - qi
                if pen_hi > 0.0:
                    tau += -p.limit_stiffness * pen_hi - p.limit_damping * max(vi, 0.0)
                    reasons |= JOINT_RANGE
                elif pen_lo > 0.0:
                    tau += p.limit_stiffness * pen_lo - p.limit_damping * min(vi, 0.0)
                    reasons |= JOINT_RANGE
                # above qd_max: drop what accelerates further, then brake
                if vi > p.qd_max[i]:
                    tau = min(tau, 0.0) - p.velocity_damping * (vi - p.qd_max[i])
                elif vi < -p.qd_max[i]:
                    tau = max(tau, 0.0) - p.velocity_damping * (vi + p.qd_max[i])
            if not math.isfinite(tau):  # overflow of huge inputs: 0 is always admissible
                reasons |= INVALID
                tau = 0.0
            # hard constraints: nothing pushes past a limit or accelerates past qd_max
            hi, lo = p.tau_max[i], -p.tau_max[i]
            if qi >= p.q_max[i]:
                hi = 0.0
            if qi <= p.q_min[i]:
                lo = 0.0
            if vi > p.qd_max[i]:
                hi = 0.0
                reasons |= VELOCITY
            elif vi < -p.qd_max[i]:
                lo = 0.0
                reasons |= VELOCITY
            if tau > hi:
                if hi < p.tau_max[i]:
                    reasons |= JOINT_RANGE if (qi >= p.q_max[i]) else VELOCITY
                else:
                    reasons |= TORQUE_LIMIT
                tau = hi
            elif tau < lo:
                if lo > -p.tau_max[i]:
                    reasons |= JOINT_RANGE if (qi <= p.q_min[i]) else VELOCITY
                else:
                    reasons |= TORQUE_LIMIT
                tau = lo
            if abs(ci) > p.tau_max[i]:
                reasons |= TORQUE_LIMIT
            out[i] = tau
        return SupervisorOutput(out, reasons)
