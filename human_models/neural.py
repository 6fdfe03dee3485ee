"""Neural control of the leg: delay lines, the voluntary-torque allocation, reflexes.

* :class:`DelayLine`: a ring buffer of samples; reading ``lag`` samples back
  models a conduction delay of ``lag * dt``.
* :func:`allocate_activations`: the activations that produce the voluntary
  joint torques at least effort,

      minimise   sum_i a_i^2 + w ||A a - b||^2
      subject to lo_i <= a_i <= hi_i,

  with A (2 x n) the joint torque per unit activation [N.m] and b (2) the
  torques [N.m]. With a large weight w this is the equality-constrained
  problem ``A a = b`` whenever it is feasible, and the least-squares best
  effort when the muscles cannot produce b (weakness, low drive ceiling).
  Solved in the dual: a = clip(A^T lambda, lo, hi) with lambda in R^2 the root
  of A clip(A^T lambda) + lambda / w = b, by a semismooth Newton method with
  backtracking on the (convex, piecewise quadratic) dual function. Finite
  and fast: a 2 x 2 solve per iteration, warm-started from the last step.
"""

from __future__ import annotations

import math
from typing import Sequence

__all__ = ["DelayLine", "allocate_activations", "ALLOCATION_WEIGHT"]

ALLOCATION_WEIGHT = 1.0e4  # w [1/(N.m)^2]: torque residual ~ lambda / w when feasible


class DelayLine:
    """Ring buffer of the last ``capacity`` samples (any Python objects).

    Parameters
    ----------
    capacity : int
        Number of samples kept [1] (>= 1); the longest readable lag is ``capacity - 1``.
    initial : object
        Value that fills the buffer (the signal before time 0).
    """

    __slots__ = ("buffer", "index", "capacity")

    def __init__(self, capacity: int, initial) -> None:
        if capacity < 1:
            raise ValueError(f"delay line capacity = {capacity!r} must be >= 1")
        self.capacity = int(capacity)
        self.buffer = [initial] * self.capacity
        self.index = 0

    def push(self, value) -> None:
        """Store the newest sample."""
        self.index = (self.index + 1) % self.capacity
        self.buffer[self.index] = value

    def read(self, lag: int):
        """The sample pushed ``lag`` pushes ago (0 = newest)."""
        return self.buffer[(self.index - lag) % self.capacity]

    def copy_state(self) -> tuple[list, int]:
        """A copy of the buffer contents and index."""
        return list(self.buffer), self.index

    def set_state(self, state: tuple[list, int]) -> None:
        """Restore :meth:`copy_state`."""
        buf, idx = state
        self.buffer[:] = buf
        self.index = idx


def _exact_line_search(z, g, lower, upper, dd, df) -> float:
    """Minimiser t > 0 of the dual along a direction (exact: its derivative is piecewise linear).

    ``z`` are the current A^T lambda, ``g`` = A^T d, ``dd`` = |d|^2 / w and
    ``df`` the directional derivative at t = 0 (< 0).
    """
    events = []
    slope = dd
    for i in range(len(z)):
        gi = g[i]
        if gi == 0.0:
            continue
        zi = z[i]
        if lower[i] < zi < upper[i]:
            slope += gi * gi
        t_a = (lower[i] - zi) / gi
        t_b = (upper[i] - zi) / gi
        if t_a > 0.0:
            events.append((t_a, i))
        if t_b > 0.0:
            events.append((t_b, i))
    events.sort()
    t = 0.0
    value = df  # phi'(t), nondecreasing in t
    for t_e, i in events:
        if value + slope * (t_e - t) >= 0.0:
            return t - value / slope
        value += slope * (t_e - t)
        t = t_e
        # just past the breakpoint: is muscle i inside its bounds?
        zn = z[i] + t * g[i] + (1e-9 * (upper[i] - lower[i]) + 1e-300) * (1.0 if g[i] > 0.0 else -1.0)
        if lower[i] < zn < upper[i]:
            slope += g[i] * g[i]
        else:
            slope -= g[i] * g[i]
            if slope < dd:
                slope = dd
    return t - value / slope


def allocate_activations(
    a_hip: Sequence[float],
    a_knee: Sequence[float],
    tau_hip: float,
    tau_knee: float,
    lower: Sequence[float],
    upper: Sequence[float],
    out: list[float],
    warm: list[float] | None = None,
    weight: float = ALLOCATION_WEIGHT,
    max_iterations: int = 30,
) -> int:
    """Least-effort activations for two joint torques, with bounds.

    Parameters
    ----------
    a_hip, a_knee : sequence of float
        Torque at hip / knee per unit activation of each muscle [N.m].
    tau_hip, tau_knee : float
        Torques to produce [N.m].
    lower, upper : sequence of float
        Activation bounds [1] (lower <= upper).
    out : list of float
        Receives the activations [1] (length n).
    warm : list of two floats, optional
        Dual variables [1/(N.m)] from the previous call; updated in place.
    weight : float
        Weight w of the torque residual [1/(N.m)^2].
    max_iterations : int
        Newton iteration cap.

    Returns
    -------
    int
        Newton iterations used.
    """
    n = len(a_hip)
    inv_w = 1.0 / weight
    lam0, lam1 = (warm[0], warm[1]) if warm is not None else (0.0, 0.0)
    it = 0
    tol = 1e-9 * (1.0 + abs(tau_hip) + abs(tau_knee))
    zs = [0.0] * n
    gs = [0.0] * n
    while True:
        j00 = j11 = inv_w
        j01 = 0.0
        f0 = lam0 * inv_w - tau_hip
        f1 = lam1 * inv_w - tau_knee
        for i in range(n):
            ah, ak = a_hip[i], a_knee[i]
            z = ah * lam0 + ak * lam1
            zs[i] = z
            if z <= lower[i]:
                z = lower[i]
            elif z >= upper[i]:
                z = upper[i]
            else:
                j00 += ah * ah
                j01 += ah * ak
                j11 += ak * ak
            out[i] = z
            f0 += ah * z
            f1 += ak * z
        if abs(f0) + abs(f1) <= tol or it >= max_iterations:
            break
        det = j00 * j11 - j01 * j01
        d0 = -(j11 * f0 - j01 * f1) / det
        d1 = -(-j01 * f0 + j00 * f1) / det
        for i in range(n):
            gs[i] = a_hip[i] * d0 + a_knee[i] * d1
        # exact line search on the convex dual: monotone progress, finite in practice
        step = _exact_line_search(zs, gs, lower, upper, (d0 * d0 + d1 * d1) * inv_w, f0 * d0 + f1 * d1)
        lam0 += step * d0
        lam1 += step * d1
        it += 1
    if warm is not None:
        warm[0], warm[1] = lam0, lam1
    return it


def smoothstep(x: float) -> float:
    """C2 ramp 0 -> 1 on [0, 1] (6x^5 - 15x^4 + 10x^3), clamped outside."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def is_finite(*values: float) -> bool:
    """True when every value is a finite float."""
    return all(math.isfinite(v) for v in values)
