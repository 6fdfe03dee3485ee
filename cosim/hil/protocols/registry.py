"""Actuator protocols by name, each with its virtual node.

A protocol registers itself with :func:`register_protocol`: its class (or
factory) and, if it has one, the class of its virtual node (or its
``"module:Class"`` string, imported when a node is started). The built-ins
are the sub-packages of :mod:`cosim.hil.protocols` (``mit/``, ``cia402/``,
``sca/``; a package's name is its protocol's name); a package is imported
on the first look-up of its name and registers itself in its
``__init__``. Packages of other distributions add theirs through the
``cosim.can_protocols`` entry-point group (a module that registers itself,
or a protocol factory). An unknown name lists the known ones.

>>> proto = get_protocol("mit", model="AK80-9", motor_ids=(1, 2))
>>> protocol_entry("cia402").load_node()  # the class of its virtual node
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Callable

from .base import ProtocolError

__all__ = ["ProtocolEntry", "register_protocol", "known_protocols", "protocol_entry", "get_protocol"]

_ENTRY_POINT_GROUP = "cosim.can_protocols"
_PACKAGE = __name__.rpartition(".")[0]
_PACKAGE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class ProtocolEntry:
    """One registered protocol.

    Parameters
    ----------
    name : str
        The registry name.
    protocol : callable
        The protocol class (an :class:`~cosim.hil.protocols.base.ActuatorProtocol`)
        or a factory returning an instance.
    node : type, str or None
        The virtual node class (a :class:`~cosim.hil.virtual_node.VirtualDriveNode`),
        its ``"module:Class"`` string, or None (no virtual node).
    """

    name: str
    protocol: Callable[..., Any]
    node: type | str | None = None

    def options_from_hil(self, ids: Any, model: Any, options: dict[str, Any]) -> dict[str, Any]:
        """The protocol's keyword arguments from a scenario's ``[hil]`` table.

        What :meth:`~cosim.hil.protocols.base.ActuatorProtocol.options_from_hil`
        of the protocol class gives; for a plain factory, ``motor_ids = ids``
        and the options.
        """
        declared = getattr(self.protocol, "options_from_hil", None)
        if callable(declared):
            return declared(ids, model, options)
        return {"motor_ids": tuple(ids), **options}

    def create(self, **options: Any) -> Any:
        """A protocol instance from its constructor's keyword arguments."""
        return self.protocol(**options)

    def load_node(self) -> type:
        """The virtual node class.

        Raises
        ------
        ProtocolError
            The protocol has no virtual node, or its module cannot be imported.
        """
        if self.node is None:
            with_node = [n for n in known_protocols() if _entry(n).node is not None]
            raise ProtocolError(
                f"actuator protocol {self.name!r} has no virtual node (--bus virtual); protocols with one: "
                f"{', '.join(with_node)}; run it against drives on a bus file (--bus BUS.toml)"
            )
        if not isinstance(self.node, str):
            return self.node
        return _load(self.name, self.node)


_REGISTRY: dict[str, ProtocolEntry] = {}


def register_protocol(name: str, protocol: Callable[..., Any] | str, node: type | str | None = None) -> None:
    """Register ``protocol`` (a class, a factory or its ``"module:attr"``) and its virtual node under ``name``.

    Parameters
    ----------
    name : str
        Registry name (what a scenario's ``[hil] protocol`` gives).
    protocol : callable or str
        Protocol class or factory, or its ``"module:attr"`` string.
    node : type, str or None
        Virtual node class or its ``"module:Class"`` string; None for none.
    """
    if isinstance(protocol, str):
        protocol = _load(name, protocol)
    _REGISTRY[name] = ProtocolEntry(name, protocol, node)


def _builtin_names() -> list[str]:
    return [m.name for m in pkgutil.iter_modules([str(_PACKAGE_DIR)]) if m.ispkg]


def known_protocols() -> list[str]:
    """Names of every protocol: registered, built-in packages and entry points, sorted."""
    names = set(_REGISTRY) | set(_builtin_names())
    names |= {ep.name for ep in entry_points(group=_ENTRY_POINT_GROUP)}
    return sorted(names)


def _load(name: str, target: str) -> Any:
    mod_name, _, attr = target.partition(":")
    try:
        mod = importlib.import_module(mod_name)
        return getattr(mod, attr) if attr else mod
    except (ImportError, AttributeError) as exc:
        raise ProtocolError(f"actuator protocol {name!r}: cannot load {target!r} ({exc})") from exc


def _entry(name: str) -> ProtocolEntry:
    entry = _REGISTRY.get(name)
    if entry is not None:
        return entry
    if name in _builtin_names():
        _load(name, f"{_PACKAGE}.{name}")  # the package registers itself
    else:
        for ep in entry_points(group=_ENTRY_POINT_GROUP):
            if ep.name == name:
                loaded = _load(name, ep.value)
                if name not in _REGISTRY and callable(loaded):
                    register_protocol(name, loaded)
                break
        else:
            raise ProtocolError(f"unknown actuator protocol {name!r}; known: {', '.join(known_protocols())}")
    entry = _REGISTRY.get(name)
    if entry is None:
        raise ProtocolError(f"actuator protocol {name!r}: its module was imported but registered no protocol {name!r}")
    return entry


def protocol_entry(name: str) -> ProtocolEntry:
    """The :class:`ProtocolEntry` registered under ``name``; an unknown name lists the known ones.

    Raises
    ------
    ProtocolError
        Unknown name, or a module that cannot be loaded.
    """
    return _entry(name)


def get_protocol(name: str, **options: Any) -> Any:
    """A protocol instance: ``get_protocol("mit", model="AK80-9", motor_ids=(1, 2))``."""
    return _entry(name).create(**options)
