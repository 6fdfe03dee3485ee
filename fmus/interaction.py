"""Interaction-layer components: TDA, AM and HTDA at 80 Hz.

Two interfaces, each shared exactly by the algorithms that fit it, so that a
scenario swaps the algorithm by changing one line (the component class):

**Joint space** (hip/knee, Zhou 2021): :class:`TDAJoint`, :class:`AdmittanceJoint`.

========================  ======  =========  =================================================
port                      unit    causality  meaning
========================  ======  =========  =================================================
tau_int_hip, tau_int_knee N.m     input      interaction torque from the cuff sensors
q_ref_hip, q_ref_knee     rad     input      reference trajectory (gait/intention generator)
qd_ref_hip, qd_ref_knee   rad/s   input      reference velocity
q_d_hip, q_d_knee         rad     output     desired (deformed) trajectory
qd_d_hip, qd_d_knee       rad/s   output     desired velocity
deformation_hip, _knee    rad     output     q_d - q_ref
========================  ======  =========  =================================================

**Task space** (ankle in the hip frame H, Yang 2024): :class:`TDATask`,
:class:`AdmittanceTask`, :class:`HTDATask`.

========================  ======  =========  =================================================
port                      unit    causality  meaning
========================  ======  =========  =================================================
F_int_x, F_int_y          N       input      interaction force at the ankle (the virtual
                                             interaction force f_v of Yang 2024 eq. 1)
ref_x, ref_y              m       input      reference ankle position
ref_vx, ref_vy            m/s     input      reference ankle velocity
des_x, des_y              m       output     desired (deformed) ankle position
des_vx, des_vy            m/s     output     desired ankle velocity
deformation_x, _y         m       output     des - ref
mu, mu_m                  1/kg,   output     HTDA only: current PDA / VDA gains
                          1/(kg.s)
========================  ======  =========  =================================================

Timing: a step from t to t + P reads the interaction at t (held) and the
reference as the master presents it, and outputs ``des = ref + deviation``
where the deviation is the one predicted for t + P. Only the reference
feeds through directly; the deviation at t + P does not depend on the
interaction at t for the TDA/HTDA with one window sample per update (their
shapes vanish at the first two waypoints). Under Gauss-Seidel with an 80 Hz
reference generator upstream the reference is that of t + P, so ``des`` is
consistent at t + P; with a faster generator (held value, sampled at t) the
reference lags one period.

The TDA needs the reference over the prediction window; a component sees only
the current sample, so it deforms the *deviation* from the reference over the
window and adds its current sample to the current reference (equivalent,
ERRATA). The window sample period is ``period / samples_per_update``.
"""

from __future__ import annotations

import numpy as np

from controllers.admittance import DISCRETISATIONS, AdmittanceModel, AdmittanceParameters
from controllers.errors import ControllerParameterError
from controllers.htda import (
    GainModelTerms,
    assist_torque,
    virtual_interaction_force,
    HierarchicalTrajectoryDeformation,
    HTDAParameters,
    PlanarLegModel,
    tangential_normal_split,
)
from controllers.tda import NORMALISATIONS, TDAParameters, TrajectoryDeformation
from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import PortType, inp, out, par

__all__ = [
    "TDAJoint",
    "TDAPredictor",
    "AdmittanceJoint",
    "TDATask",
    "AdmittanceTask",
    "HTDATask",
    "VirtualInteractionForce",
    "INTERACTION_PERIOD_NS",
]

INTERACTION_PERIOD_NS = 12_500_000  # 80 Hz

_JOINT_IO = (
    inp("tau_int_hip", "N.m", 0.0, "interaction torque at the hip (cuff sensors)"),
    inp("tau_int_knee", "N.m", 0.0, "interaction torque at the knee (cuff sensors)"),
    inp("q_ref_hip", "rad", 0.0, "reference hip angle"),
    inp("q_ref_knee", "rad", 0.0, "reference knee angle"),
    inp("qd_ref_hip", "rad/s", 0.0, "reference hip velocity"),
    inp("qd_ref_knee", "rad/s", 0.0, "reference knee velocity"),
    out("q_d_hip", "rad", 0.0, "desired (deformed) hip angle"),
    out("q_d_knee", "rad", 0.0, "desired (deformed) knee angle"),
    out("qd_d_hip", "rad/s", 0.0, "desired hip velocity"),
    out("qd_d_knee", "rad/s", 0.0, "desired knee velocity"),
    out("deformation_hip", "rad", 0.0, "desired minus reference hip angle"),
    out("deformation_knee", "rad", 0.0, "desired minus reference knee angle"),
)
_JOINT_FEEDTHROUGH = {
    "q_d_hip": ("q_ref_hip",),
    "q_d_knee": ("q_ref_knee",),
    "qd_d_hip": ("qd_ref_hip",),
    "qd_d_knee": ("qd_ref_knee",),
}

_TASK_IO = (
    inp("F_int_x", "N", 0.0, "interaction force at the ankle, x (virtual interaction force)"),
    inp("F_int_y", "N", 0.0, "interaction force at the ankle, y (virtual interaction force)"),
    inp("ref_x", "m", 0.0, "reference ankle position x in H"),
    inp("ref_y", "m", -0.8, "reference ankle position y in H"),
    inp("ref_vx", "m/s", 0.0, "reference ankle velocity x"),
    inp("ref_vy", "m/s", 0.0, "reference ankle velocity y"),
    out("des_x", "m", 0.0, "desired (deformed) ankle position x"),
    out("des_y", "m", -0.8, "desired (deformed) ankle position y"),
    out("des_vx", "m/s", 0.0, "desired ankle velocity x"),
    out("des_vy", "m/s", 0.0, "desired ankle velocity y"),
    out("deformation_x", "m", 0.0, "desired minus reference ankle x"),
    out("deformation_y", "m", 0.0, "desired minus reference ankle y"),
)
_TASK_FEEDTHROUGH = {
    "des_x": ("ref_x",),
    "des_y": ("ref_y",),
    "des_vx": ("ref_vx",),
    "des_vy": ("ref_vy",),
}

_SAMPLES_PER_UPDATE = par(
    "samples_per_update", "1", 1, "window samples per 80 Hz update (window sample period = period / this)",
    min=1, type=PortType.INTEGER,
)


class _DeviationComponent(Component):
    """Shared shell: 2 channels, reads (interaction, ref, ref rate), writes (des, des rate, deviation).

    Input order in PORTS: interaction 0-1, reference 2-3, reference rate 4-5;
    output order: desired 0-1, desired rate 2-3, deviation 4-5.
    """

    PERIOD_NS = INTERACTION_PERIOD_NS
    CAN_SAVE_STATE = True
    FIXED_STEP = True  # a discrete interaction layer runs at its own rate

    def _core_error(self, exc: Exception) -> ParameterError:
        return ParameterError(f"component {self.name}: {exc}")

    def _build(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _advance(self, interaction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _initialize(self, start_ns: int) -> None:
        self._dt = self.period_ns * 1e-9
        self._interaction = np.zeros(2)
        try:
            self._build()
        except ControllerParameterError as exc:
            raise self._core_error(exc) from exc
        self._write(np.zeros(2), np.zeros(2))

    def _write(self, dev: np.ndarray, rate: np.ndarray) -> None:
        u, y = self.u, self.y
        d0, d1 = float(dev[0]), float(dev[1])
        r0, r1 = float(rate[0]), float(rate[1])
        y[0] = u[2] + d0
        y[1] = u[3] + d1
        y[2] = u[4] + r0
        y[3] = u[5] + r1
        y[4] = d0
        y[5] = d1

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        f = self._interaction
        f[0] = self.u[0]
        f[1] = self.u[1]
        dev, rate = self._advance(f)
        self._write(dev, rate)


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
        Deformation factor from the regulator (eq. 16), held over the step.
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
        inp("u_hip", "rad/(N.m)", 0.0, "deformation factor u, hip (regulator eq. 16)", min=0.0),
        inp("u_knee", "rad/(N.m)", 0.0, "deformation factor u, knee (regulator eq. 16)", min=0.0),
    ) + _TDA_COMMON
    FEEDTHROUGH = _JOINT_FEEDTHROUGH

    def _gains(self):
        return (1.0, 1.0)  # u enters with the torque, per update

    def _advance(self, f):
        u = self.u
        f[0] *= u[6]  # Zhou 2024, eq. 13: V(t) u with u = diag(u_hip, u_knee)
        f[1] *= u[7]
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


# ------------------------------------------------------------------------ AM
class _AMMixin(_DeviationComponent):
    def _build(self) -> None:
        k = int(self.p["discretisation"])
        if not 0 <= k < len(DISCRETISATIONS):
            raise ControllerParameterError(f"discretisation = {k}: 0 (zoh), 1 (euler) or 2 (semi_implicit)")
        m, b, s = self._mbk()
        self._core = AdmittanceModel(
            AdmittanceParameters(inertia=m, damping=b, stiffness=s, sample_period=self._dt,
                                 discretisation=DISCRETISATIONS[k])
        )
        self._state = self._core.initial_state()

    def _advance(self, f):
        return self._core.update(self._state, f)



_AM_DISC = par("discretisation", "1", 0, "0 = exact zero-order hold, 1 = explicit Euler, 2 = semi-implicit Euler",
               min=0, max=2, type=PortType.INTEGER)


class AdmittanceJoint(_AMMixin):
    """Admittance model on the hip and knee deviation (Zhou 2021, eq. 7).

    ``M e'' + B e' + K e = tau_int`` with ``e = q_d - q_ref``; inertia 0 gives
    the first-order model of Yang 2024 eq. 24.

    Ports
    -----
    tau_int_hip, tau_int_knee : input [N.m]
        Interaction torque, held over the step.
    q_ref_hip, q_ref_knee : input [rad]
    qd_ref_hip, qd_ref_knee : input [rad/s]
    q_d_hip, q_d_knee : output [rad]
        Reference plus e at t + P.
    qd_d_hip, qd_d_knee : output [rad/s]
        Reference velocity plus e'.
    deformation_hip, deformation_knee : output [rad]
        e.
    inertia_hip, inertia_knee : parameter [N.m.s2/rad]
        M (0.2, Zhou 2021 Table II).
    damping_hip, damping_knee : parameter [N.m.s/rad]
        B (30).
    stiffness_hip, stiffness_knee : parameter [N.m/rad]
        K (100).
    discretisation : parameter [1]
        0 = exact zero-order hold (default), 1 = explicit Euler, 2 = semi-implicit Euler.
    """

    PORTS = _JOINT_IO + (
        par("inertia_hip", "N.m.s2/rad", 0.2, "virtual inertia M, hip", min=0.0),
        par("inertia_knee", "N.m.s2/rad", 0.2, "virtual inertia M, knee", min=0.0),
        par("damping_hip", "N.m.s/rad", 30.0, "virtual damping B, hip", min=0.0),
        par("damping_knee", "N.m.s/rad", 30.0, "virtual damping B, knee", min=0.0),
        par("stiffness_hip", "N.m/rad", 100.0, "virtual stiffness K, hip", min=0.0),
        par("stiffness_knee", "N.m/rad", 100.0, "virtual stiffness K, knee", min=0.0),
        _AM_DISC,
    )
    FEEDTHROUGH = _JOINT_FEEDTHROUGH

    def _mbk(self):
        p = self.p
        return ((p["inertia_hip"], p["inertia_knee"]), (p["damping_hip"], p["damping_knee"]),
                (p["stiffness_hip"], p["stiffness_knee"]))


class AdmittanceTask(_AMMixin):
    """Admittance model on the ankle deviation (Yang 2024, eq. 24; eq. 7 form with inertia).

    Defaults: C_d = 5 N.s/m, C_s = 100 N/m, inertia 0 (Yang 2024 Table I).

    Ports
    -----
    F_int_x, F_int_y : input [N]
        Interaction force at the ankle, held over the step.
    ref_x, ref_y : input [m]
    ref_vx, ref_vy : input [m/s]
    des_x, des_y : output [m]
    des_vx, des_vy : output [m/s]
    deformation_x, deformation_y : output [m]
    inertia_x, inertia_y : parameter [kg]
        Virtual mass (0: first-order model of eq. 24).
    damping_x, damping_y : parameter [N.s/m]
        C_d.
    stiffness_x, stiffness_y : parameter [N/m]
        C_s.
    discretisation : parameter [1]
        0 = exact zero-order hold (default), 1 = explicit Euler, 2 = semi-implicit Euler.
    """

    PORTS = _TASK_IO + (
        par("inertia_x", "kg", 0.0, "virtual mass, x", min=0.0),
        par("inertia_y", "kg", 0.0, "virtual mass, y", min=0.0),
        par("damping_x", "N.s/m", 5.0, "virtual damping C_d, x", min=0.0),
        par("damping_y", "N.s/m", 5.0, "virtual damping C_d, y", min=0.0),
        par("stiffness_x", "N/m", 100.0, "virtual stiffness C_s, x", min=0.0),
        par("stiffness_y", "N/m", 100.0, "virtual stiffness C_s, y", min=0.0),
        _AM_DISC,
    )
    FEEDTHROUGH = _TASK_FEEDTHROUGH

    def _mbk(self):
        p = self.p
        return ((p["inertia_x"], p["inertia_y"]), (p["damping_x"], p["damping_y"]),
                (p["stiffness_x"], p["stiffness_y"]))


# ---------------------------------------------------------------------- HTDA
class HTDATask(_DeviationComponent):
    """Hierarchical trajectory deformation on the ankle (Yang 2024, eqs 3-14).

    Each update splits the interaction force along the reference velocity
    (eqs 3-4), optimises (mu, mu_m) within their bounds (eqs 12-14, exact 2-D
    box QP, model terms of an analytic 2-link robot at the reference
    configuration), then applies VDA and PDA (see :mod:`controllers.htda`).

    Ports
    -----
    F_int_x, F_int_y : input [N]
        Virtual interaction force f_v at the ankle (eq. 1), sampled at the step start.
    ref_x, ref_y : input [m]
        Reference ankle position.
    ref_vx, ref_vy : input [m/s]
        Reference ankle velocity (its direction is the tangent of eq. 3).
    des_x, des_y : output [m]
        Desired ankle position: reference + VDA integral + PDA deviation.
    des_vx, des_vy : output [m/s]
        Desired ankle velocity.
    deformation_x, deformation_y : output [m]
        Desired minus reference.
    mu : output [1/kg]
        Current PDA gain.
    mu_m : output [1/(kg.s)]
        Current VDA gain.
    n_waypoints : parameter [1]
        N (60, Table I).
    samples_per_update : parameter [1]
        Window samples per update; 1 gives delta = 12.5 ms, 10 gives the
        Table I value 1.25 ms.
    mu_initial : parameter [1/kg]
    mu_m_initial : parameter [1/(kg.s)]
    mu_min, mu_max : parameter [1/kg]
        Bounds of mu (1, 5).
    mu_m_min, mu_m_max : parameter [1/(kg.s)]
        Bounds of mu_m (1, 5).
    optimise_gains : parameter [1]
        Boolean; run eqs 12-14 every update.
    weight_torque, weight_tangential, weight_normal : parameter [1]
        Q_r, Q_ft, Q_fn (diagonal, both axes equal: 5, 50, 50).
    stiffness_normal : parameter [N/m]
        K_mu of eq. 14.
    stiffness_tangential : parameter [N.s/m]
        K_mu_m of eq. 14.
    permanent_time_constant : parameter [s]
        0 (default): the global VDA deformation is permanent, as in the paper;
        T_p > 0 lets it fade as exp(-t / T_p) (not in the paper: with a biased
        force the permanent part otherwise grows without bound).
    thigh_length, shank_length : parameter [m]
    thigh_mass, shank_mass : parameter [kg]
    thigh_com, shank_com : parameter [m]
    thigh_inertia, shank_inertia : parameter [kg.m2]
        Robot link data for the model terms of eq. 13 (about the COM).
    """

    _default_model = PlanarLegModel()
    PORTS = _TASK_IO + (
        out("mu", "1/kg", 1.0, "current PDA gain mu"),
        out("mu_m", "1/(kg.s)", 1.0, "current VDA gain mu_m"),
        par("n_waypoints", "1", 60, "waypoints N of the deformation window", min=5, type=PortType.INTEGER),
        _SAMPLES_PER_UPDATE,
        par("mu_initial", "1/kg", 1.0, "initial PDA gain", min=0.0),
        par("mu_m_initial", "1/(kg.s)", 1.0, "initial VDA gain", min=0.0),
        par("mu_min", "1/kg", 1.0, "lower bound of mu", min=0.0),
        par("mu_max", "1/kg", 5.0, "upper bound of mu", min=0.0),
        par("mu_m_min", "1/(kg.s)", 1.0, "lower bound of mu_m", min=0.0),
        par("mu_m_max", "1/(kg.s)", 5.0, "upper bound of mu_m", min=0.0),
        par("optimise_gains", "1", True, "optimise (mu, mu_m) online", type=PortType.BOOLEAN),
        par("weight_torque", "1", 5.0, "Q_r diagonal", min=0.0),
        par("weight_tangential", "1", 50.0, "Q_ft diagonal", min=0.0),
        par("weight_normal", "1", 50.0, "Q_fn diagonal", min=0.0),
        par("stiffness_normal", "N/m", 20000.0, "K_mu: normal force decrease per metre of deformation", min=0.0),
        par("stiffness_tangential", "N.s/m", 20000.0, "K_mu_m: tangential force decrease per m/s", min=0.0),
        par("permanent_time_constant", "s", 0.0, "fading of the global (VDA) deformation; 0 = permanent", min=0.0),
        par("thigh_length", "m", _default_model.thigh_length, "robot thigh length L1", min=1e-3),
        par("shank_length", "m", _default_model.shank_length, "robot shank length L2", min=1e-3),
        par("thigh_mass", "kg", _default_model.thigh_mass, "robot thigh mass", min=1e-6),
        par("shank_mass", "kg", _default_model.shank_mass, "robot shank mass", min=1e-6),
        par("thigh_com", "m", _default_model.thigh_com, "hip to thigh COM distance", min=0.0),
        par("shank_com", "m", _default_model.shank_com, "knee to shank COM distance", min=0.0),
        par("thigh_inertia", "kg.m2", _default_model.thigh_inertia, "thigh inertia about its COM", min=0.0),
        par("shank_inertia", "kg.m2", _default_model.shank_inertia, "shank inertia about its COM", min=0.0),
    )
    FEEDTHROUGH = _TASK_FEEDTHROUGH

    def _build(self) -> None:
        p = self.p
        if p["mu_min"] > p["mu_max"]:
            raise ControllerParameterError(f"mu bounds: lb = mu_min = {p['mu_min']} > ub = mu_max = {p['mu_max']}")
        if p["mu_m_min"] > p["mu_m_max"]:
            raise ControllerParameterError(
                f"mu_m bounds: lb = mu_m_min = {p['mu_m_min']} > ub = mu_m_max = {p['mu_m_max']}"
            )
        self._core = HierarchicalTrajectoryDeformation(
            HTDAParameters(
                n_waypoints=int(p["n_waypoints"]),
                sample_period=_window_ns(self) * 1e-9,
                update_period=self._dt,
                mu=p["mu_initial"],
                mu_m=p["mu_m_initial"],
                mu_bounds=(p["mu_min"], p["mu_max"]),
                mu_m_bounds=(p["mu_m_min"], p["mu_m_max"]),
                optimise_gains=bool(p["optimise_gains"]),
                weight_torque=p["weight_torque"],
                weight_tangential=p["weight_tangential"],
                weight_normal=p["weight_normal"],
                stiffness_normal=p["stiffness_normal"],
                stiffness_tangential=p["stiffness_tangential"],
                permanent_time_constant=p["permanent_time_constant"],
            )
        )
        self._model = PlanarLegModel(
            thigh_length=p["thigh_length"], shank_length=p["shank_length"], thigh_mass=p["thigh_mass"],
            shank_mass=p["shank_mass"], thigh_com=p["thigh_com"], shank_com=p["shank_com"],
            thigh_inertia=p["thigh_inertia"], shank_inertia=p["shank_inertia"],
        )
        self._optimise = bool(p["optimise_gains"])
        self._state = self._core.initial_state()
        self._prev_ref_v = np.array([self.u[4], self.u[5]], dtype=float)
        self._ref_v = np.zeros(2)
        self._ref_p = np.zeros(2)
        self.y[6], self.y[7] = float(self._state.gains[0]), float(self._state.gains[1])

    def _terms(self) -> GainModelTerms | None:
        model = self._model
        q = model.inverse_kinematics(self._ref_p)
        j = model.jacobian(q)
        if abs(np.linalg.det(j)) < 1e-6:  # straight knee: no inverse, keep the gains
            return None
        qd = np.linalg.solve(j, self._ref_v)
        acc = (self._ref_v - self._prev_ref_v) / self._dt
        return GainModelTerms.from_model(model, q, qd, acc, self._ref_v)

    def _advance(self, f):
        u = self.u
        rv, rp = self._ref_v, self._ref_p
        rv[0], rv[1] = u[4], u[5]
        rp[0], rp[1] = u[2], u[3]
        f_t, f_n = tangential_normal_split(f, rv)  # Yang 2024, eqs 3-4
        terms = self._terms() if self._optimise and (f[0] != 0.0 or f[1] != 0.0) else None
        dev, rate = self._core.update(self._state, f_t, f_n, terms)
        self._prev_ref_v[:] = rv
        g = self._state.gains
        self.y[6], self.y[7] = float(g[0]), float(g[1])
        return dev, rate

    def _get_state(self):
        return (self._state.copy(), self._prev_ref_v.copy())

    def _set_state(self, s) -> None:
        self._state = s[0].copy()
        self._prev_ref_v = s[1].copy()


# ------------------------------------------------- virtual interaction force
class VirtualInteractionForce(Component):
    """Virtual interaction force at the ankle (Yang 2024, eqs 1-2), the input of TDA/AM/HTDA.

    ``f_v = J^-T (J^T f_ext - tau_a)``, ``tau_a = K_a (M_h qdd + C_h qd + G_h)``
    with the subject's leg as an analytic 2-link model (M_h, C_h, G_h, J).
    Memoryless, with direct feedthrough; runs at 800 Hz so that the 80 Hz
    interaction layer samples a current value.

    Ports
    -----
    F_ext_x, F_ext_y : input [N]
        Measured interaction force at the ankle in H (cuff sensors mapped to the ankle).
    q_hip, q_knee : input [rad]
        Joint angles.
    qd_hip, qd_knee : input [rad/s]
        Joint velocities.
    qdd_hip, qdd_knee : input [rad/s2]
        Joint accelerations.
    F_int_x, F_int_y : output [N]
        Virtual interaction force f_v.
    assist_level : parameter [1]
        K_a in [0, 1] (0.2, Table I).
    human_thigh_length, human_shank_length : parameter [m]
    human_thigh_mass, human_shank_mass : parameter [kg]
    human_thigh_com, human_shank_com : parameter [m]
    human_thigh_inertia, human_shank_inertia : parameter [kg.m2]
        Segment data of the subject (about the COM); defaults: Winter's
        proportions for 70 kg, 1.75 m.
    """

    PORTS = (
        inp("F_ext_x", "N", 0.0, "measured interaction force at the ankle, x"),
        inp("F_ext_y", "N", 0.0, "measured interaction force at the ankle, y"),
        inp("q_hip", "rad", 0.0, "hip angle"),
        inp("q_knee", "rad", 0.3, "knee angle"),
        inp("qd_hip", "rad/s", 0.0, "hip velocity"),
        inp("qd_knee", "rad/s", 0.0, "knee velocity"),
        inp("qdd_hip", "rad/s2", 0.0, "hip acceleration"),
        inp("qdd_knee", "rad/s2", 0.0, "knee acceleration"),
        out("F_int_x", "N", 0.0, "virtual interaction force f_v, x"),
        out("F_int_y", "N", 0.0, "virtual interaction force f_v, y"),
        par("assist_level", "1", 0.2, "assist level K_a", min=0.0, max=1.0),
        par("human_thigh_length", "m", 0.43, "subject thigh length", min=1e-3),
        par("human_shank_length", "m", 0.43, "subject shank length (knee to ankle)", min=1e-3),
        par("human_thigh_mass", "kg", 7.0, "subject thigh mass", min=1e-6),
        par("human_shank_mass", "kg", 3.26, "subject shank mass", min=1e-6),
        par("human_thigh_com", "m", 0.186, "hip to thigh COM distance", min=0.0),
        par("human_shank_com", "m", 0.186, "knee to shank COM distance", min=0.0),
        par("human_thigh_inertia", "kg.m2", 0.135, "thigh inertia about its COM", min=0.0),
        par("human_shank_inertia", "kg.m2", 0.055, "shank inertia about its COM", min=0.0),
    )
    PERIOD_NS = 1_250_000
    FEEDTHROUGH = {
        "F_int_x": ("F_ext_x", "F_ext_y", "q_hip", "q_knee", "qd_hip", "qd_knee", "qdd_hip", "qdd_knee"),
        "F_int_y": ("F_ext_x", "F_ext_y", "q_hip", "q_knee", "qd_hip", "qd_knee", "qdd_hip", "qdd_knee"),
    }
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        try:
            self._model = PlanarLegModel(
                thigh_length=p["human_thigh_length"], shank_length=p["human_shank_length"],
                thigh_mass=p["human_thigh_mass"], shank_mass=p["human_shank_mass"],
                thigh_com=p["human_thigh_com"], shank_com=p["human_shank_com"],
                thigh_inertia=p["human_thigh_inertia"], shank_inertia=p["human_shank_inertia"],
            )
        except ControllerParameterError as exc:
            raise ParameterError(f"component {self.name}: {exc}") from exc
        self._ka = float(p["assist_level"])
        self._compute()

    def _compute(self) -> None:
        u, m = self.u, self._model
        f = np.array([u[0], u[1]], dtype=float)
        q = np.array([u[2], u[3]], dtype=float)
        qd = np.array([u[4], u[5]], dtype=float)
        qdd = np.array([u[6], u[7]], dtype=float)
        j = m.jacobian(q)
        if abs(np.linalg.det(j)) < 1e-9:
            fv = f  # straight knee: J^-T undefined; pass the measured force through
        else:
            tau_a = assist_torque(self._ka, m.mass_matrix(q), m.coriolis_matrix(q, qd), m.gravity_torque(q), qd, qdd)
            fv = virtual_interaction_force(f, j, tau_a)  # Yang 2024, eqs 1-2
        self.y[0], self.y[1] = float(fv[0]), float(fv[1])

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._compute()
