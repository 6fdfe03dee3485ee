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
exact time derivatives of the angle function, evaluated once per call by the
chain rule: the Fourier series' phase derivatives times 1/T, 1/T^2; the
forward kinematics of the reference ankle differentiated twice; the bump
(B' = -6u(1 - u^2)^2, B'' = (1 - u^2)(30u^2 - 6)) or the polar stretch with
its smoothstep weight; the two-link inverse kinematics differentiated through
the Jacobian, J q' = p', J q'' = p'' - J' q' (det J = L1 L2 sin q_knee, never
0 on a reachable, flexed-knee path); and the product rule through the
start/stop blend. Where a piecewise part switches (a hard start/stop with
transition_time = 0, the bump's peak, where B'' jumps between the two
half-widths) the derivatives are those of the branch holding at t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers import twolink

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
_NEVER = 1e9  # [s]


def ankle_position(q_hip: float, q_knee: float, thigh_length: float, shank_length: float) -> tuple[float, float]:
    """Ankle (x, y) in the hip frame H [m] (docs/conventions.md; :func:`controllers.twolink.ankle_point`)."""
    return twolink.ankle_point(thigh_length, shank_length, q_hip, q_knee)


def inverse_kinematics(x: float, y: float, thigh_length: float, shank_length: float) -> tuple[float, float]:
    """Hip and knee angle [rad] that put the ankle at (x, y) in H [m], knee flexed (q_knee >= 0).

    :func:`controllers.twolink.inverse_kinematics` with the leg's limits.

    Raises
    ------
    UnreachableAnkleError
        The point is farther than L1 + L2 from the hip, or needs more knee
        flexion than :data:`KNEE_FLEXION_LIMIT`.
    """
    l1, l2 = thigh_length, shank_length
    c = twolink.knee_cosine(l1, l2, x, y)
    _check_knee_cosine(x, y, l1, l2, c)
    q_hip, q_knee = twolink.inverse_kinematics(l1, l2, x, y, True, c)
    if q_knee > KNEE_FLEXION_LIMIT:
        _raise_knee_limit(x, y, q_knee)
    return q_hip, q_knee


def _check_knee_cosine(x: float, y: float, l1: float, l2: float, c: float) -> None:
    if c > 1.0 + 1e-12:
        raise UnreachableAnkleError(
            f"ankle position ({x:.4f}, {y:.4f}) m is {math.sqrt(x * x + y * y):.4f} m from the hip, beyond the leg's "
            f"reach L1 + L2 = {l1 + l2:.4f} m"
        )


def _raise_knee_limit(x: float, y: float, q_knee: float) -> None:
    raise UnreachableAnkleError(
        f"ankle position ({x:.4f}, {y:.4f}) m needs knee flexion {math.degrees(q_knee):.1f} deg, beyond the "
        f"{math.degrees(KNEE_FLEXION_LIMIT):.0f} deg range"
    )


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


def _smoothstep_rates(x: float) -> tuple[float, float, float]:
    # smoothstep (neural.smoothstep, the same expression) and its derivatives 30 x^2 (1 - x)^2, 60 x (1 - x)(1 - 2 x); clamped outside [0, 1]
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    v = 1.0 - x
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0), 30.0 * x * x * v * v, 60.0 * x * v * (1.0 - 2.0 * x)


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
        # constants of evaluate() (the hot path), formed as it would form them at run time
        self._kind = params.kind
        self._hard_switch = params.transition_time == 0.0
        self._walk_start, self._walk_stop = params.walk_start, params.walk_stop
        self._phase_offset = params.phase_offset
        self._period = params.stride_period
        self._toe_off_time = TOE_OFF_PHASE * params.stride_period
        self._modification = (params.modification_start, params.modification_stop)
        self._lift = params.obstacle_height + params.clearance
        self._kappa = self._stretch - 1.0
        self._standing = (params.stand_hip, params.stand_knee, 0.0, 0.0, 0.0, 0.0)
        self._l1_sq, self._l2_sq = self._l1 * self._l1, self._l2 * self._l2
        self._two_l1_l2 = 2.0 * self._l1 * self._l2

    # ------------------------------------------------------------ set-up
    def _reference_ankle(self, s: float) -> tuple[float, float]:
        r = reference_gait(s)
        return twolink.ankle_point(self._l1, self._l2, r[0], r[1])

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
        x, y = twolink.ankle_point(self._l1, self._l2, r[0], r[1])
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

    def _gait_weight_rates(self, t: float) -> tuple[float, float, float]:
        """The gait weight g of :meth:`_gait_weight` (the same number) and dg/dt [1/s], d2g/dt2 [1/s2]."""
        p = self.p
        tr = p.transition_time
        if tr == 0.0:  # a switch: one-sided derivatives are zero
            return (1.0 if p.walk_start <= t < p.walk_stop else 0.0), 0.0, 0.0
        xs, xe = (t - p.walk_start) / tr, (t - p.walk_stop) / tr
        ss, ds, dds = _smoothstep_rates(xs)
        se, de, dde = _smoothstep_rates(xe)
        g = ss - se  # = _gait_weight(t): the same expression as neural.smoothstep
        inv = 1.0 / tr
        return g, (ds - de) * inv, (dds - dde) * (inv * inv)

    def evaluate(self, t: float) -> tuple[float, float, float, float, float, float]:
        """Intended (q_hip, q_knee [rad], qd_hip, qd_knee [rad/s], qdd_hip, qdd_knee [rad/s2]) at ``t`` [s].

        The angles are those of :meth:`angles` (the same numbers); the
        velocities and accelerations are their exact time derivatives: the
        chain rule through the Fourier series, the forward kinematics, the
        obstacle bump or the polar stretch (with its smoothstep weight), the
        two-link inverse kinematics and the start/stop blend. Where a
        piecewise definition switches (walk start/stop with
        ``transition_time`` = 0, the obstacle bump's peak, where its second
        derivative jumps) they are the one-sided derivatives of the branch
        that holds at ``t``.
        """
        if self._hard_switch:  # a switch: g is 0 or 1, its one-sided derivatives are zero
            if not (self._walk_start <= t < self._walk_stop):
                return self._standing
            g = 1.0
        else:
            g, gd, gdd = self._gait_weight_rates(t)
            if g == 0.0:  # standing (g = 0 only where the blend and its derivatives vanish)
                return self._standing
        w = self._inv_t
        cycles = (t - self._walk_start) * w + self._phase_offset
        s = cycles - math.floor(cycles)
        r = reference_gait(s)
        kind = self._kind
        if kind == NORMAL or (kind == OBSTACLE and s < TOE_OFF_PHASE):
            w2 = w * w
            qh, qk, dh, dk, ddh, ddk = r[0], r[1], r[2] * w, r[3] * w, r[4] * w2, r[5] * w2
        elif kind == OBSTACLE:
            # self._weight(t, stride start t - s T): constant over a stride
            start, stop = self._modification
            if start <= t - s * self._period + self._toe_off_time < stop:
                qh, qk, dh, dk, ddh, ddk = self._modified_rates(s, r, 1.0, 0.0, 0.0)
            else:
                w2 = w * w
                qh, qk, dh, dk, ddh, ddk = r[0], r[1], r[2] * w, r[3] * w, r[4] * w2, r[5] * w2
        else:
            w2 = w * w
            start, stop = self._modification
            xi, xo = (t - start) * w, (t - stop) * w
            si, di, ddi = _smoothstep_rates(xi)
            so, do, ddo = _smoothstep_rates(xo)
            weight = si - so  # = self._weight(t, .), the same numbers
            if weight == 0.0:
                qh, qk, dh, dk, ddh, ddk = r[0], r[1], r[2] * w, r[3] * w, r[4] * w2, r[5] * w2
            else:
                weight_d, weight_dd = (di - do) * w, (ddi - ddo) * w2
                qh, qk, dh, dk, ddh, ddk = self._modified_rates(s, r, weight, weight_d, weight_dd)
        if g < 1.0:  # start/stop blend q = q_stand + g (q_gait - q_stand), product rule
            p = self.p
            eh, ek = qh - p.stand_hip, qk - p.stand_knee
            ddh = gdd * eh + 2.0 * gd * dh + g * ddh
            ddk = gdd * ek + 2.0 * gd * dk + g * ddk
            dh = gd * eh + g * dh
            dk = gd * ek + g * dk
            qh = p.stand_hip + g * eh
            qk = p.stand_knee + g * ek
        return qh, qk, dh, dk, ddh, ddk

    def _modified_rates(
        self, s: float, r: tuple, weight: float, weight_d: float, weight_dd: float
    ) -> tuple[float, float, float, float, float, float]:
        """:meth:`_modified` (the same numbers) and the time derivatives of the modified angles.

        ``r`` is ``reference_gait(s)``; ``weight`` the modification weight at
        this time [1] with its time derivatives [1/s], [1/s2] (step length).
        """
        l1, l2 = self._l1, self._l2
        w = self._inv_t
        w2 = w * w
        # reference ankle path and its time derivatives
        x, y, xd, yd, xdd, ydd = twolink.ankle_motion(l1, l2, r[0], r[1], r[2] * w, r[3] * w, r[4] * w2, r[5] * w2)
        if self._kind == OBSTACLE:
            sp = self._peak_phase
            span = (sp - TOE_OFF_PHASE) if s < sp else (1.0 - sp)
            u = (s - sp) / span
            amp = weight * self._lift
            if -1.0 < u < 1.0:  # _bump(u) = (1 - u^2)^3; dB/du, d2B/du2, u' = w/span
                v = 1.0 - u * u
                y += amp * (v * v * v)
                ud = w / span
                yd += amp * (-6.0 * u * v * v) * ud
                ydd += amp * (v * (30.0 * u * u - 6.0)) * (ud * ud)
            else:
                y += amp * 0.0
        else:
            d, al = math.hypot(x, y), math.atan2(x, -y)
            # polar rates: d' = (x x' + y y')/d, alpha' = (x y' - y x')/d^2
            dd = (x * xd + y * yd) / d
            dsq = d * d
            ald = (x * yd - y * xd) / dsq
            ddd = (xd * xd + yd * yd + x * xdd + y * ydd - dd * dd) / d
            aldd = (x * ydd - y * xdd) / dsq - 2.0 * ald * dd / d
            kappa = self._kappa
            off = al - self._alpha_mid
            b = al + weight * kappa * off
            bd = ald + kappa * (weight_d * off + weight * ald)
            bdd = aldd + kappa * (weight_dd * off + 2.0 * weight_d * ald + weight * aldd)
            sb, cb = math.sin(b), math.cos(b)
            dsb, dcb, two_dd = d * sb, d * cb, 2.0 * dd
            dsb_bd, dcb_bd = dsb * bd, dcb * bd
            x, y = dsb, -dcb
            xd = dd * sb + dcb_bd
            yd = -dd * cb + dsb_bd
            xdd = ddd * sb + two_dd * cb * bd - dsb_bd * bd + dcb * bdd
            ydd = -ddd * cb + two_dd * sb * bd + dcb_bd * bd + dsb * bdd
        # inverse_kinematics(x, y, l1, l2) differentiated twice; the same checks
        c = (x * x + y * y - self._l1_sq - self._l2_sq) / self._two_l1_l2  # twolink.knee_cosine
        if c > 1.0 + 1e-12:
            _check_knee_cosine(x, y, l1, l2, c)
        qh, qk, dh, dk, ddh, ddk = twolink.joint_motion(l1, l2, x, y, xd, yd, xdd, ydd, c)
        if qk > KNEE_FLEXION_LIMIT:
            _raise_knee_limit(x, y, qk)
        return qh, qk, dh, dk, ddh, ddk

    def ankle(self, q_hip: float, q_knee: float) -> tuple[float, float]:
        """Ankle (x, y) in H [m] for the given angles and this leg's lengths."""
        return twolink.ankle_point(self._l1, self._l2, q_hip, q_knee)
