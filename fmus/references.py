"""Reference trajectories: the Zhou 2021 sinusoidal gait reference.

:class:`SineGaitReference` is the reference trajectory of Zhou 2021 Sec. IV-A-2:
"a subject's gait trajectory ... a sinusoidal function fitting is necessary
to obtain a sufficiently smooth periodic reference trajectory". The paper's
fit is not given; this one is the normative Fourier fit of
``human_models.gait`` (Schwartz et al. 2008, data/reference-gait.md), with the
number of harmonics kept as a parameter, periodic from t = 0 and
differentiated analytically (no start-up blend, no finite differences).
"""

from __future__ import annotations

import math

from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import PortType, out, par
from human_models.gait import HIP_COEFFICIENTS, KNEE_COEFFICIENTS

__all__ = ["SineGaitReference"]

_D2R = math.pi / 180.0


class SineGaitReference(Component):
    """Periodic hip and knee reference: a truncated Fourier series of the normative gait.

    ``q(t) = a0 + sum_{k=1..n} (a_k cos(k w t') + b_k sin(k w t'))`` with
    ``w = 2 pi / T`` and ``t' = t + s0 T`` (coefficients: human_models.gait,
    Zhou 2021 Sec. IV-A-2 "sinusoidal function fitting"); the velocity is the
    exact derivative. No input, no feedthrough.

    Ports
    -----
    q_ref_hip, q_ref_knee : output [rad]
        Reference angles at the end of the step (group ``q_ref``).
    qd_ref_hip, qd_ref_knee : output [rad/s]
        Reference velocities (group ``qd_ref``).
    stride_period : parameter [s]
        Gait cycle duration T.
    phase_offset : parameter [1]
        Gait phase s0 at t = 0.
    harmonics : parameter [1]
        Number n of harmonics kept (1..6; 6 = the full fit, RMS 0.06 / 0.09 deg).
    """

    PORTS = (
        out("q_ref_hip", "rad", 0.0, "reference hip angle", group="q_ref"),
        out("q_ref_knee", "rad", 0.0, "reference knee angle", group="q_ref"),
        out("qd_ref_hip", "rad/s", 0.0, "reference hip velocity", group="qd_ref"),
        out("qd_ref_knee", "rad/s", 0.0, "reference knee velocity", group="qd_ref"),
        par("stride_period", "s", 1.885, "gait cycle duration T", min=0.1, max=20.0, fact="gait.period"),
        par("phase_offset", "1", 0.0, "gait phase at t = 0", min=0.0, max=0.999),
        par("harmonics", "1", 6, "Fourier harmonics kept (1..6)", min=1, max=6, type=PortType.INTEGER),
    )
    PERIOD_NS = 10_000_000  # 0.01 s, the sample time of Zhou 2021 Sec. IV-A-2
    FEEDTHROUGH = {}
    CAN_SAVE_STATE = True

    def _initialize(self, start_ns: int) -> None:
        p = self.p
        n = int(p["harmonics"])
        if not 1 <= n <= 6:
            raise ParameterError(f"component {self.name}: harmonics = {n} must be 1..6")
        period = float(p["stride_period"])
        if not period > 0.0:
            raise ParameterError(f"component {self.name}: stride_period = {period!r} s must be positive")
        self._w = 2.0 * math.pi / period
        self._t0 = float(p["phase_offset"]) * period
        self._coef = []
        for a0, a, b in (HIP_COEFFICIENTS, KNEE_COEFFICIENTS):
            self._coef.append((a0 * _D2R, [x * _D2R for x in a[:n]], [x * _D2R for x in b[:n]]))
        self._write(start_ns * 1e-9)

    def _write(self, t: float) -> None:
        wt = self._w * (t + self._t0)
        angles, rates = [], []
        for a0, a, b in self._coef:  # hip, knee: the order of the groups q_ref and qd_ref
            q, qd = a0, 0.0
            for k in range(len(a)):
                m = k + 1
                c, s = math.cos(m * wt), math.sin(m * wt)
                q += a[k] * c + b[k] * s
                qd += m * self._w * (b[k] * c - a[k] * s)
            angles.append(q)
            rates.append(qd)
        y, Y = self.y, self.Y
        y[Y.q_ref] = angles
        y[Y.qd_ref] = rates

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        self._write((t_ns + dt_ns) * 1e-9)
