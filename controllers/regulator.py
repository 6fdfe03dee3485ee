"""Multi-modal adaptive regulator (Zhou 2024, TD-MACCS paper, eqs 15-18).

Per joint k, from the estimated interaction torque ``tau_I`` [N.m]:

* deformation factor ``u_k`` (eqs 15-16): ``u_u`` in the human-dominant
  region ``|tau_I| <= k_tau tau_n``, ``u_d`` in the robot-dominant region
  ``|tau_I| > tau_n``, and in between the polynomial blend of eq. 16, which is
  continuous, flat at both edges and monotone (ERRATA: correct as printed);
* soft stop (eq. 17): while ``|tau_I| > tau_s`` the amplitude factor ``r_k``
  is 0; every such sample re-arms the protection timer, and ``r_k`` returns to
  ``r0*`` only once ``L_s`` has passed since the last exceedance;
* eq. 18: the desired amplitude factor is the minimum over the joints.

Time is passed in by the caller as seconds; the timer comparisons use a
tolerance of 1 ns so that a protection time that is a whole number of samples
ends exactly on a sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ControllerParameterError

__all__ = [
    "RegulatorParameters",
    "RegulatorState",
    "RegulatorOutput",
    "MultiModalRegulator",
    "deformation_factor",
    "HUMAN_DOMINANT",
    "TRANSITION",
    "ROBOT_DOMINANT",
    "SOFT_STOP",
]

HUMAN_DOMINANT = 0
TRANSITION = 1
ROBOT_DOMINANT = 2
SOFT_STOP = 3

_TIME_TOLERANCE = 1e-9  # [s]


def _vec(name: str, value, n: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.repeat(arr, n)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ControllerParameterError(f"RegulatorParameters.{name} = {value!r} must be a finite scalar or {n}-vector")
    return arr


@dataclass(frozen=True)
class RegulatorParameters:
    """Parameters of the multi-modal regulator.

    Parameters
    ----------
    tau_n : tuple of float
        Nominal interaction torque per joint [N.m] (> 0).
    k_tau : tuple of float
        Start of the transition as a fraction of tau_n [1], in (0, 1).
    u_upper : tuple of float
        Deformation factor u_u in the human-dominant mode [rad/(N.m)] (>= u_lower); the
        unit of the joint-space TDA's factor (controllers.tda, zhou2021 normalisation).
    u_lower : tuple of float
        Deformation factor u_d in the robot-dominant mode [rad/(N.m)] (>= 0).
    tau_safe : tuple of float
        Safe interaction torque tau_s per joint [N.m] (> 0).
    protection_time : float
        L_s [s] (>= 0).
    r0_star : float
        Amplitude factor r0* outside the soft stop [1] (> 0).
    n_joints : int
        Number of joints (2 for one leg, 4 for the bilateral robot).
    """

    tau_n: tuple = (10.0, 8.0)
    k_tau: tuple = (0.5, 0.5)
    u_upper: tuple = (0.0125, 0.0125)
    u_lower: tuple = (0.0, 0.0)
    tau_safe: tuple = (30.0, 25.0)
    protection_time: float = 2.0
    r0_star: float = 1.0
    n_joints: int = 2

    def __post_init__(self) -> None:
        if int(self.n_joints) != self.n_joints or self.n_joints < 1:
            raise ControllerParameterError(
                f"RegulatorParameters.n_joints = {self.n_joints!r} must be a positive integer"
            )
        n = int(self.n_joints)
        tau_n = _vec("tau_n", self.tau_n, n)
        k_tau = _vec("k_tau", self.k_tau, n)
        u_u = _vec("u_upper", self.u_upper, n)
        u_d = _vec("u_lower", self.u_lower, n)
        tau_s = _vec("tau_safe", self.tau_safe, n)
        if np.any(tau_n <= 0):
            raise ControllerParameterError(f"RegulatorParameters.tau_n = {self.tau_n!r} must be positive")
        if np.any((k_tau <= 0) | (k_tau >= 1)):
            raise ControllerParameterError(f"RegulatorParameters.k_tau = {self.k_tau!r} must lie in (0, 1)")
        if np.any(u_d < 0):
            raise ControllerParameterError(f"RegulatorParameters.u_lower = {self.u_lower!r} must be >= 0")
        if np.any(u_d > u_u):
            raise ControllerParameterError(
                f"RegulatorParameters: u_lower = {self.u_lower!r} > u_upper = {self.u_upper!r} (lb > ub)"
            )
        if np.any(tau_s <= 0):
            raise ControllerParameterError(f"RegulatorParameters.tau_safe = {self.tau_safe!r} must be positive")
        if not (math.isfinite(self.protection_time) and self.protection_time >= 0):
            raise ControllerParameterError(
                f"RegulatorParameters.protection_time = {self.protection_time!r} s must be >= 0"
            )
        if not (math.isfinite(self.r0_star) and self.r0_star > 0):
            raise ControllerParameterError(f"RegulatorParameters.r0_star = {self.r0_star!r} must be positive")
        for name, arr in (("tau_n", tau_n), ("k_tau", k_tau), ("u_upper", u_u), ("u_lower", u_d), ("tau_safe", tau_s)):
            object.__setattr__(self, name, tuple(float(x) for x in arr))


def deformation_factor(torque, tau_n, k_tau, u_upper, u_lower):
    """Deformation factor u (Zhou 2024, eqs 15-16), element-wise.

    Parameters
    ----------
    torque : float or ndarray
        Interaction torque tau_I [N.m].
    tau_n : float or ndarray
        Nominal interaction torque [N.m].
    k_tau : float or ndarray
        Transition start as a fraction of tau_n [1].
    u_upper, u_lower : float or ndarray
        u_u and u_d [rad/(N.m)].
    """
    tau = np.abs(np.asarray(torque, dtype=float))
    tau_n = np.asarray(tau_n, dtype=float)
    k_tau = np.asarray(k_tau, dtype=float)
    h = tau**2 / tau_n**2 - 1.0  # Zhou 2024, eq. 15
    c = k_tau**2 - 1.0
    blend = (h**4 - c**4) ** 4 / c**16  # Zhou 2024, eq. 16
    u = np.where(
        tau <= k_tau * tau_n, u_upper, np.where(tau > tau_n, u_lower, u_upper + (u_lower - u_upper) * blend)
    )
    return float(u) if u.ndim == 0 else u


@dataclass
class RegulatorState:
    """Mutable state: time of the last exceedance of tau_s per joint (-inf: never) [s]."""

    last_exceedance: np.ndarray

    def copy(self) -> "RegulatorState":
        return RegulatorState(self.last_exceedance.copy())


@dataclass
class RegulatorOutput:
    """Result of one regulator update.

    Attributes
    ----------
    u : ndarray
        Deformation factor per joint [rad/(N.m)].
    r_hat : ndarray
        Amplitude factor per joint [1] (eq. 17).
    r0 : float
        Desired amplitude factor [1] (eq. 18).
    mode : ndarray of int
        Per joint: 0 human-dominant, 1 transition, 2 robot-dominant, 3 soft stop.
    soft_stop : bool
        Whether r0 is 0.
    """

    u: np.ndarray
    r_hat: np.ndarray
    r0: float
    mode: np.ndarray
    soft_stop: bool


class MultiModalRegulator:
    """The regulator of Zhou 2024, eqs 15-18.

    Parameters
    ----------
    params : RegulatorParameters
    """

    def __init__(self, params: RegulatorParameters):
        self.params = params
        self._tau_n = np.array(params.tau_n)
        self._k_tau = np.array(params.k_tau)
        self._u_u = np.array(params.u_upper)
        self._u_d = np.array(params.u_lower)
        self._tau_s = np.array(params.tau_safe)

    def initial_state(self) -> RegulatorState:
        return RegulatorState(np.full(self.params.n_joints, -np.inf))

    def update(self, state: RegulatorState, t: float, torque: np.ndarray) -> RegulatorOutput:
        """Regulate at time ``t`` [s] from the interaction torque per joint [N.m]; advances ``state``.

        Scalar per joint (the 800 Hz path); the same formulas as :func:`deformation_factor`.
        """
        p = self.params
        n = p.n_joints
        u = np.empty(n)
        r_hat = np.empty(n)
        mode = np.empty(n, dtype=int)
        last = state.last_exceedance
        horizon = p.protection_time + _TIME_TOLERANCE
        for k in range(n):
            tau = abs(float(torque[k]))
            tau_n, k_tau = p.tau_n[k], p.k_tau[k]
            if tau <= k_tau * tau_n:
                u[k] = p.u_upper[k]
                mode[k] = HUMAN_DOMINANT
            elif tau > tau_n:
                u[k] = p.u_lower[k]
                mode[k] = ROBOT_DOMINANT
            else:
                h = tau * tau / (tau_n * tau_n) - 1.0  # Zhou 2024, eq. 15
                c = k_tau * k_tau - 1.0
                c4 = c * c * c * c
                blend = (h * h * h * h - c4) ** 4 / (c4 * c4 * c4 * c4)  # Zhou 2024, eq. 16
                u[k] = p.u_upper[k] + (p.u_lower[k] - p.u_upper[k]) * blend
                mode[k] = TRANSITION
            if tau > p.tau_safe[k]:
                last[k] = t  # Zhou 2024, eq. 17: re-armed on every exceedance
            r_hat[k] = 0.0 if t - last[k] <= horizon else p.r0_star  # Zhou 2024, eq. 17
        r0 = float(r_hat.min())  # Zhou 2024, eq. 18
        soft = r0 == 0.0
        if soft:
            mode[:] = SOFT_STOP
        return RegulatorOutput(u, r_hat, r0, mode, soft)
