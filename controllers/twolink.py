"""Analytic planar 2-link (hip/knee) model of the leg robot.

A dependency-free stand-in for the Pinocchio model of the robot plant and,
later, a cross-check for it. Frames and signs follow ``docs/conventions.md``:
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

__all__ = ["RobotModel", "TwoLinkParameters", "TwoLinkModel", "GRAVITY"]

GRAVITY = 9.81  # [m/s2]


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
        """Ankle position in H [m] (docs/conventions.md)."""
        p = self.params
        t2 = q[0] - q[1]
        return np.array(
            [p.L1 * math.sin(q[0]) + p.L2 * math.sin(t2), -p.L1 * math.cos(q[0]) - p.L2 * math.cos(t2)]
        )

    def ankle_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Ankle Jacobian [m/rad], d(ankle_x, ankle_y)/d(q_hip, q_knee)."""
        p = self.params
        t2 = q[0] - q[1]
        c1, s1, c2, s2 = math.cos(q[0]), math.sin(q[0]), math.cos(t2), math.sin(t2)
        return np.array([[p.L1 * c1 + p.L2 * c2, -p.L2 * c2], [p.L1 * s1 + p.L2 * s2, -p.L2 * s2]])

    def ankle_jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Time derivative of the ankle Jacobian [m/(rad.s)]."""
        p = self.params
        t2 = q[0] - q[1]
        w2 = qd[0] - qd[1]
        c1, s1, c2, s2 = math.cos(q[0]), math.sin(q[0]), math.cos(t2), math.sin(t2)
        return np.array(
            [
                [-p.L1 * s1 * qd[0] - p.L2 * s2 * w2, p.L2 * s2 * w2],
                [p.L1 * c1 * qd[0] + p.L2 * c2 * w2, -p.L2 * c2 * w2],
            ]
        )

    def inverse_kinematics(self, ankle: np.ndarray, knee_flexed: bool = True) -> np.ndarray:
        """Joint angles [rad] that put the ankle at ``ankle`` [m] in H.

        Raises
        ------
        ValueError
            If the point is out of reach.
        """
        p = self.params
        x, y = float(ankle[0]), float(ankle[1])
        r2 = x * x + y * y
        c = (r2 - p.L1**2 - p.L2**2) / (2.0 * p.L1 * p.L2)
        if c > 1.0 + 1e-12 or c < -1.0 - 1e-12:
            raise ValueError(f"inverse_kinematics: ankle ({x:.4g}, {y:.4g}) m is out of reach")
        q_knee = math.acos(max(-1.0, min(1.0, c)))
        if not knee_flexed:
            q_knee = -q_knee
        # direction of the ankle from the hip, measured from -y towards +x
        phi = math.atan2(x, -y)
        # thigh leads the hip-ankle line by the angle opposite the shank
        psi = math.atan2(p.L2 * math.sin(q_knee), p.L1 + p.L2 * math.cos(q_knee))
        return np.array([phi + psi, q_knee])
