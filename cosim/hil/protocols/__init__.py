"""Actuator protocols, one package each, found by name.

A protocol turns joint commands into CAN frames and CAN frames into joint
feedback (:class:`ActuatorProtocol`, in SI units). Each lives in its own
package with the same three modules, and registers itself under its name:

=============  ==============================================================
``codec``      frames <-> values, pure (no bus, no clock)
``protocol``   the loop-side :class:`ActuatorProtocol` for ``n`` joints
``node``       the virtual node: the drives, played by a plant behind the bus
=============  ==============================================================

Built-ins: ``mit`` (:mod:`cosim.hil.protocols.mit`, MIT mini-cheetah frames),
``cia402`` (:mod:`cosim.hil.protocols.cia402`, CANopen CiA 402 drives in
cyclic synchronous torque mode over PDOs and SYNC) and ``sca``
(:mod:`cosim.hil.protocols.sca`, INNFOS / MINTASCA SCA actuators in current
mode). Other packages add theirs with :func:`register_protocol` or through
the ``cosim.can_protocols`` entry-point group; an unknown name lists the
known ones.

>>> proto = get_protocol("mit", model="AK80-9", motor_ids=(1, 2))
>>> drives = get_protocol("cia402", node_ids=(1, 2), rated_torque=10.0)
>>> scas = get_protocol("sca", model="PR60-100-80", motor_ids=(1, 2))

Every protocol error derives from :class:`ProtocolError` (a
:class:`~cosim.errors.HILError`).
"""

from __future__ import annotations

from .base import ActuatorProtocol, FrameShape, ProtocolError, Reply
from .registry import ProtocolEntry, get_protocol, known_protocols, protocol_entry, register_protocol

__all__ = [
    "ActuatorProtocol", "FrameShape", "ProtocolError", "Reply",
    "ProtocolEntry", "register_protocol", "known_protocols", "protocol_entry", "get_protocol",
]
