"""The swing-phase gate of the interaction force (Yang 2024, Sec. III-C, Fig. 8).

"During the stance phase, the LLRR only follows the movement of the subject": the
interaction layer sees the cuff force in swing only. The window is the same parameter
set as the hybrid controller's swing_only fields (:data:`fmus.assistance.SWING_PORTS`).
"""

from __future__ import annotations

import math

from controllers.hybrid import swing_gate
from cosim.component import Component
from cosim.ports import inp, out

from ..assistance.common import SWING_PORTS, swing_edges

__all__ = ["SwingForceGate"]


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
        Virtual interaction force at the ankle (group ``F``).
    phase : input [rad]
        Gait phase of the reference (the DMP's phase state).
    F_gated_x, F_gated_y : output [N]
        The force times the gate (group ``F_gated``).
    gate : output [1]
        g(s).
    swing_start, swing_end, swing_blend : parameter [1]
        The window: start and end phase and the switch width (fractions of the cycle).
    """

    PORTS = (
        inp("F_x", "N", 0.0, "virtual interaction force x", group="F"),
        inp("F_y", "N", 0.0, "virtual interaction force y", group="F"),
        inp("phase", "rad", 0.0, "gait phase of the reference"),
        out("F_gated_x", "N", 0.0, "interaction force x in swing, 0 in stance", group="F_gated"),
        out("F_gated_y", "N", 0.0, "interaction force y in swing, 0 in stance", group="F_gated"),
        out("gate", "1", 1.0, "swing gate"),
        *SWING_PORTS,
    )
    PERIOD_NS = 1_250_000
    FEEDTHROUGH = {"F_gated": ("F", "phase"), "gate": ("F", "phase")}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        self._edges = swing_edges(self)
        self._compute()

    def _compute(self) -> None:
        u, y, U, Y = self.u, self.y, self.U, self.Y
        g = swing_gate(u[U.phase] / (2.0 * math.pi), *self._edges)
        y[Y.F_gated_x], y[Y.F_gated_y], y[Y.gate] = g * u[U.F_x], g * u[U.F_y], g

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()
