"""Probes: components that compute a signal for a metric or a criterion, acting on nothing.

:class:`ConstraintTorque` is the joint torque of the force-field force, ``J(q)^T F_n``
(the CFP metric, Yang 2024 eq. 23 with J^T, ERRATA): it needs the ankle Jacobian
(sin/cos of the joint angles), which the scenario files' criteria expressions do not have.
"""

from __future__ import annotations

import math

from controllers.twolink import ankle_jacobian
from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import inp, out, par

from .robots.ports import robot_link_ports

__all__ = ["ConstraintTorque"]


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
        *robot_link_ports("llrr2", lengths_only=True),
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
        j11, j12, j21, j22 = ankle_jacobian(self._l1, self._l2, q1, q2)
        th = j11 * fx + j21 * fy  # tau = J^T F (Yang 2024, eq. 23, ERRATA)
        tk = j12 * fx + j22 * fy
        y[0], y[1], y[2] = th, tk, math.hypot(th, tk)

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()


