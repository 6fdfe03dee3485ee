"""Trajectory deformation algorithm (TDA) with a receding waypoint window.

Zhou et al. 2021 (tda-vs-admittance_zhou2021.txt), eqs 1-6 and appendix
eqs 15-36, plus the original normalisation of Losey and O'Malley 2018.

The algorithm deforms the *deviation* of the desired trajectory from the
reference trajectory (ERRATA, TD-MACCS notes: "Deform the deviation ... and
add it back; that is equivalent"). The state is the deviation over the
prediction window, ``window[j] = q_d(t_k + j delta) - q_d*(t_k + j delta)``,
``j = 0 .. N-1``. One update at ``t_k`` with the interaction torque
``tau(t_k)`` does

1. shift the window by ``shift`` samples and put zeros at its end (the
   reference at ``t_f``, Zhou 2021 eqs 1-2 and 20);
2. add the vector field ``u * delta * H * tau(t_k)`` (Zhou 2021, eq. 3).

For a fixed shape H and ``shift = 1`` this is exactly a causal FIR filter of
past torques, ``deviation(t_{k+1}) = u delta sum_m H[m+1] tau(t_{k-m})``; since
``H`` vanishes on its first and last two samples, the deviation returns
*exactly* to zero ``(N-3) delta`` after the torque stops (within the
prediction time ``p = (N-1) delta``).

Norm of W: the spectral norm (largest singular value, MATLAB's ``norm``),
computed as ``1 / sigma_min(Z_int)**2`` from the singular values of the
interior columns of Z (see :func:`constrained_inverse`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ControllerParameterError

__all__ = [
    "NORMALISATIONS",
    "finite_difference_matrix",
    "constraint_matrix",
    "constrained_inverse",
    "waypoint_count",
    "tda_shape",
    "TDAParameters",
    "TDAState",
    "TrajectoryDeformation",
]

NORMALISATIONS = ("zhou2021", "losey2018")

#: Number of equality constraints on the deformation (two at each end).
N_CONSTRAINTS = 4


def finite_difference_matrix(n_waypoints: int) -> np.ndarray:
    """Third-order finite differencing matrix Z (Zhou 2021, appendix eq. 26).

    Parameters
    ----------
    n_waypoints : int
        Number of waypoints N [1].

    Returns
    -------
    numpy.ndarray
        Z of shape (N+3, N): column j holds ``[1, -3, 3, -1]`` in rows j..j+3.
    """
    n = int(n_waypoints)
    z = np.zeros((n + 3, n))
    for j in range(n):
        z[j : j + 4, j] = (1.0, -3.0, 3.0, -1.0)
    return z


def constraint_matrix(n_waypoints: int) -> np.ndarray:
    """Constraint matrix C (Zhou 2021, eq. 28): the first two and last two waypoints.

    Parameters
    ----------
    n_waypoints : int
        Number of waypoints N [1].

    Returns
    -------
    numpy.ndarray
        C of shape (4, N).
    """
    n = int(n_waypoints)
    c = np.zeros((N_CONSTRAINTS, n))
    c[0, 0] = c[1, 1] = c[2, n - 2] = c[3, n - 1] = 1.0
    return c


def _check_waypoints(n_waypoints: int) -> int:
    n = int(n_waypoints)
    if n != n_waypoints or n < N_CONSTRAINTS + 1:
        raise ControllerParameterError(
            f"number of waypoints N = {n_waypoints}: the 4 endpoint constraints need N >= 5"
        )
    return n


def constrained_inverse(n_waypoints: int) -> tuple[np.ndarray, float]:
    """W of Zhou 2021 eq. 33, computed stably, and its spectral norm.

    Eq. 33, ``W = (I - R^-1 C^T (C R^-1 C^T)^-1 C) R^-1`` with ``R = Z^T Z``,
    is the inverse of the interior block of R (waypoints 2 .. N-3) padded with
    zeros at the two constrained waypoints at each end (ERRATA). Evaluated
    literally it squares a condition number of order N^6; here the interior
    block's inverse comes from the SVD of the interior columns of Z,
    ``Z_int = U S V^T``, ``R_int^-1 = V S^-2 V^T``, whose accuracy depends on
    cond(Z_int) ~ N^3 only.

    Parameters
    ----------
    n_waypoints : int
        Number of waypoints N [1], at least 5.

    Returns
    -------
    W : numpy.ndarray
        Shape (N, N), symmetric positive semi-definite.
    norm : float
        Spectral norm ``||W||_2 = 1 / sigma_min(Z_int)^2`` [1].
    """
    n = _check_waypoints(n_waypoints)
    z_int = finite_difference_matrix(n)[:, 2 : n - 2]
    _, s, vt = np.linalg.svd(z_int, full_matrices=False)
    w = np.zeros((n, n))
    w[2 : n - 2, 2 : n - 2] = (vt.T / s**2) @ vt
    return w, float(1.0 / s[-1] ** 2)


def waypoint_count(prediction_time: float, sample_period: float) -> int:
    """N = p / delta + 1 (Zhou 2021, eq. 6), requiring a whole number of samples.

    Parameters
    ----------
    prediction_time : float
        Prediction time p [s].
    sample_period : float
        Window sample period delta [s].

    Returns
    -------
    int
        Number of waypoints N [1].
    """
    if not (sample_period > 0.0 and math.isfinite(sample_period)):
        raise ControllerParameterError(f"sample period delta = {sample_period!r} s must be positive")
    if not (prediction_time > 0.0 and math.isfinite(prediction_time)):
        raise ControllerParameterError(f"prediction time p = {prediction_time!r} s must be positive")
    ratio = prediction_time / sample_period
    k = round(ratio)
    if abs(ratio - k) > 1e-9 * max(1.0, ratio):
        raise ControllerParameterError(
            f"prediction time p = {prediction_time!r} s is not a whole number of samples of "
            f"delta = {sample_period!r} s (p/delta = {ratio:.6g})"
        )
    return _check_waypoints(k + 1)


def tda_shape(
    n_waypoints: int,
    sample_period: float,
    normalisation: str = "zhou2021",
    prediction_vector: np.ndarray | None = None,
) -> np.ndarray:
    """The motor primitive H of the TDA.

    * ``"zhou2021"``: ``H = W beta / ((p + delta) ||W||)`` (Zhou 2021, eq. 3 / 36),
      unit [1/s]; the peak deformation levels off (then falls) as p grows.
    * ``"losey2018"``: ``H = sqrt(N) W beta / ||W beta||`` (Losey and O'Malley
      2018, as quoted in ERRATA), dimensionless; the peak deformation grows
      with p.

    Parameters
    ----------
    n_waypoints : int
        Number of waypoints N [1].
    sample_period : float
        Window sample period delta [s].
    normalisation : str
        ``"zhou2021"`` or ``"losey2018"``.
    prediction_vector : numpy.ndarray, optional
        beta [1], shape (N,); ones by default (Zhou 2021, eq. 12).

    Returns
    -------
    numpy.ndarray
        H, shape (N,), zero at the first two and last two waypoints.
    """
    n = _check_waypoints(n_waypoints)
    if normalisation not in NORMALISATIONS:
        raise ControllerParameterError(
            f"normalisation = {normalisation!r}: known normalisations are {', '.join(NORMALISATIONS)}"
        )
    beta = np.ones(n) if prediction_vector is None else np.asarray(prediction_vector, dtype=float)
    if beta.shape != (n,):
        raise ControllerParameterError(
            f"prediction vector beta has shape {beta.shape}, expected ({n},) for N = {n}"
        )
    w, w_norm = constrained_inverse(n)
    wb = w @ beta
    if normalisation == "zhou2021":
        p = (n - 1) * sample_period
        return wb / ((p + sample_period) * w_norm)  # Zhou 2021, eq. 3
    nrm = float(np.linalg.norm(wb))
    if nrm == 0.0:
        raise ControllerParameterError("prediction vector beta gives W beta = 0 (no deformation shape)")
    return math.sqrt(n) * wb / nrm  # Losey & O'Malley 2018 normalisation (ERRATA)


def _as_gain_vector(name: str, value) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise ControllerParameterError(f"{name} = {value!r}: expected a scalar or a 1-D sequence")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ControllerParameterError(f"{name} = {value!r}: every entry must be finite and >= 0")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class TDAParameters:
    """Frozen parameters of :class:`TrajectoryDeformation`.

    Parameters
    ----------
    prediction_time : float
        Prediction time p [s]; a whole number of window samples.
    sample_period : float
        Window sample period delta [s].
    deformation_factor : sequence of float
        Deformation factor u per channel (joint or task axis), >= 0.
        Unit [rad/(N.m)] (joint) or [m/N] (task) for ``zhou2021``;
        [rad/(N.m.s)] or [m/(N.s)] for ``losey2018`` (its H is dimensionless).
    normalisation : str
        ``"zhou2021"`` (default) or ``"losey2018"``.
    shift : int
        Window samples per update [1]: the update period is ``shift * delta``.
        1 reproduces eqs 1-2 exactly.
    prediction_vector : tuple of float or None
        beta [1] of length N; ``None`` means ones.
    """

    prediction_time: float = 1.0
    sample_period: float = 0.0125
    deformation_factor: tuple[float, ...] = (0.0125, 0.0125)
    normalisation: str = "zhou2021"
    shift: int = 1
    prediction_vector: tuple[float, ...] | None = None
    n_waypoints: int = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "deformation_factor", _as_gain_vector("deformation_factor", self.deformation_factor))
        if self.normalisation not in NORMALISATIONS:
            raise ControllerParameterError(
                f"normalisation = {self.normalisation!r}: known normalisations are {', '.join(NORMALISATIONS)}"
            )
        n = waypoint_count(self.prediction_time, self.sample_period)
        object.__setattr__(self, "n_waypoints", n)
        if int(self.shift) != self.shift or not 1 <= self.shift <= n - 2:
            raise ControllerParameterError(f"shift = {self.shift!r}: must be an integer in 1 .. N-2 = {n - 2}")
        if self.prediction_vector is not None:
            object.__setattr__(self, "prediction_vector", tuple(float(x) for x in self.prediction_vector))
            if len(self.prediction_vector) != n:
                raise ControllerParameterError(
                    f"prediction vector has {len(self.prediction_vector)} entries, expected N = {n}"
                )

    @property
    def n_channels(self) -> int:
        """Number of deformed channels (joints or task axes) [1]."""
        return len(self.deformation_factor)

    @property
    def update_period(self) -> float:
        """Time between updates, ``shift * delta`` [s]."""
        return self.shift * self.sample_period


@dataclass
class TDAState:
    """Mutable state: the deviation over the prediction window.

    Attributes
    ----------
    window : numpy.ndarray
        Shape (N, channels): deviation of the desired from the reference
        trajectory at ``t_k + j delta`` [rad] or [m].
    """

    window: np.ndarray

    def copy(self) -> "TDAState":
        """An independent copy."""
        return TDAState(self.window.copy())


class TrajectoryDeformation:
    """Receding-window TDA on a vector of channels (joints or task axes).

    Parameters
    ----------
    params : TDAParameters
        Frozen parameters.

    Notes
    -----
    :meth:`update` mutates the state in place (no allocation in the hot path);
    copy it with :meth:`TDAState.copy` to keep an old one.
    """

    def __init__(self, params: TDAParameters):
        self.params = params
        n = params.n_waypoints
        beta = None if params.prediction_vector is None else np.asarray(params.prediction_vector)
        #: Motor primitive H, shape (N,) (Zhou 2021, eq. 3).
        self.shape = tda_shape(n, params.sample_period, params.normalisation, beta)
        # V = delta H tau (eq. 3) times the deformation factor u (eq. 15), per channel.
        self._gain = params.sample_period * np.asarray(params.deformation_factor)
        self._col = self.shape[:, None]
        self._s = params.shift
        self._inv_2delta = 0.5 / params.sample_period

    def initial_state(self) -> TDAState:
        """Zero deviation over the window (Zhou 2021, eq. 22)."""
        return TDAState(np.zeros((self.params.n_waypoints, self.params.n_channels)))

    def fir_taps(self) -> np.ndarray:
        """Taps of the equivalent FIR filter for ``shift = 1``.

        ``deviation(t_{k+1}) = sum_m taps[m] * tau(t_{k-m})``, shape (N-1, channels).
        """
        return self.shape[1:, None] * self._gain[None, :]

    def update(self, state: TDAState, interaction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One receding-window update at ``t_k``.

        Parameters
        ----------
        state : TDAState
            Updated in place.
        interaction : numpy.ndarray
            Interaction torque [N.m] (joint) or force [N] (task) at ``t_k``,
            shape (channels,).

        Returns
        -------
        deviation : numpy.ndarray
            Deviation at the end of the update period, ``t_k + shift delta``
            [rad] or [m] (a view into the state).
        deviation_rate : numpy.ndarray
            Its time derivative by a central difference over the window
            [rad/s] or [m/s].
        """
        w = state.window
        s = self._s
        w[:-s] = w[s:]  # Zhou 2021, eq. 2: the window recedes by one update
        w[-s:] = 0.0  # ... and ends on the reference, q_d*(t_f)
        w += self._col * (self._gain * interaction)  # Zhou 2021, eq. 3: + u delta H tau
        rate = (w[s + 1] - w[s - 1]) * self._inv_2delta
        return w[s], rate
