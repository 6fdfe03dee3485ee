"""Hierarchical trajectory deformation (HTDA) in ankle task space.

Yang et al. 2024 (htda-hybrid-controller_yang2024.txt):

* virtual interaction force and its tangential/normal split (eqs 1-4);
* velocity deformation algorithm, VDA (problem 6), solved from the problem
  itself (ERRATA: eq. 8 uses an undefined matrix M);
* position deformation algorithm, PDA (problem 10, eq. 11);
* online optimisation of the gains (mu, mu_m) (eqs 12-14) as a 2-variable
  box-constrained convex quadratic, solved exactly by enumerating the
  interior stationary point and the four edges (constant work per update).

Both deformations recede like the TDA (Zhou 2021 eqs 1-2): the state keeps
the velocity deviation window (VDA) and the position deviation window (PDA)
over the N waypoints, shifts them every update and adds the new shape. The
desired ankle trajectory is::

    des_v(t) = ref_v(t) + dY(t) + d/dt dG(t)
    des_x(t) = ref_x(t) + integral dY dt + dG(t)

where dY is the VDA velocity deviation (its integral is the permanent, global
deformation of the paper's Fig. 2) and dG the PDA position deviation (local,
back to zero within the window).

Mapping of VDA onto the paper's gain mu_m
-----------------------------------------
Problem (6): minimise ``-dY^T F_t + 1/(2 alpha) dY^T R dY`` subject to the four
endpoint constraints ``B dY = 0`` and the momentum constraint
``K_m 1^T dY = N delta f_t``. The constant force vector ``F_t = f_t 1`` lies
along the momentum constraint's gradient, so its multiplier absorbs it: the
solution is ``dY = (N delta f_t / K_m) w / (1^T w)`` with ``w = W 1`` the same
bell as PDA/TDA (W of Zhou 2021 eq. 33), independent of alpha. Written as the
paper's eq. 8, ``dY = mu_m H_m f_t`` with ``H_m = H`` of eq. 11
(``H = delta w / (f (N+1) ||w||)`` [s2]), the gain is tied to the virtual
mass by ``mu_m = N f (N+1) ||w|| / (K_m 1^T w)`` [1/(kg.s)]
(:func:`momentum_mass` gives K_m from mu_m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import twolink
from .errors import ControllerParameterError
from .tda import _check_waypoints, constrained_inverse

__all__ = [
    "PlanarLegModel",
    "assist_torque",
    "virtual_interaction_force",
    "tangential_normal_split",
    "htda_shape",
    "momentum_mass",
    "box_qp_2d",
    "GainModelTerms",
    "HTDAParameters",
    "HTDAState",
    "HierarchicalTrajectoryDeformation",
]


# --------------------------------------------------------------------- model
_TABLE_I = twolink.TwoLinkParameters()  # Zhou 2021, Table I: the defaults below (inertia about the joint)


@dataclass(frozen=True)
class PlanarLegModel:
    """Analytic 2-link sagittal leg/robot (hip, knee), conventions of docs/conventions.md.

    Ankle: ``x = L1 sin q1 + L2 sin(q1 - q2)``, ``y = -L1 cos q1 - L2 cos(q1 - q2)``.
    A stand-in for the Pinocchio model of the robot-plant issue. The
    kinematics is :mod:`controllers.twolink`'s; the defaults are its Table I
    link data (:class:`~controllers.twolink.TwoLinkParameters`), with the
    inertias moved to the centres of mass.

    Parameters
    ----------
    thigh_length, shank_length : float
        L1, L2 [m].
    thigh_mass, shank_mass : float
        m1, m2 [kg].
    thigh_com, shank_com : float
        Distance of the centre of mass from the proximal joint d1, d2 [m].
    thigh_inertia, shank_inertia : float
        Moment of inertia about the centre of mass I1, I2 [kg.m2].
    gravity : float
        g [m/s2].
    """

    thigh_length: float = _TABLE_I.L1
    shank_length: float = _TABLE_I.L2
    thigh_mass: float = _TABLE_I.m1
    shank_mass: float = _TABLE_I.m2
    thigh_com: float = _TABLE_I.lc1
    shank_com: float = _TABLE_I.lc2
    thigh_inertia: float = _TABLE_I.inertia_com[0]
    shank_inertia: float = _TABLE_I.inertia_com[1]
    gravity: float = _TABLE_I.g

    def __post_init__(self) -> None:
        for name in ("thigh_length", "shank_length", "thigh_mass", "shank_mass"):
            if not getattr(self, name) > 0.0:
                raise ControllerParameterError(f"{name} = {getattr(self, name)!r} must be > 0")
        for name in ("thigh_com", "shank_com", "thigh_inertia", "shank_inertia", "gravity"):
            if not getattr(self, name) >= 0.0:
                raise ControllerParameterError(f"{name} = {getattr(self, name)!r} must be >= 0")

    # Absolute shank angle th2 = q1 - q2; dth = T dq with T = [[1, 0], [1, -1]].
    _T = np.array([[1.0, 0.0], [1.0, -1.0]])

    def ankle_position(self, q: np.ndarray) -> np.ndarray:
        """Ankle position in the hip frame [m] for joint angles q [rad] (:func:`controllers.twolink.ankle_point`)."""
        return np.array(twolink.ankle_point(self.thigh_length, self.shank_length, q[0], q[1]))

    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        """Joint angles [rad] (knee flexion >= 0) that put the ankle at p [m]; out of reach: the straight leg."""
        return np.array(twolink.inverse_kinematics(self.thigh_length, self.shank_length, float(p[0]), float(p[1])))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d(ankle)/dq [m/rad], shape (2, 2)."""
        j11, j12, j21, j22 = twolink.ankle_jacobian(self.thigh_length, self.shank_length, q[0], q[1])
        return np.array([[j11, j12], [j21, j22]])

    def jacobian_derivative(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """dJ/dt [m/(rad.s)], shape (2, 2)."""
        d11, d12, d21, d22 = twolink.ankle_jacobian_dot(self.thigh_length, self.shank_length, q[0], q[1], qd[0], qd[1])
        return np.array([[d11, d12], [d21, d22]])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg.m2], shape (2, 2)."""
        m1, m2, l1, d1, d2 = self.thigh_mass, self.shank_mass, self.thigh_length, self.thigh_com, self.shank_com
        a = m2 * l1 * d2 * math.cos(q[1])  # cos(th1 - th2) = cos(q2)
        m_abs = np.array(
            [[self.thigh_inertia + m1 * d1 * d1 + m2 * l1 * l1, a], [a, self.shank_inertia + m2 * d2 * d2]]
        )
        return self._T.T @ m_abs @ self._T

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) [kg.m2/s] with M' - 2C skew-symmetric, shape (2, 2)."""
        h = self.shank_mass * self.thigh_length * self.shank_com * math.sin(q[1])  # sin(th1 - th2)
        th = self._T @ qd
        c_abs = np.array([[0.0, h * th[1]], [-h * th[0], 0.0]])
        return self._T.T @ c_abs @ self._T

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N.m]."""
        g, m1, m2, l1, d1, d2 = self.gravity, self.thigh_mass, self.shank_mass, self.thigh_length, self.thigh_com, self.shank_com
        g_abs = np.array([(m1 * d1 + m2 * l1) * g * math.sin(q[0]), m2 * d2 * g * math.sin(q[0] - q[1])])
        return self._T.T @ g_abs

    def gravity_jacobian(self, q: np.ndarray) -> np.ndarray:
        """dG/dq [N.m/rad], shape (2, 2)."""
        g, m1, m2, l1, d1, d2 = self.gravity, self.thigh_mass, self.shank_mass, self.thigh_length, self.thigh_com, self.shank_com
        k_abs = np.diag([(m1 * d1 + m2 * l1) * g * math.cos(q[0]), m2 * d2 * g * math.cos(q[0] - q[1])])
        return self._T.T @ k_abs @ self._T


# --------------------------------------------------- interaction force (1-4)
def assist_torque(assist_level: float, mass_matrix, coriolis_matrix, gravity_torque, qd, qdd) -> np.ndarray:
    """Desired assistance torque, ``tau_a = K_a (M_h qdd + C_h qd + G_h)`` (Yang 2024, eq. 2).

    Parameters
    ----------
    assist_level : float
        K_a in [0, 1] [1].
    mass_matrix, coriolis_matrix : numpy.ndarray
        Human M_h [kg.m2] and C_h [kg.m2/s], shape (2, 2).
    gravity_torque : numpy.ndarray
        Human G_h [N.m].
    qd, qdd : numpy.ndarray
        Joint velocity [rad/s] and acceleration [rad/s2].

    Returns
    -------
    numpy.ndarray
        tau_a [N.m].
    """
    if not 0.0 <= assist_level <= 1.0:
        raise ControllerParameterError(f"assist level K_a = {assist_level!r} must be in [0, 1]")
    return assist_level * (mass_matrix @ qdd + coriolis_matrix @ qd + gravity_torque)  # Yang 2024, eq. 2


def virtual_interaction_force(measured_force, jacobian, assist) -> np.ndarray:
    """``f_v = J^-T (J^T f_ext - tau_a)`` (Yang 2024, eq. 1).

    Parameters
    ----------
    measured_force : numpy.ndarray
        f_ext at the ankle [N].
    jacobian : numpy.ndarray
        Ankle Jacobian J [m/rad], shape (2, 2).
    assist : numpy.ndarray
        tau_a [N.m].

    Returns
    -------
    numpy.ndarray
        f_v [N].
    """
    jt = np.asarray(jacobian).T
    return np.linalg.solve(jt, jt @ measured_force - assist)  # Yang 2024, eq. 1


def tangential_normal_split(force, reference_velocity, min_speed: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Split f_v along the reference velocity (Yang 2024, eqs 3-4 with ERRATA).

    ``f_t = (f_v . t) t`` with ``t = V/||V||``; ``f_n = f_v - f_t``. Below
    ``min_speed`` the tangent is undefined and the whole force is normal.

    Parameters
    ----------
    force : numpy.ndarray
        f_v [N].
    reference_velocity : numpy.ndarray
        V(t_s) [m/s].
    min_speed : float
        Speed below which there is no tangent [m/s].

    Returns
    -------
    f_t, f_n : numpy.ndarray
        Tangential and normal components [N].
    """
    vx, vy = float(reference_velocity[0]), float(reference_velocity[1])
    speed = math.hypot(vx, vy)
    if speed < min_speed:
        return np.zeros(2), np.array(force, dtype=float)
    tx, ty = vx / speed, vy / speed
    proj = force[0] * tx + force[1] * ty
    ft = np.array([proj * tx, proj * ty])  # Yang 2024, eq. 3 (projection, ERRATA)
    return ft, np.asarray(force, dtype=float) - ft  # eq. 4


# ------------------------------------------------------------- shapes (8, 11)
def htda_shape(n_waypoints: int, sample_period: float, frequency: float) -> np.ndarray:
    """``H = delta w / (f (N+1) ||w||)``, ``w = W 1`` (Yang 2024, eq. 11) [s2].

    Also the VDA shape H_m (see the module notes). ``||w||`` is the Euclidean norm.

    Parameters
    ----------
    n_waypoints : int
        N [1].
    sample_period : float
        delta [s].
    frequency : float
        Operating frequency f [1/s].
    """
    n = _check_waypoints(n_waypoints)
    w = constrained_inverse(n)[0].sum(axis=1)  # W 1: Yang 2024 "Z" below eq. 8
    return sample_period * w / (frequency * (n + 1) * np.linalg.norm(w))  # Yang 2024, eq. 11


def momentum_mass(n_waypoints: int, frequency: float, mu_m: float) -> float:
    """Virtual mass K_m of problem (6) equivalent to the gain mu_m [kg].

    ``K_m = N f (N+1) ||w|| / (mu_m 1^T w)`` (module notes).

    Parameters
    ----------
    n_waypoints : int
        N [1].
    frequency : float
        f [1/s].
    mu_m : float
        VDA gain [1/(kg.s)], > 0.
    """
    n = _check_waypoints(n_waypoints)
    if not mu_m > 0.0:
        raise ControllerParameterError(f"mu_m = {mu_m!r} must be > 0 for a finite virtual mass")
    w = constrained_inverse(n)[0].sum(axis=1)
    return n * frequency * (n + 1) * float(np.linalg.norm(w)) / (mu_m * float(w.sum()))


# ----------------------------------------------------------- exact box QP 2-D
def box_qp_2d(p: np.ndarray, q: np.ndarray, lb: np.ndarray, ub: np.ndarray, x_prev: np.ndarray) -> np.ndarray:
    """Exact minimiser of ``x^T P x - 2 q^T x`` over ``lb <= x <= ub`` (P PSD, 2x2).

    Candidates: the interior stationary point (if P is non-singular and it
    lies in the box) and, on each of the four edges, the clipped 1-D
    minimiser; the best candidate wins. For a convex quadratic this is the
    global minimum. Ties (e.g. P = 0) keep ``x_prev`` (clipped to the box).
    Constant work: no iteration.

    Parameters
    ----------
    p : numpy.ndarray
        Symmetric PSD matrix, shape (2, 2).
    q : numpy.ndarray
        Linear term, shape (2,).
    lb, ub : numpy.ndarray
        Bounds, shape (2,), lb <= ub.
    x_prev : numpy.ndarray
        Previous solution, used on ties.
    """
    p00, p01, p11 = float(p[0, 0]), float(p[0, 1]), float(p[1, 1])
    q0, q1 = float(q[0]), float(q[1])
    l0, l1, u0, u1 = float(lb[0]), float(lb[1]), float(ub[0]), float(ub[1])

    def cost(a: float, b: float) -> float:
        return p00 * a * a + 2.0 * p01 * a * b + p11 * b * b - 2.0 * (q0 * a + q1 * b)

    best = (min(u0, max(l0, float(x_prev[0]))), min(u1, max(l1, float(x_prev[1]))))
    best_cost = cost(*best)
    scale = abs(p00) + abs(p11) + 2 * abs(p01) + abs(q0) + abs(q1) + 1e-300
    cands = []
    det = p00 * p11 - p01 * p01
    if det > 1e-12 * (p00 * p11 + 1e-300):
        a = (p11 * q0 - p01 * q1) / det
        b = (p00 * q1 - p01 * q0) / det
        if l0 <= a <= u0 and l1 <= b <= u1:
            cands.append((a, b))
    for b in (l1, u1):  # edges with x1 fixed: minimise over x0
        a = (q0 - p01 * b) / p00 if p00 > 0.0 else (u0 if q0 - p01 * b > 0.0 else l0)
        cands.append((min(u0, max(l0, a)), b))
    for a in (l0, u0):  # edges with x0 fixed
        b = (q1 - p01 * a) / p11 if p11 > 0.0 else (u1 if q1 - p01 * a > 0.0 else l1)
        cands.append((a, min(u1, max(l1, b))))
    for c in cands:
        cc = cost(*c)
        if cc < best_cost - 1e-13 * scale * (1.0 + abs(best_cost)):
            best, best_cost = c, cc
    return np.array(best)


# ------------------------------------------------------------ the HTDA core
@dataclass(frozen=True)
class GainModelTerms:
    """Model terms of eq. 13 at the start of the deformation (t_s).

    Parameters
    ----------
    a_acc, a_vel, a_pos : numpy.ndarray
        Blocks of ``A_t = (M0 J0^-1, C0 J0^-1 - M0 J0^-1 dJ0 J0^-1, dG0 J0^-1)``
        (ERRATA), mapping task acceleration [m/s2], velocity [m/s] and position
        change [m] to joint torque [N.m]; each (2, 2).
    jacobian_inverse : numpy.ndarray
        J0^-1 [rad/m], (2, 2), used in eq. 14.
    nominal_torque_norm : float
        ``||W_i0|| = ||A_t Q_t + G0||`` [N.m], > 0.
    """

    a_acc: np.ndarray
    a_vel: np.ndarray
    a_pos: np.ndarray
    jacobian_inverse: np.ndarray
    nominal_torque_norm: float

    @classmethod
    def from_model(
        cls, model: PlanarLegModel, q: np.ndarray, qd: np.ndarray, task_acc: np.ndarray, task_vel: np.ndarray
    ) -> "GainModelTerms":
        """Build the terms from a :class:`PlanarLegModel` at configuration q [rad], qd [rad/s].

        ``Q_t = (task_acc, task_vel, 0)`` (the reference's acceleration [m/s2]
        and velocity [m/s] at t_s; the position change is zero at t_s).
        """
        j = model.jacobian(q)
        j_inv = np.linalg.inv(j)
        m = model.mass_matrix(q)
        a_acc = m @ j_inv
        a_vel = model.coriolis_matrix(q, qd) @ j_inv - a_acc @ model.jacobian_derivative(q, qd) @ j_inv
        a_pos = model.gravity_jacobian(q) @ j_inv
        w0 = a_acc @ task_acc + a_vel @ task_vel + model.gravity_torque(q)  # Yang 2024, eq. 13: A_t Q_t + G0
        return cls(a_acc, a_vel, a_pos, j_inv, max(float(np.linalg.norm(w0)), 1e-6))

    @classmethod
    def from_robot_model(cls, model, q: np.ndarray, qd: np.ndarray, task_acc: np.ndarray, task_vel: np.ndarray,
                         step: float = 1e-6) -> "GainModelTerms":
        """Build the terms from any model with the ``controllers.twolink.RobotModel`` methods.

        Uses ``mass_matrix``, ``coriolis`` (matrix), ``gravity``,
        ``ankle_jacobian`` and ``ankle_jacobian_dot``; dG/dq by a central
        difference with ``step`` [rad]. Arguments as in :meth:`from_model`.
        """
        j = np.asarray(model.ankle_jacobian(q))
        j_inv = np.linalg.inv(j)
        a_acc = np.asarray(model.mass_matrix(q)) @ j_inv
        a_vel = np.asarray(model.coriolis(q, qd)) @ j_inv - a_acc @ np.asarray(model.ankle_jacobian_dot(q, qd)) @ j_inv
        eye = np.eye(len(q))
        dg = np.stack(
            [(np.asarray(model.gravity(q + step * e)) - np.asarray(model.gravity(q - step * e))) / (2 * step) for e in eye],
            axis=1,
        )
        a_pos = dg @ j_inv
        w0 = a_acc @ task_acc + a_vel @ task_vel + np.asarray(model.gravity(q))  # Yang 2024, eq. 13
        return cls(a_acc, a_vel, a_pos, j_inv, max(float(np.linalg.norm(w0)), 1e-6))


def _diag2(name: str, value) -> tuple[float, float]:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.repeat(arr, 2)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ControllerParameterError(f"{name} = {value!r}: expected 2 finite entries >= 0 (a diagonal weight)")
    return (float(arr[0]), float(arr[1]))


@dataclass(frozen=True)
class HTDAParameters:
    """Frozen parameters of :class:`HierarchicalTrajectoryDeformation`.

    Parameters
    ----------
    n_waypoints : int
        N, waypoints per window [1] (Table I: 60), >= 5.
    sample_period : float
        Window sample period delta [s] (Table I lists 1.25 ms; see ERRATA).
    update_period : float
        Time between updates 1/f [s] (Table I: f = 80 Hz); a whole multiple
        of ``sample_period``.
    mu, mu_m : float
        Initial (or fixed) PDA and VDA gains [1/kg] and [1/(kg.s)].
    mu_bounds, mu_m_bounds : tuple of float
        (lb, ub) of each gain, ``0 <= lb <= ub``.
    optimise_gains : bool
        Run the online optimisation of eqs 12-14 every update.
    weight_torque, weight_tangential, weight_normal : tuple of float
        Diagonals of Q_r, Q_ft, Q_fn [1] (Table I: 5, 50, 50).
    stiffness_normal : float
        K_mu, hypothesised decrease of the normal force per metre of position
        deformation [N/m] (eq. 14).
    stiffness_tangential : float
        K_mu_m, decrease of the tangential force per m/s of velocity
        deformation [N.s/m] (eq. 14).
    permanent_time_constant : float
        T_p [s]; 0 (default) keeps the global deformation permanent, as the
        paper's VDA. A positive T_p lets it fade, ``offset`` times
        ``exp(-dt / T_p)`` per update (not in the paper): with a force bias the
        permanent part otherwise grows without bound.

    Notes
    -----
    The paper gives no values for K_mu and K_mu_m; the defaults put the
    optimum of the force terms inside the Table I bounds for N = 60,
    delta = 12.5 ms. With the printed scaling of eq. 11 the deformation per
    newton is small: a constant normal force f_n held for a window gives a
    position deviation ``mu f_n sum(H)``, ``sum(H) = 1.54e-5 s2`` for
    N = 60, delta = 1/f = 12.5 ms (1.5 mm for 20 N at mu = 5), and ten times
    less with delta = 1.25 ms. delta = 12.5 ms (one sample per update) is the
    default; centimetre deformations need gains of order 100 1/kg.
    """

    n_waypoints: int = 60
    sample_period: float = 0.0125
    update_period: float = 0.0125
    mu: float = 1.0
    mu_m: float = 1.0
    mu_bounds: tuple[float, float] = (1.0, 5.0)
    mu_m_bounds: tuple[float, float] = (1.0, 5.0)
    optimise_gains: bool = True
    weight_torque: tuple[float, float] = (5.0, 5.0)
    weight_tangential: tuple[float, float] = (50.0, 50.0)
    weight_normal: tuple[float, float] = (50.0, 50.0)
    stiffness_normal: float = 20000.0
    stiffness_tangential: float = 20000.0
    permanent_time_constant: float = 0.0

    def __post_init__(self) -> None:
        n = _check_waypoints(self.n_waypoints)
        object.__setattr__(self, "n_waypoints", n)
        for name in ("sample_period", "update_period"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ControllerParameterError(f"{name} = {v!r} s must be positive")
        ratio = self.update_period / self.sample_period
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or not 1 <= round(ratio) <= n - 2:
            raise ControllerParameterError(
                f"update_period = {self.update_period!r} s must be a whole multiple (1 .. N-2) of "
                f"sample_period = {self.sample_period!r} s (ratio {ratio:.6g})"
            )
        for name in ("mu_bounds", "mu_m_bounds"):
            lb, ub = (float(x) for x in getattr(self, name))
            if not (math.isfinite(lb) and math.isfinite(ub)) or lb < 0.0:
                raise ControllerParameterError(f"{name} = ({lb}, {ub}): bounds must be finite and >= 0")
            if lb > ub:
                raise ControllerParameterError(f"{name}: lower bound lb = {lb} > upper bound ub = {ub}")
            object.__setattr__(self, name, (lb, ub))
        for name in ("mu", "mu_m", "stiffness_normal", "stiffness_tangential"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ControllerParameterError(f"{name} = {v!r} must be finite and >= 0")
        for name in ("weight_torque", "weight_tangential", "weight_normal"):
            object.__setattr__(self, name, _diag2(name, getattr(self, name)))
        tc = self.permanent_time_constant
        if not (math.isfinite(tc) and tc >= 0.0):
            raise ControllerParameterError(f"permanent_time_constant = {tc!r} s must be finite and >= 0 (0: no decay)")

    @property
    def shift(self) -> int:
        """Window samples per update [1]."""
        return int(round(self.update_period / self.sample_period))


@dataclass
class HTDAState:
    """Mutable state of the HTDA.

    Attributes
    ----------
    velocity_window : numpy.ndarray
        VDA velocity deviation over the window, (N, 2) [m/s].
    position_window : numpy.ndarray
        PDA position deviation over the window, (N, 2) [m].
    offset : numpy.ndarray
        Integral of the VDA velocity deviation (global deformation), (2,) [m].
    gains : numpy.ndarray
        Current (mu, mu_m) [1/kg, 1/(kg.s)].
    previous_reference_velocity : numpy.ndarray
        Reference ankle velocity of the previous update, (2,) [m/s]; its
        difference to the current one is the reference acceleration of the
        model terms (:meth:`HierarchicalTrajectoryDeformation.update_from_force`).
    """

    velocity_window: np.ndarray
    position_window: np.ndarray
    offset: np.ndarray
    gains: np.ndarray
    previous_reference_velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def copy(self) -> "HTDAState":
        """An independent copy."""
        return HTDAState(
            self.velocity_window.copy(), self.position_window.copy(), self.offset.copy(), self.gains.copy(),
            self.previous_reference_velocity.copy(),
        )


class HierarchicalTrajectoryDeformation:
    """HTDA: VDA + PDA on the ankle deviation, with online gain optimisation.

    Parameters
    ----------
    params : HTDAParameters
        Frozen parameters.
    """

    def __init__(self, params: HTDAParameters):
        self.params = params
        n, d = params.n_waypoints, params.sample_period
        #: Shape H = H_m [s2] (Yang 2024, eq. 11; module notes for H_m).
        self.shape = htda_shape(n, d, 1.0 / params.update_period)
        self._col = self.shape[:, None]
        self._s = params.shift
        self._inv_2d = 0.5 / d
        tp = params.permanent_time_constant
        self._decay = math.exp(-params.update_period / tp) if tp > 0.0 else None
        self._inv_tp = 1.0 / tp if tp > 0.0 else 0.0
        # Accumulated shapes S_i X (ERRATA: S_i sums the first i samples), i = 0..N.
        h = self.shape
        dh = np.gradient(h, d, edge_order=2)  # D H
        ddh = np.gradient(dh, d, edge_order=2)  # D D H
        ih = np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * d)])  # D^- H (trapezoid)

        def acc(x: np.ndarray) -> np.ndarray:
            return np.concatenate([[0.0], np.cumsum(x)])

        # PDA (position shape H f_n): accel, velocity, position levels.
        self._pda = np.stack([acc(ddh), acc(dh), acc(h)])  # (3, N+1)
        # VDA (velocity shape H_m f_t): accel, velocity, position levels.
        self._vda = np.stack([acc(dh), acc(h), acc(ih)])  # (3, N+1)
        self._lb = np.array([params.mu_bounds[0], params.mu_m_bounds[0]])
        self._ub = np.array([params.mu_bounds[1], params.mu_m_bounds[1]])
        self._qr = np.asarray(params.weight_torque)
        self._qt = np.asarray(params.weight_tangential)
        self._qn = np.asarray(params.weight_normal)
        self._inv_n1 = 1.0 / (n + 1)
        # Sums used by the force terms of eq. 12 with eq. 14.
        self._sum_pos, self._sum_pos2 = float(self._pda[2].sum()), float((self._pda[2] ** 2).sum())
        self._sum_vel, self._sum_vel2 = float(self._vda[1].sum()), float((self._vda[1] ** 2).sum())

    def initial_state(self, reference_velocity=(0.0, 0.0)) -> HTDAState:
        """No deformation; gains at their initial values clipped to the bounds.

        Parameters
        ----------
        reference_velocity : array_like
            Reference ankle velocity at the start [m/s], the previous one of
            the first update.
        """
        n = self.params.n_waypoints
        g = np.clip([self.params.mu, self.params.mu_m], self._lb, self._ub)
        return HTDAState(np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(2), g,
                         np.array(reference_velocity, dtype=float))

    # ---------------------------------------------------- gain optimisation
    def gain_problem(self, f_t: np.ndarray, f_n: np.ndarray, terms: GainModelTerms) -> tuple[np.ndarray, np.ndarray, float]:
        """Cost of eq. 12 as ``x^T P x - 2 q^T x + r`` in ``x = (mu, mu_m)``.

        With eqs 13-14: ``W_i = (mu a_i + mu_m b_i) / ||W_i0||`` where
        ``a_i = A_t [S_i DDH; S_i DH; S_i H] f_n`` and
        ``b_i = A_t [S_i D H_m; S_i H_m; S_i D^- H_m] f_t``;
        ``F_ti = g_t (1 - K_mu_m mu_m S_i H_m)``, ``F_ni = g_n (1 - K_mu mu S_i H)``
        with ``g = J^-1 f / ||J^-1 f||`` (zero when the force is zero).

        Returns
        -------
        P : numpy.ndarray
            (2, 2) [cost per gain^2].
        q : numpy.ndarray
            (2,).
        r : float
            Constant term.
        """
        # Three 2-vectors per deformation: A_acc f, A_vel f, A_pos f.
        an = np.stack([terms.a_acc @ f_n, terms.a_vel @ f_n, terms.a_pos @ f_n])  # (3, 2)
        bt = np.stack([terms.a_acc @ f_t, terms.a_vel @ f_t, terms.a_pos @ f_t])
        a = self._pda.T @ an  # (N+1, 2): a_i, Yang 2024 eq. 13
        b = self._vda.T @ bt
        s = 1.0 / terms.nominal_torque_norm
        qr = self._qr
        paa = s * s * float(np.sum(a * a * qr))
        pbb = s * s * float(np.sum(b * b * qr))
        pab = s * s * float(np.sum(a * b * qr))
        jt, jn = terms.jacobian_inverse @ f_t, terms.jacobian_inverse @ f_n
        nt, nn = float(np.hypot(*jt)), float(np.hypot(*jn))
        ct = float(jt @ (self._qt * jt)) / (nt * nt) if nt > 0.0 else 0.0  # g_t^T Q_ft g_t
        cn = float(jn @ (self._qn * jn)) / (nn * nn) if nn > 0.0 else 0.0
        km, kp = self.params.stiffness_tangential, self.params.stiffness_normal
        p = np.array(
            [[paa + cn * kp * kp * self._sum_pos2, pab], [pab, pbb + ct * km * km * self._sum_vel2]]
        ) * self._inv_n1
        q = np.array([cn * kp * self._sum_pos, ct * km * self._sum_vel]) * self._inv_n1
        r = (ct + cn)  # (N+1) terms / (N+1)
        return p, q, r

    def gain_cost(self, gains: np.ndarray, f_t, f_n, terms: GainModelTerms) -> float:
        """Eq. 12 evaluated term by term at gains (mu, mu_m) (for checks)."""
        mu, mu_m = float(gains[0]), float(gains[1])
        an = np.stack([terms.a_acc @ f_n, terms.a_vel @ f_n, terms.a_pos @ f_n])
        bt = np.stack([terms.a_acc @ f_t, terms.a_vel @ f_t, terms.a_pos @ f_t])
        w = (mu * self._pda.T @ an + mu_m * self._vda.T @ bt) / terms.nominal_torque_norm
        jt, jn = terms.jacobian_inverse @ f_t, terms.jacobian_inverse @ f_n
        nt, nn = np.linalg.norm(jt), np.linalg.norm(jn)
        gt = jt / nt if nt > 0 else np.zeros(2)
        gn = jn / nn if nn > 0 else np.zeros(2)
        ft = gt[None, :] * (1.0 - self.params.stiffness_tangential * mu_m * self._vda[1])[:, None]  # eq. 14
        fn = gn[None, :] * (1.0 - self.params.stiffness_normal * mu * self._pda[2])[:, None]
        total = np.sum(w * w * self._qr) + np.sum(ft * ft * self._qt) + np.sum(fn * fn * self._qn)
        return float(total) * self._inv_n1

    def optimise_gains(self, state: HTDAState, f_t, f_n, terms: GainModelTerms) -> np.ndarray:
        """Solve eq. 12 exactly within the bounds; writes and returns ``state.gains``."""
        p, q, _ = self.gain_problem(f_t, f_n, terms)
        state.gains[:] = box_qp_2d(p, q, self._lb, self._ub, state.gains)
        return state.gains

    def reference_terms(
        self, state: HTDAState, model: PlanarLegModel, reference_position: np.ndarray, reference_velocity: np.ndarray
    ) -> GainModelTerms | None:
        """Model terms of eq. 13 at the reference configuration, None at the straight knee.

        The joint configuration is the inverse kinematics of the reference
        ankle position, the joint velocity ``J^-1 V``, the task acceleration
        the difference of the reference velocity to the previous update's
        (``state.previous_reference_velocity``) over the update period.

        Parameters
        ----------
        state : HTDAState
            Read only.
        model : PlanarLegModel
            The robot's links.
        reference_position : numpy.ndarray
            Reference ankle position at t_s [m].
        reference_velocity : numpy.ndarray
            Reference ankle velocity at t_s [m/s].
        """
        q = model.inverse_kinematics(reference_position)
        j = model.jacobian(q)
        if abs(np.linalg.det(j)) < 1e-6:  # straight knee: no inverse, keep the gains
            return None
        qd = np.linalg.solve(j, reference_velocity)
        acc = (reference_velocity - state.previous_reference_velocity) / self.params.update_period
        return GainModelTerms.from_model(model, q, qd, acc, reference_velocity)

    def update_from_force(
        self,
        state: HTDAState,
        force: np.ndarray,
        reference_position: np.ndarray,
        reference_velocity: np.ndarray,
        model: PlanarLegModel,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One update from the virtual interaction force at the reference (Yang 2024, eqs 3-14).

        Splits the force along the reference velocity (eqs 3-4), builds the
        model terms at the reference (:meth:`reference_terms`) when the gains
        are optimised and the force is not zero, then runs :meth:`update`;
        the reference velocity becomes the state's previous one.

        Parameters
        ----------
        state : HTDAState
            Updated in place.
        force : numpy.ndarray
            Virtual interaction force f_v at t_s [N].
        reference_position : numpy.ndarray
            Reference ankle position at t_s [m].
        reference_velocity : numpy.ndarray
            Reference ankle velocity at t_s [m/s] (the tangent of eq. 3).
        model : PlanarLegModel
            The robot's links, for the model terms of eq. 13.

        Returns
        -------
        position_deviation, velocity_deviation : numpy.ndarray
            As :meth:`update` [m], [m/s].
        """
        f_t, f_n = tangential_normal_split(force, reference_velocity)  # Yang 2024, eqs 3-4
        optimise = self.params.optimise_gains and (force[0] != 0.0 or force[1] != 0.0)
        terms = self.reference_terms(state, model, reference_position, reference_velocity) if optimise else None
        dev, rate = self.update(state, f_t, f_n, terms)
        state.previous_reference_velocity[:] = reference_velocity
        return dev, rate

    # ------------------------------------------------------------- update
    def update(
        self, state: HTDAState, f_t: np.ndarray, f_n: np.ndarray, terms: GainModelTerms | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """One update at t_s with the tangential and normal forces [N].

        Parameters
        ----------
        state : HTDAState
            Updated in place.
        f_t, f_n : numpy.ndarray
            Tangential and normal virtual interaction force at t_s [N].
        terms : GainModelTerms, optional
            Model terms; the gains are optimised when given and
            ``optimise_gains`` is set.

        Returns
        -------
        position_deviation : numpy.ndarray
            des_x - ref_x at the end of the update period [m].
        velocity_deviation : numpy.ndarray
            des_v - ref_v at the end of the update period [m/s].
        """
        if terms is not None and self.params.optimise_gains:
            self.optimise_gains(state, f_t, f_n, terms)
        mu, mu_m = state.gains
        s = self._s
        vw, pw = state.velocity_window, state.position_window
        vw[:-s] = vw[s:]
        vw[-s:] = 0.0
        pw[:-s] = pw[s:]
        pw[-s:] = 0.0
        vw += self._col * (mu_m * f_t)  # VDA: Y~ = Y + mu_m H_m f_t (module notes)
        pw += self._col * (mu * f_n)  # PDA: Gamma~ = Gamma + mu H f_n (Yang 2024, eq. 11)
        # Global deformation: trapezoid of the velocity deviation over [t_k, t_k + s delta].
        d = self.params.sample_period
        if s == 1:
            state.offset += (0.5 * d) * (vw[0] + vw[1])
        else:
            state.offset += d * (0.5 * (vw[0] + vw[s]) + vw[1:s].sum(axis=0))
        vel = vw[s] + (pw[s + 1] - pw[s - 1]) * self._inv_2d
        if self._decay is not None:
            # not in the paper: the global deformation fades with time constant T_p,
            # offset(t + s delta) = offset e^{-s delta / T_p}; its rate -offset / T_p joins des_v
            state.offset *= self._decay
            vel = vel - state.offset * self._inv_tp
        pos = state.offset + pw[s]
        return pos, vel
