"""The MIT mini-cheetah protocol (CubeMars AK series and others).

``codec``     frames <-> values, bit-exact with the firmware (:mod:`.codec`)
``protocol``  :class:`~cosim.hil.protocols.mit.protocol.MitProtocol`, the loop's view of ``n`` joints
``node``      :class:`~cosim.hil.protocols.mit.node.VirtualMitNode`, drives played by a plant
``dbc``       DBC text of the frames (``data/mit_ak80_9.dbc``)

Registered as ``"mit"``.
"""

from __future__ import annotations

from ..registry import register_protocol
from .protocol import MitProtocol

__all__ = ["MitProtocol"]

register_protocol(MitProtocol.name, MitProtocol, node=f"{__name__}.node:VirtualMitNode")
