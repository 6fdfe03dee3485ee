"""The plant components: LLRR2Plant, LLRR2HumanPlant, WLLRR4Plant, WLLRR4HumanPlant over the LegPlant core."""

from __future__ import annotations

import math

from cosim.component import Component

from ..robots import load_robot
from .model import LegPlant
from .params import ContactParameters, LegPlantConfig, Obstacle, person_segments
from .ports import _doc, _plant_ports

__all__ = ["LLRR2Plant", "LLRR2HumanPlant", "WLLRR4Plant", "WLLRR4HumanPlant"]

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
            human = person_segments(
                int(p["human_subject"]), float(p["human_height"]), float(p["human_mass"]),
                float(p["human_thigh_length"]) or None, float(p["human_shank_length"]) or None,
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
