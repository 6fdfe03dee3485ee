"""The components we ship, by name: the table behind ``type = "<name>"`` in a scenario.

Each name maps to ``"module:Class"``. The framework (``cosim``) knows none of
these names: pyproject.toml declares every entry of :data:`COMPONENTS` in the
``cosim.components`` entry-point group, and :mod:`cosim.registry` finds them
there, as it finds the components of any other installed package
(tests/test_house.py checks that the two tables are equal). Looking a name up
imports only that component's module.
"""

from __future__ import annotations

__all__ = ["COMPONENTS"]

#: name -> ``module:Class`` of every component the product ships
COMPONENTS: dict[str, str] = {
    # examples with closed-form behaviour
    "msd_plant": "fmus.examples:MassSpringDamper",
    "pd_position": "fmus.examples:PDPositionController",
    "gain": "fmus.examples:Gain",
    "integrator": "fmus.examples:Integrator",
    "min": "fmus.examples:Minimum",
    # robot plants (Exudyn)
    "llrr2": "fmus.plant:LLRR2Plant",
    "llrr2_human": "fmus.plant:LLRR2HumanPlant",
    "wllrr4": "fmus.plant:WLLRR4Plant",
    "wllrr4_human": "fmus.plant:WLLRR4HumanPlant",
    # the simulated person
    "human_leg": "fmus.human_leg:HumanLeg",
    "two_leg_human": "fmus.human_leg:TwoLegHuman",
    "gait_intention": "fmus.human_leg:GaitIntention",
    # interaction layer (80 Hz): task space (ankle) and joint space
    "am": "fmus.interaction:AdmittanceTask",
    "tda": "fmus.interaction:TDATask",
    "htda": "fmus.interaction:HTDATask",
    "am_joint": "fmus.interaction:AdmittanceJoint",
    "tda_joint": "fmus.interaction:TDAJoint",
    "tda_predictor": "fmus.interaction:TDAPredictor",
    "virtual_interaction_force": "fmus.interaction:VirtualInteractionForce",
    "cuff_interaction": "fmus.sensing:CuffInteraction",
    # assistance and tracking layer (800 Hz), TD-MACCS parts, safety
    "hybrid": "fmus.assistance:HybridController",
    "pd_joint": "fmus.assistance:PDJointController",
    "ladrc": "fmus.assistance:LADRCController",
    "dmp_gait": "fmus.assistance:DMPGaitGenerator",
    "dmp_torque_estimator": "fmus.assistance:DMPTorqueEstimator",
    "regulator": "fmus.assistance:Regulator",
    "supervisor": "fmus.assistance:SafetySupervisor",
    # helpers of the paper scenarios
    "constraint_torque": "fmus.scenario_helpers_htda:ConstraintTorque",
    "swing_force_gate": "fmus.scenario_helpers_htda:SwingForceGate",
    "desired_trajectory": "fmus.scenario_helpers_tdmaccs:DesiredTrajectory",
    "interaction_arming": "fmus.scenario_helpers_tdmaccs:InteractionArming",
    "sine_gait_reference": "fmus.scenario_helpers_zhou:SineGaitReference",
}
