"""Subject presets like the participants of the TD-MACCS paper (Zhou et al. 2024, Table I).

=====  =====  ====  ======  ======  ============  ================
index  name   age   mass    height  months after  hemiplegic side
              [y]   [kg]    [m]     stroke
=====  =====  ====  ======  ======  ============  ================
0      HP#1   30    65      1.68    -             -
1      HP#2   22    72      1.75    -             -
2      HP#3   27    73      1.70    -             -
3      HP#4   23    57      1.69    -             -
4      SS#1   14    48      1.70    16            left
5      SS#2   54    55      1.65    6             right
=====  =====  ====  ======  ======  ============  ================

Age, mass, height and side are the paper's. **The impairment values are
assumptions** (the paper reports none): on the hemiplegic side a moderate
hemiparesis, weakness 0.5 (SS#1) / 0.4 (SS#2, earlier after stroke), voluntary
drive ceiling 0.6 / 0.5, a spastic velocity-dependent stretch reflex
(gain 0.08 / 0.12 s above 0.3 l_opt/s: some 10-40 N.m of extra knee
resistance at 1.5-3 rad/s of passive flexion) in the knee extensors and plantarflexor
(RF, VAS, GAS; the typical stiff-knee pattern) and a little extra passive knee
stiffness (5 / 8 N.m/rad about 0.1 rad). The other leg is healthy.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import UnknownSubjectError
from .impairments import HEALTHY, Impairments

__all__ = ["Subject", "SUBJECTS", "subject", "LEFT", "RIGHT"]

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class Subject:
    """One subject preset.

    Parameters
    ----------
    name : str
    age : float
        [year]
    mass : float
        [kg]
    height : float
        [m]
    hemiplegic_side : int or None
        0 left, 1 right, None healthy.
    months_after_stroke : float or None
        [month]
    paretic : Impairments
        Impairments of the hemiplegic leg (assumptions).
    """

    name: str
    age: float
    mass: float
    height: float
    hemiplegic_side: int | None = None
    months_after_stroke: float | None = None
    paretic: Impairments = HEALTHY

    def impairments(self, side: int) -> Impairments:
        """Impairments of the leg on ``side`` (0 left, 1 right)."""
        if side not in (LEFT, RIGHT):
            raise UnknownSubjectError(f"subject {self.name}: side = {side!r} must be 0 (left) or 1 (right)")
        return self.paretic if side == self.hemiplegic_side else HEALTHY


_SPASTIC = ("RF", "VAS", "GAS")

SUBJECTS: tuple[Subject, ...] = (
    Subject("HP#1", 30, 65.0, 1.68),
    Subject("HP#2", 22, 72.0, 1.75),
    Subject("HP#3", 27, 73.0, 1.70),
    Subject("HP#4", 23, 57.0, 1.69),
    Subject(
        "SS#1", 14, 48.0, 1.70, LEFT, 16,
        Impairments(weakness=0.5, drive_ceiling=0.6, spasticity_gain=0.08, spasticity_threshold=0.3,
                    spastic_muscles=_SPASTIC, knee_stiffness=5.0, knee_rest_angle=0.1),
    ),
    Subject(
        "SS#2", 54, 55.0, 1.65, RIGHT, 6,
        Impairments(weakness=0.4, drive_ceiling=0.5, spasticity_gain=0.12, spasticity_threshold=0.3,
                    spastic_muscles=_SPASTIC, knee_stiffness=8.0, knee_rest_angle=0.1),
    ),
)


def subject(key: int | str) -> Subject:
    """A preset by index (0..5) or name (``"HP#1"`` .. ``"SS#2"``); an unknown key lists the known ones."""
    names = ", ".join(f"{i} = {s.name}" for i, s in enumerate(SUBJECTS))
    if isinstance(key, str):
        for s in SUBJECTS:
            if s.name == key:
                return s
        raise UnknownSubjectError(f"unknown subject {key!r}; known subjects: {names}")
    try:
        i = int(key)
    except (TypeError, ValueError):
        raise UnknownSubjectError(f"unknown subject {key!r}; known subjects: {names}") from None
    if i != key or not 0 <= i < len(SUBJECTS):
        raise UnknownSubjectError(f"unknown subject {key!r}; known subjects: {names}")
    return SUBJECTS[i]
