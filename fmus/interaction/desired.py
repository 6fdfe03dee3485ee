"""The TD-MACCS desired trajectory at the joint-control rate (Zhou 2024, eqs 10-13; ERRATA).

The desired-trajectory predictor (``tda_predictor``, Zhou 2024 eqs 10-14) runs at the
paper's window sample period delta = 0.02 s (50 Hz). Its ``q_d`` output is the reference
sampled at the predictor's step start plus the deviation, so at 50 Hz it is a staircase of
the fast-moving reference (steps up to ~0.1 rad at the knee). :class:`DesiredTrajectory`
rebuilds the desired trajectory at the joint-control rate instead: the 800 Hz DMP reference
plus the slowly varying deviation of the predictor (held between its updates), which is the
equivalence the ERRATA note on eqs 10-14 states (``q_d = q_r + (q_d - q_r)``).
"""

from __future__ import annotations

from cosim.component import Component
from cosim.ports import inp, out

__all__ = ["DesiredTrajectory"]


class DesiredTrajectory(Component):
    """Desired joint trajectory = reference + predicted deviation (Zhou 2024, eqs 10-13; ERRATA).

    Ports
    -----
    q_ref_hip, q_ref_knee : input [rad]
        Reference trajectory q_r (DMP, eq. 1), at this component's rate.
    deformation_hip, deformation_knee : input [rad]
        Deviation q_d - q_r of the desired-trajectory predictor (held between its updates).
    q_d_hip, q_d_knee : output [rad]
        Desired trajectory q_d = q_r + deviation (direct feedthrough).
    """

    PORTS = (
        inp("q_ref_hip", "rad", 0.0, "reference hip angle"),
        inp("q_ref_knee", "rad", 0.0, "reference knee angle"),
        inp("deformation_hip", "rad", 0.0, "predicted deviation q_d - q_r, hip"),
        inp("deformation_knee", "rad", 0.0, "predicted deviation q_d - q_r, knee"),
        out("q_d_hip", "rad", 0.0, "desired hip angle"),
        out("q_d_knee", "rad", 0.0, "desired knee angle"),
    )
    PERIOD_NS = 1_250_000  # 800 Hz, the joint-control rate
    FEEDTHROUGH = {
        "q_d_hip": ("q_ref_hip", "deformation_hip"),
        "q_d_knee": ("q_ref_knee", "deformation_knee"),
    }
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        self._write()

    def _write(self) -> None:
        u, y = self.u, self.y
        y[0] = u[0] + u[2]  # Zhou 2024, eq. 13: q_d = q_r + V(t) u (deviation form, ERRATA)
        y[1] = u[1] + u[3]

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._write()

