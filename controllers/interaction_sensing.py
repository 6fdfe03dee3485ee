"""Interaction torque and ankle-equivalent force from the cuff (brace) force sensors.

The robot measures the force the person exerts on each cuff, F_thigh and
F_calf, expressed in the hip frame H (docs/conventions.md). The joint
interaction torque is the virtual work of both (Zhou 2021, Sec. II: the
interaction torque tau_h that drives the deformation):

    tau_int = J_thigh(q)^T F_thigh + J_calf(q)^T F_calf

with J_c the Jacobian of the cuff point (distance d_thigh from the hip
along the thigh, d_calf from the knee along the shank)::

    J_thigh = [[d_t cos q1, 0], [d_t sin q1, 0]]
    J_calf  = [[L1 cos q1 + d_c cos(q1 - q2), -d_c cos(q1 - q2)],
               [L1 sin q1 + d_c sin(q1 - q2), -d_c sin(q1 - q2)]]

The ankle-equivalent force (the force at the ankle that produces the same
joint torques, the input of the task-space interaction layer of the HTDA
paper) solves J_ankle^T F = tau_int. J_ankle is singular at a straight knee
(det = L1 L2 sin q2), so the solve is damped least squares:
F = J (J^T J + lambda^2 I)^-1 tau_int, which equals the exact solution when
lambda = 0 and stays bounded near the singularity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ControllerParameterError
from .twolink import TwoLinkParameters, ankle_jacobian_from_trig

__all__ = ["CuffGeometry", "interaction_from_cuffs", "interaction_from_cuff_forces"]


@dataclass(frozen=True)
class CuffGeometry:
    """Link lengths and cuff positions of the 2-link leg robot.

    Parameters
    ----------
    thigh_length, shank_length : float
        L1, L2 [m].
    cuff_thigh : float
        Distance of the thigh cuff from the hip along the thigh [m].
    cuff_calf : float
        Distance of the calf cuff from the knee along the shank [m].
    damping : float
        Damped-least-squares lambda [m] for the ankle-force solve.
    """

    thigh_length: float = TwoLinkParameters.L1  # Zhou 2021, Table I
    shank_length: float = TwoLinkParameters.L2
    cuff_thigh: float = 0.2
    cuff_calf: float = 0.2
    damping: float = 0.02

    def __post_init__(self) -> None:
        for name in ("thigh_length", "shank_length"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ControllerParameterError(f"CuffGeometry: {name} = {v!r} m must be positive")
        if not 0 <= self.cuff_thigh <= self.thigh_length:
            raise ControllerParameterError(f"CuffGeometry: cuff_thigh = {self.cuff_thigh!r} m is outside the thigh (0..{self.thigh_length})")
        if not 0 <= self.cuff_calf <= self.shank_length:
            raise ControllerParameterError(f"CuffGeometry: cuff_calf = {self.cuff_calf!r} m is outside the shank (0..{self.shank_length})")
        if not (math.isfinite(self.damping) and self.damping >= 0):
            raise ControllerParameterError(f"CuffGeometry: damping = {self.damping!r} m must be non-negative")


def interaction_from_cuffs(geo: CuffGeometry, q_hip: float, q_knee: float, f_thigh: np.ndarray, f_calf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint interaction torque [N.m] and ankle-equivalent force [N] in H.

    Parameters
    ----------
    geo : CuffGeometry
    q_hip, q_knee : float
        Joint angles [rad].
    f_thigh, f_calf : array_like, shape (2,)
        Cuff forces in H [N].

    Returns
    -------
    tau : ndarray, shape (2,)
        Hip and knee interaction torque [N.m].
    force : ndarray, shape (2,)
        Ankle-equivalent force in H [N].
    """
    tau_hip, tau_knee, fx, fy = interaction_from_cuff_forces(
        geo, q_hip, q_knee, f_thigh[0], f_thigh[1], f_calf[0], f_calf[1]
    )
    return np.array([tau_hip, tau_knee]), np.array([fx, fy])


def interaction_from_cuff_forces(
    geo: CuffGeometry, q_hip: float, q_knee: float, f_thigh_x: float, f_thigh_y: float, f_calf_x: float,
    f_calf_y: float,
) -> tuple[float, float, float, float]:
    """:func:`interaction_from_cuffs` on scalars, for the 800 Hz path (no arrays built).

    Parameters
    ----------
    geo : CuffGeometry
    q_hip, q_knee : float
        Joint angles [rad].
    f_thigh_x, f_thigh_y, f_calf_x, f_calf_y : float
        Cuff forces in H [N].

    Returns
    -------
    tuple of float
        ``(tau_hip, tau_knee, F_x, F_y)``: interaction torques [N.m] and
        the ankle-equivalent force in H [N].
    """
    c1, s1 = math.cos(q_hip), math.sin(q_hip)
    c12, s12 = math.cos(q_hip - q_knee), math.sin(q_hip - q_knee)
    L1, L2, dt, dc = geo.thigh_length, geo.shank_length, geo.cuff_thigh, geo.cuff_calf
    tau_hip = dt * (c1 * f_thigh_x + s1 * f_thigh_y) + (L1 * c1 + dc * c12) * f_calf_x + (L1 * s1 + dc * s12) * f_calf_y
    tau_knee = -dc * (c12 * f_calf_x + s12 * f_calf_y)
    # F = J (J^T J + lambda^2 I)^-1 tau, the 2x2 solve written out (this runs at 800 Hz)
    j00, j01, j10, j11 = ankle_jacobian_from_trig(L1, L2, c1, s1, c12, s12)
    lam2 = geo.damping * geo.damping
    a00 = j00 * j00 + j10 * j10 + lam2
    a01 = j00 * j01 + j10 * j11
    a11 = j01 * j01 + j11 * j11 + lam2
    det = max(a00 * a11 - a01 * a01, 1e-18)  # lambda = 0 at the straight knee: keep it finite
    z0 = (a11 * tau_hip - a01 * tau_knee) / det
    z1 = (a00 * tau_knee - a01 * tau_hip) / det
    return tau_hip, tau_knee, j00 * z0 + j01 * z1, j10 * z0 + j11 * z1
