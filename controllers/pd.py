"""PD joint position control (Zhou 2021, TDA-vs-admittance paper, Fig. 4 and Table II).

``tau = K_p (q_d - q) + K_d (qd_d - qd) + tau_ff`` per joint, with an
optional symmetric torque clamp. Table II uses K_p = diag{4000, 4000} and
K_d = diag{90, 90} (its units are not printed; here N.m/rad and N.m.s/rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ControllerParameterError

__all__ = ["PDParameters", "PDController"]


@dataclass(frozen=True)
class PDParameters:
    """Gains of the PD joint controller.

    Parameters
    ----------
    kp : tuple of float
        Proportional gain per joint [N.m/rad] (>= 0).
    kd : tuple of float
        Derivative gain per joint [N.m.s/rad] (>= 0).
    tau_max : float
        Symmetric clamp of the output [N.m] (> 0; inf for none).
    """

    kp: tuple = (4000.0, 4000.0)
    kd: tuple = (90.0, 90.0)
    tau_max: float = math.inf

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            arr = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ControllerParameterError(f"PDParameters.{name} = {getattr(self, name)!r} must be finite and >= 0")
            object.__setattr__(self, name, tuple(float(x) for x in arr))
        if len(self.kp) != len(self.kd):
            raise ControllerParameterError(
                f"PDParameters: kp has {len(self.kp)} joints but kd has {len(self.kd)}"
            )
        if not (self.tau_max > 0):
            raise ControllerParameterError(f"PDParameters.tau_max = {self.tau_max!r} N.m must be positive")


class PDController:
    """Stateless PD joint controller (Zhou 2021).

    Parameters
    ----------
    params : PDParameters
    """

    def __init__(self, params: PDParameters | None = None):
        self.params = params if params is not None else PDParameters()
        self._kp = np.array(self.params.kp)
        self._kd = np.array(self.params.kd)
        self._tau_max = self.params.tau_max

    def torque(self, q_d, qd_d, q, qd, tau_ff=0.0) -> np.ndarray:
        """Joint torque [N.m] from desired/measured angles [rad] and velocities [rad/s]."""
        tau = self._kp * (np.asarray(q_d) - q) + self._kd * (np.asarray(qd_d) - qd) + tau_ff  # Zhou 2021, Fig. 4
        if self._tau_max != math.inf:
            tau = np.clip(tau, -self._tau_max, self._tau_max)
        return tau
