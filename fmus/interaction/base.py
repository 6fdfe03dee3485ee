"""What the interaction-layer components share: the 80 Hz period, joint and task port sets, the deviation shell."""

from __future__ import annotations

import numpy as np

from controllers.errors import ControllerParameterError
from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import PortType, inp, out, par

__all__ = ["INTERACTION_PERIOD_NS"]

INTERACTION_PERIOD_NS = 12_500_000  # 80 Hz

_JOINT_IO = (
    inp("tau_int_hip", "N.m", 0.0, "interaction torque at the hip (cuff sensors)"),
    inp("tau_int_knee", "N.m", 0.0, "interaction torque at the knee (cuff sensors)"),
    inp("q_ref_hip", "rad", 0.0, "reference hip angle"),
    inp("q_ref_knee", "rad", 0.0, "reference knee angle"),
    inp("qd_ref_hip", "rad/s", 0.0, "reference hip velocity"),
    inp("qd_ref_knee", "rad/s", 0.0, "reference knee velocity"),
    out("q_d_hip", "rad", 0.0, "desired (deformed) hip angle"),
    out("q_d_knee", "rad", 0.0, "desired (deformed) knee angle"),
    out("qd_d_hip", "rad/s", 0.0, "desired hip velocity"),
    out("qd_d_knee", "rad/s", 0.0, "desired knee velocity"),
    out("deformation_hip", "rad", 0.0, "desired minus reference hip angle"),
    out("deformation_knee", "rad", 0.0, "desired minus reference knee angle"),
)
_JOINT_FEEDTHROUGH = {
    "q_d_hip": ("q_ref_hip",),
    "q_d_knee": ("q_ref_knee",),
    "qd_d_hip": ("qd_ref_hip",),
    "qd_d_knee": ("qd_ref_knee",),
}

_TASK_IO = (
    inp("F_int_x", "N", 0.0, "interaction force at the ankle, x (virtual interaction force)"),
    inp("F_int_y", "N", 0.0, "interaction force at the ankle, y (virtual interaction force)"),
    inp("ref_x", "m", 0.0, "reference ankle position x in H"),
    inp("ref_y", "m", -0.8, "reference ankle position y in H"),
    inp("ref_vx", "m/s", 0.0, "reference ankle velocity x"),
    inp("ref_vy", "m/s", 0.0, "reference ankle velocity y"),
    out("des_x", "m", 0.0, "desired (deformed) ankle position x"),
    out("des_y", "m", -0.8, "desired (deformed) ankle position y"),
    out("des_vx", "m/s", 0.0, "desired ankle velocity x"),
    out("des_vy", "m/s", 0.0, "desired ankle velocity y"),
    out("deformation_x", "m", 0.0, "desired minus reference ankle x"),
    out("deformation_y", "m", 0.0, "desired minus reference ankle y"),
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
    """Shared shell: 2 channels, reads (interaction, ref, ref rate), writes (des, des rate, deviation).

    Input order in PORTS: interaction 0-1, reference 2-3, reference rate 4-5;
    output order: desired 0-1, desired rate 2-3, deviation 4-5.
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
        u, y = self.u, self.y
        d0, d1 = float(dev[0]), float(dev[1])
        r0, r1 = float(rate[0]), float(rate[1])
        y[0] = u[2] + d0
        y[1] = u[3] + d1
        y[2] = u[4] + r0
        y[3] = u[5] + r1
        y[4] = d0
        y[5] = d1

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        f = self._interaction
        f[0] = self.u[0]
        f[1] = self.u[1]
        dev, rate = self._advance(f)
        self._write(dev, rate)
