"""What the person intends: the reference gait, its modifications, and when it runs.

An :class:`Intention` maps time t [s] to intended hip and knee angles, their
velocities and accelerations, and the ankle position in the hip frame H
(docs/conventions.md). It is built from :class:`IntentionParameters`:

* **Timing.** Walking starts at ``walk_start`` and stops at ``walk_stop``;
  before, after and in between the person stands at (``stand_hip``,
  ``stand_knee``). Start and stop blend gait and standing with a C2
  smoothstep over ``transition_time``. The gait phase is
  s = (t - walk_start)/stride_period + phase_offset (mod 1); cadence is set by
  the stride period.
* **kind = 0 (normal)**: the reference gait (:mod:`human_models.gait`,
  Schwartz et al. 2008).
* **kind = 1 (obstacle)**: a higher step, as in the HTDA paper's Exp. 1
  (Yang et al. 2024, Fig. 7a: cuboid obstacles 15 cm high): during the swing
  phase of every stride whose toe-off falls in [modification_start,
  modification_stop), the ankle path is raised by
  dy = (obstacle_height + clearance) * B(s), with B a C2 polynomial bump
  (1 - u^2)^3 that is 0 at toe-off and at heel strike and 1 at the phase at
  which the reference ankle passes ``obstacle_x`` (moving forward); the
  raised path goes through the two-link inverse kinematics.
* **kind = 2 (step length)**: a longer or shorter step, as in the HTDA
  paper's Exp. 2 (fixed step 50 cm, change +-10 cm): the ankle path, in polar
  coordinates about the hip (distance D(s), angle alpha(s) from the downward
  vertical), keeps D and stretches alpha about its mid-range,
  alpha' = alpha_mid + k (alpha - alpha_mid), with k found so that the
  horizontal excursion of the ankle (the step length in the hip frame) changes
  by exactly ``step_length_change``; blended in and out with a smoothstep over
  one stride from ``modification_start`` / ``modification_stop``; the new
  ankle point goes through the inverse kinematics. Keeping D keeps the point
  reachable at heel strike, where the reference leg is almost straight.

The whole modified stride is checked at construction: an ankle point beyond
reach (|D| > L1 + L2) or needing knee flexion beyond ``KNEE_FLEXION_LIMIT``
raises :class:`UnreachableAnkleError`. Velocities and accelerations are the
analytic derivatives for the normal gait and central differences
(h = 0.5 ms) of the angle function while a modification or a start/stop
blend acts (the analytic path elsewhere).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import IntentionError, UnreachableAnkleError
from .gait import TOE_OFF_PHASE, reference_gait
from .neural import smoothstep

__all__ = [
    "NORMAL",
    "OBSTACLE",
    "STEP_LENGTH",
    "INTENTION_KINDS",
    "KNEE_FLEXION_LIMIT",
    "IntentionParameters",
    "Intention",
    "ankle_position",
    "inverse_kinematics",
]

NORMAL, OBSTACLE, STEP_LENGTH = 0, 1, 2
INTENTION_KINDS = {NORMAL: "normal gait", OBSTACLE: "step over an obstacle", STEP_LENGTH: "step length change"}
KNEE_FLEXION_LIMIT = math.radians(140.0)  # anatomical knee flexion range (Kapandji), [rad]
_FD_STEP = 5e-4  # [s]
_NEVER = 1e9  # [s]


def ankle_position(q_hip: float, q_knee: float, thigh_length: float, shank_length: float) -> tuple[float, float]:
    """Ankle (x, y) in the hip frame H [m] (docs/conventions.md)."""
    a = q_hip - q_knee
    return (
        thigh_length * math.sin(q_hip) + shank_length * math.sin(a),
        -thigh_length * math.cos(q_hip) - shank_length * math.cos(a),
    )


def inverse_kinematics(x: float, y: float, thigh_length: float, shank_length: float) -> tuple[float, float]:
    """Hip and knee angle [rad] that put the ankle at (x, y) in H [m], knee flexed (q_knee >= 0).

    Raises
    ------
    UnreachableAnkleError
        The point is farther than L1 + L2 from the hip, or needs more knee
        flexion than :data:`KNEE_FLEXION_LIMIT`.
    """
    l1, l2 = thigh_length, shank_length
    d2 = x * x + y * y
    c = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if c > 1.0 + 1e-12:
        raise UnreachableAnkleError(
            f"ankle position ({x:.4f}, {y:.4f}) m is {math.sqrt(d2):.4f} m from the hip, beyond the leg's "
            f"reach L1 + L2 = {l1 + l2:.4f} m"
        )
    c = min(1.0, c)
    q_knee = math.acos(c)
    if q_knee > KNEE_FLEXION_LIMIT:
        raise UnreachableAnkleError(
            f"ankle position ({x:.4f}, {y:.4f}) m needs knee flexion {math.degrees(q_knee):.1f} deg, beyond the "
            f"{math.degrees(KNEE_FLEXION_LIMIT):.0f} deg range"
        )
    alpha = math.atan2(x, -y)  # angle of the hip-ankle line from the downward vertical
    q_hip = alpha + math.atan2(l2 * math.sin(q_knee), l1 + l2 * math.cos(q_knee))
    return q_hip, q_knee


@dataclass(frozen=True)
class IntentionParameters:
    """Parameters of an intention.

    Parameters
    ----------
    thigh_length, shank_length : float
        L1, L2 [m] (from :func:`human_models.anthropometry.leg_segments`).
    stride_period : float
        Duration of one gait cycle [s]; default 1.885 s = 2 pi kappa with the
        TD-MACCS paper's kappa = 0.3 (robot-assisted walking; ERRATA.md).
    kind : int
        0 normal, 1 obstacle, 2 step length (see module docstring) [1].
    obstacle_height : float
        Obstacle height [m], 0..0.5; HTDA Exp. 1 uses 0.15 m.
    clearance : float
        Extra foot lift above the obstacle height [m], 0..0.2.
    obstacle_x : float
        Ankle x in H at which the foot is highest [m]; must lie on the swing path.
    step_length_change : float
        Change of the step length [m], -0.3..0.3; HTDA Exp. 2 uses +-0.10 m.
    modification_start, modification_stop : float
        Time window of the modification [s].
    walk_start, walk_stop : float
        When walking starts and stops [s].
    transition_time : float
        Blend time between standing and walking [s].
    phase_offset : float
        Gait phase at walk_start [1] (0.5 for the contralateral leg).
    stand_hip, stand_knee : float
        Standing posture [rad].
    """

    thigh_length: float = 0.4165
    shank_length: float = 0.4182
    stride_period: float = 1.885
    kind: int = NORMAL
    obstacle_height: float = 0.15
    clearance: float = 0.02
    obstacle_x: float = 0.10
    step_length_change: float = 0.0
    modification_start: float = 0.0
    modification_stop: float = _NEVER
    walk_start: float = 0.0
    walk_stop: float = _NEVER
    transition_time: float = 1.0
    phase_offset: float = 0.0
    stand_hip: float = 0.0
    stand_knee: float = 0.0

    def __post_init__(self) -> None:
        def bad(name, rule):
            raise IntentionError(f"intention {name} = {getattr(self, name)!r}: {rule}")

        for name in ("thigh_length", "shank_length"):
            if not (0.15 <= getattr(self, name) <= 0.7):
                bad(name, "must be 0.15..0.7 m")
        if not (0.5 <= self.stride_period <= 10.0):
            bad("stride_period", "must be 0.5..10 s")
        if self.kind not in INTENTION_KINDS:
            known = ", ".join(f"{k} = {v}" for k, v in INTENTION_KINDS.items())
            bad("kind", f"unknown intention kind; known kinds: {known}")
        if not (0.0 <= self.obstacle_height <= 0.5):
            bad("obstacle_height", "must be 0..0.5 m")
        if not (0.0 <= self.clearance <= 0.2):
            bad("clearance", "must be 0..0.2 m")
        if not (-0.3 <= self.step_length_change <= 0.3):
            bad("step_length_change", "must be -0.3..0.3 m")
        if not (self.modification_stop >= self.modification_start):
            bad("modification_stop", f"must not precede modification_start = {self.modification_start}")
        if not (self.walk_stop >= self.walk_start):
            bad("walk_stop", f"must not precede walk_start = {self.walk_start}")
        if not (0.0 <= self.transition_time <= 10.0):
            bad("transition_time", "must be 0..10 s")
        if not (0.0 <= self.phase_offset < 1.0):
            bad("phase_offset", "must be in [0, 1)")
        if not (-0.6 <= self.stand_hip <= 1.5 and 0.0 <= self.stand_knee <= 1.5):
            bad("stand_hip", "standing posture must be hip -0.6..1.5 rad, knee 0..1.5 rad")


def _bump(u: float) -> float:
    # C2 polynomial bump on [-1, 1], 1 at 0
    if u <= -1.0 or u >= 1.0:
        return 0.0
    w = 1.0 - u * u
    return w * w * w


class Intention:
    """Time -> intended joint trajectory and ankle path (see the module docstring).

    Parameters
    ----------
    params : IntentionParameters

    Raises
    ------
    IntentionError, UnreachableAnkleError
        Bad parameters or an intended ankle path the leg cannot reach.
    """

    def __init__(self, params: IntentionParameters) -> None:
        self.p = params
        self._l1, self._l2 = params.thigh_length, params.shank_length
        self._inv_t = 1.0 / params.stride_period
        self._peak_phase = TOE_OFF_PHASE
        self._stretch = 1.0
        self._alpha_mid = 0.0
        if params.kind == OBSTACLE:
            self._peak_phase = self._obstacle_phase(params.obstacle_x)
        elif params.kind == STEP_LENGTH:
            self._alpha_mid, self._stretch = self._stretch_factor(params.step_length_change)
        if params.kind != NORMAL:
            self._check_reachable()

    # ------------------------------------------------------------ set-up
    def _reference_ankle(self, s: float) -> tuple[float, float]:
        r = reference_gait(s)
        return ankle_position(r[0], r[1], self._l1, self._l2)

    def _obstacle_phase(self, x_obstacle: float) -> float:
        n = 400
        s_prev, x_prev = TOE_OFF_PHASE, self._reference_ankle(TOE_OFF_PHASE)[0]
        for i in range(1, n + 1):
            s = TOE_OFF_PHASE + (1.0 - TOE_OFF_PHASE) * i / n
            x = self._reference_ankle(s)[0]
            if x_prev <= x_obstacle <= x and x > x_prev:
                return s_prev + (s - s_prev) * (x_obstacle - x_prev) / (x - x_prev)
            s_prev, x_prev = s, x
        lo = min(self._reference_ankle(TOE_OFF_PHASE + (1 - TOE_OFF_PHASE) * i / n)[0] for i in range(n + 1))
        hi = max(self._reference_ankle(TOE_OFF_PHASE + (1 - TOE_OFF_PHASE) * i / n)[0] for i in range(n + 1))
        raise IntentionError(
            f"intention obstacle_x = {x_obstacle!r} m is not on the swing path of the ankle "
            f"(x from {lo:.3f} to {hi:.3f} m in the hip frame)"
        )

    def _polar(self, s: float) -> tuple[float, float]:
        x, y = self._reference_ankle(s)
        return math.hypot(x, y), math.atan2(x, -y)

    def _stretch_factor(self, change: float) -> tuple[float, float]:
        grid = [self._polar(i / 400.0) for i in range(400)]
        alphas = [a for _, a in grid]
        mid = 0.5 * (max(alphas) + min(alphas))

        def excursion(k: float) -> float:
            xs = [d * math.sin(mid + k * (a - mid)) for d, a in grid]
            return max(xs) - min(xs)

        target = excursion(1.0) + change
        if target <= 0.05:
            raise IntentionError(f"intention step_length_change = {change!r} m leaves no step")
        lo, hi = 0.05, 3.0
        if excursion(hi) < target:
            raise UnreachableAnkleError(
                f"intention step_length_change = {change!r} m asks for a step of {target:.3f} m the leg cannot make"
            )
        for _ in range(60):
            k = 0.5 * (lo + hi)
            if excursion(k) < target:
                lo = k
            else:
                hi = k
        return mid, 0.5 * (lo + hi)

    def _check_reachable(self) -> None:
        for i in range(200):
            s = i / 200.0
            try:
                self._modified(s, 1.0)
            except UnreachableAnkleError as exc:
                kind = INTENTION_KINDS[self.p.kind]
                raise UnreachableAnkleError(f"intention '{kind}' at gait phase {s:.3f}: {exc}") from None

    # ---------------------------------------------------------- evaluation
    def _modified(self, s: float, weight: float) -> tuple[float, float]:
        r = reference_gait(s)
        if weight == 0.0:
            return r[0], r[1]
        x, y = ankle_position(r[0], r[1], self._l1, self._l2)
        if self.p.kind == OBSTACLE:
            if s < TOE_OFF_PHASE:
                return r[0], r[1]
            sp = self._peak_phase
            u = (s - sp) / (sp - TOE_OFF_PHASE) if s < sp else (s - sp) / (1.0 - sp)
            y += weight * (self.p.obstacle_height + self.p.clearance) * _bump(u)
        else:
            d, a = math.hypot(x, y), math.atan2(x, -y)
            a = a + weight * (self._stretch - 1.0) * (a - self._alpha_mid)
            x, y = d * math.sin(a), -d * math.cos(a)
        return inverse_kinematics(x, y, self._l1, self._l2)

    def _weight(self, t: float, stride_start: float) -> float:
        p = self.p
        if p.kind == OBSTACLE:
            toe_off = stride_start + TOE_OFF_PHASE * p.stride_period
            return 1.0 if p.modification_start <= toe_off < p.modification_stop else 0.0
        if p.kind == STEP_LENGTH:
            ramp_in = smoothstep((t - p.modification_start) * self._inv_t)
            ramp_out = smoothstep((t - p.modification_stop) * self._inv_t)
            return ramp_in - ramp_out
        return 0.0

    def angles(self, t: float) -> tuple[float, float]:
        """Intended hip and knee angle [rad] at time ``t`` [s]."""
        p = self.p
        cycles = (t - p.walk_start) * self._inv_t + p.phase_offset
        s = cycles - math.floor(cycles)
        if p.kind == NORMAL:
            r = reference_gait(s)
            qh, qk = r[0], r[1]
        else:
            stride_start = t - s * p.stride_period
            qh, qk = self._modified(s, self._weight(t, stride_start))
        g = self._gait_weight(t)
        if g < 1.0:
            qh = p.stand_hip + g * (qh - p.stand_hip)
            qk = p.stand_knee + g * (qk - p.stand_knee)
        return qh, qk

    def _gait_weight(self, t: float) -> float:
        p = self.p
        if p.transition_time == 0.0:
            return 1.0 if p.walk_start <= t < p.walk_stop else 0.0
        return smoothstep((t - p.walk_start) / p.transition_time) - smoothstep((t - p.walk_stop) / p.transition_time)

    def _unmodified_at(self, t: float) -> bool:
        """True when no modification acts within +-h of ``t`` (then the analytic path is exact)."""
        p = self.p
        if p.kind == NORMAL:
            return True
        h = _FD_STEP
        if p.kind == STEP_LENGTH:
            return self._weight(t - h, 0.0) == 0.0 and self._weight(t + h, 0.0) == 0.0
        for tt in (t - h, t + h):
            cycles = (tt - p.walk_start) * self._inv_t + p.phase_offset
            s = cycles - math.floor(cycles)
            if s >= TOE_OFF_PHASE and self._weight(tt, tt - s * p.stride_period) != 0.0:
                return False
        return True

    def evaluate(self, t: float) -> tuple[float, float, float, float, float, float]:
        """Intended (q_hip, q_knee [rad], qd_hip, qd_knee [rad/s], qdd_hip, qdd_knee [rad/s2]) at ``t`` [s]."""
        p = self.p
        g = self._gait_weight(t)
        # with transition_time = 0 walking starts and stops as a switch: the
        # derivatives are one-sided (the gait's, or zero), never a difference
        # across the switch
        hard = p.transition_time == 0.0
        if g == 0.0 and (hard or (self._gait_weight(t - _FD_STEP) == 0.0 and self._gait_weight(t + _FD_STEP) == 0.0)):
            return p.stand_hip, p.stand_knee, 0.0, 0.0, 0.0, 0.0
        if g == 1.0 and self._unmodified_at(t) and (hard or (self._gait_weight(t - _FD_STEP) == 1.0 and (
            self._gait_weight(t + _FD_STEP) == 1.0
        ))):
            cycles = (t - p.walk_start) * self._inv_t + p.phase_offset
            s = cycles - math.floor(cycles)
            qh, qk, dh, dk, ddh, ddk = reference_gait(s)
            w, w2 = self._inv_t, self._inv_t * self._inv_t
            return qh, qk, dh * w, dk * w, ddh * w2, ddk * w2
        h = _FD_STEP
        qh0, qk0 = self.angles(t)
        qh1, qk1 = self.angles(t + h)
        qhm, qkm = self.angles(t - h)
        return (
            qh0,
            qk0,
            (qh1 - qhm) / (2 * h),
            (qk1 - qkm) / (2 * h),
            (qh1 - 2 * qh0 + qhm) / (h * h),
            (qk1 - 2 * qk0 + qkm) / (h * h),
        )

    def ankle(self, q_hip: float, q_knee: float) -> tuple[float, float]:
        """Ankle (x, y) in H [m] for the given angles and this leg's lengths."""
        return ankle_position(q_hip, q_knee, self._l1, self._l2)
