"""Helper components for the ``zhou2024-tdmaccs`` scenario.

The TD-MACCS desired-trajectory predictor (``tda_predictor``, Zhou 2024 eqs
10-14) runs at the paper's window sample period delta = 0.02 s (50 Hz). Its
``q_d`` output is the reference sampled at the predictor's step start plus the
deviation, so at 50 Hz it is a staircase of the fast-moving reference (steps up
to ~0.1 rad at the knee). :class:`DesiredTrajectory` rebuilds the desired
trajectory at the joint-control rate instead: the 800 Hz DMP reference plus
the slowly varying deviation of the predictor (held between its updates),
which is the equivalence the ERRATA note on eqs 10-14 states
(``q_d = q_r + (q_d - q_r)``).

:class:`InteractionArming` fades the interaction torque into the regulator
over the first ``arm_time`` seconds. The simulated person's muscles start at
rest activation and need ~0.15 s to carry their own leg; meanwhile the cuffs
carry it and the cuff torque (J^T F) reaches 25-30 N.m at the hip, above the
safe torque tau_s, which would start every run with a soft stop. (The paper's
estimator, eqs 6-8, subtracts the learned normal joint torque and would not
see the leg's weight; the cuff torque used here does.)
"""

from __future__ import annotations

from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import inp, out, par

__all__ = ["DesiredTrajectory", "InteractionArming"]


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


class InteractionArming(Component):
    """Interaction torque faded in after the start: ``tau_out = s(t / arm_time) tau_in``.

    ``s(x) = 3 x^2 - 2 x^3`` for 0 <= x <= 1 (smoothstep), 1 afterwards.

    Ports
    -----
    tau_int_hip, tau_int_knee : input [N.m]
        Interaction torque (cuff sensors).
    tau_hip, tau_knee : output [N.m]
        The same, faded in over ``arm_time`` (direct feedthrough).
    arm_time : parameter [s]
        Fade-in time (0: no fade).
    """

    PORTS = (
        inp("tau_int_hip", "N.m", 0.0, "interaction torque, hip"),
        inp("tau_int_knee", "N.m", 0.0, "interaction torque, knee"),
        out("tau_hip", "N.m", 0.0, "interaction torque after the fade-in, hip"),
        out("tau_knee", "N.m", 0.0, "interaction torque after the fade-in, knee"),
        par("arm_time", "s", 0.5, "fade-in time of the interaction torque after the start", min=0.0),
    )
    PERIOD_NS = 1_250_000
    FEEDTHROUGH = {"tau_hip": ("tau_int_hip",), "tau_knee": ("tau_int_knee",)}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        arm = float(self.p["arm_time"])
        if not arm >= 0.0:
            raise ParameterError(f"component {self.name}: arm_time = {arm!r} s must be >= 0")
        self._start_ns = start_ns
        self._arm_ns = round(arm * 1e9)
        self._write(start_ns)

    def _write(self, t_ns: int) -> None:
        elapsed = t_ns - self._start_ns
        if elapsed >= self._arm_ns:
            w = 1.0
        else:
            x = elapsed / self._arm_ns
            w = x * x * (3.0 - 2.0 * x)
        u, y = self.u, self.y
        y[0] = w * u[0]
        y[1] = w * u[1]

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        # outputs at t + P from the inputs at t (held): the fade factor of the step start
        self._write(t_ns)
