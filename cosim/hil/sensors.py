"""Sensor frames: non-joint plant signals (cuff forces, ...) over CAN next to the actuator replies.

Frame format (classic CAN, standard 11-bit ids, little-endian IEEE-754 float32):

* the signals are numbered in the order the codec was given, ``0 .. n-1``;
* frame ``k`` has id ``base_id + k`` and carries signals ``2k`` and ``2k+1``
  as ``<ff`` (8 bytes); when ``n`` is odd the last frame carries one float
  (4 bytes);
* the virtual node sends every sensor frame of the plant with **every reply
  round**, *before* the joint replies of that round, so a controller that
  stops receiving once every joint has replied has already read them.

Frame age: :class:`SensorFrameReceiver` decodes the frames on the
controller side and keeps, per frame id, when the newest one was stamped;
the real-time loop's watchdog (``WatchdogConfig.sensor_timeout_s``) trips
when the oldest of them is older than the timeout, as it does for joint
feedback (a silent or stopped sensor node: the commands go to the safe
state within two control periods beyond the timeout).

The ids must not collide with the actuators' ids (checked by the runner
against the MIT motor ids and the master id). ``float32`` keeps ~7
significant digits: 1e-5 N on a 100 N force.
"""

from __future__ import annotations

import math
import struct
from typing import Callable, Sequence

import can

from ..errors import HILError
from .protocols.base import FrameShape

__all__ = ["SensorFrameCodec", "SensorFrameReceiver"]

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


class SensorFrameReceiver:
    """The controller side of the sensor frames: decode, store, and date them.

    Parameters
    ----------
    codec : SensorFrameCodec
        The frames' layout.
    store : callable, optional
        ``store(index, value)`` for every received signal value [signal
        units]; a NaN value is not stored (the last one is kept).

    Attributes
    ----------
    values : list of float
        Newest value of every signal (NaN before the first).
    last_frame_time : list of float
        When each frame id was last received [s, the loop's clock];
        ``-inf`` before the first.
    rejected : int
        Frames on a sensor id with the wrong length.
    """

    def __init__(self, codec: SensorFrameCodec, store: Callable[[int, float], None] | None = None):
        self.codec = codec
        self.store = store
        self.values = [math.nan] * len(codec.names)
        self.last_frame_time = [-math.inf] * codec.n_frames
        self.rejected = 0

    def accept(self, msg: can.Message, t_frame: float) -> bool:
        """Take ``msg`` if it is a sensor frame (the real-time loop's ``on_foreign`` hook)."""
        try:
            r = self.codec.decode(msg.arbitration_id, bytes(msg.data))
        except HILError:
            self.rejected += 1
            return False
        if r is None:
            return False
        i0, vals = r
        for n, v in enumerate(vals):
            if v == v:  # NaN: keep the last value
                self.values[i0 + n] = v
                if self.store is not None:
                    self.store(i0 + n, v)
        k = msg.arbitration_id - self.codec.base_id
        if t_frame > self.last_frame_time[k]:
            self.last_frame_time[k] = t_frame
        return True

    def oldest_frame_time(self) -> float:
        """The stamp of the stalest sensor frame id [s] (``-inf`` if one never arrived)."""
        return min(self.last_frame_time)
