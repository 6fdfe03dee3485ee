"""Trajectory deformation (TDA, Zhou 2021 and Losey-O'Malley forms) in joint and task space, and the TD-MACCS TDA predictor."""

from __future__ import annotations

from controllers.errors import ControllerParameterError
from controllers.tda import NORMALISATIONS, TDAParameters, TrajectoryDeformation
from cosim.ports import PortType, inp, par

from .base import (
    _JOINT_FEEDTHROUGH,
    _JOINT_IO,
    _SAMPLES_PER_UPDATE,
    _TASK_FEEDTHROUGH,
    _TASK_IO,
    _DeviationComponent,
)

__all__ = ["TDAJoint", "TDAPredictor", "TDATask"]

# ----------------------------------------------------------------------- TDA
def _window_ns(self) -> int:
    spu = int(self.p["samples_per_update"])
    if self.period_ns % spu:
        raise ControllerParameterError(
            f"samples_per_update = {spu} does not divide the period {self.period_ns} ns into whole nanoseconds"
        )
    return self.period_ns // spu


def _tda_params(self, gains: tuple[float, float]) -> TDAParameters:
    norm_index = int(self.p["normalisation"])
    if not 0 <= norm_index < len(NORMALISATIONS):
        raise ControllerParameterError(f"normalisation = {norm_index}: 0 (zhou2021) or 1 (losey2018)")
    window_ns = _window_ns(self)
    p_s = self.p["prediction_time"]
    p_ns = round(p_s * 1e9)
    if abs(p_s * 1e9 - p_ns) > 1e-3 or p_ns % window_ns:
        raise ControllerParameterError(
            f"prediction_time = {p_s!r} s is not a whole number of window samples of {window_ns} ns"
        )
    return TDAParameters(
        prediction_time=p_ns * 1e-9,
        sample_period=window_ns * 1e-9,
        deformation_factor=gains,
        normalisation=NORMALISATIONS[norm_index],
        shift=int(self.p["samples_per_update"]),
    )


_TDA_COMMON = (
    par("prediction_time", "s", 1.0, "prediction time p; a whole number of window samples", min=0.0),
    _SAMPLES_PER_UPDATE,
    par("normalisation", "1", 0, "shape normalisation: 0 = zhou2021, 1 = losey2018", min=0, max=1,
        type=PortType.INTEGER),
)


class _TDAMixin(_DeviationComponent):
    def _build(self) -> None:
        self._core = TrajectoryDeformation(_tda_params(self, self._gains()))
        self._state = self._core.initial_state()

    def _advance(self, f):
        return self._core.update(self._state, f)



class TDAJoint(_TDAMixin):
    """Trajectory deformation algorithm on the hip and knee (Zhou 2021, eqs 1-6).

    Ports
    -----
    tau_int_hip, tau_int_knee : input [N.m]
        Interaction torque (cuff sensors), sampled at the step start.
    q_ref_hip, q_ref_knee : input [rad]
        Reference trajectory.
    qd_ref_hip, qd_ref_knee : input [rad/s]
        Reference velocity.
    q_d_hip, q_d_knee : output [rad]
        Desired trajectory, reference plus the window deviation at t + P.
    qd_d_hip, qd_d_knee : output [rad/s]
        Desired velocity (central difference of the window deviation).
    deformation_hip, deformation_knee : output [rad]
        Desired minus reference.
    prediction_time : parameter [s]
        p (1 s); a whole number of window samples.
    samples_per_update : parameter [1]
        Window samples per update (1: the window sample period is the period).
    normalisation : parameter [1]
        0 = zhou2021 (``1/((p+delta)||W||)``), 1 = losey2018 (``sqrt(N)/||W beta||``).
    deformation_factor_hip, deformation_factor_knee : parameter [rad/(N.m)]
        u (0.0125, Zhou 2021 Table II); in [rad/(N.m.s)] when normalisation = 1.
    """

    PORTS = _JOINT_IO + _TDA_COMMON + (
        par("deformation_factor_hip", "rad/(N.m)", 0.0125, "deformation factor u, hip", min=0.0),
        par("deformation_factor_knee", "rad/(N.m)", 0.0125, "deformation factor u, knee", min=0.0),
    )
    FEEDTHROUGH = _JOINT_FEEDTHROUGH

    def _gains(self):
        return (self.p["deformation_factor_hip"], self.p["deformation_factor_knee"])


class TDAPredictor(_TDAMixin):
    """The TD-MACCS desired-trajectory predictor: TDA with the deformation factor as an input.

    Zhou 2024 (TD-MACCS), eqs 10-14: Gamma(u, t) = Gamma(0, t) + V(t) u,
    V(t) = delta H tau_IA^T(t_s), H = W beta / ((p + delta) ||W||), the same
    motor primitive as the 2021 TDA (Zhou 2021, eq. 3). The diagonal
    deformation factor u comes from the multi-modal regulator (eq. 16) at run
    time, so each update adds ``delta H (u * tau_IA)`` to the window. The
    online DMP gives no reference p seconds ahead, so the window holds the
    deviation from the DMP output and the desired trajectory is the current
    DMP output plus that deviation (ERRATA, TD-MACCS eqs 10-14); this is the
    same as deforming the reference itself.

    Ports
    -----
    tau_int_hip, tau_int_knee : input [N.m]
        Truncated interaction torque tau_IA (eq. 9, the regulator's output).
    q_ref_hip, q_ref_knee : input [rad]
        Reference (DMP) trajectory.
    qd_ref_hip, qd_ref_knee : input [rad/s]
        Reference velocity.
    u_hip, u_knee : input [rad/(N.m)]
        Deformation factor from the regulator (eq. 16), held over the step (group ``deformation_factor``).
    q_d_hip, q_d_knee : output [rad]
        Desired trajectory, reference plus the window deviation at t + P.
    qd_d_hip, qd_d_knee : output [rad/s]
        Desired velocity.
    deformation_hip, deformation_knee : output [rad]
        Desired minus reference.
    prediction_time : parameter [s]
        p; a whole number of window samples.
    samples_per_update : parameter [1]
        Window samples per update.
    normalisation : parameter [1]
        0 = zhou2021 (the TD-MACCS form, eq. 14), 1 = losey2018.
    """

    PORTS = _JOINT_IO + (
        inp("u_hip", "rad/(N.m)", 0.0, "deformation factor u, hip (regulator eq. 16)", min=0.0,
            group="deformation_factor"),
        inp("u_knee", "rad/(N.m)", 0.0, "deformation factor u, knee (regulator eq. 16)", min=0.0,
            group="deformation_factor"),
    ) + _TDA_COMMON
    FEEDTHROUGH = _JOINT_FEEDTHROUGH

    def _gains(self):
        return (1.0, 1.0)  # u enters with the torque, per update

    def _advance(self, f):
        u_hip, u_knee = self.u[self.U.deformation_factor]
        f[0] *= u_hip  # Zhou 2024, eq. 13: V(t) u with u = diag(u_hip, u_knee)
        f[1] *= u_knee
        return self._core.update(self._state, f)


class TDATask(_TDAMixin):
    """Trajectory deformation algorithm on the ankle position (x, y in H).

    Ports
    -----
    F_int_x, F_int_y : input [N]
        Interaction force at the ankle, sampled at the step start.
    ref_x, ref_y : input [m]
        Reference ankle position.
    ref_vx, ref_vy : input [m/s]
        Reference ankle velocity.
    des_x, des_y : output [m]
        Desired ankle position.
    des_vx, des_vy : output [m/s]
        Desired ankle velocity.
    deformation_x, deformation_y : output [m]
        Desired minus reference.
    prediction_time : parameter [s]
    samples_per_update : parameter [1]
    normalisation : parameter [1]
        0 = zhou2021, 1 = losey2018.
    deformation_factor_x, deformation_factor_y : parameter [m/N]
        u; [m/(N.s)] when normalisation = 1.
    """

    PORTS = _TASK_IO + _TDA_COMMON + (
        par("deformation_factor_x", "m/N", 0.002, "deformation factor u, x", min=0.0),
        par("deformation_factor_y", "m/N", 0.002, "deformation factor u, y", min=0.0),
    )
    FEEDTHROUGH = _TASK_FEEDTHROUGH

    def _gains(self):
        return (self.p["deformation_factor_x"], self.p["deformation_factor_y"])
