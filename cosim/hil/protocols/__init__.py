"""Actuator protocols found by name.

A protocol turns joint commands into CAN frames and CAN frames into joint
feedback. Built-ins are registered as ``module:factory`` strings so looking up
one imports only its module; packages add protocols through the
``cosim.can_protocols`` entry-point group. An unknown name lists the known
ones.

>>> proto = get_protocol("mit", model="AK80-9", motor_ids=(1, 2))
>>> drives = get_protocol("cia402", node_ids=(1, 2), rated_torque=10.0)
>>> scas = get_protocol("sca", model="PR60-100-80", motor_ids=(1, 2))

Built-ins: ``mit`` (:class:`~cosim.hil.protocols.mit_protocol.MitProtocol`,
MIT mini-cheetah frames), ``cia402``
(:class:`~cosim.hil.protocols.cia402_protocol.Cia402Protocol`, CANopen CiA
402 drives in cyclic synchronous torque mode over PDOs and SYNC) and ``sca``
(:class:`~cosim.hil.protocols.sca_protocol.ScaProtocol`, INNFOS / MINTASCA
SCA actuators in current mode; codec in :mod:`cosim.hil.protocols.sca`).
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any, Callable

from ...errors import HILError

__all__ = ["ProtocolError", "register_protocol", "known_protocols", "get_protocol"]


class ProtocolError(HILError, ValueError):
    """An actuator protocol is unknown or configured wrongly."""


_BUILTINS: dict[str, str | Callable[..., Any]] = {
    "mit": "cosim.hil.protocols.mit_protocol:MitProtocol",
    "cia402": "cosim.hil.protocols.cia402_protocol:Cia402Protocol",
    "sca": "cosim.hil.protocols.sca_protocol:ScaProtocol",
}


def register_protocol(name: str, target: str | Callable[..., Any]) -> None:
    """Register a protocol factory (or its ``module:factory`` string) under ``name``."""
    _BUILTINS[name] = target


def known_protocols() -> list[str]:
    """Names of every registered protocol (built-ins and entry points), sorted."""
    names = set(_BUILTINS)
    names |= {ep.name for ep in entry_points(group="cosim.can_protocols")}
    return sorted(names)


def _resolve(name: str) -> Callable[..., Any]:
    target: str | Callable[..., Any] | None = _BUILTINS.get(name)
    if target is None:
        for ep in entry_points(group="cosim.can_protocols"):
            if ep.name == name:
                target = ep.value
                break
    if target is None:
        raise ProtocolError(f"unknown actuator protocol {name!r}; known: {', '.join(known_protocols())}")
    if not isinstance(target, str):
        return target
    mod_name, _, attr = target.partition(":")
    try:
        return getattr(importlib.import_module(mod_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ProtocolError(f"actuator protocol {name!r}: cannot load {target!r} ({exc})") from exc


def get_protocol(name: str, **options: Any) -> Any:
    """A protocol instance: ``get_protocol("mit", model="AK80-9", motor_ids=(1, 2))``."""
    return _resolve(name)(**options)
