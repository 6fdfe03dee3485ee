"""Assistance/tracking-layer components (800 Hz), TD-MACCS parts and the safety supervisor.

Each component wraps a pure core of ``controllers/``:

=====================  ==========================================  ===========================
component              core                                        paper
=====================  ==========================================  ===========================
HybridController       controllers.hybrid.HybridController         Yang 2024, eqs 15-19
PDJointController      controllers.pd.PDController                 Zhou 2021, Fig. 4
LADRCController        controllers.ladrc.LADRCController           Zhou 2024, eqs 19-25
SafetySupervisor       controllers.supervisor.SafetySupervisor     (product requirement)
DMPGaitGenerator       controllers.dmp.RhythmicDMP                 Zhou 2024, eqs 1-5
Regulator              controllers.regulator.MultiModalRegulator   Zhou 2024, eqs 9, 15-18
=====================  ==========================================  ===========================

Port names follow docs/conventions.md. Every component has the period
1 250 000 ns (800 Hz). A core's parameter error is raised as
:class:`cosim.errors.ParameterError` naming the component.

Timing: inputs are held over a step; ``do_step(t, dt)`` computes the outputs
from the inputs set before the call (direct feedthrough where FEEDTHROUGH
says so) and the state advanced to ``t + dt``. The values after
``initialize`` are those the first step would produce from the same inputs,
computed without advancing any state.
"""

from __future__ import annotations

from .common import ASSISTANCE_PERIOD_NS, SWING_PORTS, swing_edges
from .hybrid import HybridController
from .supervisor import SafetySupervisor
from .tdmaccs import (
    DMPGaitGenerator,
    DMPTorqueEstimator,
    InteractionArming,
    Regulator,
    interaction_free_torque,
)
from .tracking import LADRCController, PDJointController

__all__ = [
    "HybridController",
    "PDJointController",
    "LADRCController",
    "SafetySupervisor",
    "DMPGaitGenerator",
    "DMPTorqueEstimator",
    "Regulator",
    "InteractionArming",
    "interaction_free_torque",
    "ASSISTANCE_PERIOD_NS",
    "SWING_PORTS",
    "swing_edges",
]
