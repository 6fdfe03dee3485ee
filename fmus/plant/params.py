"""Plant parameters: human segments (Winter), contact, obstacles, the frozen plant configuration."""

from __future__ import annotations

import math
from dataclasses import dataclass

from cosim.errors import ParameterError

from ..robots import RobotDescription

__all__ = ["GRAVITY", "HumanSegments", "winter_segments", "ContactParameters", "Obstacle", "LegPlantConfig"]

GRAVITY = 9.81  # [m/s2]


# ---------------------------------------------------------------- parameters
@dataclass(frozen=True)
class HumanSegments:
    """Human thigh and shank+foot as rigid segments.

    Parameters
    ----------
    thigh_mass : float
        [kg]
    thigh_length : float
        Hip to knee [m].
    thigh_com : float
        COM distance from the hip along the thigh [m].
    thigh_inertia : float
        Moment of inertia about the COM, about z [kg.m2].
    shank_mass : float
        Shank plus foot [kg].
    shank_length : float
        Knee to ankle [m].
    shank_com : float
        COM distance of shank+foot from the knee [m].
    shank_inertia : float
        Moment of inertia of shank+foot about its COM [kg.m2].
    foot_offset : float
        Distance from the ankle to the foot contact point along the shank axis [m].
    """

    thigh_mass: float
    thigh_length: float
    thigh_com: float
    thigh_inertia: float
    shank_mass: float
    shank_length: float
    shank_com: float
    shank_inertia: float
    foot_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("thigh_mass", "thigh_length", "thigh_inertia", "shank_mass", "shank_length", "shank_inertia"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f"human segments: {name} = {v!r} must be positive")
        for name in ("thigh_com", "shank_com", "foot_offset"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"human segments: {name} = {v!r} must be >= 0")


def winter_segments(
    body_mass: float = 75.0,
    height: float = 1.75,
    thigh_length: float | None = None,
    shank_length: float | None = None,
) -> HumanSegments:
    """Segment data from Winter's anthropometric table.

    Winter (2009), *Biomechanics and Motor Control of Human Movement*, 4th
    ed., Table 4.1: thigh 0.100 M, COM at 0.433 L from the hip, radius of
    gyration about the COM 0.323 L; leg and foot 0.061 M (0.0465 + 0.0145),
    COM at 0.606 L from the knee, radius of gyration 0.416 L; segment
    lengths 0.245 H (thigh) and 0.246 H (knee to ankle), ankle height
    0.039 H. For 75 kg: 7.5 kg and 4.575 kg.

    Parameters
    ----------
    body_mass : float
        [kg]
    height : float
        [m]
    thigh_length, shank_length : float or None
        Segment lengths [m]; Winter's fractions of ``height`` when None. The
        plant defaults pass the robot's link lengths here (an exoskeleton is
        adjusted to its user, so the joints align).
    """
    lt = 0.245 * height if thigh_length is None else thigh_length
    ls = 0.246 * height if shank_length is None else shank_length
    mt, ms = 0.100 * body_mass, 0.061 * body_mass
    return HumanSegments(
        thigh_mass=mt,
        thigh_length=lt,
        thigh_com=0.433 * lt,
        thigh_inertia=mt * (0.323 * lt) ** 2,
        shank_mass=ms,
        shank_length=ls,
        shank_com=0.606 * ls,
        shank_inertia=ms * (0.416 * ls) ** 2,
        foot_offset=0.039 * height,
    )


@dataclass(frozen=True)
class Obstacle:
    """A box on the ground.

    Parameters
    ----------
    x : float
        Position of its near (smaller x) face in H at t = 0 [m].
    height : float
        [m]; 0 means no obstacle.
    length : float
        Extent along x [m].
    """

    x: float
    height: float
    length: float


@dataclass(frozen=True)
class ContactParameters:
    """Ground and obstacle contact.

    Parameters
    ----------
    ground_height : float
        Ground below the hip [m].
    walking_speed : float
        Speed of the ground moving in -x [m/s].
    stiffness : float
        Normal penalty stiffness [N/m].
    damping : float
        Normal penalty damping [N.s/m].
    friction_coefficient : float
        Coulomb coefficient [1].
    slip_velocity : float
        Regularisation velocity of the friction law [m/s].
    obstacles : tuple of Obstacle
    """

    ground_height: float = 0.93
    walking_speed: float = 0.5
    stiffness: float = 5.0e4
    damping: float = 500.0
    friction_coefficient: float = 0.8
    slip_velocity: float = 0.01
    obstacles: tuple[Obstacle, ...] = ()

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping", "friction_coefficient"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"contact: {name} = {v!r} must be >= 0")
        if not (math.isfinite(self.slip_velocity) and self.slip_velocity > 0.0):
            raise ParameterError(f"contact: slip_velocity = {self.slip_velocity!r} m/s must be positive")
        for i, o in enumerate(self.obstacles, 1):
            if o.height < 0.0 or o.length < 0.0:
                raise ParameterError(f"contact: obstacle {i} height {o.height} m and length {o.length} m must be >= 0")


@dataclass(frozen=True)
class LegPlantConfig:
    """Everything a :class:`LegPlant` is built from.

    Parameters
    ----------
    robot : RobotDescription
    sides : tuple of str
        Joint/frame name suffixes, ``("",)`` or ``("_l", "_r")``.
    period : float
        Communication period [s].
    substeps : int
        RK4 steps per period.
    gravity : float
        [m/s2]
    coulomb_friction, viscous_friction : tuple of float
        Per robot joint, [N.m] and [N.m.s/rad].
    friction_velocity : float
        Regularisation of the Coulomb friction [rad/s].
    limit_stops : bool
    limit_stiffness, limit_damping : float
        [N.m/rad], [N.m.s/rad].
    q0, qd0 : tuple of float
        Initial robot joint angles [rad] and velocities [rad/s]; the human
        segments start aligned with the robot.
    human : HumanSegments or None
    cuff_stiffness, cuff_damping : float
        [N/m], [N.s/m].
    cuff_thigh, cuff_calf : tuple of float
        Brace distance from the proximal joint along each link, per side [m].
    contact : ContactParameters or None
        Needs ``human`` (the foot is the human's).
    """

    robot: RobotDescription
    sides: tuple[str, ...] = ("",)
    period: float = 1.25e-3
    substeps: int = 2
    gravity: float = GRAVITY
    coulomb_friction: tuple[float, ...] = ()
    viscous_friction: tuple[float, ...] = ()
    friction_velocity: float = 0.01
    limit_stops: bool = True
    limit_stiffness: float = 3.0e5
    limit_damping: float = 150.0
    q0: tuple[float, ...] = ()
    qd0: tuple[float, ...] = ()
    human: HumanSegments | None = None
    cuff_stiffness: float = 5000.0
    cuff_damping: float = 50.0
    cuff_thigh: tuple[float, ...] = ()
    cuff_calf: tuple[float, ...] = ()
    contact: ContactParameters | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ParameterError(f"plant {self.robot.name}: substeps = {self.substeps!r} must be an integer >= 1")
        if not self.period > 0.0:
            raise ParameterError(f"plant {self.robot.name}: period = {self.period!r} s must be positive")
        n = len(self.robot.joints)
        for name in ("coulomb_friction", "viscous_friction", "q0", "qd0"):
            v = getattr(self, name)
            if v and len(v) != n:
                raise ParameterError(f"plant {self.robot.name}: {name} needs {n} values (one per joint), got {len(v)}")
        for name in ("coulomb_friction", "viscous_friction"):
            if any(f < 0.0 for f in getattr(self, name)):
                raise ParameterError(f"plant {self.robot.name}: {name} = {getattr(self, name)} must be >= 0")
        if self.friction_velocity <= 0.0:
            raise ParameterError(f"plant {self.robot.name}: friction_velocity = {self.friction_velocity} must be > 0")
