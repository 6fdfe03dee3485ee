"""Interaction-layer components: TDA, AM and HTDA at 80 Hz.

Two interfaces, each shared exactly by the algorithms that fit it, so that a
scenario swaps the algorithm by changing one line (the component class):

**Joint space** (hip/knee, Zhou 2021): :class:`TDAJoint`, :class:`AdmittanceJoint`.

========================  ======  =========  =================================================
port                      unit    causality  meaning
========================  ======  =========  =================================================
tau_int_hip, tau_int_knee N.m     input      interaction torque from the cuff sensors
q_ref_hip, q_ref_knee     rad     input      reference trajectory (gait/intention generator)
qd_ref_hip, qd_ref_knee   rad/s   input      reference velocity
q_d_hip, q_d_knee         rad     output     desired (deformed) trajectory
qd_d_hip, qd_d_knee       rad/s   output     desired velocity
deformation_hip, _knee    rad     output     q_d - q_ref
========================  ======  =========  =================================================

**Task space** (ankle in the hip frame H, Yang 2024): :class:`TDATask`,
:class:`AdmittanceTask`, :class:`HTDATask`.

========================  ======  =========  =================================================
port                      unit    causality  meaning
========================  ======  =========  =================================================
F_int_x, F_int_y          N       input      interaction force at the ankle (the virtual
                                             interaction force f_v of Yang 2024 eq. 1)
ref_x, ref_y              m       input      reference ankle position
ref_vx, ref_vy            m/s     input      reference ankle velocity
des_x, des_y              m       output     desired (deformed) ankle position
des_vx, des_vy            m/s     output     desired ankle velocity
deformation_x, _y         m       output     des - ref
mu, mu_m                  1/kg,   output     HTDA only: current PDA / VDA gains
                          1/(kg.s)
========================  ======  =========  =================================================

Both interfaces declare their channels as port groups named by role, so that
one shell serves both (``u[U.reference]`` is ``[q_ref_hip, q_ref_knee]`` or
``[ref_x, ref_y]``): inputs ``interaction``, ``reference``, ``reference_rate``;
outputs ``desired``, ``desired_rate``, ``deformation``. The groups are for the
shells' code only; the scalar ports above are the FMI variables.

Timing: a step from t to t + P reads the interaction at t (held) and the
reference as the master presents it, and outputs ``des = ref + deviation``
where the deviation is the one predicted for t + P. Only the reference
feeds through directly; the deviation at t + P does not depend on the
interaction at t for the TDA/HTDA with one window sample per update (their
shapes vanish at the first two waypoints). Under Gauss-Seidel with an 80 Hz
reference generator upstream the reference is that of t + P, so ``des`` is
consistent at t + P; with a faster generator (held value, sampled at t) the
reference lags one period.

The TDA needs the reference over the prediction window; a component sees only
the current sample, so it deforms the *deviation* from the reference over the
window and adds its current sample to the current reference (equivalent,
ERRATA). The window sample period is ``period / samples_per_update``.
"""

from __future__ import annotations

from .admittance import AdmittanceJoint, AdmittanceTask
from .base import INTERACTION_PERIOD_NS
from .desired import DesiredTrajectory
from .gate import SwingForceGate
from .htda import HTDATask
from .tda import TDAJoint, TDAPredictor, TDATask
from .virtual_force import VirtualInteractionForce

__all__ = [
    "TDAJoint",
    "TDAPredictor",
    "AdmittanceJoint",
    "TDATask",
    "AdmittanceTask",
    "HTDATask",
    "VirtualInteractionForce",
    "SwingForceGate",
    "DesiredTrajectory",
    "INTERACTION_PERIOD_NS",
]
