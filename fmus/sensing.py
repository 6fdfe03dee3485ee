"""Interaction sensing: cuff forces -> joint interaction torque and ankle-equivalent force."""

from __future__ import annotations

import math

from controllers.interaction_sensing import CuffGeometry, interaction_from_cuff_forces
from cosim.component import Component
from cosim.ports import inp, out, par

from .robots.ports import robot_link_ports

__all__ = ["CuffInteraction"]


class CuffInteraction(Component):
    """Interaction torque and ankle-equivalent force from the two cuff force sensors.

    See :mod:`controllers.interaction_sensing` for the formulas.

    Ports
    -----
    F_cuff_thigh_x, F_cuff_thigh_y : input [N]
        Force of the person on the thigh cuff, in H.
    F_cuff_calf_x, F_cuff_calf_y : input [N]
        Force of the person on the calf cuff, in H.
    q_hip, q_knee : input [rad]
        Robot joint angles.
    tau_int_hip, tau_int_knee : output [N.m]
        Joint interaction torque.
    F_int_x, F_int_y : output [N]
        Ankle-equivalent interaction force in H.
    F_int : output [N]
        Its magnitude (for the safety supervisor).
    thigh_length, shank_length, cuff_thigh_position, cuff_calf_position : parameter [m]
    damping : parameter [m]
        Damped-least-squares lambda near the straight knee.
    """

    PORTS = (
        inp("F_cuff_thigh_x", "N", 0.0, "thigh cuff force in H, x"),
        inp("F_cuff_thigh_y", "N", 0.0, "thigh cuff force in H, y"),
        inp("F_cuff_calf_x", "N", 0.0, "calf cuff force in H, x"),
        inp("F_cuff_calf_y", "N", 0.0, "calf cuff force in H, y"),
        inp("q_hip", "rad", 0.0, "robot hip angle"),
        inp("q_knee", "rad", 0.0, "robot knee angle"),
        out("tau_int_hip", "N.m", 0.0, "hip interaction torque"),
        out("tau_int_knee", "N.m", 0.0, "knee interaction torque"),
        out("F_int_x", "N", 0.0, "ankle-equivalent interaction force x in H"),
        out("F_int_y", "N", 0.0, "ankle-equivalent interaction force y in H"),
        out("F_int", "N", 0.0, "magnitude of the ankle-equivalent interaction force"),
        *robot_link_ports("llrr2", lengths_only=True),
        par("cuff_thigh_position", "m", 0.2, "thigh cuff distance from the hip", min=0.0),
        par("cuff_calf_position", "m", 0.2, "calf cuff distance from the knee", min=0.0),
        par("damping", "m", 0.02, "damped-least-squares lambda", min=0.0),
    )
    PERIOD_NS = 1_250_000
    FEEDTHROUGH = {o: ("F_cuff_thigh_x", "F_cuff_thigh_y", "F_cuff_calf_x", "F_cuff_calf_y", "q_hip", "q_knee")
                   for o in ("tau_int_hip", "tau_int_knee", "F_int_x", "F_int_y", "F_int")}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        self._geo = CuffGeometry(p["thigh_length"], p["shank_length"], p["cuff_thigh_position"], p["cuff_calf_position"], p["damping"])
        self._compute()

    def _compute(self) -> None:
        u, y = self.u, self.y
        # scalars in and out: building and unpacking small arrays cost more than the formula
        y[0], y[1], fx, fy = interaction_from_cuff_forces(
            self._geo, float(u[4]), float(u[5]), float(u[0]), float(u[1]), float(u[2]), float(u[3])
        )
        y[2], y[3], y[4] = fx, fy, math.hypot(fx, fy)

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()
