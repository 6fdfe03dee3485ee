"""INNFOS / MINTASCA SCA actuators (QDD, QDD Pro, QDD Lite) in current mode.

``codec``     frames <-> values after the vendor's SDK (:mod:`.codec`, sources cited there)
``protocol``  :class:`~cosim.hil.protocols.sca.protocol.ScaProtocol`, the loop's view of ``n`` joints
``node``      :class:`~cosim.hil.protocols.sca.node.VirtualScaNode`, drives played by a plant

Registered as ``"sca"``.
"""

from __future__ import annotations

from ..registry import register_protocol
from .protocol import ScaProtocol

__all__ = ["ScaProtocol"]

register_protocol(ScaProtocol.name, ScaProtocol, node=f"{__name__}.node:VirtualScaNode")
