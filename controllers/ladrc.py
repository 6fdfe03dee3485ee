"""Linear active disturbance rejection control per joint (Zhou 2024, TD-MACCS paper, eqs 19-25).

The joint error ``e = q - q_d`` obeys ``e'' = f + b tau_A`` (eq. 20), where the
total disturbance ``f`` (eq. 21) lumps the unknown dynamics, the human torque
and ``-q_d''``. A linear extended state observer (eq. 23) estimates
``z = [e, e', f]`` with gains ``L = [3 w, 3 w^2, w^3]`` that put all three
observer poles at ``-w`` (eq. 24); the control law is
``tau_A = (-k_p z1 - k_d z2 - z3) / b`` (eq. 25).

Discretisation (the observer runs at the controller's sample period T): the
"current" discrete observer of Miklosovic, Radke and Herbst (2006),
``z- = Ad z + Bd tau_prev``, ``z = z- + Lc (e - z1-)``, with ``Ad = exp(A T)``
and ``Lc = [1 - beta^3, 3 (1 - beta)^2 (1 + beta) / (2 T), (1 - beta)^3 / T^2]``
where ``beta = exp(-w T)``: the discrete observer poles are all at
``exp(-w T)``, the exact image of the continuous poles at ``-w``, and the
control uses the estimate corrected with the current measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ControllerParameterError

__all__ = ["LADRCParameters", "LADRCState", "LADRCController", "continuous_observer_matrix"]


def _vec(name, value, n=None):
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ControllerParameterError(f"LADRCParameters.{name} = {value!r} must be finite")
    return arr


@dataclass(frozen=True)
class LADRCParameters:
    """Parameters of the per-joint LADRC.

    Parameters
    ----------
    b : tuple of float
        Compensation factor b_k per joint [rad/(N.m.s2)] (> 0). On a coupled
        leg the joint's input gain is the diagonal of M(q)^-1, not 1 / M_kk;
        keep b_k between half and all of that gain over the working range
        (the ESO loop needs 0.5 < b_true / b_k < 2 with margin). Defaults for
        the llrr2 leg alone: diag(M^-1) is 1.5-2.8 (hip) and 5.8-13.5 (knee)
        rad/(N.m.s2) for knee angles 57-0 deg.
    observer_bandwidth : tuple of float
        omega_k [rad/s] (> 0).
    kp : tuple of float
        Proportional gain of the error feedback [1/s2] (>= 0).
    kd : tuple of float
        Derivative gain of the error feedback [1/s] (>= 0).
    sample_period : float
        Controller period T [s] (> 0).
    tau_max : float
        Symmetric clamp of the output [N.m] (> 0; inf for none); the
        observer is fed the clamped torque.
    """

    b: tuple = (1.5, 6.0)
    observer_bandwidth: tuple = (150.0, 150.0)
    kp: tuple = (900.0, 900.0)
    kd: tuple = (60.0, 60.0)
    sample_period: float = 1.25e-3
    tau_max: float = math.inf

    def __post_init__(self) -> None:
        arrays = {n: _vec(n, getattr(self, n)) for n in ("b", "observer_bandwidth", "kp", "kd")}
        sizes = {n: a.size for n, a in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise ControllerParameterError(f"LADRCParameters: per-joint sizes differ: {sizes}")
        if np.any(arrays["b"] <= 0):
            raise ControllerParameterError(f"LADRCParameters.b = {self.b!r} must be positive")
        if np.any(arrays["observer_bandwidth"] <= 0):
            raise ControllerParameterError(
                f"LADRCParameters.observer_bandwidth = {self.observer_bandwidth!r} rad/s must be positive"
            )
        for n in ("kp", "kd"):
            if np.any(arrays[n] < 0):
                raise ControllerParameterError(f"LADRCParameters.{n} = {getattr(self, n)!r} must be >= 0")
        if not (math.isfinite(self.sample_period) and self.sample_period > 0):
            raise ControllerParameterError(f"LADRCParameters.sample_period = {self.sample_period!r} s must be positive")
        if not (self.tau_max > 0):
            raise ControllerParameterError(f"LADRCParameters.tau_max = {self.tau_max!r} N.m must be positive")
        for n, a in arrays.items():
            object.__setattr__(self, n, tuple(float(x) for x in a))

    @property
    def n_joints(self) -> int:
        return len(self.b)


def continuous_observer_matrix(w: float) -> tuple[np.ndarray, np.ndarray]:
    """(A - L C, L) of the continuous extended state observer (Zhou 2024, eqs 22-24)."""
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    gain = np.array([3.0 * w, 3.0 * w * w, w**3])  # Zhou 2024, eq. 24 and ERRATA
    c = np.array([[1.0, 0.0, 0.0]])
    return a - np.outer(gain, c), gain


@dataclass
class LADRCState:
    """Observer state z = [e, e', f] per joint (shape (n, 3)) and the last applied torque [N.m]."""

    z: np.ndarray
    tau_prev: np.ndarray

    def copy(self) -> "LADRCState":
        return LADRCState(self.z.copy(), self.tau_prev.copy())


class LADRCController:
    """LADRC joint controller (Zhou 2024, eqs 20-25), all joints at once.

    Parameters
    ----------
    params : LADRCParameters
    """

    def __init__(self, params: LADRCParameters | None = None):
        self.params = p = params if params is not None else LADRCParameters()
        T = p.sample_period
        self._b = np.array(p.b)
        self._kp = np.array(p.kp)
        self._kd = np.array(p.kd)
        beta = np.exp(-np.array(p.observer_bandwidth) * T)
        # current-observer gains with all discrete poles at exp(-w T) (Miklosovic et al. 2006)
        self.observer_gain = np.column_stack(
            [1.0 - beta**3, 1.5 * (1.0 - beta) ** 2 * (1.0 + beta) / T, (1.0 - beta) ** 3 / T**2]
        )  # (n, 3)
        self._T = T
        self._tau_max = p.tau_max

    def discrete_observer_matrix(self, joint: int) -> np.ndarray:
        """Error dynamics matrix (I - Lc C) Ad of the discrete observer of ``joint``."""
        T = self._T
        ad = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
        c = np.array([[1.0, 0.0, 0.0]])
        return (np.eye(3) - np.outer(self.observer_gain[joint], c)) @ ad

    def initial_state(self, error0=None) -> LADRCState:
        """Observer started at the error ``error0`` [rad] (default 0), at rest, no disturbance."""
        n = self.params.n_joints
        z = np.zeros((n, 3))
        if error0 is not None:
            z[:, 0] = error0
        return LADRCState(z, np.zeros(n))

    def update(self, state: LADRCState, q_d, q) -> np.ndarray:
        """Control torque [N.m] from desired and measured angles [rad]; advances ``state``.

        Parameters
        ----------
        state : LADRCState
        q_d : ndarray
            Desired joint angles [rad].
        q : ndarray
            Measured joint angles [rad].
        """
        T = self._T
        z = state.z
        e = np.asarray(q, dtype=float) - q_d  # Zhou 2024, eq. 20: e = q - q_d
        # prediction with the torque held over the last period (Ad, Bd of eq. 22)
        z1 = z[:, 0] + T * z[:, 1] + 0.5 * T * T * (z[:, 2] + self._b * state.tau_prev)
        z2 = z[:, 1] + T * (z[:, 2] + self._b * state.tau_prev)
        z3 = z[:, 2]
        innovation = e - z1
        lc = self.observer_gain
        z[:, 0] = z1 + lc[:, 0] * innovation  # Zhou 2024, eq. 23 (current discrete form)
        z[:, 1] = z2 + lc[:, 1] * innovation
        z[:, 2] = z3 + lc[:, 2] * innovation
        tau = (-self._kp * z[:, 0] - self._kd * z[:, 1] - z[:, 2]) / self._b  # Zhou 2024, eq. 25
        if self._tau_max != math.inf:
            tau = np.clip(tau, -self._tau_max, self._tau_max)
        state.tau_prev = tau
        return tau
