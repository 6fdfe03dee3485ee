"""The robot's link data as component parameters, declared once and defaulted from the URDF.

Every component that carries a model of the robot's links (the hybrid and
tracking controllers, the HTDA model terms, the cuff-force sensing, the
probes, the DMP gait generator's ankle outputs) declares its link
parameters with :func:`robot_link_ports`, so their names, units, ranges and
defaults are the same everywhere and the defaults are the URDF's
(:func:`fmus.robots.two_link_data`), never retyped.
"""

from __future__ import annotations

from cosim.errors import ParameterError
from cosim.ports import Port, par

from . import two_link_data

__all__ = ["robot_link_ports"]


def robot_link_ports(
    robot: str = "llrr2", side: str = "", *, inertia_about: str = "joint", lengths_only: bool = False
) -> tuple[Port, ...]:
    """Parameters of one leg's link data, defaults read from the robot's URDF.

    Parameters
    ----------
    robot : str
        Shipped robot name or URDF path (see :func:`fmus.robots.two_link_data`).
    side : str
        Joint-name suffix of the leg (``""``, ``"_l"``, ``"_r"``); the
        parameter names do not carry it.
    inertia_about : str
        ``"joint"``: ``thigh_inertia``/``shank_inertia`` default to the link
        inertias about the proximal joints (Zhou 2021, Table I for llrr2);
        ``"com"``: about the centres of mass (those values less ``m lc^2``,
        as :class:`controllers.twolink.TwoLinkParameters` forms them).
    lengths_only : bool
        Only ``thigh_length`` and ``shank_length`` (for kinematics-only
        components).

    Returns
    -------
    tuple of Port
        ``thigh_mass`` [kg], ``thigh_length`` [m], ``thigh_com`` [m] (from
        the hip), ``thigh_inertia`` [kg.m2], then the same for the shank (the
        calf link, knee to ankle); or the two lengths.
    """
    d = two_link_data(robot, side)
    length = (
        par("thigh_length", "m", d.L1, f"robot thigh length L1, hip to knee ({robot} URDF)", min=1e-6,
            fact="robot.thigh_length"),
        par("shank_length", "m", d.L2, f"robot shank (calf) length L2, knee to ankle ({robot} URDF)", min=1e-6,
            fact="robot.shank_length"),
    )
    if lengths_only:
        return length
    if inertia_about == "joint":
        i1, i2, about = d.I1, d.I2, ("hip", "knee")
    elif inertia_about == "com":
        (i1, i2), about = d.inertia_com, ("COM", "COM")
    else:
        raise ParameterError(f"robot_link_ports: inertia_about = {inertia_about!r} must be 'joint' or 'com'")
    return (
        par("thigh_mass", "kg", d.m1, f"robot thigh link mass ({robot} URDF)", min=1e-6),
        length[0],
        par("thigh_com", "m", d.lc1, "robot thigh COM distance from the hip", min=0.0),
        par("thigh_inertia", "kg.m2", i1, f"robot thigh inertia (default: about the {about[0]})", min=0.0),
        par("shank_mass", "kg", d.m2, f"robot shank (calf) link mass ({robot} URDF)", min=1e-6),
        length[1],
        par("shank_com", "m", d.lc2, "robot shank COM distance from the knee", min=0.0),
        par("shank_inertia", "kg.m2", i2, f"robot shank inertia (default: about the {about[1]})", min=0.0),
    )
