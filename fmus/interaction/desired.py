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
        Reference trajectory q_r (DMP, eq. 1), at this component's rate (group ``q_ref``).
    deformation_hip, deformation_knee : input [rad]
        Deviation q_d - q_r of the desired-trajectory predictor (held between its updates;
        group ``deformation``).
    q_d_hip, q_d_knee : output [rad]
        Desired trajectory q_d = q_r + deviation (direct feedthrough; group ``q_d``).
    """

    PORTS = (
        inp("q_ref_hip", "rad", 0.0, "reference hip angle", group="q_ref"),
        inp("q_ref_knee", "rad", 0.0, "reference knee angle", group="q_ref"),
        inp("deformation_hip", "rad", 0.0, "predicted deviation q_d - q_r, hip", group="deformation"),
        inp("deformation_knee", "rad", 0.0, "predicted deviation q_d - q_r, knee", group="deformation"),
        out("q_d_hip", "rad", 0.0, "desired hip angle", group="q_d"),
        out("q_d_knee", "rad", 0.0, "desired knee angle", group="q_d"),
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
        u, y, U, Y = self.u, self.y, self.U, self.Y
        # Zhou 2024, eq. 13: q_d = q_r + V(t) u (deviation form, ERRATA)
        y[Y.q_d_hip] = u[U.q_ref_hip] + u[U.deformation_hip]
        y[Y.q_d_knee] = u[U.q_ref_knee] + u[U.deformation_knee]

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._write()

