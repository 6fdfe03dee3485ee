"""Interaction and tracking metrics of the three papers, as pure functions.

Signals are numpy arrays sampled uniformly with sample time ``dt`` [s];
the first axis is time. Each docstring states the discretisation.

=========  ===========================================  ==========================
metric     meaning                                      source
=========  ===========================================  ==========================
EPUD       energy per unit distance                     Zhou 2021 eq. 10, Yang 2024 eq. 20
DSJ        dimensionless squared jerk                   Zhou 2021 eq. 8 (amplitude), Yang 2024 eq. 21 (range)
SAT        sum of applied torque                        Yang 2024 eq. 22
CFP        constraint force percentage                  Yang 2024 eq. 23 (J^T F_n, ERRATA)
NRMSD      normalised RMS deviation (tracking)          Zhou 2021 eq. 9
NRMSTE     normalised RMS tracking error                Zhou 2024 (TD-MACCS) eq. 28
RMSTD      RMS of trajectory deviation                  Zhou 2024 eq. 27
AWS        average walking speed                        Zhou 2024 eq. 26
=========  ===========================================  ==========================
"""

from __future__ import annotations

import numpy as np

from cosim.errors import ParameterError

__all__ = [
    "epud",
    "dsj_amplitude",
    "dsj_range",
    "jerk",
    "sat",
    "cfp",
    "nrmsd",
    "nrmste",
    "rmstd",
    "aws",
]


def _arr(name: str, x, min_len: int = 1) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[0] < min_len:
        raise ParameterError(f"metric input {name}: need at least {min_len} samples, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"metric input {name}: contains NaN or Inf")
    return a


def _dt(dt: float) -> float:
    if not (np.isfinite(dt) and dt > 0.0):
        raise ParameterError(f"metric sample time dt = {dt!r} s must be positive")
    return float(dt)


def _trapezoid(y: np.ndarray, dt: float) -> float:
    return float(dt * (y.sum() - 0.5 * (y[0] + y[-1]))) if y.shape[0] > 1 else 0.0


def epud(interaction, deviation) -> float:
    """Energy per unit distance (Zhou 2021 eq. 10; Yang 2024 eq. 20).

    ``EPUD = sum_j |tau(t_j) Delta d(t_j)| / sum_j |Delta d(t_j)|``, with
    ``Delta d`` the deviation of the desired from the reference trajectory
    (not the per-sample increment, ERRATA). Sums over samples; the sample
    time cancels. For vector signals (shape (n, m), e.g. the ankle force and
    deviation of Yang 2024) the product is the dot product and ``|Delta d|``
    the Euclidean norm per sample.

    Parameters
    ----------
    interaction : array_like
        Interaction torque [N.m] or force [N], shape (n,) or (n, m).
    deviation : array_like
        Deviation [rad] or [m], same shape.

    Returns
    -------
    float
        EPUD [N.m] (torque x rad / rad) or [N]; 0 when the deviation is zero.
    """
    f, d = _arr("interaction", interaction), _arr("deviation", deviation)
    if f.shape != d.shape:
        raise ParameterError(f"epud: interaction shape {f.shape} != deviation shape {d.shape}")
    if f.ndim == 1:
        num, den = np.abs(f * d).sum(), np.abs(d).sum()
    else:
        num, den = np.abs(np.sum(f * d, axis=1)).sum(), np.linalg.norm(d, axis=1).sum()
    return float(num / den) if den > 0.0 else 0.0


def jerk(x, dt: float) -> np.ndarray:
    """Third time derivative of a sampled trajectory.

    Discretisation: the central five-point stencil
    ``(x[i+2] - 2 x[i+1] + 2 x[i-1] - x[i-2]) / (2 dt^3)`` inside and the
    one-sided second-order stencils ``(-5, 18, -24, 14, -3) / (2 dt^3)``
    (forward, at the first two samples) and its mirror (backward, at the last
    two). O(dt^2) accurate and exact for polynomials up to degree 4; the
    result has the length of ``x``.

    Parameters
    ----------
    x : array_like
        Trajectory [rad] or [m], shape (n,) or (n, m), n >= 5.
    dt : float
        Sample time [s].

    Returns
    -------
    numpy.ndarray
        Jerk [rad/s3] or [m/s3], same shape as ``x``.
    """
    x, dt = _arr("x", x, 5), _dt(dt)
    c = 1.0 / (2.0 * dt**3)
    j = np.empty_like(x)
    j[2:-2] = (x[4:] - 2.0 * x[3:-1] + 2.0 * x[1:-3] - x[:-4]) * c
    for i in (0, 1):
        j[i] = (-5.0 * x[i] + 18.0 * x[i + 1] - 24.0 * x[i + 2] + 14.0 * x[i + 3] - 3.0 * x[i + 4]) * c
        k = -1 - i
        j[k] = (5.0 * x[k] - 18.0 * x[k - 1] + 24.0 * x[k - 2] - 14.0 * x[k - 3] + 3.0 * x[k - 4]) * c
    return j


def _dsj(x, dt: float, scale: np.ndarray) -> np.ndarray | float:
    x = _arr("x", x, 5)
    duration = (x.shape[0] - 1) * _dt(dt)
    integral = np.asarray(
        [_trapezoid(c, dt) for c in np.atleast_2d((jerk(x, dt) ** 2).T)]
    )  # trapezoid of jerk^2 per column
    with np.errstate(divide="ignore"):
        out = integral * duration**5 / scale**2
    out = np.where(scale > 0.0, out, 0.0)
    return float(out[0]) if x.ndim == 1 else out


def dsj_amplitude(x, dt: float):
    """Dimensionless squared jerk with the amplitude normalisation (Zhou 2021 eq. 8).

    ``DSJ = integral_{t_a}^{t_b} x'''(t)^2 dt (t_b - t_a)^5 / A^2`` with
    ``A = max_t |x(t)|`` the maximum amplitude of the trajectory. Jerk from
    :func:`jerk`; the integral by the trapezoidal rule over all samples;
    ``t_b - t_a = (n - 1) dt``. A minimum-jerk movement from 0 to D gives 720;
    one period of ``A sin`` gives (2 pi)^6 / 2.

    Parameters
    ----------
    x : array_like
        Trajectory [rad] or [m], shape (n,) or (n, m) (one value per column), n >= 5.
    dt : float
        Sample time [s].

    Returns
    -------
    float or numpy.ndarray
        DSJ [1]; 0 for an identically zero trajectory.
    """
    a = _arr("x", x, 5)
    return _dsj(a, dt, np.atleast_1d(np.abs(a).max(axis=0)))


def dsj_range(x, dt: float):
    """Dimensionless squared jerk with the range normalisation (Yang 2024 eq. 21).

    As :func:`dsj_amplitude` but divided by ``(x_max - x_min)^2``. A
    minimum-jerk movement from 0 to D gives 720; one period of ``A sin`` gives
    (2 pi)^6 / 8.

    Parameters
    ----------
    x : array_like
        Trajectory [rad] or [m], shape (n,) or (n, m).
    dt : float
        Sample time [s].

    Returns
    -------
    float or numpy.ndarray
        DSJ [1]; 0 for a constant trajectory.
    """
    a = _arr("x", x, 5)
    return _dsj(a, dt, np.atleast_1d(a.max(axis=0) - a.min(axis=0)))


def sat(torque, dt: float) -> float:
    """Sum of applied torque, ``SAT = integral ||tau_out(t)|| dt`` (Yang 2024 eq. 22).

    Euclidean norm over the joints per sample, trapezoidal rule in time.

    Parameters
    ----------
    torque : array_like
        Output torque [N.m], shape (n,) or (n, joints).
    dt : float
        Sample time [s].

    Returns
    -------
    float
        SAT [N.m.s].
    """
    t = _arr("torque", torque, 1)
    norm = np.abs(t) if t.ndim == 1 else np.linalg.norm(t, axis=1)
    return _trapezoid(norm, _dt(dt))


def cfp(normal_force, jacobian, torque, dt: float) -> float:
    """Constraint force percentage, ``CFP = integral ||J^T F_n|| dt / SAT`` (Yang 2024 eq. 23).

    ``J^T F_n`` replaces the printed ``J^-T F_n`` (dimensionally wrong for a
    joint torque, ERRATA). Trapezoidal rule for both integrals; a ratio in
    [0, ...) (not multiplied by 100).

    Parameters
    ----------
    normal_force : array_like
        Force-field force F_n at the ankle [N], shape (n, 2).
    jacobian : array_like
        Ankle Jacobian [m/rad], shape (n, 2, 2) or (2, 2) (constant).
    torque : array_like
        Output torque tau_out [N.m], shape (n, 2).
    dt : float
        Sample time [s].

    Returns
    -------
    float
        CFP [1]; 0 when SAT is 0.
    """
    f = _arr("normal_force", normal_force, 1)
    j = np.asarray(jacobian, dtype=float)
    if j.ndim == 2:
        j = np.broadcast_to(j, (f.shape[0],) + j.shape)
    if j.shape[0] != f.shape[0]:
        raise ParameterError(f"cfp: jacobian has {j.shape[0]} samples, normal_force {f.shape[0]}")
    constraint = np.einsum("nij,ni->nj", j, f)  # J^T F_n per sample
    total = sat(torque, dt)
    return _trapezoid(np.linalg.norm(constraint, axis=1), _dt(dt)) / total if total > 0.0 else 0.0


def _normalised_rms(desired, tracking) -> float | np.ndarray:
    qd, q = _arr("desired", desired), _arr("tracking", tracking)
    if qd.shape != q.shape:
        raise ParameterError(f"desired shape {qd.shape} != tracking shape {q.shape}")
    rms = np.sqrt(np.mean((qd - q) ** 2, axis=0))
    rng = qd.max(axis=0) - qd.min(axis=0)
    if np.any(rng <= 0.0):
        raise ParameterError("normalised RMS: the desired trajectory has zero range")
    out = rms / rng
    return float(out) if np.ndim(out) == 0 else out


def nrmsd(desired, tracking):
    """Normalised RMS deviation of tracking from desired (Zhou 2021 eq. 9).

    ``NRMSD = sqrt(mean_j e(t_j)^2) / (max q_d - min q_d)``, e = q_d - q,
    mean over samples (per column for 2-D input). A ratio (x100 for %).

    Parameters
    ----------
    desired : array_like
        Desired trajectory q_d [rad] or [m], shape (n,) or (n, m).
    tracking : array_like
        Tracked (measured) trajectory, same shape.

    Returns
    -------
    float or numpy.ndarray
        NRMSD [1].
    """
    return _normalised_rms(desired, tracking)


def nrmste(desired, tracking):
    """Normalised RMS tracking error (Zhou 2024 TD-MACCS eq. 28).

    Same formula as :func:`nrmsd`: ``sqrt(sum_n e_k(n)^2 / M) / (max q_d,k - min q_d,k)``
    per joint k over the M samples.

    Parameters
    ----------
    desired : array_like
        Desired trajectory [rad], shape (M,) or (M, joints).
    tracking : array_like
        Tracked trajectory [rad], same shape.

    Returns
    -------
    float or numpy.ndarray
        NRMSTE [1].
    """
    return _normalised_rms(desired, tracking)


def rmstd(reference, desired):
    """RMS of trajectory deviation (Zhou 2024 TD-MACCS eq. 27).

    ``RMSTD = sqrt(sum_n Delta d_k(n)^2 / M)``, Delta d = q_d - q_r, per joint.

    Parameters
    ----------
    reference : array_like
        Reference trajectory q_r [rad], shape (M,) or (M, joints).
    desired : array_like
        Desired trajectory q_d [rad], same shape.

    Returns
    -------
    float or numpy.ndarray
        RMSTD [rad] (or the unit of the input).
    """
    r, d = _arr("reference", reference), _arr("desired", desired)
    if r.shape != d.shape:
        raise ParameterError(f"rmstd: reference shape {r.shape} != desired shape {d.shape}")
    out = np.sqrt(np.mean((d - r) ** 2, axis=0))
    return float(out) if np.ndim(out) == 0 else out


def aws(distance: float, duration: float) -> float:
    """Average walking speed ``AWS = L_w / T_w`` (Zhou 2024 TD-MACCS eq. 26).

    Parameters
    ----------
    distance : float
        Straight-line distance walked L_w [m], >= 0.
    duration : float
        Time of the trial T_w [s], > 0.

    Returns
    -------
    float
        AWS [m/s].
    """
    if not (np.isfinite(distance) and distance >= 0.0):
        raise ParameterError(f"aws: distance L_w = {distance!r} m must be >= 0")
    if not (np.isfinite(duration) and duration > 0.0):
        raise ParameterError(f"aws: duration T_w = {duration!r} s must be > 0")
    return float(distance) / float(duration)
