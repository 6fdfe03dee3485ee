"""human_models: the musculoskeletal human leg (pure cores: no FMI, no clock, no I/O).

Modules: :mod:`.anthropometry` (Winter segment parameters), :mod:`.muscles`
(Hill-type MTUs, Song & Geyer 2015 set), :mod:`.neural` (allocation, delay
lines), :mod:`.impairments`, :mod:`.gait` (reference gait), :mod:`.intention`
(modifications, inverse kinematics), :mod:`.subjects` (TD-MACCS Table I
presets), :mod:`.dynamics` (the leg's own two-link dynamics), :mod:`.leg`
(the stepped leg model), :mod:`.errors`.
"""

from .anthropometry import LegSegments, Segment, leg_segments
from .errors import HumanModelError
from .impairments import HEALTHY, Impairments
from .intention import Intention, IntentionParameters
from .leg import HumanLegModel, LegParameters, NeuralParameters, make_leg
from .muscles import MUSCLE_NAMES
from .subjects import SUBJECTS, subject

__all__ = [
    "HEALTHY",
    "HumanLegModel",
    "HumanModelError",
    "Impairments",
    "Intention",
    "IntentionParameters",
    "LegParameters",
    "LegSegments",
    "MUSCLE_NAMES",
    "NeuralParameters",
    "SUBJECTS",
    "Segment",
    "leg_segments",
    "make_leg",
    "subject",
]
