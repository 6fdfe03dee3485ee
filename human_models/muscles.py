"""Hill-type muscle-tendon units of the hip and knee (Geyer & Herr 2010; Song & Geyer 2015).

Each muscle-tendon unit (MTU) is a contractile element (CE) with a parallel
elastic element (PE) and a buffer element (BE), in series with an elastic
tendon (SE). Curves (Geyer & Herr 2010, IEEE TNSRE 18:263, Appendix; the same
in Song & Geyer 2015, J Physiol 593:3493):

* force-length  f_l(l) = exp(c |(l - 1)/w|^3), w = 0.56, c = ln(0.05), l = l_ce/l_opt;
* force-velocity (x = v_ce / (v_max l_opt), lengthening positive)
  f_v = (1 + x)/(1 - K x) for x <= 0 (concentric Hill curve, f_v(-1) = 0),
  f_v = N + (N - 1)(x - 1)/(7.56 K x + 1) for x > 0 (eccentric, plateau
  N + (N - 1)/(7.56 K) ~ 1.513), N = 1.5, K = 5;
* parallel elastic f_pe = ((l - 1)/w)^2 for l > 1 (slack at l_opt), else 0;
* buffer elastic f_be = ((l - (1 - w))/(w/2))^2 for l < 1 - w, else 0;
* series elastic (tendon) f_se = (eps/eps_ref)^2 for eps > 0, eps = (l_se - l_slack)/l_slack,
  eps_ref = 0.04;
* activation da/dt = (u - a)/tau, tau = 0.01 s, a >= 0.01 (pre-activation).

Force equilibrium F_se = F_max (a f_l f_v + f_pe - f_be + beta x) gives the CE
velocity. The damping term beta x, beta = 0.1, is the one of Millard et al.
(2013, J Biomech Eng 135:021005, damped equilibrium model); it makes the
equilibrium solvable for every activation (including a -> 0) and the fibre
ODE well-posed. With the rational f_v the equilibrium is a quadratic in x and
is solved in closed form. The fibre length is advanced with a linearly
implicit (Rosenbrock-Euler) step, l+ = l + h v / (1 - h dv/dl), A- and
L-stable, so one substep per 800 Hz step is stable; more are allowed.

Muscle parameters (reference body 1.80 m, 80 kg): the Song & Geyer 2015 set
(F_max, l_opt, l_slack, v_max of HFL, GLU, HAM, VAS, GAS are those of Geyer &
Herr 2010; RF and BFSH, the scaled-cosine knee arms and the revised hip arms
and reference angles are Song & Geyer 2015's). The papers were not at hand:
the values are as recalled and cross-checked against a public
re-implementation of the 2015 model; verify them against the paper's
supplementary table before quoting them.

=====  ======  =====  =======  =====
name   F_max   l_opt  l_slack  v_max
       [N]     [m]    [m]      [l_opt/s]
=====  ======  =====  =======  =====
HFL    2000    0.11   0.10     12
GLU    1500    0.11   0.13     12
HAM    3000    0.10   0.31     12
RF     1200    0.08   0.35     12
VAS    6000    0.08   0.23     12
BFSH    350    0.12   0.10     12
GAS    1500    0.05   0.40     12
=====  ======  =====  =======  =====

Attachments, in Geyer's internal joint angles phi (180 deg = straight;
phi_hip = pi - q_hip, phi_knee = pi - q_knee, phi_ankle = 90 deg neutral);
"flexor" in the frame of docs/conventions.md (positive torque flexes):

=====  =====  =======  ======  ======  =======  =======  =====
name   joint  action   r_max   r_min   phi_max  phi_ref  rho
                       [m]     [m]     [deg]    [deg]
=====  =====  =======  ======  ======  =======  =======  =====
HFL    hip    flexor   0.08    const   -        160      0.5
GLU    hip    extensor 0.08    const   -        120      0.5
HAM    hip    extensor 0.08    const   -        150      0.5
HAM    knee   flexor   0.05    const   -        180      0.5
RF     hip    flexor   0.08    const   -        170      0.3
RF     knee   extensor 0.06    0.04    165      125      0.5
VAS    knee   extensor 0.06    0.04    165      120      0.6
BFSH   knee   flexor   0.04    const   -        160      0.7
GAS    knee   flexor   0.05    0.02    140      165      0.7
GAS    ankle  plantar  0.06    0.02    100      80       0.7
=====  =====  =======  ======  ======  =======  =======  =====

Cosine moment arms (Song & Geyer 2015): r(phi) = r_max cos(s (phi - phi_max)),
s = arccos(r_min/r_max)/(phi_min - phi_max) with phi_min = 45 deg at the knee
and 180 deg at the ankle (s = 1 gives Geyer & Herr 2010's r_0 cos(phi - phi_max)).
MTU length l_mtu = l_opt + l_slack + sum_j d_j rho_j int_{phi_ref}^{phi} r dphi,
d = +1 for a muscle that lengthens as phi grows (flexor), -1 otherwise:
constant arm: d rho r (phi - phi_ref); cosine arm:
d rho (r_max/s)[sin(s(phi - phi_max)) - sin(s(phi_ref - phi_max))].
Joint torque tau_j = d_j r_j(phi) F_se (flexion positive).

**The ankle is fixed at neutral (phi_ankle = 90 deg)**: GAS's ankle term is
the constant length offset it has there (-7.1 mm for the reference body) and
its ankle torque is not used. Lengths and arms scale with the segment length
ratio, F_max with the body-mass ratio (:mod:`human_models.anthropometry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .anthropometry import force_scale, length_scale
from .errors import HumanModelError, UnknownMuscleError

__all__ = [
    "MUSCLE_NAMES",
    "FL_WIDTH",
    "FL_C",
    "FV_N",
    "FV_K",
    "FV_ECCENTRIC_SHAPE",
    "TENDON_REFERENCE_STRAIN",
    "FIBRE_DAMPING",
    "ACTIVATION_TIME_CONSTANT",
    "MIN_ACTIVATION",
    "Attachment",
    "MuscleParameters",
    "SONG_GEYER_2015",
    "muscle_parameters",
    "muscle_index",
    "scaled_muscles",
    "force_length",
    "force_length_slope",
    "force_velocity",
    "force_velocity_slope",
    "parallel_elastic",
    "buffer_elastic",
    "series_elastic",
    "normalized_fibre_velocity",
    "mtu_geometry",
    "isometric_fibre_length",
    "advance_fibre",
    "advance_activation",
    "FibreState",
    "isometric_joint_torques",
    "maximum_isometric_torque",
]

MUSCLE_NAMES = ("HFL", "GLU", "HAM", "RF", "VAS", "BFSH", "GAS")

FL_WIDTH = 0.56  # w, Geyer & Herr 2010
FL_C = math.log(0.05)  # c, Geyer & Herr 2010
FV_N = 1.5  # eccentric force enhancement N, Geyer & Herr 2010
FV_K = 5.0  # curvature K, Geyer & Herr 2010
FV_ECCENTRIC_SHAPE = 7.56  # Geyer & Herr 2010 eccentric branch constant
TENDON_REFERENCE_STRAIN = 0.04  # eps_ref, Geyer & Herr 2010
FIBRE_DAMPING = 0.1  # beta, Millard et al. 2013
ACTIVATION_TIME_CONSTANT = 0.01  # tau [s], Geyer & Herr 2010
MIN_ACTIVATION = 0.01  # pre-activation, Geyer & Herr 2010

HIP, KNEE = 0, 1
_NEUTRAL_ANKLE = math.pi / 2  # [rad] Geyer ankle angle at neutral


@dataclass(frozen=True)
class Attachment:
    """How a muscle crosses one joint (Geyer internal angles).

    Parameters
    ----------
    joint : str
        ``"hip"``, ``"knee"`` or ``"ankle"`` (the ankle is fixed at neutral).
    direction : int
        +1 if the MTU lengthens as phi grows (a flexor at hip and knee), -1 otherwise [1].
    r_max : float
        Maximum (or constant) moment arm [m].
    phi_ref : float
        Angle at which l_mtu = l_opt + l_slack [rad].
    rho : float
        Length-change factor (pennation, path) [1].
    phi_max : float or None
        Angle of the maximum moment arm [rad]; None for a constant arm.
    scale : float
        s of r = r_max cos(s (phi - phi_max)) [1] (1 for Geyer & Herr 2010).
    """

    joint: str
    direction: int
    r_max: float
    phi_ref: float
    rho: float
    phi_max: float | None = None
    scale: float = 1.0

    def moment_arm(self, phi: float) -> float:
        """Moment arm at Geyer angle ``phi`` [rad] -> [m] (unsigned)."""
        if self.phi_max is None:
            return self.r_max
        return self.r_max * math.cos(self.scale * (phi - self.phi_max))  # Song & Geyer 2015

    def length_change(self, phi: float) -> float:
        """MTU length change from the reference angle at ``phi`` [rad] -> [m]."""
        if self.phi_max is None:
            return self.direction * self.rho * self.r_max * (phi - self.phi_ref)  # Geyer & Herr 2010
        s = self.scale
        return (
            self.direction
            * self.rho
            * (self.r_max / s)
            * (math.sin(s * (phi - self.phi_max)) - math.sin(s * (self.phi_ref - self.phi_max)))
        )


@dataclass(frozen=True)
class MuscleParameters:
    """One muscle-tendon unit.

    Parameters
    ----------
    name : str
    max_force : float
        Maximum isometric force F_max [N].
    optimal_length : float
        Optimal CE length l_opt [m].
    slack_length : float
        Tendon slack length l_slack [m].
    max_velocity : float
        Maximum shortening velocity v_max [l_opt/s].
    attachments : tuple of Attachment
    """

    name: str
    max_force: float
    optimal_length: float
    slack_length: float
    max_velocity: float
    attachments: tuple[Attachment, ...]

    def length_offset(self) -> float:
        """Constant MTU length change from joints held fixed (the ankle at neutral) [m]."""
        return sum(a.length_change(_NEUTRAL_ANKLE) for a in self.attachments if a.joint == "ankle")


def _deg(x: float) -> float:
    return math.radians(x)


def _cos_scale(r_max: float, r_min: float, phi_min_deg: float, phi_max_deg: float) -> float:
    return math.acos(r_min / r_max) / (_deg(phi_min_deg) - _deg(phi_max_deg))  # Song & Geyer 2015


SONG_GEYER_2015: dict[str, MuscleParameters] = {
    "HFL": MuscleParameters("HFL", 2000.0, 0.11, 0.10, 12.0, (Attachment("hip", +1, 0.08, _deg(160), 0.5),)),
    "GLU": MuscleParameters("GLU", 1500.0, 0.11, 0.13, 12.0, (Attachment("hip", -1, 0.08, _deg(120), 0.5),)),
    "HAM": MuscleParameters(
        "HAM",
        3000.0,
        0.10,
        0.31,
        12.0,
        (Attachment("hip", -1, 0.08, _deg(150), 0.5), Attachment("knee", +1, 0.05, _deg(180), 0.5)),
    ),
    "RF": MuscleParameters(
        "RF",
        1200.0,
        0.08,
        0.35,
        12.0,
        (
            Attachment("hip", +1, 0.08, _deg(170), 0.3),
            Attachment("knee", -1, 0.06, _deg(125), 0.5, _deg(165), _cos_scale(0.06, 0.04, 45, 165)),
        ),
    ),
    "VAS": MuscleParameters(
        "VAS",
        6000.0,
        0.08,
        0.23,
        12.0,
        (Attachment("knee", -1, 0.06, _deg(120), 0.6, _deg(165), _cos_scale(0.06, 0.04, 45, 165)),),
    ),
    "BFSH": MuscleParameters("BFSH", 350.0, 0.12, 0.10, 12.0, (Attachment("knee", +1, 0.04, _deg(160), 0.7),)),
    "GAS": MuscleParameters(
        "GAS",
        1500.0,
        0.05,
        0.40,
        12.0,
        (
            Attachment("knee", +1, 0.05, _deg(165), 0.7, _deg(140), _cos_scale(0.05, 0.02, 45, 140)),
            Attachment("ankle", -1, 0.06, _deg(80), 0.7, _deg(100), _cos_scale(0.06, 0.02, 180, 100)),
        ),
    ),
}


def muscle_index(name: str) -> int:
    """Index of muscle ``name`` in :data:`MUSCLE_NAMES`; an unknown name lists the known ones."""
    try:
        return MUSCLE_NAMES.index(name)
    except ValueError:
        raise UnknownMuscleError(f"unknown muscle {name!r}; known muscles: {', '.join(MUSCLE_NAMES)}") from None


def muscle_parameters(name: str) -> MuscleParameters:
    """Reference-body parameters of muscle ``name`` (Song & Geyer 2015)."""
    muscle_index(name)
    return SONG_GEYER_2015[name]


def _scaled(m: MuscleParameters, length_ratio: float, force_ratio: float) -> MuscleParameters:
    atts = tuple(
        Attachment(a.joint, a.direction, a.r_max * length_ratio, a.phi_ref, a.rho, a.phi_max, a.scale)
        for a in m.attachments
    )
    return MuscleParameters(
        m.name,
        m.max_force * force_ratio,
        m.optimal_length * length_ratio,
        m.slack_length * length_ratio,
        m.max_velocity,
        atts,
    )


def scaled_muscles(height: float, mass: float, strength: dict[str, float] | None = None) -> tuple[MuscleParameters, ...]:
    """The seven muscles scaled to a subject, in :data:`MUSCLE_NAMES` order.

    Parameters
    ----------
    height : float
        Body height [m].
    mass : float
        Body mass [kg].
    strength : dict, optional
        Extra F_max factor per muscle name [1] (hemiparetic weakness), each in 0..1.5.
    """
    lr, fr = length_scale(height), force_scale(mass)
    strength = dict(strength or {})
    for k, v in strength.items():
        muscle_index(k)
        if not (0.0 <= float(v) <= 1.5):
            raise HumanModelError(f"strength factor of {k} = {v!r} is outside 0..1.5")
    return tuple(_scaled(SONG_GEYER_2015[n], lr, fr * float(strength.get(n, 1.0))) for n in MUSCLE_NAMES)


# ---------------------------------------------------------------- curves
def force_length(l_norm: float) -> float:
    """Active force-length factor at CE length l_ce/l_opt [1] -> [1] (Geyer & Herr 2010)."""
    d = abs((l_norm - 1.0) / FL_WIDTH)
    return math.exp(FL_C * d * d * d)


def force_length_slope(l_norm: float) -> float:
    """d f_l / d(l_ce/l_opt) [1]."""
    d = (l_norm - 1.0) / FL_WIDTH
    return force_length(l_norm) * FL_C * 3.0 * d * abs(d) / FL_WIDTH


_ECC = FV_ECCENTRIC_SHAPE * FV_K
_ECC_NUM = FV_N * _ECC + FV_N - 1.0


def force_velocity(x: float) -> float:
    """Force-velocity factor at x = v_ce/(v_max l_opt), lengthening positive [1] -> [1] (Geyer & Herr 2010)."""
    if x <= 0.0:
        return (1.0 + x) / (1.0 - FV_K * x)
    return (_ECC_NUM * x + 1.0) / (_ECC * x + 1.0)  # = N + (N-1)(x-1)/(7.56 K x + 1)


def force_velocity_slope(x: float) -> float:
    """d f_v / dx [1]."""
    if x <= 0.0:
        d = 1.0 - FV_K * x
        return (1.0 + FV_K) / (d * d)
    d = _ECC * x + 1.0
    return (FV_N - 1.0) * (1.0 + _ECC) / (d * d)


def parallel_elastic(l_norm: float) -> float:
    """Passive parallel-elastic force / F_max at l_ce/l_opt [1]; zero up to the slack length l_opt."""
    if l_norm <= 1.0:
        return 0.0
    d = (l_norm - 1.0) / FL_WIDTH
    return d * d


def buffer_elastic(l_norm: float) -> float:
    """Buffer-elastic force / F_max resisting shortening below l_opt (1 - w) [1]."""
    d = (l_norm - (1.0 - FL_WIDTH)) / (0.5 * FL_WIDTH)
    return d * d if d < 0.0 else 0.0


def series_elastic(strain: float) -> float:
    """Tendon force / F_max at strain (l_se - l_slack)/l_slack [1]; zero when slack."""
    if strain <= 0.0:
        return 0.0
    e = strain / TENDON_REFERENCE_STRAIN
    return e * e


def normalized_fibre_velocity(active: float, force: float) -> float:
    """Solve a f_l f_v(x) + beta x = F for x (closed form, both branches).

    Parameters
    ----------
    active : float
        a f_l [1], >= 0.
    force : float
        Normalized force the CE must carry, (F_se - F_pe + F_be)/F_max [1].

    Returns
    -------
    float
        x = v_ce/(v_max l_opt) [1], lengthening positive.
    """
    beta = FIBRE_DAMPING
    if force <= active:  # concentric: beta K x^2 - B x - C = 0, negative root
        b = active + beta + force * FV_K
        c = active - force
        return -2.0 * c / (b + math.sqrt(b * b + 4.0 * beta * FV_K * c))
    # eccentric: beta c x^2 + B x - D = 0, positive root
    b = active * _ECC_NUM + beta - force * _ECC
    d = force - active
    return 2.0 * d / (b + math.sqrt(b * b + 4.0 * beta * _ECC * d))


# ------------------------------------------------------------- geometry
def mtu_geometry(muscle: MuscleParameters, q_hip: float, q_knee: float) -> tuple[float, float, float]:
    """MTU length [m] and signed moment arms at hip and knee [m] (flexion positive).

    Parameters
    ----------
    muscle : MuscleParameters
    q_hip, q_knee : float
        Joint angles [rad] (docs/conventions.md).
    """
    phi = (math.pi - q_hip, math.pi - q_knee)
    length = muscle.optimal_length + muscle.slack_length
    arms = [0.0, 0.0]
    for a in muscle.attachments:
        if a.joint == "ankle":
            length += a.length_change(_NEUTRAL_ANKLE)
            continue
        j = HIP if a.joint == "hip" else KNEE
        length += a.length_change(phi[j])
        arms[j] = a.direction * a.moment_arm(phi[j])
    return length, arms[0], arms[1]


# --------------------------------------------------------------- dynamics
def isometric_fibre_length(muscle: MuscleParameters, mtu_length: float, activation: float) -> float:
    """CE length [m] at static equilibrium (v = 0) for an MTU length [m] and activation [1] (bisection)."""
    lo_, ls = muscle.optimal_length, muscle.slack_length

    def g(l_ce: float) -> float:
        ln = l_ce / lo_
        fse = series_elastic((mtu_length - l_ce - ls) / ls)
        return fse - (activation * force_length(ln) + parallel_elastic(ln) - buffer_elastic(ln))

    lo, hi = 0.05 * lo_, max(mtu_length - ls, 0.06 * lo_)
    if g(hi) >= 0.0:
        return hi
    if g(lo) <= 0.0:
        return lo
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if g(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass
class FibreState:
    """Mutable state of one MTU: activation [1] and CE length [m]."""

    activation: float
    fibre_length: float


def advance_activation(activation: float, excitation: float, dt: float) -> float:
    """Exact first-order activation update over ``dt`` [s] with the excitation held (Geyer & Herr 2010)."""
    return excitation + (activation - excitation) * math.exp(-dt / ACTIVATION_TIME_CONSTANT)


def advance_fibre(
    l_ce: float,
    mtu_length: float,
    activation: float,
    dt: float,
    max_force: float,
    optimal_length: float,
    slack_length: float,
    max_velocity: float,
) -> tuple[float, float, float]:
    """One linearly implicit Euler step of the CE length.

    Parameters
    ----------
    l_ce : float
        CE length at the step start [m].
    mtu_length : float
        MTU length at the step end [m].
    activation : float
        Activation over the step [1].
    dt : float
        Step [s].
    max_force, optimal_length, slack_length, max_velocity : float
        F_max [N], l_opt [m], l_slack [m], v_max [l_opt/s].

    Returns
    -------
    tuple
        (new CE length [m], CE velocity [m/s], tendon force at the new state [N]).
    """
    inv_lopt = 1.0 / optimal_length
    vmax = max_velocity * optimal_length  # [m/s]
    strain = (mtu_length - l_ce - slack_length) / slack_length
    if strain > 0.0:
        e = strain / TENDON_REFERENCE_STRAIN
        fse = e * e
        kse = 2.0 * e / (TENDON_REFERENCE_STRAIN * slack_length)  # d f_se / d l_se [1/m]
    else:
        fse = kse = 0.0
    ln = l_ce * inv_lopt
    d = (ln - 1.0) / FL_WIDTH
    ad = d if d >= 0.0 else -d
    fl = math.exp(FL_C * ad * ad * ad)
    dfl = fl * FL_C * 3.0 * d * ad / FL_WIDTH * inv_lopt  # [1/m]
    if d > 0.0:
        fpe = d * d
        kpe = 2.0 * d / FL_WIDTH * inv_lopt
    else:
        fpe = kpe = 0.0
    db = (ln - (1.0 - FL_WIDTH)) / (0.5 * FL_WIDTH)
    if db < 0.0:
        fbe = db * db
        kbe = 2.0 * db / (0.5 * FL_WIDTH) * inv_lopt  # negative
    else:
        fbe = kbe = 0.0
    active = activation * fl
    force = fse - fpe + fbe
    # closed-form CE velocity (normalized_fibre_velocity) and f_v, f_v' inlined: hot path
    beta = FIBRE_DAMPING
    if force <= active:
        b = active + beta + force * FV_K
        c = active - force
        x = -2.0 * c / (b + math.sqrt(b * b + 4.0 * beta * FV_K * c))
        den_v = 1.0 - FV_K * x
        fv = (1.0 + x) / den_v
        dfv = (1.0 + FV_K) / (den_v * den_v)
    else:
        b = active * _ECC_NUM + beta - force * _ECC
        c = force - active
        x = 2.0 * c / (b + math.sqrt(b * b + 4.0 * beta * _ECC * c))
        den_v = _ECC * x + 1.0
        fv = (_ECC_NUM * x + 1.0) / den_v
        dfv = (FV_N - 1.0) * (1.0 + _ECC) / (den_v * den_v)
    # dv/dl from the implicit function theorem on the equilibrium
    num = kse + kpe - kbe + activation * dfl * fv
    den = (active * dfv + FIBRE_DAMPING) / vmax
    jac = -num / den
    if jac > 0.0:  # descending-limb instability: fall back to explicit there
        jac = 0.0
    v = x * vmax
    l_new = l_ce + dt * v / (1.0 - dt * jac)
    strain = (mtu_length - l_new - slack_length) / slack_length
    f_out = max_force * (strain / TENDON_REFERENCE_STRAIN) ** 2 if strain > 0.0 else 0.0
    return l_new, v, f_out


def isometric_joint_torques(
    muscles: tuple[MuscleParameters, ...], q_hip: float, q_knee: float, activations: list[float]
) -> tuple[float, float, list[float]]:
    """Static (v = 0) hip and knee torques [N.m] and tendon forces [N] of muscles at fixed activations [1].

    Parameters
    ----------
    muscles : tuple of MuscleParameters
    q_hip, q_knee : float
        Joint angles [rad].
    activations : list of float
        One per muscle [1].
    """
    tau_h = tau_k = 0.0
    forces = []
    for m, a in zip(muscles, activations):
        length, arm_h, arm_k = mtu_geometry(m, q_hip, q_knee)
        l_ce = isometric_fibre_length(m, length, a)
        f = m.max_force * series_elastic((length - l_ce - m.slack_length) / m.slack_length)
        forces.append(f)
        tau_h += arm_h * f
        tau_k += arm_k * f
    return tau_h, tau_k, forces


def maximum_isometric_torque(
    muscles: tuple[MuscleParameters, ...], joint: str, direction: int, q_hip: float, q_knee: float
) -> float:
    """Largest static torque [N.m] at ``joint`` (``"hip"``/``"knee"``) in ``direction`` (+1 flexion, -1 extension).

    Every muscle whose moment arm at that joint has the sign of ``direction`` is
    fully activated, the others rest at the minimum activation.
    """
    if joint not in ("hip", "knee"):
        raise HumanModelError(f"joint = {joint!r} must be 'hip' or 'knee'")
    if direction not in (1, -1):
        raise HumanModelError(f"direction = {direction!r} must be +1 (flexion) or -1 (extension)")
    j = 1 if joint == "hip" else 2
    acts = []
    for m in muscles:
        arm = mtu_geometry(m, q_hip, q_knee)[j]
        acts.append(1.0 if arm * direction > 0.0 else MIN_ACTIVATION)
    th, tk, _ = isometric_joint_torques(muscles, q_hip, q_knee, acts)
    return th if joint == "hip" else tk
