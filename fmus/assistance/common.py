"""Port groups and helpers shared by the assistance-layer components (and the swing gate)."""

from __future__ import annotations

import math

import numpy as np

from controllers.dmp import ReferenceGait
from controllers.hybrid import SampledPath
from controllers.twolink import RobotModel, TwoLinkParameters
from cosim.component import Component
from cosim.errors import ParameterError
from cosim.ports import PortType, inp, par

from ..robots.ports import robot_link_ports

__all__ = ["ASSISTANCE_PERIOD_NS", "SWING_PORTS", "swing_edges"]

ASSISTANCE_PERIOD_NS = 1_250_000  # 800 Hz
_DEG = math.pi / 180.0

_JOINT_STATE = (
    inp("q_hip", "rad", 0.0, "measured hip angle"),
    inp("q_knee", "rad", 0.0, "measured knee angle"),
    inp("qd_hip", "rad/s", 0.0, "measured hip velocity"),
    inp("qd_knee", "rad/s", 0.0, "measured knee velocity"),
)

# the llrr2 URDF's link data (Zhou 2021, Table I), inertias about the proximal
# joints (see controllers.twolink for why) unless inertia_about_joint is off
_LINKS = robot_link_ports("llrr2") + (
    par("inertia_about_joint", "1", True, "link inertias are about the proximal joints (else the COMs)",
        type=PortType.BOOLEAN),
)


def _core_error(component: Component, exc: Exception) -> ParameterError:
    return ParameterError(f"component {component.name}: {exc}")


def _link_parameters(p) -> TwoLinkParameters:
    return TwoLinkParameters(
        m1=p["thigh_mass"], L1=p["thigh_length"], lc1=p["thigh_com"], I1=p["thigh_inertia"],
        m2=p["shank_mass"], L2=p["shank_length"], lc2=p["shank_com"], I2=p["shank_inertia"],
        inertia_about="joint" if p["inertia_about_joint"] else "com",
    )



def reference_ankle_path(model: RobotModel, gait_period: float, n_samples: int) -> SampledPath:
    """Closed ankle path of :class:`controllers.dmp.ReferenceGait` through ``model`` [m, m/s].

    Parameters
    ----------
    model : RobotModel
    gait_period : float
        Duration of one gait cycle [s].
    n_samples : int
        Samples along the cycle.
    """
    gait = ReferenceGait()
    s = np.arange(n_samples) / n_samples
    q = gait.angles(s)
    qd = gait.derivative(s, 1) / gait_period
    pts = np.array([model.ankle_position(qi) for qi in q])
    vel = np.array([model.ankle_jacobian(qi) @ vi for qi, vi in zip(q, qd)])
    return SampledPath(pts, vel, closed=True)


#: The swing window of :func:`controllers.hybrid.swing_gate` as parameters (the hybrid's
#: swing_only fields, fmus.interaction.SwingForceGate).
SWING_PORTS = (
    par("swing_start", "1", 0.6, "gait phase where the swing window starts (toe-off: 0.6)", min=0.0, max=1.0),
    par("swing_end", "1", 1.0, "gait phase where it ends (heel strike: 1.0)", min=0.0, max=1.0),
    par("swing_blend", "1", 0.05, "width of the stance/swing switch (fraction of the cycle)", min=0.0, max=0.5),
)


def swing_edges(component: Component) -> tuple[float, float, float]:
    """(start, end, blend) of ``component``'s SWING_PORTS parameters, for swing_gate; an empty window is an error."""
    p = component.p
    edges = (float(p["swing_start"]), float(p["swing_end"]), float(p["swing_blend"]))
    if edges[0] == edges[1]:
        raise ParameterError(f"{component.name}: swing_start = swing_end = {edges[0]!r}: the swing phase is empty")
    return edges
