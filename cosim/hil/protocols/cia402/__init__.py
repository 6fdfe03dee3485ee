"""CANopen CiA 402 drives in cyclic synchronous torque mode.

``codec``     COB-IDs, payload layouts, state machine values (:mod:`.codec`)
``protocol``  :class:`~cosim.hil.protocols.cia402.protocol.Cia402Protocol`: PDOs + SYNC each cycle, SDO set-up
``node``      the simulated drive (a ``canopen.LocalNode``) and
              :class:`~cosim.hil.protocols.cia402.node.VirtualCia402Node`, drives played by a plant
``data/cia402_drive.eds``  the simulated drive's object dictionary

Registered as ``"cia402"``.
"""

from __future__ import annotations

from ..registry import register_protocol
from .protocol import Cia402Protocol

__all__ = ["Cia402Protocol"]

register_protocol(Cia402Protocol.name, Cia402Protocol, node=f"{__name__}.node:VirtualCia402Node")
