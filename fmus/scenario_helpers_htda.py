"""Small helper components for the HTDA-paper scenarios (scenarios/yang2024-*.toml).

Only what the expression language of the scenario files cannot compute
itself: the joint torque of the force-field force, ``J(q)^T F_n``, needs
the ankle Jacobian (sin/cos of the joint angles), which the criteria
expressions do not have.
"""

from __future__ import annotations

import math

from controllers.hybrid import swing_gate
from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import inp, out, par
from fmus.assistance import SWING_PORTS, swing_edges

__all__ = ["ConstraintTorque", "SwingForceGate"]


class ConstraintTorque(Component):
    """Joint torque of the force-field (constraint) force, for the CFP metric.

    ``tau_n = J(q)^T F_n`` (Yang 2024, eq. 23 with ``J^T`` for the printed
    ``J^-T``, ERRATA), with J the ankle Jacobian of the two-link robot
    (docs/conventions.md: ankle x = L1 sin q_hip + L2 sin(q_hip - q_knee),
    y = -L1 cos q_hip - L2 cos(q_hip - q_knee)).

    Ports
    -----
    q_hip, q_knee : input [rad]
        Measured joint angles.
    F_n_x, F_n_y : input [N]
        Force-field force at the ankle in H (the hybrid controller's eq. 15).
    tau_n_hip, tau_n_knee : output [N.m]
        ``J^T F_n``.
    tau_n : output [N.m]
        Its Euclidean norm ``||J^T F_n||`` (the integrand of CFP's numerator).
    thigh_length : parameter [m]
        Hip to knee L1.
    shank_length : parameter [m]
        Knee to ankle L2.
    """

    PORTS = (
        inp("q_hip", "rad", 0.0, "measured hip angle"),
        inp("q_knee", "rad", 0.0, "measured knee angle"),
        inp("F_n_x", "N", 0.0, "force-field force at the ankle, x in H"),
        inp("F_n_y", "N", 0.0, "force-field force at the ankle, y in H"),
        out("tau_n_hip", "N.m", 0.0, "hip component of J^T F_n"),
        out("tau_n_knee", "N.m", 0.0, "knee component of J^T F_n"),
        out("tau_n", "N.m", 0.0, "norm of J^T F_n"),
        par("thigh_length", "m", 0.39, "robot thigh length L1", min=1e-3),
        par("shank_length", "m", 0.464, "robot shank length L2", min=1e-3),
    )
    PERIOD_NS = 1_250_000
    _INPUTS = ("q_hip", "q_knee", "F_n_x", "F_n_y")
    FEEDTHROUGH = {"tau_n_hip": _INPUTS, "tau_n_knee": _INPUTS, "tau_n": _INPUTS}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        self._l1, self._l2 = float(self.p["thigh_length"]), float(self.p["shank_length"])
        if not (self._l1 > 0.0 and self._l2 > 0.0):
            raise ParameterError(f"constraint torque: link lengths must be positive, got {self._l1!r}, {self._l2!r} m")
        self._compute()

    def _compute(self) -> None:
        u, y = self.u, self.y
        q1, q2, fx, fy = u[0], u[1], u[2], u[3]
        t2 = q1 - q2
        c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(t2), math.sin(t2)
        l1, l2 = self._l1, self._l2
        # J = [[L1 c1 + L2 c2, -L2 c2], [L1 s1 + L2 s2, -L2 s2]]; tau = J^T F (Yang 2024, eq. 23, ERRATA)
        th = (l1 * c1 + l2 * c2) * fx + (l1 * s1 + l2 * s2) * fy
        tk = -l2 * c2 * fx - l2 * s2 * fy
        y[0], y[1], y[2] = th, tk, math.hypot(th, tk)

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()


class SwingForceGate(Component):
    """The interaction force seen by the interaction layer in the swing phase only.

    Yang 2024, Sec. III-C and Fig. 8: "during the swing phase, the interaction
    algorithm takes effect and updates the reference trajectory based on the
    virtual interactive forces"; "this study does not consider physical
    human-robot interaction during the stance phase". ``F_out = g(s) F_in``
    with ``g`` the smooth swing gate of :func:`controllers.hybrid.swing_gate`
    (1 in swing, 0 in stance) at the gait phase ``s = phase / (2 pi)`` of the
    reference generator (the DMP's phase).

    Ports
    -----
    F_x, F_y : input [N]
        Virtual interaction force at the ankle.
    phase : input [rad]
        Gait phase of the reference (the DMP's phase state).
    F_gated_x, F_gated_y : output [N]
        The force times the gate.
    gate : output [1]
        g(s).
    swing_start, swing_end, swing_blend : parameter [1]
        The window: start and end phase and the switch width (fractions of the cycle).
    """

    PORTS = (
        inp("F_x", "N", 0.0, "virtual interaction force x"),
        inp("F_y", "N", 0.0, "virtual interaction force y"),
        inp("phase", "rad", 0.0, "gait phase of the reference"),
        out("F_gated_x", "N", 0.0, "interaction force x in swing, 0 in stance"),
        out("F_gated_y", "N", 0.0, "interaction force y in swing, 0 in stance"),
        out("gate", "1", 1.0, "swing gate"),
        *SWING_PORTS,
    )
    PERIOD_NS = 1_250_000
    FEEDTHROUGH = {name: ("F_x", "F_y", "phase") for name in ("F_gated_x", "F_gated_y", "gate")}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        self._edges = swing_edges(self)
        self._compute()

    def _compute(self) -> None:
        u, y = self.u, self.y
        g = swing_gate(u[2] / (2.0 * math.pi), *self._edges)
        y[0], y[1], y[2] = g * u[0], g * u[1], g

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()
