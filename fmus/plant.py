"""Robot plants in Exudyn, built from the robots' URDF files.

A plant is one Exudyn multibody system advanced by an explicit RK4 solver in
fixed substeps. It holds, for each leg (one for ``llrr2``, left and right
for ``wllrr4``):

* the **robot**: the URDF's revolute joints as one ``ObjectKinematicTree``
  (hip frame H fixed in space, gravity along -y); per joint a
  ``CoordinateSpringDamperExt`` for Coulomb plus viscous friction (Exudyn's
  regularised model: the Coulomb part is linear in the velocity for
  ``|qd| < friction_velocity``) and a second one for the limit stops (a
  penalty spring-damper beyond the URDF range; Exudyn accepts friction and
  limit stops in one connector only with its bristle friction model, whose
  sticking stiffness an explicit solver would have to resolve); the motor
  torque input is saturated at the URDF effort limit and held over the step;
* optionally the **human leg**: thigh and shank+foot as further links of
  the same ``ObjectKinematicTree`` (a second root, with its own hip joint at
  the robot's hip point; one tree evaluates faster than two and takes one
  force vector, with the same arithmetic), tied to the robot
  links by **cuffs**: a linear spring-damper between the robot brace point
  and the point of the human segment that coincides with it in the initial
  pose (stiffness and damping as parameters). The cuff force is the robot's
  force-sensor output;
* optionally **ground and obstacles** acting on the human foot point.

Cuff and contact forces are computed in Python once per substep
(``PreStepUserFunction``), from the state at the start of the substep, and
held over it as generalized forces (``jointForceVector``) on the tree.
Exudyn's ``CartesianSpringDamper`` between kinematic-tree markers would
evaluate them at every RK stage but costs about 30 us per connector per
1/800 s step here (marker Jacobians through the tree), which breaks the
50 us budget; the held force is a first-order coupling, stable while
``omega h`` stays small (cuff stiffness 5e3 N/m, h = 625 us: omega h ~ 0.03).
Raise ``substeps`` for very stiff cuffs or contact.

Cost per step (issue 8): the forces computed for the outputs at the end of
a step are the ones the first substep of the next step needs (same state),
so they are reused there; Exudyn evaluates end-of-step accelerations (the
``qdd`` outputs) only after the last substep. Both leave every result bit
for bit unchanged (``tests/plant/test_plant_step_path.py``).

The core is :class:`LegPlant` (frozen :class:`LegPlantConfig` in, arrays
out); the components :class:`LLRR2Plant`, :class:`LLRR2HumanPlant`,
:class:`WLLRR4Plant` and :class:`WLLRR4HumanPlant` wrap it.

Definitions
-----------
Sensor frame S of a cuff: origin at the brace point; ``t`` along the link
from its proximal joint toward its distal end, ``n`` = ``t`` turned by +90
deg about +z (at q = 0, t points down and n forward). Cuff force: the force
the human segment exerts on the robot link at the brace,
``F = k (p_human - p_robot) + c (v_human - v_robot)`` [N].

Ground: the plane y = -ground_height in H, moving with velocity
``-walking_speed`` along x. Foot point: on the human shank axis, at
``shank_length + foot_offset`` from the knee. Normal force
``F_n = max(0, k d + c d')`` for penetration ``d > 0`` and its rate ``d'``
(penalty law, no pulling);
friction ``F_t = -mu F_n v_slip / sqrt(v_slip^2 + v_eps^2)`` with ``v_slip``
the foot's velocity relative to the ground (regularised Coulomb).

Obstacles: boxes standing on the ground, moving with it; obstacle ``i``
occupies ``x_i - walking_speed t <= x <= x_i - walking_speed t + length_i``
and ``-ground_height <= y <= -ground_height + height_i`` (t from the
component's start; height 0 means no obstacle). A foot point inside a box
is pushed out through the nearest face (top: vertical force with friction,
like the ground; front/back: a horizontal force ``obstacle_fx``).

Clearance: the vertical distance of the foot point above the top of the
nearest obstacle, where nearest means the smallest horizontal distance
between the foot's x and the obstacle's x-interval (0 when the foot is
above it); without obstacles, the foot's height above the ground. Negative
when the foot is below the obstacle's top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import exudyn as exu
import numpy as np
from exudyn.itemInterface import (
    CoordinateSpringDamperExt,
    MarkerNodeCoordinate,
    NodeGenericData,
    NodeGenericODE2,
    NodePointGround,
    ObjectKinematicTree,
)

from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import PortType, inp, out, par

from .robots import RobotDescription, URDFError, load_robot

__all__ = [
    "GRAVITY",
    "HumanSegments",
    "winter_segments",
    "ContactParameters",
    "Obstacle",
    "LegPlantConfig",
    "LegPlant",
    "LLRR2Plant",
    "LLRR2HumanPlant",
    "WLLRR4Plant",
    "WLLRR4HumanPlant",
]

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


# --------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class _Leg:
    """Planar geometry of one leg (robot side), resolved from the URDF."""

    hip: int  # robot joint index
    knee: int
    origin: tuple[float, float, float]  # hip joint in H
    knee_offset: tuple[float, float]  # knee in the thigh frame
    ankle: tuple[float, float]  # ankle in the calf frame
    s_hip: int
    s_knee: int
    thigh_length: float
    calf_length: float
    thigh_axis: tuple[float, float]  # unit vector, thigh frame
    calf_axis: tuple[float, float]


def _rot(phi: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(phi), math.sin(phi)
    return c * x - s * y, s * x + c * y


def _leg(robot: RobotDescription, sfx: str) -> _Leg:
    hip, knee = robot.joint("hip" + sfx), robot.joint("knee" + sfx)
    if knee.parent != hip.child:
        raise URDFError(f'{robot.where("joint", knee.name)}: parent {knee.parent!r} is not the thigh {hip.child!r}')
    if hip.parent != robot.base:
        raise URDFError(f'{robot.where("joint", hip.name)}: parent {hip.parent!r} is not the base {robot.base!r}')
    ankle = robot.frame("ankle" + sfx)
    if ankle.link != knee.child:
        raise URDFError(f'{robot.where("link", ankle.name)}: must be fixed to the calf {knee.child!r}')
    for b, link in (("thigh_brace" + sfx, hip.child), ("calf_brace" + sfx, knee.child)):
        if robot.frame(b).link != link:
            raise URDFError(f'{robot.where("link", b)}: must be fixed to {link!r}')
    ko, an = knee.origin[:2], ankle.position[:2]
    lt, lc = math.hypot(*ko), math.hypot(*an)
    if lt <= 0.0 or lc <= 0.0:
        raise URDFError(f"URDF {robot.source}: zero-length thigh or calf on side {sfx or '(single)'}")
    return _Leg(
        robot.joint_index(hip.name), robot.joint_index(knee.name), hip.origin, ko, an, hip.axis_sign,
        knee.axis_sign, lt, lc, (ko[0] / lt, ko[1] / lt), (an[0] / lc, an[1] / lc),
    )


# --------------------------------------------------------------------- core
class LegPlant:
    """The Exudyn multibody system of a robot (plus human leg, ground, obstacles).

    Parameters
    ----------
    config : LegPlantConfig

    Notes
    -----
    Exudyn coordinates are joint rotations about +z; a URDF joint about -z
    (the knee) has coordinate ``c = -q``. All outputs use the URDF / the
    conventions' signs. Exudyn systems cannot be pickled; :meth:`get_state`
    returns plain arrays.
    """

    def __init__(self, config: LegPlantConfig):
        self.config = cfg = config
        robot = cfg.robot
        n = len(robot.joints)
        self.n = n
        self.legs = tuple(_leg(robot, s) for s in cfg.sides)
        self.sign = np.array([j.axis_sign for j in robot.joints], dtype=float)
        self.effort = np.array([j.effort for j in robot.joints], dtype=float)
        self.human = cfg.human
        if cfg.contact is not None and cfg.human is None:
            raise ParameterError("plant: ground contact needs the human leg (the foot is the human's)")
        q0 = np.array(cfg.q0 if cfg.q0 else [0.0] * n, dtype=float)
        qd0 = np.array(cfg.qd0 if cfg.qd0 else [0.0] * n, dtype=float)
        if q0.shape != (n,) or qd0.shape != (n,):
            raise ParameterError(f"plant {robot.name}: q0 and qd0 need {n} values")

        self.SC = exu.SystemContainer()
        self.mbs = mbs = self.SC.AddSystem()
        g = [0.0, -cfg.gravity, 0.0]
        # ---- one kinematic tree: the robot's links, then (with the human) the human segments as
        # further roots. Same ODE2 layout and arithmetic as two trees, but one object to evaluate
        # per RK stage and one jointForceVector to write per substep.
        eye = np.eye(3)
        coords0, coords0_t = list(self.sign * q0), list(self.sign * qd0)
        parents = [robot.parent_index(j) for j in robot.joints]
        offsets = [list(j.origin) for j in robot.joints]
        inertias = [np.array(robot.links[j.child].inertia) for j in robot.joints]
        coms = [list(robot.links[j.child].com) for j in robot.joints]
        masses = [robot.links[j.child].mass for j in robot.joints]
        if cfg.human is not None:
            hs = cfg.human
            for k, leg in enumerate(self.legs):
                coords0 += [float(q0[leg.hip]), float(-q0[leg.knee])]
                coords0_t += [float(qd0[leg.hip]), float(-qd0[leg.knee])]
                offsets += [list(leg.origin), [0.0, -hs.thigh_length, 0.0]]
                parents += [-1, n + 2 * k]
                coms += [[0.0, -hs.thigh_com, 0.0], [0.0, -hs.shank_com, 0.0]]
                inertias += [eye * hs.thigh_inertia, eye * hs.shank_inertia]
                masses += [hs.thigh_mass, hs.shank_mass]
        nc = len(coords0)
        self.robot_node = mbs.AddNode(
            NodeGenericODE2(
                referenceCoordinates=[0.0] * nc,
                initialCoordinates=coords0,
                initialCoordinates_t=coords0_t,
                numberOfODE2Coordinates=nc,
            )
        )
        self.robot_tree = mbs.AddObject(
            ObjectKinematicTree(
                nodeNumber=self.robot_node,
                jointTypes=[exu.JointType.RevoluteZ] * nc,
                linkParents=parents,
                jointTransformations=exu.Matrix3DList([eye] * nc),
                jointOffsets=exu.Vector3DList(offsets),
                linkInertiasCOM=exu.Matrix3DList(inertias),
                linkCOMs=exu.Vector3DList(coms),
                linkMasses=masses,
                gravity=g,
                jointForceVector=[0.0] * nc,
                visualization={"show": False, "showLinks": False, "showJoints": False, "color": [-1.0] * 4,
                               "graphicsDataList": []},
            )
        )
        ground = mbs.AddNode(NodePointGround())
        m_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        coulomb = cfg.coulomb_friction or tuple(j.friction for j in robot.joints)
        viscous = cfg.viscous_friction or tuple(j.damping for j in robot.joints)
        self.friction_connectors = []
        for i, j in enumerate(robot.joints):
            mc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.robot_node, coordinate=i))
            if coulomb[i] > 0.0 or viscous[i] > 0.0:
                self.friction_connectors.append(
                    mbs.AddObject(
                        CoordinateSpringDamperExt(
                            markerNumbers=[m_ground, mc],
                            dynamicFrictionForce=float(coulomb[i]),
                            viscousFrictionFactor=float(viscous[i]),
                            frictionProportionalZone=float(cfg.friction_velocity),
                            visualization={"show": False, "drawSize": -1.0, "color": [-1.0] * 4},
                        )
                    )
                )
            if cfg.limit_stops:
                lo, hi = sorted((j.axis_sign * j.lower, j.axis_sign * j.upper))
                data = mbs.AddNode(NodeGenericData(initialCoordinates=[0.0, 0.0, 0.0], numberOfDataCoordinates=3))
                mbs.AddObject(
                    CoordinateSpringDamperExt(
                        markerNumbers=[m_ground, mc],
                        nodeNumber=data,
                        useLimitStops=True,
                        limitStopsLower=lo,
                        limitStopsUpper=hi,
                        limitStopsStiffness=float(cfg.limit_stiffness),
                        limitStopsDamping=float(cfg.limit_damping),
                        visualization={"show": False, "drawSize": -1.0, "color": [-1.0] * 4},
                    )
                )

        # ---- human tree and cuffs
        self.brace_local: list[tuple[tuple[float, float], tuple[float, float]]] = []
        # Python lists on the hot path: element access on numpy arrays costs more than the arithmetic
        self.tau_robot: list[float] = [0.0] * n  # applied motor torques, URDF signs
        self.tau_human: list[float] = [0.0] * n  # human torques, Exudyn coordinates of the human tree
        self._motor_c: list[float] = [0.0] * n  # motor torques, Exudyn coordinates
        self._sign_list = self.sign.tolist()
        self._effort_list = self.effort.tolist()
        self.contact = cfg.contact
        self._obstacles = () if cfg.contact is None else tuple(o for o in cfg.contact.obstacles if o.height > 0.0)
        if cfg.contact is not None:  # plain floats for contact_forces (hot path); -mu, v_eps^2: same roundings
            c = cfg.contact
            yg = -c.ground_height
            self._contact_constants = (c.stiffness, c.damping, -c.friction_coefficient,
                                       c.slip_velocity * c.slip_velocity, yg, c.walking_speed)
            self._obstacle_boxes = tuple((o.x, o.length, yg + o.height) for o in self._obstacles)
        if cfg.human is not None:
            self._build_human(q0, qd0)
            self._interaction_constants()
            mbs.SetPreStepUserFunction(self._pre_step)
        mbs.Assemble()

        ss = self.settings = exu.SimulationSettings()
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = 1e12
        ss.timeIntegration.verboseMode = 0
        ss.show.computationTime = False
        ss.show.statistics = False
        ss.timeIntegration.solverType = exu.DynamicSolverType.RK44
        ss.timeIntegration.explicit.computeEndOfStepAccelerations = True
        self.h = cfg.period / cfg.substeps
        ss.timeIntegration.numberOfSteps = cfg.substeps
        ss.timeIntegration.endTime = cfg.period
        self.solver = exu.MainSolverExplicit()
        self.solver.InitializeSolver(mbs, ss)
        self.sd = mbs.systemData
        self._it = self.solver.it  # attribute chains through pybind cost a microsecond each
        self._explicit = ss.timeIntegration.explicit
        # end-of-step accelerations only after the last substep; needs the pre-step function
        self._toggle_end_accelerations = cfg.human is not None and cfg.substeps > 1
        self._t_last_substep = math.inf  # substeps ending after this time turn them on (set per advance)
        self.time = 0.0
        self._t_step_end = 0.0  # end time of the last substep (the next one starts there)
        self._qdd0: np.ndarray | None = None
        self._parts: list | None = None  # cuff and contact terms from end_of_step() at the current state ...
        self._parts_time = 0.0  # ... and time

    # ------------------------------------------------------------ human part
    def _build_human(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        cfg, mbs, hs = self.config, self.mbs, self.config.human
        assert hs is not None
        robot = cfg.robot
        k_c, d_c = float(cfg.cuff_stiffness), float(cfg.cuff_damping)
        self.human_attach = []
        for k, (leg, sfx) in enumerate(zip(self.legs, cfg.sides)):
            dt = cfg.cuff_thigh[k] if cfg.cuff_thigh else -robot.frame("thigh_brace" + sfx).position[1]
            dc = cfg.cuff_calf[k] if cfg.cuff_calf else -robot.frame("calf_brace" + sfx).position[1]
            for d, name, length, pname in (
                (dt, robot.joint("hip" + sfx).child, leg.thigh_length, "cuff_thigh_position" + sfx),
                (dc, robot.joint("knee" + sfx).child, leg.calf_length, "cuff_calf_position" + sfx),
            ):
                if not 0.0 < d <= length:
                    raise URDFError(
                        f'{robot.where("link", name)}: {pname} = {d} m is outside the link (0 .. {length:g} m)'
                    )
            rt = (dt * leg.thigh_axis[0], dt * leg.thigh_axis[1])
            rc = (dc * leg.calf_axis[0], dc * leg.calf_axis[1])
            self.brace_local.append((rt, rc))
            # the human points that coincide with the braces in the initial pose
            q_h, q_k = q0[leg.hip], q0[leg.knee]
            pt, _ = self._robot_point(leg, q_h, q_k, 0.0, 0.0, rt, False)
            pc, _ = self._robot_point(leg, q_h, q_k, 0.0, 0.0, rc, True)
            phi1, phi2 = q_h, q_h - q_k
            at = _rot(-phi1, pt[0] - leg.origin[0], pt[1] - leg.origin[1])
            kx, ky = _rot(phi1, 0.0, -hs.thigh_length)
            ac = _rot(-phi2, pc[0] - leg.origin[0] - kx, pc[1] - leg.origin[1] - ky)
            for a, seg, length, pname in ((at, "thigh", hs.thigh_length, "cuff_thigh_position" + sfx),
                                          (ac, "shank", hs.shank_length, "cuff_calf_position" + sfx)):
                if not 0.0 <= -a[1] <= length + 1e-12:
                    raise ParameterError(
                        f"plant {robot.name}: {pname} puts the cuff at {-a[1]:.4g} m along the human {seg}, "
                        f"outside it (0 .. {length:g} m)"
                    )
            self.human_attach.append((at, ac))

    # -------------------------------------------------------------- geometry
    @staticmethod
    def _robot_point(leg: _Leg, q_h, q_k, qd_h, qd_k, r, on_calf):
        """Position and velocity in H of point r (link frame) on the thigh or calf."""
        phi1 = leg.s_hip * q_h
        w1 = leg.s_hip * qd_h
        ox, oy = leg.origin[0], leg.origin[1]
        if not on_calf:
            dx, dy = _rot(phi1, r[0], r[1])
            return (ox + dx, oy + dy), (-w1 * dy, w1 * dx)
        kx, ky = _rot(phi1, leg.knee_offset[0], leg.knee_offset[1])
        phi2 = phi1 + leg.s_knee * q_k
        w2 = w1 + leg.s_knee * qd_k
        dx, dy = _rot(phi2, r[0], r[1])
        return (ox + kx + dx, oy + ky + dy), (-w1 * ky - w2 * dy, w1 * kx + w2 * dx)

    def _human_point(self, leg: _Leg, c1, c2, w1, w2rel, r, on_shank):
        """Position, velocity in H of point r on the human thigh/shank (Exudyn coordinates)."""
        hs = self.human
        ox, oy = leg.origin[0], leg.origin[1]
        if not on_shank:
            dx, dy = _rot(c1, r[0], r[1])
            return (ox + dx, oy + dy), (-w1 * dy, w1 * dx), (dx, dy), (0.0, 0.0)
        kx, ky = _rot(c1, 0.0, -hs.thigh_length)
        phi2 = c1 + c2
        w2 = w1 + w2rel
        dx, dy = _rot(phi2, r[0], r[1])
        return (ox + kx + dx, oy + ky + dy), (-w1 * ky - w2 * dy, w1 * kx + w2 * dx), (kx + dx, ky + dy), (dx, dy)

    # --------------------------------------------------------------- contact
    def contact_forces(self, px: float, py: float, vx: float, vy: float, t: float):
        """Ground and obstacle forces on the foot point [N] and its clearance [m].

        Parameters
        ----------
        px, py : float
            Foot point in H [m].
        vx, vy : float
            Its velocity [m/s].
        t : float
            Time since the start [s] (the ground's displacement).

        Returns
        -------
        tuple
            ``(grf_x, grf_y, obstacle_fx, obstacle_fy, clearance)``.
        """
        if self.contact is None:
            raise ParameterError("plant: contact_forces() needs a contact model (ContactParameters)")
        k, d, nmu, veps2, yg, speed = self._contact_constants
        sqrt = math.sqrt
        vslip = vx + speed  # foot velocity relative to the ground
        gx = gy = ox = oy = 0.0
        pen = yg - py
        if pen > 0.0:
            gy = k * pen - d * vy
            if gy < 0.0:
                gy = 0.0
            gx = nmu * gy * vslip / sqrt(vslip * vslip + veps2)
        shift = speed * t
        best = math.inf
        clearance = py - yg
        for x_near, length, top in self._obstacle_boxes:
            x0 = x_near - shift
            x1 = x0 + length
            dist = x0 - px if px < x0 else (px - x1 if px > x1 else 0.0)
            if dist < best:
                best = dist
                clearance = py - top
            if dist == 0.0 and py < top and py > yg:
                d_top, d_front, d_back = top - py, px - x0, x1 - px
                if d_top <= d_front and d_top <= d_back:
                    fy = k * d_top - d * vy
                    if fy > 0.0:
                        oy += fy
                        ox += nmu * fy * vslip / sqrt(vslip * vslip + veps2)
                elif d_front <= d_back:
                    fx = -(k * d_front + d * vslip)
                    if fx < 0.0:
                        ox += fx
                        oy += nmu * (-fx) * vy / sqrt(vy * vy + veps2)
                else:
                    fx = k * d_back - d * vslip
                    if fx > 0.0:
                        ox += fx
                        oy += nmu * fx * vy / sqrt(vy * vy + veps2)
        return gx, gy, ox, oy, clearance

    def _interaction_constants(self) -> None:
        """Per-leg constants of the cuff and contact forces, flattened into tuples (hot path)."""
        hs, n = self.human, self.n
        self._icon = []
        for k, leg in enumerate(self.legs):
            (rtx, rty), (rcx, rcy) = self.brace_local[k]
            (atx, aty), (acx, acy) = self.human_attach[k]
            self._icon.append((
                leg.hip, leg.knee, n + 2 * k, n + 2 * k + 1, leg.origin[0], leg.origin[1],
                leg.knee_offset[0], leg.knee_offset[1], rtx, rty, rcx, rcy, atx, aty, acx, acy,
            ))
        self._joint_index = [c[:4] for c in self._icon]
        self._icuff = (float(self.config.cuff_stiffness), float(self.config.cuff_damping), hs.thigh_length,
                       hs.shank_length + hs.foot_offset)

    def _cuff_contact(self, x: list, v: list, t: float, out: list | None) -> list:
        """Cuff and contact generalized forces at state (x, v) (Python floats) and time t [s].

        Returns per leg the terms ``(robot hip, robot knee, human hip, human
        knee, (contact on the human hip, on the human knee), foot point)``
        (Exudyn coordinates; the contact pair is None without contact
        force; the foot point as :meth:`_foot_contact` takes it), which
        :meth:`_joint_forces` adds to the held torques. With
        ``out``, appends per leg ``(F_thigh_x, F_thigh_y, F_calf_x, F_calf_y,
        foot_x, foot_y, contact result, cos a1, sin a1, cos a2, sin a2)``,
        a1 and a2 the robot thigh and calf rotations about +z.
        """
        kc, dc, lh, foot = self._icuff
        cos, sin = math.cos, math.sin
        contact, contact_forces = self.contact, self.contact_forces
        parts = []
        for i1, i2, j1, j2, ox, oy, kx0, ky0, rtx, rty, rcx, rcy, atx, aty, acx, acy in self._icon:
            # robot: Exudyn coordinates are the thigh's absolute and the calf's relative rotation about +z
            a1 = x[i1]
            a2 = a1 + x[i2]
            w1 = v[i1]
            w2 = w1 + v[i2]
            c1, s1, c2, s2 = cos(a1), sin(a1), cos(a2), sin(a2)
            kx, ky = c1 * kx0 - s1 * ky0, s1 * kx0 + c1 * ky0
            tx, ty = c1 * rtx - s1 * rty, s1 * rtx + c1 * rty  # thigh brace - hip
            cx, cy = c2 * rcx - s2 * rcy, s2 * rcx + c2 * rcy  # calf brace - knee
            # human
            b1 = x[j1]
            b2 = b1 + x[j2]
            u1 = v[j1]
            u2 = u1 + v[j2]
            d1, e1, d2, e2 = cos(b1), sin(b1), cos(b2), sin(b2)
            hkx, hky = e1 * lh, -d1 * lh
            htx, hty = d1 * atx - e1 * aty, e1 * atx + d1 * aty
            hcx, hcy = d2 * acx - e2 * acy, e2 * acx + d2 * acy
            # cuff forces on the robot: k (p_h - p_r) + c (v_h - v_r); the hip points cancel
            ftx = kc * (htx - tx) + dc * (w1 * ty - u1 * hty)
            fty = kc * (hty - ty) + dc * (u1 * htx - w1 * tx)
            rx, ry = kx + cx, ky + cy
            hrx, hry = hkx + hcx, hky + hcy
            fcx = kc * (hrx - rx) + dc * (w1 * ky + w2 * cy - u1 * hky - u2 * hcy)
            fcy = kc * (hry - ry) + dc * (u1 * hkx + u2 * hcx - w1 * kx - w2 * cx)
            # foot point on the shank axis
            fx_, fy_ = e2 * foot, -d2 * foot
            frx, fry = hkx + fx_, hky + fy_  # foot point - hip
            px, py = ox + hkx + fx_, oy + hky + fy_
            pvx, pvy = -u1 * hky - u2 * fy_, u1 * hkx + u2 * fx_
            if contact is not None:  # _foot_contact() written out (hot path)
                res = contact_forces(px, py, pvx, pvy, t)
                gx, gy = res[0] + res[2], res[1] + res[3]
                g_contact = None if gx == 0.0 and gy == 0.0 else (frx * gy - fry * gx, fx_ * gy - fy_ * gx)
            else:
                res, g_contact = (0.0, 0.0, 0.0, 0.0, math.nan), None  # no ground: clearance undefined
            if out is not None:
                out.append((ftx, fty, fcx, fcy, px, py, res, c1, s1, c2, s2))
            # generalized forces (e_z x r) . F, r from the joint axis to the point
            parts.append((
                tx * fty - ty * ftx + rx * fcy - ry * fcx, cx * fcy - cy * fcx,
                htx * fty - hty * ftx + hrx * fcy - hry * fcx, hcx * fcy - hcy * fcx, g_contact,
                (frx, fry, fx_, fy_, px, py, pvx, pvy),
            ))
        return parts

    def _foot_contact(self, foot_point: tuple, t: float) -> tuple:
        """Contact result at time t [s] and its generalized forces on the human (None when zero)."""
        rx, ry, fx_, fy_, px, py, vx, vy = foot_point
        res = self.contact_forces(px, py, vx, vy, t)
        gx, gy = res[0] + res[2], res[1] + res[3]
        if gx != 0.0 or gy != 0.0:
            return res, (rx * gy - ry * gx, fx_ * gy - fy_ * gx)
        return res, None

    def _joint_forces(self, parts: list) -> list:
        """The jointForceVector of the tree: held motor and human torques plus the parts of :meth:`_cuff_contact`."""
        f = self._motor_c + self.tau_human
        for (i1, i2, j1, j2), (r1, r2, h1, h2, gc, _) in zip(self._joint_index, parts):
            # same order of operations as summing torque, cuff and contact terms one by one
            f[i1] += r1
            f[i2] += r2
            f[j1] -= h1
            f[j2] -= h2
            if gc is not None:
                f[j1] += gc[0]
                f[j2] += gc[1]
        return f

    def interaction(self, x, v, t: float, out: list | None = None) -> list:
        """Cuff and contact forces at state (x, v) and time t [s].

        Returns the generalized forces on the tree's coordinates (robot
        then human, Exudyn coordinates; held motor and human torques
        included). With ``out``, appends per side the cuff forces on the
        robot in H (thigh x, y, calf x, y) [N], the foot point (x, y) [m],
        the contact result of :meth:`contact_forces` (NaN clearance without
        a contact model) and the cosines and sines of the robot's thigh and
        calf rotations.
        """
        x = x.tolist() if hasattr(x, "tolist") else list(x)
        v = v.tolist() if hasattr(v, "tolist") else list(v)
        return self._joint_forces(self._cuff_contact(x, v, t, out))

    def end_of_step(self) -> tuple[list, list, list, list]:
        """Coordinates, velocities, accelerations (lists) and the :meth:`interaction` rows at the current state.

        The cuff and contact terms are kept for the first substep of the
        next advance, which starts from this state (the torques may still
        change; they are added then).
        """
        sd = self.sd
        x, v = sd.GetODE2Coordinates().tolist(), sd.GetODE2Coordinates_t().tolist()
        if self.time == 0.0:  # before the first step Exudyn has no accelerations yet
            if self._qdd0 is None:
                self._qdd0 = self._initial_accelerations()
            a = self._qdd0.tolist()
        else:
            a = sd.GetODE2Coordinates_tt().tolist()
        rows: list = []
        if self.human is not None:
            self._parts = self._cuff_contact(x, v, self.time, rows)
            self._parts_time = self.time
        return x, v, a, rows

    def _pre_step(self, mbs, t: float) -> bool:
        # Exudyn passes the end time of the step; forces are evaluated at its start and held over it.
        t_start, self._t_step_end = self._t_step_end, t
        parts = self._parts
        if parts is None:
            sd = self.sd
            parts = self._cuff_contact(sd.GetODE2Coordinates().tolist(), sd.GetODE2Coordinates_t().tolist(),
                                       t_start, None)
        else:
            # the state end_of_step() saw: its cuff terms hold; contact depends on time too, and
            # Exudyn's substep time may differ from self.time in the last bit
            self._parts = None
            if self.contact is not None and t_start != self._parts_time:
                parts = [(*p[:4], self._foot_contact(p[5], t_start)[1], p[5]) for p in parts]
        mbs.SetObjectParameter(self.robot_tree, "jointForceVector", self._joint_forces(parts))
        if t > self._t_last_substep:
            # accelerations are an output only at the end of the advance: Exudyn's extra
            # evaluation after every other substep would feed nothing (RK44 recomputes stage 1)
            self._explicit.computeEndOfStepAccelerations = True
        return True

    # -------------------------------------------------------------- stepping
    def set_torques(self, tau_robot, tau_human=None) -> list[float]:
        """Hold motor torques (saturated) [N.m] and human joint torques [N.m] over the next advance.

        Both in URDF/convention signs, robot joint order (human: the robot's
        hip/knee of each side). Returns the applied (saturated) motor torques.
        """
        tau = self.tau_robot
        mc = self._motor_c
        for i, (t, e, s) in enumerate(zip(tau_robot, self._effort_list, self._sign_list)):
            t = float(t)
            t = e if t > e else (-e if t < -e else t)
            tau[i] = t
            mc[i] = s * t
        if self.human is None:
            self.mbs.SetObjectParameter(self.robot_tree, "jointForceVector", mc)
        elif tau_human is not None:
            th = self.tau_human
            for k, leg in enumerate(self.legs):
                th[2 * k] = tau_human[leg.hip]
                th[2 * k + 1] = -tau_human[leg.knee]
        return tau

    def advance(self, dt: float) -> None:
        """Advance the system by dt [s] in RK4 steps of ``period / substeps``."""
        self.advance_to(self.time + dt)

    def advance_to(self, t_end: float) -> None:
        """Advance the system to time t_end [s] since its start (a last shorter step if needed)."""
        self.time = t_end
        self._it.endTime = t_end
        if self._toggle_end_accelerations:
            self._t_last_substep = t_end - 0.5 * self.h
            self._explicit.computeEndOfStepAccelerations = False  # _pre_step turns it on for the last substep
        self.solver.SolveSteps(self.mbs, self.settings)

    def _initial_accelerations(self) -> np.ndarray:
        if self.human is not None:
            f = self.interaction(self.sd.GetODE2Coordinates(), self.sd.GetODE2Coordinates_t(), self.time)
            self.mbs.SetObjectParameter(self.robot_tree, "jointForceVector", f)
        s = self.solver
        s.ComputeMassMatrix(self.mbs)
        m = np.array(s.GetSystemMassMatrix())
        s.ComputeODE2RHS(self.mbs)
        r = np.array(s.GetSystemResidual())[: m.shape[0]]
        return np.linalg.solve(m, r)

    def evaluate(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exudyn's mass matrix [kg.m2] and accelerations [rad/s2] at a robot state.

        For checking the multibody model (robot-only plants): sets the
        state (q [rad], qd [rad/s], URDF signs) without advancing time and
        returns ``(M, qdd)`` in URDF signs, with the torques currently held.
        """
        if self.human is not None:
            raise ParameterError("plant: evaluate() is for the robot-only plant")
        s = self.sign
        self._parts = None
        self.sd.SetODE2Coordinates(list(s * np.asarray(q, float)))
        self.sd.SetODE2Coordinates_t(list(s * np.asarray(qd, float)))
        solver = self.solver
        solver.ComputeMassMatrix(self.mbs)
        m = np.array(solver.GetSystemMassMatrix())
        solver.ComputeODE2RHS(self.mbs)
        r = np.array(solver.GetSystemResidual())[: self.n]
        return s[:, None] * m * s[None, :], s * np.linalg.solve(m, r)

    # ---------------------------------------------------------------- state
    def coordinates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All Exudyn ODE2 coordinates, velocities, accelerations (robot then human)."""
        sd = self.sd
        if self.time == 0.0:  # before the first step Exudyn has no accelerations yet
            if self._qdd0 is None:
                self._qdd0 = self._initial_accelerations()
            return sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t(), self._qdd0
        return sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t(), sd.GetODE2Coordinates_tt()

    def get_state(self):
        """Copy of the full state (plain arrays and floats)."""
        st = self.sd.GetSystemState()
        return ([np.array(a) for a in st], self.time, list(self.tau_robot), list(self.tau_human))

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`."""
        st, t, tr, th = state
        self.sd.SetSystemState([np.array(a) for a in st])
        self.time = t
        self._t_step_end = t
        self._qdd0 = None
        self._parts = None
        self.solver.it.currentTime = t
        self.tau_robot[:] = tr
        self.tau_human[:] = th


# --------------------------------------------------------------- components
_WINTER = winter_segments()  # thigh/shank fractions for a 1.75 m, 75 kg adult


def _plant_ports(robot_name: str, sides: tuple[str, ...], human: bool) -> tuple:
    robot = load_robot(robot_name)
    ports = []
    for sfx in sides:
        for j in ("hip", "knee"):
            ports.append(inp(f"tau_{j}{sfx}", "N.m", 0.0, f"motor torque command, {j}{sfx} (saturated at the effort limit)"))
        if human:
            for j in ("hip", "knee"):
                ports.append(inp(f"tau_human_{j}{sfx}", "N.m", 0.0, f"human muscle torque on the human {j}{sfx}"))
    for sfx in sides:
        for j in ("hip", "knee"):
            ports += [
                out(f"q_{j}{sfx}", "rad", 0.0, f"robot {j}{sfx} angle"),
                out(f"qd_{j}{sfx}", "rad/s", 0.0, f"robot {j}{sfx} velocity"),
                out(f"qdd_{j}{sfx}", "rad/s2", 0.0, f"robot {j}{sfx} acceleration (end of step)"),
                out(f"tau_applied_{j}{sfx}", "N.m", 0.0, f"motor torque applied over the last step, {j}{sfx}"),
            ]
        ports += [
            out(f"ankle_x{sfx}", "m", 0.0, "robot ankle x in the hip frame H"),
            out(f"ankle_y{sfx}", "m", 0.0, "robot ankle y in H"),
            out(f"ankle_vx{sfx}", "m/s", 0.0, "robot ankle velocity x in H"),
            out(f"ankle_vy{sfx}", "m/s", 0.0, "robot ankle velocity y in H"),
        ]
        if human:
            for c in ("thigh", "calf"):
                ports += [
                    out(f"F_cuff_{c}_S_t{sfx}", "N", 0.0, f"{c} cuff force on the robot, sensor frame, along the link"),
                    out(f"F_cuff_{c}_S_n{sfx}", "N", 0.0, f"{c} cuff force on the robot, sensor frame, normal"),
                    out(f"F_cuff_{c}_x{sfx}", "N", 0.0, f"{c} cuff force on the robot, x in H"),
                    out(f"F_cuff_{c}_y{sfx}", "N", 0.0, f"{c} cuff force on the robot, y in H"),
                ]
            ports += [
                out(f"q_human_hip{sfx}", "rad", 0.0, "human thigh angle (hip), conventions' signs"),
                out(f"q_human_knee{sfx}", "rad", 0.0, "human knee angle"),
                out(f"qd_human_hip{sfx}", "rad/s", 0.0, "human hip velocity"),
                out(f"qd_human_knee{sfx}", "rad/s", 0.0, "human knee velocity"),
                out(f"grf_x{sfx}", "N", 0.0, "ground reaction force on the foot, x in H"),
                out(f"grf_y{sfx}", "N", 0.0, "ground reaction force on the foot, y in H"),
                out(f"obstacle_fx{sfx}", "N", 0.0, "obstacle contact force on the foot, x in H"),
                out(f"obstacle_fy{sfx}", "N", 0.0, "obstacle contact force on the foot, y in H"),
                out(f"clearance{sfx}", "m", 0.0, "foot height above the nearest obstacle's top (or the ground)"),
            ]
    ports += [
        par("substeps", "1", 2, "RK4 steps per communication period", min=1, max=1000, type=PortType.INTEGER),
        par("gravity", "m/s2", GRAVITY, "gravitational acceleration (along -y)", min=0.0),
        par("friction_velocity", "rad/s", 0.01, "regularisation velocity of the Coulomb joint friction", min=1e-9),
        par("limit_stops", "1", True, "joint limit stops on", type=PortType.BOOLEAN),
        par("limit_stiffness", "N.m/rad", 3.0e5, "limit-stop stiffness", min=0.0),
        par("limit_damping", "N.m.s/rad", 150.0, "limit-stop damping", min=0.0),
    ]
    for sfx in sides:
        for j in ("hip", "knee"):
            js = robot.joint(j + sfx)
            ports += [
                par(f"coulomb_friction_{j}{sfx}", "N.m", js.friction, f"Coulomb friction, {j}{sfx} (URDF)", min=0.0),
                par(f"viscous_friction_{j}{sfx}", "N.m.s/rad", js.damping, f"viscous friction, {j}{sfx} (URDF)",
                    min=0.0),
                par(f"q0_{j}{sfx}", "rad", 0.0, f"initial {j}{sfx} angle (robot and human)"),
                par(f"qd0_{j}{sfx}", "rad/s", 0.0, f"initial {j}{sfx} velocity (robot and human)"),
            ]
    if human:
        leg0 = _leg(robot, sides[0])
        w = winter_segments(thigh_length=leg0.thigh_length, shank_length=leg0.calf_length)
        ports += [
            par("human_thigh_mass", "kg", w.thigh_mass, "human thigh mass (Winter: 0.100 x 75 kg)", min=1e-9),
            par("human_thigh_length", "m", w.thigh_length, "human hip-knee length (default: robot thigh)", min=1e-9),
            par("human_thigh_com", "m", w.thigh_com, "human thigh COM from the hip (0.433 L)", min=0.0),
            par("human_thigh_inertia", "kg.m2", w.thigh_inertia, "human thigh inertia about its COM", min=1e-12),
            par("human_shank_mass", "kg", w.shank_mass, "human shank+foot mass (0.061 x 75 kg)", min=1e-9),
            par("human_shank_length", "m", w.shank_length, "human knee-ankle length (default: robot calf)", min=1e-9),
            par("human_shank_com", "m", w.shank_com, "human shank+foot COM from the knee (0.606 L)", min=0.0),
            par("human_shank_inertia", "kg.m2", w.shank_inertia, "human shank+foot inertia about its COM", min=1e-12),
            par("human_foot_offset", "m", _WINTER.foot_offset, "ankle to foot contact point (0.039 x 1.75 m)",
                min=0.0),
            par("cuff_stiffness", "N/m", 5000.0, "cuff stiffness (x and y)", min=0.0),
            par("cuff_damping", "N.s/m", 50.0, "cuff damping", min=0.0),
        ]
        for sfx in sides:
            ports += [
                par(f"cuff_thigh_position{sfx}", "m", -robot.frame("thigh_brace" + sfx).position[1],
                    "thigh brace distance from the hip along the link"),
                par(f"cuff_calf_position{sfx}", "m", -robot.frame("calf_brace" + sfx).position[1],
                    "calf brace distance from the knee along the link"),
            ]
        c = ContactParameters()
        ports += [
            par("ground_height", "m", c.ground_height, "ground below the hip"),
            par("walking_speed", "m/s", c.walking_speed, "ground speed in -x (treadmill view)"),
            par("ground_stiffness", "N/m", c.stiffness, "contact normal stiffness", min=0.0),
            par("ground_damping", "N.s/m", c.damping, "contact normal damping", min=0.0),
            par("ground_friction", "1", c.friction_coefficient, "contact Coulomb coefficient", min=0.0),
            par("slip_velocity", "m/s", c.slip_velocity, "friction regularisation velocity", min=1e-9),
        ]
        for i in (1, 2, 3):
            ports += [
                par(f"obstacle_{i}_x", "m", 1.0 * i, f"obstacle {i}: near face x at t = 0"),
                par(f"obstacle_{i}_height", "m", 0.0, f"obstacle {i}: height (0 = none)", min=0.0),
                par(f"obstacle_{i}_length", "m", 0.2, f"obstacle {i}: length along x", min=0.0),
            ]
    return tuple(ports)


class _LegPlantComponent(Component):
    """Shared shell of the plant components (see the subclasses)."""

    ROBOT = "llrr2"
    SIDES: tuple[str, ...] = ("",)
    HUMAN = False
    PERIOD_NS = 1_250_000
    CAN_SAVE_STATE = True

    def _config(self) -> LegPlantConfig:
        p, robot, sides = self.p, load_robot(self.ROBOT), self.SIDES
        names = [j.name for j in robot.joints]
        per = lambda key: tuple(float(p[f"{key}_{n}"]) for n in names)  # noqa: E731
        human = contact = None
        cuff_t = cuff_c = ()
        if self.HUMAN:
            human = HumanSegments(
                p["human_thigh_mass"], p["human_thigh_length"], p["human_thigh_com"], p["human_thigh_inertia"],
                p["human_shank_mass"], p["human_shank_length"], p["human_shank_com"], p["human_shank_inertia"],
                p["human_foot_offset"],
            )
            cuff_t = tuple(float(p[f"cuff_thigh_position{s}"]) for s in sides)
            cuff_c = tuple(float(p[f"cuff_calf_position{s}"]) for s in sides)
            obstacles = tuple(
                Obstacle(p[f"obstacle_{i}_x"], p[f"obstacle_{i}_height"], p[f"obstacle_{i}_length"]) for i in (1, 2, 3)
            )
            contact = ContactParameters(
                p["ground_height"], p["walking_speed"], p["ground_stiffness"], p["ground_damping"],
                p["ground_friction"], p["slip_velocity"], obstacles,
            )
        return LegPlantConfig(
            robot=robot, sides=sides, period=self.period_ns * 1e-9, substeps=int(p["substeps"]),
            gravity=float(p["gravity"]), coulomb_friction=per("coulomb_friction"),
            viscous_friction=per("viscous_friction"), friction_velocity=float(p["friction_velocity"]),
            limit_stops=bool(p["limit_stops"]), limit_stiffness=float(p["limit_stiffness"]),
            limit_damping=float(p["limit_damping"]), q0=per("q0"), qd0=per("qd0"), human=human,
            cuff_stiffness=float(p.get("cuff_stiffness", 0.0)), cuff_damping=float(p.get("cuff_damping", 0.0)),
            cuff_thigh=cuff_t, cuff_calf=cuff_c, contact=contact,
        )

    def _initialize(self, start_ns: int) -> None:
        self.plant = plant = LegPlant(self._config())
        self._start_ns = start_ns
        n = plant.n
        names = [j.name for j in plant.config.robot.joints]
        ii = self.input_index
        self._tau_idx = [ii[f"tau_{nm}"] for nm in names]
        self._tau_h_idx = [ii[f"tau_human_{nm}"] for nm in names] if self.HUMAN else []
        oi = self.output_index
        self._y_joint = [(oi[f"q_{nm}"], oi[f"qd_{nm}"], oi[f"qdd_{nm}"], oi[f"tau_applied_{nm}"]) for nm in names]
        self._y_leg = [
            (leg.hip, leg.knee, leg.origin[0], leg.origin[1], *leg.knee_offset, *leg.ankle, *leg.thigh_axis,
             *leg.calf_axis, oi[f"ankle_x{s}"])
            for leg, s in zip(plant.legs, self.SIDES)
        ]
        if self.HUMAN:
            self._y_human = [oi[f"F_cuff_thigh_S_t{s}"] for s in self.SIDES]
            self._y_hq = [oi[f"q_human_hip{s}"] for s in self.SIDES]
            self._y_contact = [oi[f"grf_x{s}"] for s in self.SIDES]
        self._read_inputs()
        self._write_outputs()

    def _read_inputs(self) -> None:
        u = self.u
        tau = [u[k] for k in self._tau_idx]
        if self.HUMAN:
            self.plant.set_torques(tau, [u[k] for k in self._tau_h_idx])
        else:
            self.plant.set_torques(tau)

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._read_inputs()
        # time from integer nanoseconds: no drift from summing float steps
        self.plant.advance_to((t_ns + dt_ns - self._start_ns) * 1e-9)
        self._write_outputs()

    def _write_outputs(self) -> None:
        plant, y = self.plant, self.y
        x, v, a, rows = plant.end_of_step()
        sign, tau = plant._sign_list, plant.tau_robot
        for i, (iq, iqd, iqdd, it) in enumerate(self._y_joint):
            s = sign[i]
            y[iq] = s * x[i]
            y[iqd] = s * v[i]
            y[iqdd] = s * a[i]
            y[it] = tau[i]
        cos, sin = math.cos, math.sin
        for k, (ih, ik, ox, oy, kx0, ky0, ax0, ay0, ttx, tty, ctx, cty, j) in enumerate(self._y_leg):
            # Exudyn coordinates are the absolute link rotations about +z (thigh) and relative (calf)
            a1, w1 = x[ih], v[ih]
            a2, w2 = a1 + x[ik], w1 + v[ik]
            if rows:
                ftx, fty, fcx, fcy, _, _, contact, c1, s1, c2, s2 = rows[k]  # cos, sin of the same angles
            else:
                c1, s1, c2, s2 = cos(a1), sin(a1), cos(a2), sin(a2)
            kx, ky = c1 * kx0 - s1 * ky0, s1 * kx0 + c1 * ky0
            dx, dy = c2 * ax0 - s2 * ay0, s2 * ax0 + c2 * ay0
            y[j] = ox + kx + dx
            y[j + 1] = oy + ky + dy
            y[j + 2] = -w1 * ky - w2 * dy
            y[j + 3] = w1 * kx + w2 * dx
            if not rows:
                continue
            # sensor frames: t along the link (distal), n = t turned +90 deg
            j = self._y_human[k]
            tx, ty = c1 * ttx - s1 * tty, s1 * ttx + c1 * tty
            y[j], y[j + 1], y[j + 2], y[j + 3] = ftx * tx + fty * ty, -ftx * ty + fty * tx, ftx, fty
            tx, ty = c2 * ctx - s2 * cty, s2 * ctx + c2 * cty
            y[j + 4], y[j + 5], y[j + 6], y[j + 7] = fcx * tx + fcy * ty, -fcx * ty + fcy * tx, fcx, fcy
            j, m = self._y_hq[k], plant.n + 2 * k
            y[j], y[j + 1] = x[m], -x[m + 1]
            y[j + 2], y[j + 3] = v[m], -v[m + 1]
            j = self._y_contact[k]
            y[j], y[j + 1], y[j + 2], y[j + 3], y[j + 4] = contact

    def _terminate(self) -> None:
        plant = getattr(self, "plant", None)
        if plant is not None:
            plant.mbs.SetPreStepUserFunction(0)  # drop the reference cycle plant -> mbs -> plant
            self.plant = None

    def _get_state(self):
        return self.plant.get_state()

    def _set_state(self, state) -> None:
        self.plant.set_state(state)


_PORTS_DOC = """
    No output has direct feedthrough: every output is a function of the
    state at the end of the step; ``tau_applied_*`` is the saturated torque
    that was held over the step just taken. After ``initialize`` the outputs
    are those of the initial state (``qdd`` with the start inputs).

    Ports
    -----
    tau_hip{s}, tau_knee{s} : input [N.m]
        Motor torque commands, saturated at the URDF effort limits.{hin}
    q_hip{s}, q_knee{s} : output [rad]
    qd_hip{s}, qd_knee{s} : output [rad/s]
    qdd_hip{s}, qdd_knee{s} : output [rad/s2]
        Accelerations at the end of the step.
    tau_applied_hip{s}, tau_applied_knee{s} : output [N.m]
        Saturated motor torques applied over the last step.
    ankle_x{s}, ankle_y{s} : output [m]
    ankle_vx{s}, ankle_vy{s} : output [m/s]
        Robot ankle in the hip frame H.{hout}
    substeps : parameter [1]
        RK4 steps per period (default 2: 625 us).
    gravity : parameter [m/s2]
    friction_velocity : parameter [rad/s]
        Coulomb friction regularisation.
    limit_stops : parameter [1]
        Boolean; limit_stiffness [N.m/rad], limit_damping [N.m.s/rad].
    coulomb_friction_<joint>, viscous_friction_<joint> : parameter [N.m], [N.m.s/rad]
        Defaults from the URDF <dynamics>.
    q0_<joint>, qd0_<joint> : parameter [rad], [rad/s]
        Initial state of robot (and human).{hpar}
"""

_HUMAN_IN = """
    tau_human_hip{s}, tau_human_knee{s} : input [N.m]
        Human muscle torques on the human segments."""

_HUMAN_OUT = """
    F_cuff_thigh_S_t{s}, F_cuff_thigh_S_n{s}, F_cuff_calf_S_t{s}, F_cuff_calf_S_n{s} : output [N]
        Cuff forces on the robot in the sensor frames (t along the link, n normal).
    F_cuff_thigh_x{s}, F_cuff_thigh_y{s}, F_cuff_calf_x{s}, F_cuff_calf_y{s} : output [N]
        The same forces in H.
    q_human_hip{s}, q_human_knee{s} : output [rad]
    qd_human_hip{s}, qd_human_knee{s} : output [rad/s]
        Human segment angles and velocities.
    grf_x{s}, grf_y{s} : output [N]
        Ground reaction on the foot.
    obstacle_fx{s}, obstacle_fy{s} : output [N]
        Obstacle contact force on the foot.
    clearance{s} : output [m]
        Foot above the nearest obstacle's top (module docstring)."""

_HUMAN_PAR = """
    human_thigh_mass, human_shank_mass : parameter [kg]
        Winter's 0.100 and 0.061 (shank+foot) of 75 kg.
    human_thigh_length, human_shank_length : parameter [m]
        Default: the robot's link lengths (joints aligned).
    human_thigh_com, human_shank_com : parameter [m]
        From the proximal joint (0.433 L, 0.606 L).
    human_thigh_inertia, human_shank_inertia : parameter [kg.m2]
        About the COM (radii of gyration 0.323 L, 0.416 L).
    human_foot_offset : parameter [m]
        Ankle to foot contact point.
    cuff_stiffness : parameter [N/m]
    cuff_damping : parameter [N.s/m]
    cuff_thigh_position{s}, cuff_calf_position{s} : parameter [m]
        Brace distance from the proximal joint; outside the link is an error.
    ground_height : parameter [m]
    walking_speed : parameter [m/s]
    ground_stiffness : parameter [N/m]
    ground_damping : parameter [N.s/m]
    ground_friction : parameter [1]
    slip_velocity : parameter [m/s]
    obstacle_<i>_x, obstacle_<i>_height, obstacle_<i>_length : parameter [m]
        i = 1, 2, 3; height 0 = no obstacle."""


def _doc(summary: str, sides: str, human: bool) -> str:
    return summary + _PORTS_DOC.format(
        s=sides,
        hin=_HUMAN_IN.format(s=sides) if human else "",
        hout=_HUMAN_OUT.format(s=sides) if human else "",
        hpar=_HUMAN_PAR.format(s=sides) if human else "",
    )


class LLRR2Plant(_LegPlantComponent):
    ROBOT, SIDES, HUMAN = "llrr2", ("",), False
    PORTS = _plant_ports("llrr2", ("",), False)


class LLRR2HumanPlant(_LegPlantComponent):
    ROBOT, SIDES, HUMAN = "llrr2", ("",), True
    PORTS = _plant_ports("llrr2", ("",), True)


class WLLRR4Plant(_LegPlantComponent):
    ROBOT, SIDES, HUMAN = "wllrr4", ("_l", "_r"), False
    PORTS = _plant_ports("wllrr4", ("_l", "_r"), False)


class WLLRR4HumanPlant(_LegPlantComponent):
    ROBOT, SIDES, HUMAN = "wllrr4", ("_l", "_r"), True
    PORTS = _plant_ports("wllrr4", ("_l", "_r"), True)


LLRR2Plant.__doc__ = _doc("The llrr2 robot alone (2 joints), Exudyn, from llrr2.urdf.\n", "", False)
LLRR2HumanPlant.__doc__ = _doc(
    "The llrr2 robot with the human leg, cuffs, ground and obstacles (Exudyn).\n", "", True
)
WLLRR4Plant.__doc__ = _doc("The bilateral wllrr4 robot alone (4 joints), Exudyn; side suffix _l/_r.\n", "_l/_r", False)
WLLRR4HumanPlant.__doc__ = _doc(
    "The wllrr4 robot with both human legs, cuffs, ground and obstacles (Exudyn); side suffix _l/_r.\n", "_l/_r", True
)
