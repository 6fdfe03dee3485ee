"""Robot descriptions (URDF) and their loading and validation.

One URDF per robot is the single source for the Exudyn plant
(:mod:`fmus.plant`) and the controllers' Pinocchio model
(:mod:`controllers.rigid_model`):

* ``llrr2.urdf``: the 2-DoF hip/knee robot of the HTDA paper;
* ``wllrr4.urdf``: the bilateral 4-joint exoskeleton of the TD-MACCS paper.

:func:`two_link_data` reads one leg of a robot as the link data of the
analytic two-link model (:class:`controllers.twolink.TwoLinkParameters`), so
the controllers and the component defaults take the link masses, lengths,
centres of mass and inertias from the URDF instead of retyping them.

:func:`load_robot` parses and validates a file into a
:class:`RobotDescription` (planar chains of revolute joints about +-z, fixed
frames for braces and ankles). Every problem raises :class:`URDFError`, a
:class:`cosim.errors.ParameterError`, whose message names the file and the
element, e.g. ``URDF llrr2.urdf: <link name="calf">: mass 0 must be
positive``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from decimal import Decimal
from functools import lru_cache
from pathlib import Path

from controllers.twolink import TwoLinkParameters
from cosim.errors import ParameterError

__all__ = [
    "URDFError",
    "LinkSpec",
    "JointSpec",
    "FrameSpec",
    "RobotDescription",
    "ROBOT_DIR",
    "urdf_path",
    "urdf_text",
    "parse_urdf",
    "load_robot",
    "two_link_data",
]

ROBOT_DIR = Path(__file__).resolve().parent


class URDFError(ParameterError):
    """A URDF file is malformed or describes an invalid robot."""


@dataclass(frozen=True)
class LinkSpec:
    """A moving link.

    Parameters
    ----------
    name : str
        Link name.
    mass : float
        Mass [kg].
    com : tuple of float
        Centre of mass in the link frame [m] (x, y, z).
    inertia : tuple of tuple of float
        Inertia tensor about the COM in the link frame [kg.m2] (3x3).
    """

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]

    @property
    def izz(self) -> float:
        """Moment of inertia about the COM about z [kg.m2]."""
        return self.inertia[2][2]


@dataclass(frozen=True)
class JointSpec:
    """An actuated revolute joint about +z or -z.

    Parameters
    ----------
    name : str
        Joint name.
    parent, child : str
        Parent and child link names.
    origin : tuple of float
        Joint origin in the parent link frame [m].
    axis_sign : int
        +1 for an axis along +z, -1 along -z.
    lower, upper : float
        Joint range [rad].
    effort : float
        Motor torque limit [N.m].
    velocity : float
        Velocity limit [rad/s].
    damping : float
        Viscous friction [N.m.s/rad].
    friction : float
        Coulomb friction [N.m].
    """

    name: str
    parent: str
    child: str
    origin: tuple[float, float, float]
    axis_sign: int
    lower: float
    upper: float
    effort: float
    velocity: float
    damping: float
    friction: float


@dataclass(frozen=True)
class FrameSpec:
    """A fixed frame (brace, ankle) on a moving link.

    Parameters
    ----------
    name : str
        Frame (child link) name.
    link : str
        The moving link it is fixed to.
    position : tuple of float
        Position in that link's frame [m].
    """

    name: str
    link: str
    position: tuple[float, float, float]


@dataclass(frozen=True)
class RobotDescription:
    """A validated planar robot: a base link, revolute joints, fixed frames.

    Parameters
    ----------
    name : str
        Robot name (``<robot name=...>``).
    source : str
        File name (or ``<string>``) used in every message.
    urdf : str
        The URDF text (what Pinocchio parses).
    base : str
        Root link (the hip frame H).
    joints : tuple of JointSpec
        Revolute joints in file order; parents come before children.
    links : dict
        Moving link name -> :class:`LinkSpec`.
    frames : dict
        Fixed frame name -> :class:`FrameSpec` (resolved to a moving link).
    """

    name: str
    source: str
    urdf: str
    base: str
    joints: tuple[JointSpec, ...]
    links: dict
    frames: dict

    def where(self, kind: str, name: str) -> str:
        """Message prefix naming the file and an element."""
        return f'URDF {self.source}: <{kind} name="{name}">'

    def joint(self, name: str) -> JointSpec:
        """The revolute joint ``name``; an error names the file and the known joints."""
        for j in self.joints:
            if j.name == name:
                return j
        known = ", ".join(j.name for j in self.joints)
        raise URDFError(f"URDF {self.source}: no revolute joint {name!r} (known: {known})")

    def frame(self, name: str) -> FrameSpec:
        """The fixed frame ``name``; an error names the file and the known frames."""
        try:
            return self.frames[name]
        except KeyError:
            known = ", ".join(self.frames) or "(none)"
            raise URDFError(f"URDF {self.source}: no link/frame {name!r} (known frames: {known})") from None

    def joint_index(self, name: str) -> int:
        """Position of joint ``name`` in :attr:`joints`."""
        return self.joints.index(self.joint(name))

    def parent_index(self, joint: JointSpec) -> int:
        """Index of the joint that moves ``joint``'s parent link, -1 for the base."""
        for i, j in enumerate(self.joints):
            if j.child == joint.parent:
                return i
        return -1

    def link_length(self, link: str) -> float:
        """Length of a link [m]: distance from its joint to its farthest child joint or frame."""
        ends = [j.origin for j in self.joints if j.parent == link]
        ends += [f.position for f in self.frames.values() if f.link == link and f.name not in self._braces()]
        if not ends:
            raise URDFError(f"URDF {self.source}: link {link!r} has no child joint or end frame to give its length")
        return max(math.hypot(p[0], p[1]) for p in ends)

    def _braces(self) -> set[str]:
        return {n for n in self.frames if "brace" in n}


def urdf_path(robot: str) -> Path:
    """Path of a shipped robot's URDF (``llrr2``, ``wllrr4``) or of a given file."""
    p = Path(robot)
    if p.suffix == ".urdf":
        return p
    q = ROBOT_DIR / f"{robot}.urdf"
    if not q.exists():
        known = ", ".join(sorted(f.stem for f in ROBOT_DIR.glob("*.urdf")))
        raise URDFError(f"no robot {robot!r}; known robots: {known}")
    return q


def urdf_text(robot: str) -> str:
    """The URDF text of a shipped robot or a file."""
    p = urdf_path(robot)
    try:
        return p.read_text()
    except OSError as exc:
        raise URDFError(f"URDF {p}: cannot read ({exc})") from exc


def load_robot(robot: str) -> RobotDescription:
    """Load and validate a shipped robot (``llrr2``, ``wllrr4``) or a URDF file path."""
    p = urdf_path(robot)
    return parse_urdf(urdf_text(robot), source=p.name)


def _floats(text: str | None, n: int, where: str, attr: str, default: str | None = None) -> tuple[float, ...]:
    if text is None:
        if default is None:
            raise URDFError(f"{where}: missing attribute {attr}")
        text = default
    try:
        vals = tuple(float(v) for v in text.split())
    except ValueError:
        raise URDFError(f"{where}: {attr}={text!r} is not {n} numbers") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise URDFError(f"{where}: {attr}={text!r} is not {n} finite numbers")
    return vals


def _float_attr(el: ET.Element | None, attr: str, where: str, default: float | None = None) -> float:
    text = None if el is None else el.get(attr)
    if text is None:
        if default is None:
            raise URDFError(f"{where}: missing {attr}")
        return default
    return _floats(text, 1, where, attr)[0]


def _origin(el: ET.Element, where: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    o = el.find("origin")
    if o is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    return (_floats(o.get("xyz"), 3, where, "origin xyz", "0 0 0"), _floats(o.get("rpy"), 3, where, "origin rpy", "0 0 0"))


def parse_urdf(text: str, source: str = "<string>") -> RobotDescription:
    """Parse and validate URDF text.

    Parameters
    ----------
    text : str
        URDF XML.
    source : str
        Name used in messages (the file name).

    Returns
    -------
    RobotDescription

    Raises
    ------
    URDFError
        Malformed XML, unknown parent/child links, a moving link without a
        positive mass or with an inertia that is not positive definite, joint
        limits with lower > upper, a non-planar joint, a non-positive effort.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"URDF {source}: malformed XML ({exc})") from exc
    if root.tag != "robot":
        raise URDFError(f"URDF {source}: root element is <{root.tag}>, expected <robot>")
    robot_name = root.get("name") or "(unnamed)"

    link_elements: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise URDFError(f"URDF {source}: a <link> has no name")
        if name in link_elements:
            raise URDFError(f'URDF {source}: <link name="{name}"> is defined twice')
        link_elements[name] = el

    revolute: list[JointSpec] = []
    fixed: list[tuple[str, str, str, tuple[float, ...]]] = []
    children: set[str] = set()
    for el in root.findall("joint"):
        name = el.get("name")
        if not name:
            raise URDFError(f"URDF {source}: a <joint> has no name")
        where = f'URDF {source}: <joint name="{name}">'
        jtype = el.get("type")
        pe, ce = el.find("parent"), el.find("child")
        parent = None if pe is None else pe.get("link")
        child = None if ce is None else ce.get("link")
        if not parent or not child:
            raise URDFError(f"{where}: needs <parent link=...> and <child link=...>")
        for role, ln in (("parent", parent), ("child", child)):
            if ln not in link_elements:
                raise URDFError(f"{where}: {role} link {ln!r} is not defined")
        if child in children:
            raise URDFError(f"{where}: link {child!r} has two parent joints")
        children.add(child)
        xyz, rpy = _origin(el, where)
        if any(abs(a) > 1e-12 for a in rpy):
            raise URDFError(f"{where}: origin rpy={rpy} not supported (planar robots need rpy 0 0 0)")
        if jtype == "fixed":
            fixed.append((name, parent, child, xyz))
            continue
        if jtype != "revolute":
            raise URDFError(f"{where}: type {jtype!r} not supported (revolute or fixed)")
        axis = _floats(None if el.find("axis") is None else el.find("axis").get("xyz"), 3, where, "axis xyz", "1 0 0")
        if abs(axis[0]) > 1e-12 or abs(axis[1]) > 1e-12 or abs(abs(axis[2]) - 1.0) > 1e-12:
            raise URDFError(f"{where}: axis {axis} must be 0 0 1 or 0 0 -1 (sagittal plane)")
        lim = el.find("limit")
        if lim is None:
            raise URDFError(f"{where}: revolute joint needs a <limit>")
        lower = _float_attr(lim, "lower", f"{where} <limit>")
        upper = _float_attr(lim, "upper", f"{where} <limit>")
        if lower > upper:
            raise URDFError(f"{where} <limit>: lower {lower} > upper {upper}")
        effort = _float_attr(lim, "effort", f"{where} <limit>")
        if effort <= 0.0:
            raise URDFError(f"{where} <limit>: effort {effort} must be positive")
        velocity = _float_attr(lim, "velocity", f"{where} <limit>")
        if velocity <= 0.0:
            raise URDFError(f"{where} <limit>: velocity {velocity} must be positive")
        dyn = el.find("dynamics")
        damping = _float_attr(dyn, "damping", f"{where} <dynamics>", 0.0)
        friction = _float_attr(dyn, "friction", f"{where} <dynamics>", 0.0)
        if damping < 0.0 or friction < 0.0:
            raise URDFError(f"{where} <dynamics>: damping {damping} and friction {friction} must be >= 0")
        revolute.append(
            JointSpec(name, parent, child, xyz, int(round(axis[2])), lower, upper, effort, velocity, damping, friction)
        )

    roots = [n for n in link_elements if n not in children]
    if len(roots) != 1:
        raise URDFError(f"URDF {source}: expected one root link, found {roots}")
    base = roots[0]
    moving = {j.child for j in revolute}
    # a revolute joint may hang below fixed links: resolve each parent to its moving link
    fixed_parent = {c: p for (_, p, c, _) in fixed}
    fixed_offset = {c: x for (_, _, c, x) in fixed}

    def moving_ancestor(link: str) -> tuple[str, tuple[float, float, float]]:
        off = (0.0, 0.0, 0.0)
        while link not in moving and link != base:
            x = fixed_offset[link]
            off = (off[0] + x[0], off[1] + x[1], off[2] + x[2])
            link = fixed_parent[link]
        return link, off

    resolved = []
    for j in revolute:
        anc, off = moving_ancestor(j.parent)
        origin = (off[0] + j.origin[0], off[1] + j.origin[1], off[2] + j.origin[2])
        resolved.append(JointSpec(j.name, anc, j.child, origin, j.axis_sign, j.lower, j.upper, j.effort,
                                  j.velocity, j.damping, j.friction))
    # parents before children (the kinematic tree needs p_i < i), file order otherwise
    ordered: list[JointSpec] = []
    placed = {base}
    while len(ordered) < len(resolved):
        for j in resolved:
            if j not in ordered and j.parent in placed:
                ordered.append(j)
                placed.add(j.child)
                break
        else:  # pragma: no cover - cycles are excluded by the single-parent rule
            raise URDFError(f"URDF {source}: joints do not connect to the root link {base!r}")

    links: dict[str, LinkSpec] = {}
    for name in moving:
        el = link_elements[name]
        where = f'URDF {source}: <link name="{name}">'
        inert = el.find("inertial")
        if inert is None:
            raise URDFError(f"{where}: a moving link needs an <inertial>")
        mass = _float_attr(inert.find("mass"), "value", f"{where} <mass>")
        if mass <= 0.0:
            raise URDFError(f"{where}: mass {mass} must be positive")
        com, crpy = _origin(inert, where)
        if any(abs(a) > 1e-12 for a in crpy):
            raise URDFError(f"{where}: inertial origin rpy must be 0 0 0")
        ie = inert.find("inertia")
        if ie is None:
            raise URDFError(f"{where}: <inertial> needs an <inertia>")
        v = {k: _float_attr(ie, k, f"{where} <inertia>", 0.0 if k in ("ixy", "ixz", "iyz") else None)
             for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = ((v["ixx"], v["ixy"], v["ixz"]), (v["ixy"], v["iyy"], v["iyz"]), (v["ixz"], v["iyz"], v["izz"]))
        if not _positive_definite(tensor):
            raise URDFError(f"{where}: inertia {v} must be positive definite (ixx, iyy, izz > 0)")
        links[name] = LinkSpec(name, mass, com, tensor)  # type: ignore[arg-type]

    frames: dict[str, FrameSpec] = {}
    for (_, _, child, _) in fixed:
        anc, off = moving_ancestor(child)
        if anc == base:
            continue
        frames[child] = FrameSpec(child, anc, off)

    return RobotDescription(robot_name, source, text, base, tuple(ordered), links, frames)


def _positive_definite(t) -> bool:
    a, b, c = t[0][0], t[1][1], t[2][2]
    d1 = a
    d2 = a * b - t[0][1] ** 2
    d3 = (
        a * (b * c - t[1][2] ** 2)
        - t[0][1] * (t[0][1] * c - t[1][2] * t[0][2])
        + t[0][2] * (t[0][1] * t[1][2] - b * t[0][2])
    )
    return d1 > 0.0 and d2 > 0.0 and d3 > 0.0


def _joint_inertia(izz: float, mass: float, com: float) -> float:
    # izz + m c^2 in exact decimal arithmetic on the numbers as written (the
    # shortest repr of each double), rounded once: the URDF stores the COM
    # inertia I - m c^2 of a table's I about the joint, and this gives the
    # table's I back exactly (0.029218112 + 2.582 * 0.328^2 = 0.307, where
    # binary floating point gives 0.30700000000000005)
    return float(Decimal(repr(izz)) + Decimal(repr(mass)) * Decimal(repr(com)) ** 2)


@lru_cache(maxsize=16)
def two_link_data(robot: str = "llrr2", side: str = "") -> TwoLinkParameters:
    """One leg of a robot as the link data of the analytic two-link model.

    Parameters
    ----------
    robot : str
        Shipped robot name (``llrr2``, ``wllrr4``) or URDF file path.
    side : str
        Joint-name suffix of the leg: ``""`` for llrr2, ``"_l"`` or ``"_r"``
        for wllrr4.

    Returns
    -------
    controllers.twolink.TwoLinkParameters
        ``m1, m2`` [kg] the thigh and calf link masses; ``L1`` [m] the hip-knee
        distance (knee joint origin), ``L2`` [m] the knee-ankle distance (the
        ``ankle`` frame); ``lc1, lc2`` [m] the centres of mass along the
        links from the proximal joints; ``I1, I2`` [kg.m2] the link inertias
        about the proximal joints (``inertia_about="joint"``), the URDF's
        ``izz`` about the centre of mass moved by ``m lc^2``; gravity the
        model's default. For llrr2 these are Zhou 2021, Table I.

    Raises
    ------
    URDFError
        The robot has no hip/knee joints and ankle frame of that side, the
        knee does not hang from the thigh, or a centre of mass lies off its
        link's axis (the two-link model has none off the axis).
    """
    r = load_robot(robot)
    hip, knee = r.joint("hip" + side), r.joint("knee" + side)
    if hip.parent != r.base:
        raise URDFError(f'{r.where("joint", hip.name)}: parent {hip.parent!r} is not the base {r.base!r}')
    if knee.parent != hip.child:
        raise URDFError(f'{r.where("joint", knee.name)}: parent {knee.parent!r} is not the thigh {hip.child!r}')
    ankle = r.frame("ankle" + side)
    if ankle.link != knee.child:
        raise URDFError(f'{r.where("link", ankle.name)}: must be fixed to the calf {knee.child!r}')
    data = []
    for link, end in ((hip.child, knee.origin), (knee.child, ankle.position)):
        length = math.hypot(end[0], end[1])
        if not length > 0.0:
            raise URDFError(f'{r.where("link", link)}: zero length (its distal joint or frame is at its origin)')
        ux, uy = end[0] / length, end[1] / length
        spec = r.links[link]
        along = spec.com[0] * ux + spec.com[1] * uy
        off = spec.com[0] * uy - spec.com[1] * ux
        if abs(off) > 1e-9 * length:
            raise URDFError(
                f'{r.where("link", link)}: centre of mass {spec.com[:2]} m is {off:.6g} m off the link axis '
                "(the two-link model needs it on the axis)"
            )
        data.append((spec.mass, length, along, _joint_inertia(spec.izz, spec.mass, along)))
    (m1, l1, c1, i1), (m2, l2, c2, i2) = data
    try:
        return TwoLinkParameters(m1=m1, m2=m2, L1=l1, L2=l2, lc1=c1, lc2=c2, I1=i1, I2=i2, inertia_about="joint")
    except ValueError as exc:
        raise URDFError(f"URDF {r.source}: two-link data of side {side or '(single)'}: {exc}") from exc
