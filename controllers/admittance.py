"""Admittance model (AM) on the deviation from the reference trajectory.

Zhou 2021, eq. 7 (second order, per channel)::

    M (q_d'' - q*'') + B (q_d' - q*') + K (q_d - q*) = tau

and Yang 2024 (HTDA paper), eq. 24 (first order: damping and stiffness on the
trajectory deviation, the same equation with M = 0)::

    C_d e' + C_s e = f_v

with ``e = q_d - q*`` the deviation of the desired from the reference
trajectory. In eq. 24 the paper's ``s`` (the measured deviation) is taken as
the reference, so that AM, TDA and HTDA share one interface; the deviation
``e`` is the state.

Discretisations (selectable, input held over the sample period ``T``):

* ``"zoh"`` (default): exact zero-order hold, ``x+ = Ad x + Bd tau`` with
  ``[Ad Bd; 0 1] = expm([A B; 0 0] T)``; exact at any period.
* ``"euler"``: explicit (forward) Euler, ``x+ = x + T (A x + B tau)``.
* ``"semi_implicit"``: semi-implicit (symplectic) Euler for the second-order
  model (velocity first, then position with the new velocity); backward Euler
  for the first-order model.

The discretisation changes the jerk of the desired trajectory by orders of
magnitude at a 0.01 s sample (ERRATA); a scenario names the one it uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .errors import ControllerParameterError

__all__ = ["DISCRETISATIONS", "AdmittanceParameters", "AdmittanceState", "AdmittanceModel"]

DISCRETISATIONS = ("zoh", "euler", "semi_implicit")


def _vec(name: str, value, n: int | None = None) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or (n is not None and arr.size != n):
        raise ControllerParameterError(f"{name} = {value!r}: expected {n} entries")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ControllerParameterError(f"{name} = {value!r}: every entry must be finite and >= 0")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class AdmittanceParameters:
    """Frozen parameters of :class:`AdmittanceModel`.

    Parameters
    ----------
    inertia : sequence of float
        M per channel [N.m.s2/rad] (joint) or [kg] (task), >= 0; 0 gives the
        first-order model of Yang 2024 eq. 24.
    damping : sequence of float
        B (or C_d) per channel [N.m.s/rad] or [N.s/m], >= 0; > 0 where M = 0.
    stiffness : sequence of float
        K (or C_s) per channel [N.m/rad] or [N/m], >= 0.
    sample_period : float
        T [s], > 0.
    discretisation : str
        ``"zoh"`` (default), ``"euler"`` or ``"semi_implicit"``.
    """

    inertia: tuple[float, ...] = (0.2, 0.2)
    damping: tuple[float, ...] = (30.0, 30.0)
    stiffness: tuple[float, ...] = (100.0, 100.0)
    sample_period: float = 0.0125
    discretisation: str = "zoh"

    def __post_init__(self) -> None:
        m = _vec("inertia", self.inertia)
        object.__setattr__(self, "inertia", m)
        object.__setattr__(self, "damping", _vec("damping", self.damping, len(m)))
        object.__setattr__(self, "stiffness", _vec("stiffness", self.stiffness, len(m)))
        if not (self.sample_period > 0.0 and np.isfinite(self.sample_period)):
            raise ControllerParameterError(f"sample_period = {self.sample_period!r} s must be positive")
        if self.discretisation not in DISCRETISATIONS:
            raise ControllerParameterError(
                f"discretisation = {self.discretisation!r}: known are {', '.join(DISCRETISATIONS)}"
            )
        for i, (mi, bi) in enumerate(zip(self.inertia, self.damping)):
            if mi == 0.0 and bi == 0.0:
                raise ControllerParameterError(
                    f"channel {i}: inertia and damping both 0 leave no dynamics (damping must be > 0 when inertia is 0)"
                )

    @property
    def n_channels(self) -> int:
        """Number of channels [1]."""
        return len(self.inertia)


@dataclass
class AdmittanceState:
    """Mutable state.

    Attributes
    ----------
    deviation : numpy.ndarray
        e = q_d - q* per channel [rad] or [m].
    rate : numpy.ndarray
        e' per channel [rad/s] or [m/s].
    """

    deviation: np.ndarray
    rate: np.ndarray

    def copy(self) -> "AdmittanceState":
        """An independent copy."""
        return AdmittanceState(self.deviation.copy(), self.rate.copy())


class AdmittanceModel:
    """Discrete admittance filter, one independent channel per joint or axis.

    Parameters
    ----------
    params : AdmittanceParameters
        Frozen parameters.
    """

    def __init__(self, params: AdmittanceParameters):
        self.params = params
        n, T = params.n_channels, params.sample_period
        # Per channel: [e+, e'+] = ad @ [e, e'] + bd * tau.
        self._ad = np.zeros((n, 2, 2))
        self._bd = np.zeros((n, 2))
        for i, (m, b, k) in enumerate(zip(params.inertia, params.damping, params.stiffness)):
            self._ad[i], self._bd[i] = self._discretise(m, b, k, T, params.discretisation)
        self._a00, self._a01 = self._ad[:, 0, 0].copy(), self._ad[:, 0, 1].copy()
        self._a10, self._a11 = self._ad[:, 1, 0].copy(), self._ad[:, 1, 1].copy()
        self._b0, self._b1 = self._bd[:, 0].copy(), self._bd[:, 1].copy()
        self._first_order = np.array([m == 0.0 for m in params.inertia])
        self._damping = np.asarray(params.damping)
        self._stiffness = np.asarray(params.stiffness)

    @staticmethod
    def _discretise(m: float, b: float, k: float, T: float, method: str) -> tuple[np.ndarray, np.ndarray]:
        if m > 0.0:
            a = np.array([[0.0, 1.0], [-k / m, -b / m]])  # Zhou 2021, eq. 7
            bb = np.array([0.0, 1.0 / m])
            if method == "zoh":
                aug = np.zeros((3, 3))
                aug[:2, :2], aug[:2, 2] = a, bb
                e = expm(aug * T)
                return e[:2, :2], e[:2, 2]
            if method == "euler":
                return np.eye(2) + T * a, T * bb
            # semi-implicit Euler: v+ = v + T a(e, v, tau); e+ = e + T v+
            av = np.array([-k / m * T, 1.0 - b / m * T])
            ad = np.array([[1.0 + T * av[0], T * av[1]], av])
            bd = np.array([T * T / m, T / m])
            return ad, bd
        # First order, Yang 2024 eq. 24: b e' + k e = tau; the rate is an output, not a state.
        lam = k / b
        if method == "zoh":
            phi = np.exp(-lam * T)
            gain = (1.0 - phi) / k if k > 0.0 else T / b
        elif method == "euler":
            phi, gain = 1.0 - lam * T, T / b
        else:
            phi, gain = 1.0 / (1.0 + lam * T), T / b / (1.0 + lam * T)
        return np.array([[phi, 0.0], [0.0, 0.0]]), np.array([gain, 0.0])

    def initial_state(self) -> AdmittanceState:
        """Zero deviation and rate."""
        n = self.params.n_channels
        return AdmittanceState(np.zeros(n), np.zeros(n))

    def update(self, state: AdmittanceState, interaction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance one sample period with the interaction held.

        Parameters
        ----------
        state : AdmittanceState
            Updated in place.
        interaction : numpy.ndarray
            Interaction torque [N.m] or force [N] per channel, held over the period.

        Returns
        -------
        deviation, rate : numpy.ndarray
            e and e' at the end of the period [rad, rad/s] or [m, m/s].
        """
        e, v = state.deviation, state.rate
        e_new = self._a00 * e + self._a01 * v + self._b0 * interaction
        v_new = self._a10 * e + self._a11 * v + self._b1 * interaction
        if self._first_order.any():
            # e' from the model itself at the end of the period (eq. 24 solved for e').
            fo = self._first_order
            v_new[fo] = (interaction[fo] - self._stiffness[fo] * e_new[fo]) / self._damping[fo]
        e[:] = e_new
        v[:] = v_new
        return e, v
