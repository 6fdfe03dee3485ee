"""The plant core: one Exudyn multibody system of robot, human leg, cuffs, ground and obstacles (see fmus.plant)."""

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

from cosim.errors import ParameterError

from ..robots import RobotDescription, URDFError
from .params import LegPlantConfig

__all__ = ["LegPlant"]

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
        cfg, hs = self.config, self.config.human
        assert hs is not None
        robot = cfg.robot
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
