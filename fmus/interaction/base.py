"""What the interaction-layer components share: the 80 Hz period, joint and task port sets, the deviation shell."""

from __future__ import annotations

import numpy as np

from controllers.errors import ControllerParameterError
from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import PortType, inp, out, par

__all__ = ["INTERACTION_PERIOD_NS"]

INTERACTION_PERIOD_NS = 12_500_000  # 80 Hz

# Both interfaces name their groups by role, so that one shell serves them:
# inputs interaction, reference, reference_rate; outputs desired, desired_rate, deformation.
_JOINT_IO = (
    inp("tau_int_hip", "N.m", 0.0, "interaction torque at the hip (cuff sensors)", group="interaction"),
    inp("tau_int_knee", "N.m", 0.0, "interaction torque at the knee (cuff sensors)", group="interaction"),
    inp("q_ref_hip", "rad", 0.0, "reference hip angle", group="reference"),
    inp("q_ref_knee", "rad", 0.0, "reference knee angle", group="reference"),
    inp("qd_ref_hip", "rad/s", 0.0, "reference hip velocity", group="reference_rate"),
    inp("qd_ref_knee", "rad/s", 0.0, "reference knee velocity", group="reference_rate"),
    out("q_d_hip", "rad", 0.0, "desired (deformed) hip angle", group="desired"),
    out("q_d_knee", "rad", 0.0, "desired (deformed) knee angle", group="desired"),
    out("qd_d_hip", "rad/s", 0.0, "desired hip velocity", group="desired_rate"),
    out("qd_d_knee", "rad/s", 0.0, "desired knee velocity", group="desired_rate"),
    out("deformation_hip", "rad", 0.0, "desired minus reference hip angle", group="deformation"),
    out("deformation_knee", "rad", 0.0, "desired minus reference knee angle", group="deformation"),
)
# channel by channel: a group-to-group entry would make each output depend on both channels
_JOINT_FEEDTHROUGH = {
    "q_d_hip": ("q_ref_hip",),
    "q_d_knee": ("q_ref_knee",),
    "qd_d_hip": ("qd_ref_hip",),
    "qd_d_knee": ("qd_ref_knee",),
}

_TASK_IO = (
    inp("F_int_x", "N", 0.0, "interaction force at the ankle, x (virtual interaction force)", group="interaction"),
    inp("F_int_y", "N", 0.0, "interaction force at the ankle, y (virtual interaction force)", group="interaction"),
    inp("ref_x", "m", 0.0, "reference ankle position x in H", group="reference"),
    inp("ref_y", "m", -0.8, "reference ankle position y in H", group="reference"),
    inp("ref_vx", "m/s", 0.0, "reference ankle velocity x", group="reference_rate"),
    inp("ref_vy", "m/s", 0.0, "reference ankle velocity y", group="reference_rate"),
    out("des_x", "m", 0.0, "desired (deformed) ankle position x", group="desired"),
    out("des_y", "m", -0.8, "desired (deformed) ankle position y", group="desired"),
    out("des_vx", "m/s", 0.0, "desired ankle velocity x", group="desired_rate"),
    out("des_vy", "m/s", 0.0, "desired ankle velocity y", group="desired_rate"),
    out("deformation_x", "m", 0.0, "desired minus reference ankle x", group="deformation"),
    out("deformation_y", "m", 0.0, "desired minus reference ankle y", group="deformation"),
)
_TASK_FEEDTHROUGH = {
    "des_x": ("ref_x",),
    "des_y": ("ref_y",),
    "des_vx": ("ref_vx",),
    "des_vy": ("ref_vy",),
}

_SAMPLES_PER_UPDATE = par(
    "samples_per_update", "1", 1, "window samples per 80 Hz update (window sample period = period / this)",
    min=1, type=PortType.INTEGER,
)


class _DeviationComponent(Component):
    """Shared shell of both interfaces: 2 channels, reference plus the core's deviation.

    Reads the groups interaction, reference and reference_rate and writes
    desired, desired_rate and deformation (those of ``_JOINT_IO`` and
    ``_TASK_IO``); the core returns the deviation and its rate, the shell adds
    the reference.
    """

    PERIOD_NS = INTERACTION_PERIOD_NS
    CAN_SAVE_STATE = True
    FIXED_STEP = True  # a discrete interaction layer runs at its own rate

    def _core_error(self, exc: Exception) -> ParameterError:
        return ParameterError(f"component {self.name}: {exc}")

    def _build(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _advance(self, interaction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _initialize(self, start_ns: int) -> None:
        self._dt = self.period_ns * 1e-9
        self._interaction = np.zeros(2)
        try:
            self._build()
        except ControllerParameterError as exc:
            raise self._core_error(exc) from exc
        self._write(np.zeros(2), np.zeros(2))

    def _write(self, dev: np.ndarray, rate: np.ndarray) -> None:
        u, y, U, Y = self.u, self.y, self.U, self.Y
        d0, d1 = float(dev[0]), float(dev[1])
        r0, r1 = float(rate[0]), float(rate[1])
        ref0, ref1 = u[U.reference]
        ref_rate0, ref_rate1 = u[U.reference_rate]
        y[Y.desired] = (ref0 + d0, ref1 + d1)
        y[Y.desired_rate] = (ref_rate0 + r0, ref_rate1 + r1)
        y[Y.deformation] = (d0, d1)

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        f = self._interaction
        f[0], f[1] = self.u[self.U.interaction]
        dev, rate = self._advance(f)
        self._write(dev, rate)
