"""Components found by name.

A scenario names a component in one of three ways:

* a built-in name (``msd_plant``, ``llrr2``, ``hybrid``, ...), listed by
  :func:`known_components`; packages add names through the ``cosim.components``
  entry-point group;
* a path to an ``.fmu`` file (a foreign or exported FMU);
* ``module:Class``, a class importable from the Python path.

Built-ins are registered as ``module:Class`` strings, so looking up one
component imports only its own module.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Callable

from .errors import ScenarioError

__all__ = ["register", "known_components", "resolve_class", "is_fmu_spec"]

_BUILTINS: dict[str, str] = {
    # examples with closed-form behaviour
    "msd_plant": "fmus.examples:MassSpringDamper",
    "pd_position": "fmus.examples:PDPositionController",
    "gain": "fmus.examples:Gain",
    "integrator": "fmus.examples:Integrator",
    "min": "fmus.examples:Minimum",
    # robot plants (Exudyn)
    "llrr2": "fmus.plant.components:LLRR2Plant",
    "llrr2_human": "fmus.plant.components:LLRR2HumanPlant",
    "wllrr4": "fmus.plant.components:WLLRR4Plant",
    "wllrr4_human": "fmus.plant.components:WLLRR4HumanPlant",
    # the simulated person
    "human_leg": "fmus.human_leg:HumanLeg",
    "two_leg_human": "fmus.human_leg:TwoLegHuman",
    "gait_intention": "fmus.human_leg:GaitIntention",
    # interaction layer (80 Hz): task space (ankle) and joint space
    "am": "fmus.interaction.admittance:AdmittanceTask",
    "tda": "fmus.interaction.tda:TDATask",
    "htda": "fmus.interaction.htda:HTDATask",
    "am_joint": "fmus.interaction.admittance:AdmittanceJoint",
    "tda_joint": "fmus.interaction.tda:TDAJoint",
    "tda_predictor": "fmus.interaction.tda:TDAPredictor",
    "virtual_interaction_force": "fmus.interaction.virtual_force:VirtualInteractionForce",
    "cuff_interaction": "fmus.sensing:CuffInteraction",
    # assistance and tracking layer (800 Hz), TD-MACCS parts, safety
    "hybrid": "fmus.assistance.hybrid:HybridController",
    "pd_joint": "fmus.assistance.tracking:PDJointController",
    "ladrc": "fmus.assistance.tracking:LADRCController",
    "dmp_gait": "fmus.assistance.tdmaccs:DMPGaitGenerator",
    "dmp_torque_estimator": "fmus.assistance.tdmaccs:DMPTorqueEstimator",
    "regulator": "fmus.assistance.tdmaccs:Regulator",
    "supervisor": "fmus.assistance.supervisor:SafetySupervisor",
}


def register(name: str, target: str | type) -> None:
    """Register a component class (or its ``module:Class`` string) under ``name``."""
    _BUILTINS[name] = target  # type: ignore[assignment]


def known_components() -> dict[str, str]:
    """All registered names (built-ins and entry points) -> ``module:Class``."""
    names = dict(_BUILTINS)
    for ep in entry_points(group="cosim.components"):
        names.setdefault(ep.name, ep.value)
    return {k: (v if isinstance(v, str) else f"{v.__module__}:{v.__qualname__}") for k, v in names.items()}


def is_fmu_spec(spec: str) -> bool:
    return spec.lower().endswith(".fmu")


def _import(target: str, what: str) -> type:
    mod_name, _, cls_name = target.partition(":")
    if not cls_name:
        raise ScenarioError(f"{what}: {target!r} is not of the form module:Class")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ScenarioError(f"{what}: cannot import module {mod_name!r} ({exc})") from exc
    obj: object = mod
    for part in cls_name.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ScenarioError(f"{what}: module {mod_name!r} has no {cls_name!r}") from None
    if not isinstance(obj, type):
        raise ScenarioError(f"{what}: {target!r} is not a class")
    return obj


def resolve_class(spec: str, what: str = "component") -> type:
    """The component class for a built-in name or ``module:Class``."""
    from .component import Component

    if ":" in spec:
        cls = _import(spec, what)
    else:
        known = known_components()
        if spec not in known:
            raise ScenarioError(
                f"{what}: unknown component {spec!r}; known: {', '.join(sorted(known))}"
                " (or give an .fmu path or module:Class)"
            )
        target = _BUILTINS.get(spec, known[spec])
        cls = target if isinstance(target, type) else _import(target, what)
    if not (isinstance(cls, type) and issubclass(cls, Component)):
        raise ScenarioError(f"{what}: {spec!r} is not a cosim Component class")
    return cls


Factory = Callable[..., object]
