"""Analytic planar 2-link (hip/knee) model of the leg robot, and the two-link kinematics every module uses.

A dependency-free stand-in for the Pinocchio model of the robot plant and,
later, a cross-check for it. Its module functions (:func:`ankle_point`,
:func:`ankle_jacobian`, :func:`ankle_point_jacobian`, :func:`ankle_from_trig`,
:func:`ankle_jacobian_from_trig`,
:func:`ankle_jacobian_dot`, :func:`ankle_motion`, :func:`knee_cosine`,
:func:`inverse_kinematics`, :func:`joint_motion`) are the scalar fast path:
plain floats for the 800 Hz callers (controllers, the human leg, the
component shells), with the link lengths as arguments so that the robot's
links and the person's segments share them. Frames and signs follow ``docs/conventions.md``:
hip frame H with x forward and y up; ``q_hip`` is the thigh angle from the
downward vertical, flexion positive about +z; ``q_knee`` is the shank angle
relative to the thigh, flexion positive about -z, so the shank's absolute
angle is ``theta2 = q_hip - q_knee``.

Equations of motion ``M(q) qdd + C(q, qd) qd + G(q) = tau``, derived from the
Lagrangian (kinetic energy of the two links plus gravity potential, y up).
With ``a = m1 lc1^2 + I1 + m2 L1^2``, ``d = m2 lc2^2 + I2`` (link inertias
about their centres of mass) and ``beta = m2 L1 lc2``::

    M = [[a + d + 2 beta cos q2, -(d + beta cos q2)],
         [-(d + beta cos q2),      d               ]]
    C = beta sin q2 [[-qd2, -(qd1 - qd2)],
                     [ qd1,  0          ]]          (Christoffel symbols)
    G = g [(m1 lc1 + m2 L1) sin q1 + m2 lc2 sin(q1 - q2),
           -m2 lc2 sin(q1 - q2)]

so that ``dM/dt - 2 C`` is skew-symmetric.

Default link data: Zhou 2021, Table I (thigh 2.582 kg, 0.390 m, COM 0.328 m,
I 0.307 kg m^2; calf 3.192 kg, 0.464 m, COM 0.355 m, I 0.446 kg m^2). The
paper does not say about which point I is taken. Read about the COM it would
need radii of gyration (0.345 m, 0.374 m) nearly as long as the links; read
about the proximal joint it gives COM inertias I - m lc^2 = 0.0292 and
0.0437 kg m^2, close to a uniform rod's m L^2 / 12 (0.0327, 0.0573). The
default is therefore the joint reading (``inertia_about="joint"``), the same
as the llrr2 URDF of the plant; ``inertia_about="com"`` selects the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .errors import ControllerParameterError

__all__ = [
    "GRAVITY",
    "RobotModel",
    "TwoLinkParameters",
    "TwoLinkModel",
    "ankle_point",
    "ankle_jacobian",
    "ankle_from_trig",
    "ankle_jacobian_from_trig",
    "ankle_point_jacobian",
    "ankle_jacobian_dot",
    "ankle_motion",
    "knee_cosine",
    "inverse_kinematics",
    "joint_motion",
]

GRAVITY = 9.81  # [m/s2]


# ------------------------------------------------- scalar fast path (floats)
# The kinematics of the two-link leg, written once. Plain Python floats in,
# tuples of floats out, no arrays: these run on the 800 Hz paths (the hybrid
# controller, the cuff-force mapping, the human leg's intention). Every other
# module calls these instead of writing the formulas out, and the methods of
# TwoLinkModel and controllers.htda.PlanarLegModel are built on them, so the
# operation order below is the one all results depend on (the golden tests pin
# it): change it and the numbers change.
def ankle_point(l1: float, l2: float, q_hip: float, q_knee: float) -> tuple[float, float]:
    """Ankle position in the hip frame H [m] (docs/conventions.md).

    ``x = L1 sin q_hip + L2 sin(q_hip - q_knee)``,
    ``y = -L1 cos q_hip - L2 cos(q_hip - q_knee)``.

    Parameters
    ----------
    l1, l2 : float
        Thigh (hip-knee) and shank (knee-ankle) lengths [m]. With ``l2`` the
        distance of another point on the shank axis from the knee (a cuff),
        the result is that point.
    q_hip, q_knee : float
        Joint angles [rad] (knee flexion positive).

    Returns
    -------
    tuple of float
        ``(x, y)`` [m].
    """
    t2 = q_hip - q_knee
    return l1 * math.sin(q_hip) + l2 * math.sin(t2), -l1 * math.cos(q_hip) - l2 * math.cos(t2)


def ankle_jacobian(l1: float, l2: float, q_hip: float, q_knee: float) -> tuple[float, float, float, float]:
    """Ankle Jacobian d(x, y)/d(q_hip, q_knee) [m/rad], row by row.

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    q_hip, q_knee : float
        Joint angles [rad].

    Returns
    -------
    tuple of float
        ``(j11, j12, j21, j22)`` = ``(L1 c1 + L2 c12, -L2 c12, L1 s1 + L2 s12, -L2 s12)``
        with ``c1 = cos q_hip``, ``c12 = cos(q_hip - q_knee)`` (s likewise).
    """
    t2 = q_hip - q_knee
    c2, s2 = math.cos(t2), math.sin(t2)
    return l1 * math.cos(q_hip) + l2 * c2, -l2 * c2, l1 * math.sin(q_hip) + l2 * s2, -l2 * s2


def ankle_from_trig(
    l1: float, l2: float, c1: float, s1: float, c12: float, s12: float
) -> tuple[float, float, float, float, float, float]:
    """Ankle point [m] and Jacobian [m/rad] from the link angles' cosines and sines.

    For callers that need ``cos``/``sin`` of ``q_hip`` and ``q_hip - q_knee``
    for other terms too (gravity, cuff torques) and form them once.

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    c1, s1 : float
        ``cos q_hip``, ``sin q_hip`` [1].
    c12, s12 : float
        ``cos(q_hip - q_knee)``, ``sin(q_hip - q_knee)`` [1].

    Returns
    -------
    tuple of float
        ``(x, y, j11, j12, j21, j22)``, the same numbers as :func:`ankle_point`
        and :func:`ankle_jacobian` (``x`` is ``j21``; ``-(L1 c1)`` is
        ``(-L1) c1`` exactly).
    """
    l1c1, l2c2, l2s2 = l1 * c1, l2 * c12, l2 * s12
    j21 = l1 * s1 + l2s2
    return j21, -l1c1 - l2c2, l1c1 + l2c2, -l2c2, j21, -l2s2


def ankle_jacobian_from_trig(
    l1: float, l2: float, c1: float, s1: float, c12: float, s12: float
) -> tuple[float, float, float, float]:
    """:func:`ankle_jacobian` [m/rad] from the link angles' cosines and sines (see :func:`ankle_from_trig`).

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    c1, s1 : float
        ``cos q_hip``, ``sin q_hip`` [1].
    c12, s12 : float
        ``cos(q_hip - q_knee)``, ``sin(q_hip - q_knee)`` [1].

    Returns
    -------
    tuple of float
        ``(j11, j12, j21, j22)``.
    """
    l2c2, l2s2 = l2 * c12, l2 * s12
    return l1 * c1 + l2c2, -l2c2, l1 * s1 + l2s2, -l2s2


def ankle_point_jacobian(
    l1: float, l2: float, q_hip: float, q_knee: float
) -> tuple[float, float, float, float, float, float]:
    """:func:`ankle_point` and :func:`ankle_jacobian` in one pass (one sine and cosine each).

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    q_hip, q_knee : float
        Joint angles [rad].

    Returns
    -------
    tuple of float
        ``(x, y, j11, j12, j21, j22)`` [m], [m/rad].
    """
    t2 = q_hip - q_knee
    l1c1, l2c2 = l1 * math.cos(q_hip), l2 * math.cos(t2)
    l2s2 = l2 * math.sin(t2)
    j21 = l1 * math.sin(q_hip) + l2s2
    return j21, -l1c1 - l2c2, l1c1 + l2c2, -l2c2, j21, -l2s2


def ankle_jacobian_dot(
    l1: float, l2: float, q_hip: float, q_knee: float, qd_hip: float, qd_knee: float
) -> tuple[float, float, float, float]:
    """Time derivative of the ankle Jacobian [m/(rad.s)], row by row.

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    q_hip, q_knee : float
        Joint angles [rad].
    qd_hip, qd_knee : float
        Joint velocities [rad/s].

    Returns
    -------
    tuple of float
        ``(dj11, dj12, dj21, dj22)``.
    """
    t2 = q_hip - q_knee
    w2 = qd_hip - qd_knee
    c1, s1, c2, s2 = math.cos(q_hip), math.sin(q_hip), math.cos(t2), math.sin(t2)
    return (
        -l1 * s1 * qd_hip - l2 * s2 * w2,
        l2 * s2 * w2,
        l1 * c1 * qd_hip + l2 * c2 * w2,
        -l2 * c2 * w2,
    )


def ankle_motion(
    l1: float, l2: float, q_hip: float, q_knee: float, qd_hip: float, qd_knee: float, qdd_hip: float,
    qdd_knee: float,
) -> tuple[float, float, float, float, float, float]:
    """Ankle position [m], velocity [m/s] and acceleration [m/s2] in H from the joint motion.

    :func:`ankle_point` differentiated twice; the products shared between
    lines are formed once (``(-L1) c1 = -(L1 c1)`` exactly).

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    q_hip, q_knee : float
        Joint angles [rad].
    qd_hip, qd_knee : float
        Joint velocities [rad/s].
    qdd_hip, qdd_knee : float
        Joint accelerations [rad/s2].

    Returns
    -------
    tuple of float
        ``(x, y, vx, vy, ax, ay)``.
    """
    dh, ddh = qd_hip, qdd_hip
    a = q_hip - q_knee
    sh, ch, sa, ca = math.sin(q_hip), math.cos(q_hip), math.sin(a), math.cos(a)
    l1sh, l1ch, l2sa, l2ca = l1 * sh, l1 * ch, l2 * sa, l2 * ca
    da, dda = dh - qd_knee, ddh - qdd_knee
    return (
        l1sh + l2sa,
        -l1ch - l2ca,
        l1ch * dh + l2ca * da,
        l1sh * dh + l2sa * da,
        l1 * (ch * ddh - sh * dh * dh) + l2 * (ca * dda - sa * da * da),
        l1 * (sh * ddh + ch * dh * dh) + l2 * (sa * dda + ca * da * da),
    )


def knee_cosine(l1: float, l2: float, x: float, y: float) -> float:
    """``cos q_knee`` of the leg whose ankle is at (x, y) in H, by the law of cosines [1].

    Not clamped: above 1 the point is beyond the leg's reach ``L1 + L2``,
    below -1 nearer to the hip than ``|L1 - L2|``.

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    x, y : float
        Ankle position in H [m].
    """
    return (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)


def inverse_kinematics(
    l1: float, l2: float, x: float, y: float, knee_flexed: bool = True, cos_knee: float | None = None
) -> tuple[float, float]:
    """Joint angles [rad] that put the ankle at (x, y) in H [m].

    The knee cosine is clamped to [-1, 1]: a point out of reach gives the
    straight (or folded) leg pointing at it. Callers for which that is an
    error test :func:`knee_cosine` first and pass its value as ``cos_knee``.

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    x, y : float
        Ankle position in H [m].
    knee_flexed : bool
        The solution with ``q_knee >= 0`` (default) or its mirror.
    cos_knee : float or None
        :func:`knee_cosine` of these arguments when the caller has it [1].

    Returns
    -------
    tuple of float
        ``(q_hip, q_knee)`` [rad].
    """
    c = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2) if cos_knee is None else cos_knee
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    q_knee = math.acos(c)
    if not knee_flexed:
        q_knee = -q_knee
    # direction of the hip-ankle line from -y towards +x, plus the angle by which the thigh leads it
    return math.atan2(x, -y) + math.atan2(l2 * math.sin(q_knee), l1 + l2 * math.cos(q_knee)), q_knee


def joint_motion(
    l1: float, l2: float, x: float, y: float, vx: float, vy: float, ax: float, ay: float,
    cos_knee: float | None = None,
) -> tuple[float, float, float, float, float, float]:
    """Joint angles [rad], velocities [rad/s] and accelerations [rad/s2] from the ankle's motion in H.

    :func:`inverse_kinematics` (knee flexed) differentiated twice:
    ``J qd = v`` and ``J qdd = a - Jd qd`` with J the ankle Jacobian at the
    solution, ``det J = L1 L2 sin q_knee`` (singular with the knee straight).

    Parameters
    ----------
    l1, l2 : float
        Thigh and shank lengths [m].
    x, y : float
        Ankle position [m].
    vx, vy : float
        Ankle velocity [m/s].
    ax, ay : float
        Ankle acceleration [m/s2].
    cos_knee : float or None
        :func:`knee_cosine` of (x, y) when the caller has it [1].

    Returns
    -------
    tuple of float
        ``(q_hip, q_knee, qd_hip, qd_knee, qdd_hip, qdd_knee)``.
    """
    # inverse_kinematics(l1, l2, x, y, True, cos_knee) written out: one call less on the 800 Hz path
    # (the test pins the two to the same numbers)
    c = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2) if cos_knee is None else cos_knee
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    qk = math.acos(c)
    qh = math.atan2(x, -y) + math.atan2(l2 * math.sin(qk), l1 + l2 * math.cos(qk))
    a = qh - qk
    sh, ch, sa, ca = math.sin(qh), math.cos(qh), math.sin(a), math.cos(a)
    l1sh, l1ch, l2sa, l2ca = l1 * sh, l1 * ch, l2 * sa, l2 * ca
    j11, j12 = l1ch + l2ca, -l2ca
    j21, j22 = l1sh + l2sa, -l2sa
    inv_det = 1.0 / (j11 * j22 - j12 * j21)
    dh = (j22 * vx - j12 * vy) * inv_det
    dk = (j11 * vy - j21 * vx) * inv_det
    da = dh - dk
    bx = ax + l1sh * dh * dh + l2sa * da * da
    by = ay - l1ch * dh * dh - l2ca * da * da
    return qh, qk, dh, dk, (j22 * bx - j12 * by) * inv_det, (j11 * by - j21 * bx) * inv_det


@runtime_checkable
class RobotModel(Protocol):
    """What the model-based controllers need from a robot model.

    Any implementation (this analytic model, a Pinocchio model) provides
    these methods over numpy arrays of length n (joint space) and 2 (task
    space, the ankle in the hip frame H).
    """

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) [kg.m2], shape (n, n)."""

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal matrix C(q, qd) [kg.m2/s] with C @ qd the Coriolis torque."""

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q) [N.m], shape (n,)."""

    def ankle_position(self, q: np.ndarray) -> np.ndarray:
        """Ankle position in H [m], shape (2,)."""

    def ankle_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Ankle Jacobian d(ankle)/dq [m/rad], shape (2, n)."""

    def ankle_jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Time derivative of the ankle Jacobian [m/(rad.s)], shape (2, n)."""


@dataclass(frozen=True)
class TwoLinkParameters:
    """Link data of the planar 2-link leg robot.

    Parameters
    ----------
    m1, m2 : float
        Thigh and shank masses [kg].
    L1, L2 : float
        Thigh and shank lengths (joint to joint, knee to ankle) [m].
    lc1, lc2 : float
        Distance of each link's centre of mass from its proximal joint [m].
    I1, I2 : float
        Link moments of inertia about the z axis [kg.m2], about the point
        chosen by ``inertia_about``.
    inertia_about : str
        ``"joint"`` (default): I1, I2 are about the proximal joints;
        ``"com"``: about the centres of mass.
    g : float
        Gravitational acceleration [m/s2] (acting along -y of H).
    """

    m1: float = 2.582
    m2: float = 3.192
    L1: float = 0.390
    L2: float = 0.464
    lc1: float = 0.328
    lc2: float = 0.355
    I1: float = 0.307
    I2: float = 0.446
    inertia_about: str = "joint"
    g: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "L1", "L2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ControllerParameterError(f"TwoLinkParameters: {name} = {v!r} must be positive")
        for name in ("lc1", "lc2", "I1", "I2", "g"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ControllerParameterError(f"TwoLinkParameters: {name} = {v!r} must be >= 0")
        if self.inertia_about not in ("com", "joint"):
            raise ControllerParameterError(
                f"TwoLinkParameters: inertia_about = {self.inertia_about!r} must be 'com' or 'joint'"
            )
        if self.inertia_about == "joint":
            for i, (m, lc, inertia) in enumerate(((self.m1, self.lc1, self.I1), (self.m2, self.lc2, self.I2)), 1):
                if inertia < m * lc * lc:
                    raise ControllerParameterError(
                        f"TwoLinkParameters: I{i} = {inertia!r} kg.m2 about the joint is below m{i} lc{i}^2 = "
                        f"{m * lc * lc:.6g} (negative inertia about the COM)"
                    )

    @property
    def inertia_com(self) -> tuple[float, float]:
        """Link inertias about the centres of mass [kg.m2]."""
        if self.inertia_about == "com":
            return self.I1, self.I2
        return self.I1 - self.m1 * self.lc1**2, self.I2 - self.m2 * self.lc2**2


class TwoLinkModel:
    """Analytic dynamics and ankle kinematics of the 2-link leg (a :class:`RobotModel`).

    Parameters
    ----------
    params : TwoLinkParameters
        Link data (SI units).
    """

    n_joints = 2

    def __init__(self, params: TwoLinkParameters | None = None):
        self.params = params if params is not None else TwoLinkParameters()
        p = self.params
        i1, i2 = p.inertia_com
        self._a = p.m1 * p.lc1**2 + i1 + p.m2 * p.L1**2
        self._d = p.m2 * p.lc2**2 + i2
        self._beta = p.m2 * p.L1 * p.lc2
        self._g1 = p.g * (p.m1 * p.lc1 + p.m2 * p.L1)
        self._g2 = p.g * p.m2 * p.lc2

    # ------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix M(q) [kg.m2] (2x2, symmetric positive definite)."""
        b = self._beta * math.cos(q[1])
        m12 = -(self._d + b)
        return np.array([[self._a + self._d + 2.0 * b, m12], [m12, self._d]])

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, qd) [kg.m2/s] from the Christoffel symbols."""
        s = self._beta * math.sin(q[1])
        return np.array([[-s * qd[1], -s * (qd[0] - qd[1])], [s * qd[0], 0.0]])

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q) [N.m]."""
        s12 = math.sin(q[0] - q[1])
        return np.array([self._g1 * math.sin(q[0]) + self._g2 * s12, -self._g2 * s12])

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint acceleration [rad/s2] for torque ``tau`` [N.m]."""
        rhs = np.asarray(tau, dtype=float) - self.coriolis(q, qd) @ qd - self.gravity(q)
        return np.linalg.solve(self.mass_matrix(q), rhs)

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Total mechanical energy [J] (kinetic plus gravity potential, zero at the hip height)."""
        p = self.params
        kinetic = 0.5 * float(qd @ self.mass_matrix(q) @ qd)
        y1 = -p.lc1 * math.cos(q[0])
        y2 = -p.L1 * math.cos(q[0]) - p.lc2 * math.cos(q[0] - q[1])
        return kinetic + p.g * (p.m1 * y1 + p.m2 * y2)

    # ----------------------------------------------------------- kinematics
    def ankle_position(self, q: np.ndarray) -> np.ndarray:
        """Ankle position in H [m] (docs/conventions.md; :func:`ankle_point`)."""
        p = self.params
        return np.array(ankle_point(p.L1, p.L2, q[0], q[1]))

    def ankle_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Ankle Jacobian [m/rad], d(ankle_x, ankle_y)/d(q_hip, q_knee) (:func:`ankle_jacobian`)."""
        p = self.params
        j11, j12, j21, j22 = ankle_jacobian(p.L1, p.L2, q[0], q[1])
        return np.array([[j11, j12], [j21, j22]])

    def ankle_jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Time derivative of the ankle Jacobian [m/(rad.s)] (:func:`ankle_jacobian_dot`)."""
        p = self.params
        d11, d12, d21, d22 = ankle_jacobian_dot(p.L1, p.L2, q[0], q[1], qd[0], qd[1])
        return np.array([[d11, d12], [d21, d22]])

    def inverse_kinematics(self, ankle: np.ndarray, knee_flexed: bool = True) -> np.ndarray:
        """Joint angles [rad] that put the ankle at ``ankle`` [m] in H (:func:`inverse_kinematics`).

        Raises
        ------
        ValueError
            If the point is out of reach.
        """
        p = self.params
        x, y = float(ankle[0]), float(ankle[1])
        c = knee_cosine(p.L1, p.L2, x, y)
        if c > 1.0 + 1e-12 or c < -1.0 - 1e-12:
            raise ValueError(f"inverse_kinematics: ankle ({x:.4g}, {y:.4g}) m is out of reach")
        return np.array(inverse_kinematics(p.L1, p.L2, x, y, knee_flexed, c))
