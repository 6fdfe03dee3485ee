"""Sensor frames: non-joint plant signals (cuff forces, ...) over CAN next to the actuator replies.

Frame format (classic CAN, standard 11-bit ids, little-endian IEEE-754 float32):

* the signals are numbered in the order the codec was given, ``0 .. n-1``;
* frame ``k`` has id ``base_id + k`` and carries signals ``2k`` and ``2k+1``
  as ``<ff`` (8 bytes); when ``n`` is odd the last frame carries one float
  (4 bytes);
* the virtual node sends every sensor frame of the plant with **every reply
  round**, *before* the joint replies of that round, so a controller that
  stops receiving once every joint has replied has already read them.

The ids must not collide with the actuators' ids (checked by the runner
against the MIT motor ids and the master id). ``float32`` keeps ~7
significant digits: 1e-5 N on a 100 N force.
"""

from __future__ import annotations

import struct
from typing import Sequence

import can

from ..errors import HILError
from .protocols.mit_protocol import FrameShape

__all__ = ["SensorFrameCodec"]

_PAIR = struct.Struct("<ff")
_ONE = struct.Struct("<f")


class SensorFrameCodec:
    """Encode and decode the sensor frames of ``names`` (see the module docstring).

    Parameters
    ----------
    names : sequence of str
        Signal names (``"component.port"``), in frame order.
    base_id : int
        Id of the first frame; frame ``k`` is ``base_id + k``.
    """

    def __init__(self, names: Sequence[str], base_id: int = 0x200):
        self.names = tuple(names)
        n_frames = (len(self.names) + 1) // 2
        if not 0 <= base_id or base_id + n_frames - 1 > 0x7FF:
            raise HILError(f"sensor frames: base_id {base_id:#x} + {n_frames} frames leaves the 11-bit id range")
        self.base_id = int(base_id)
        self.n_frames = n_frames
        self.ids = tuple(range(self.base_id, self.base_id + n_frames))

    def frames_per_cycle(self) -> list[FrameShape]:
        """Frame shapes per reply round (for the bus-load estimate)."""
        return [FrameShape(8 if 2 * k + 1 < len(self.names) else 4) for k in range(self.n_frames)]

    def encode(self, values: Sequence[float]) -> list[can.Message]:
        """Frames carrying ``values`` [signal units], one per pair."""
        out = []
        n = len(self.names)
        for k in range(self.n_frames):
            i = 2 * k
            data = _PAIR.pack(values[i], values[i + 1]) if i + 1 < n else _ONE.pack(values[i])
            out.append(can.Message(arbitration_id=self.base_id + k, data=data, is_extended_id=False))
        return out

    def decode(self, arbitration_id: int, data: bytes) -> tuple[int, tuple[float, ...]] | None:
        """``(first signal index, values)`` of a sensor frame, or ``None`` if the id is not one.

        Raises
        ------
        HILError
            A frame on a sensor id with the wrong length.
        """
        k = arbitration_id - self.base_id
        if not 0 <= k < self.n_frames:
            return None
        i = 2 * k
        want = 8 if i + 1 < len(self.names) else 4
        if len(data) != want:
            raise HILError(f"sensor frame {arbitration_id:#x}: {len(data)} bytes, expected {want}")
        vals = _PAIR.unpack(data) if want == 8 else _ONE.unpack(data)
        return i, vals
