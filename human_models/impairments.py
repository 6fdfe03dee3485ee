"""Impairment profiles of one leg: each a parameter with a default (healthy) and a source.

==========================  =======  ===========  ==============================================
parameter                   default  range        meaning and source
==========================  =======  ===========  ==============================================
weakness [1]                1.0      0.05..1      F_max scale of every muscle (hemiparetic
                                                  weakness: paretic-side strength is typically
                                                  30-70 % of the non-paretic side, Andrews &
                                                  Bohannon 2000, Clin Rehabil 14:79)
drive_ceiling [1]           1.0      0.05..1      upper bound of the voluntary activations
                                                  (reduced voluntary drive / incomplete
                                                  activation after stroke, Klein et al. 2010,
                                                  J Neurophysiol 103:2366)
spasticity_gain [s]         0.0      0..10        excitation per unit of MTU lengthening
                                                  velocity [l_opt/s] above the threshold:
                                                  a velocity-dependent stretch reflex (Lance
                                                  1980: "a velocity-dependent increase in tonic
                                                  stretch reflexes"); 0 = none
spasticity_threshold [1/s]  0.3      0..5         lengthening velocity [l_opt/s] below which
                                                  the spastic reflex is silent (0.3 l_opt/s is
                                                  ~35 deg/s of knee flexion for VAS, within the
                                                  reported velocity thresholds of the spastic
                                                  catch; assumption)
spastic_muscles             all      names        which muscles are spastic
tremor_amplitude [1]        0.0      0..0.5       peak excitation of the tremor drive
tremor_frequency [Hz]       5.0      1..15        centre frequency (rest tremor 4-6 Hz,
                                                  essential tremor 4-12 Hz; Deuschl et al.
                                                  1998, Mov Disord 13 S3:2)
tremor_bandwidth [Hz]       0.5      0..5         full width at half maximum of its spectrum
hip_stiffness [N.m/rad]     0.0      0..100       extra passive joint stiffness about the rest
knee_stiffness [N.m/rad]    0.0      0..100       angle (increased passive tone after stroke;
                                                  assumption, off by default)
hip_rest_angle [rad]        0.0      -0.5..1.5    rest angle of that passive spring
knee_rest_angle [rad]       0.0      0..1.5
==========================  =======  ===========  ==============================================

The tremor is a band-limited oscillation sin(phi(t)) whose phase diffuses,
d phi = 2 pi f dt + sqrt(2 D) dW with D = pi * bandwidth (a Lorentzian line of
that full width), seeded; it drives the monoarticular antagonists in turn:
HFL and BFSH on the positive half-wave, GLU and VAS on the negative one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .errors import ImpairmentError
from .muscles import MUSCLE_NAMES, muscle_index

__all__ = ["Impairments", "HEALTHY", "spastic_mask", "muscles_from_mask"]

_RANGES = {
    "weakness": (0.05, 1.0, "1"),
    "drive_ceiling": (0.05, 1.0, "1"),
    "spasticity_gain": (0.0, 10.0, "s"),
    "spasticity_threshold": (0.0, 5.0, "l_opt/s"),
    "tremor_amplitude": (0.0, 0.5, "1"),
    "tremor_frequency": (1.0, 15.0, "Hz"),
    "tremor_bandwidth": (0.0, 5.0, "Hz"),
    "hip_stiffness": (0.0, 100.0, "N.m/rad"),
    "knee_stiffness": (0.0, 100.0, "N.m/rad"),
    "hip_rest_angle": (-0.5, 1.5, "rad"),
    "knee_rest_angle": (0.0, 1.5, "rad"),
}


@dataclass(frozen=True)
class Impairments:
    """Impairments of one leg (see the module docstring for units, ranges and sources)."""

    weakness: float = 1.0
    drive_ceiling: float = 1.0
    spasticity_gain: float = 0.0
    spasticity_threshold: float = 0.3
    spastic_muscles: tuple[str, ...] = field(default=MUSCLE_NAMES)
    tremor_amplitude: float = 0.0
    tremor_frequency: float = 5.0
    tremor_bandwidth: float = 0.5
    hip_stiffness: float = 0.0
    knee_stiffness: float = 0.0
    hip_rest_angle: float = 0.0
    knee_rest_angle: float = 0.0

    def __post_init__(self) -> None:
        for name, (lo, hi, unit) in _RANGES.items():
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ImpairmentError(f"impairment {name} = {v!r} {unit} is outside its range {lo}..{hi}")
        for m in self.spastic_muscles:
            muscle_index(m)


HEALTHY = Impairments()


def spastic_mask(names: tuple[str, ...]) -> int:
    """Bit mask (bit i = MUSCLE_NAMES[i]) of the named muscles [1]."""
    mask = 0
    for n in names:
        mask |= 1 << muscle_index(n)
    return mask


def muscles_from_mask(mask: int) -> tuple[str, ...]:
    """Muscle names of a bit mask (see :func:`spastic_mask`)."""
    mask = int(mask)
    if not (0 <= mask < (1 << len(MUSCLE_NAMES))):
        raise ImpairmentError(f"impairment spastic muscle mask = {mask!r} must be 0..{(1 << len(MUSCLE_NAMES)) - 1}")
    return tuple(n for i, n in enumerate(MUSCLE_NAMES) if mask & (1 << i))
