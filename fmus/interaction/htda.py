"""The hierarchical TDA (Yang 2024: velocity and position deformation, online gain optimisation) at 80 Hz."""

from __future__ import annotations

import numpy as np

from controllers.errors import ControllerParameterError
from controllers.htda import (
    GainModelTerms,
    HierarchicalTrajectoryDeformation,
    HTDAParameters,
    PlanarLegModel,
    tangential_normal_split,
)
from cosim.ports import PortType, out, par

from ..robots.ports import robot_link_ports
from .base import _SAMPLES_PER_UPDATE, _TASK_FEEDTHROUGH, _TASK_IO, _DeviationComponent
from .tda import _window_ns

__all__ = ["HTDATask"]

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
    thigh_mass, thigh_length, thigh_com, thigh_inertia : parameter [kg], [m], [m], [kg.m2]
    shank_mass, shank_length, shank_com, shank_inertia : parameter [kg], [m], [m], [kg.m2]
        Robot link data for the model terms of eq. 13, inertias about the
        COMs; defaults from the llrr2 URDF (:func:`fmus.robots.ports.robot_link_ports`).
    """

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
        *robot_link_ports("llrr2", inertia_about="com"),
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
