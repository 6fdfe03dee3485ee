"""Fault injection around any python-can bus.

:class:`FaultInjectingBus` wraps a ``can.BusABC`` and, seeded and scripted by
a small dict, damages the traffic it carries:

===================  ======================================================
key                  effect
===================  ======================================================
``seed``             seed of the random faults (int)
``drop_rate``        probability that a frame is lost [1]
``delay_s``          extra latency of every received frame [s]
``jitter_s``         uniform extra latency in ``[0, jitter_s]`` [s]
``corrupt_rate``     probability that a received payload is corrupted [1]
                     (one random byte XOR a random non-zero value)
``silent_nodes``     node ids whose frames are all dropped (a silent node)
``stop_after_s``     from this time on, no frame passes either way (a node
                     that stops mid-run) [s]
``bus_off_after_s``  from this time on the bus is off: ``send`` raises
                     ``can.CanOperationError``, ``recv`` returns nothing [s]
``direction``        ``"rx"`` (default), ``"tx"`` or ``"both"``: which way
                     drop, corrupt and silent-node faults act (delay and
                     jitter act on received frames only)
``events``           list of ``{"at_s": t, <any key above but seed>}``
                     changing the faults at time ``t`` after the start
===================  ======================================================

Script times count from the wrapper's creation (or
:meth:`FaultInjectingBus.restart_clock`) on the ``clock`` given; delays and
receive timeouts always run on the real monotonic clock.
A node id is what ``node_of(arbitration_id, data)`` returns (by default the
arbitration id; the MIT protocol gives the motor id of a reply).
Counters of every fault are in :attr:`FaultInjectingBus.counts`.
"""

from __future__ import annotations

import heapq
import time
from typing import Any, Callable, Mapping

import can
import numpy as np

from ..errors import HILError

__all__ = ["FaultConfigError", "FaultInjectingBus", "FAULT_KEYS"]

FAULT_KEYS = {
    "drop_rate",
    "delay_s",
    "jitter_s",
    "corrupt_rate",
    "silent_nodes",
    "stop_after_s",
    "bus_off_after_s",
    "direction",
}


class FaultConfigError(HILError, ValueError):
    """A fault-injection configuration is wrong."""


def _check(cfg: Mapping[str, Any], where: str) -> dict[str, Any]:
    unknown = set(cfg) - FAULT_KEYS
    if unknown:
        raise FaultConfigError(f"fault config {where}: unknown keys {sorted(unknown)}; known: {sorted(FAULT_KEYS)}")
    out = dict(cfg)
    for k in ("drop_rate", "corrupt_rate"):
        if k in out and not 0.0 <= float(out[k]) <= 1.0:
            raise FaultConfigError(f"fault config {where}: {k} = {out[k]} must be in [0, 1]")
    for k in ("delay_s", "jitter_s", "stop_after_s", "bus_off_after_s"):
        if k in out and out[k] is not None and float(out[k]) < 0.0:
            raise FaultConfigError(f"fault config {where}: {k} = {out[k]} must be >= 0 s")
    if "direction" in out and out["direction"] not in ("rx", "tx", "both"):
        raise FaultConfigError(f"fault config {where}: direction {out['direction']!r} must be rx, tx or both")
    if "silent_nodes" in out:
        out["silent_nodes"] = frozenset(int(i) for i in out["silent_nodes"])
    return out


class FaultInjectingBus(can.BusABC):
    """A bus that damages the traffic of ``bus`` as ``config`` says.

    Parameters
    ----------
    bus : can.BusABC
        The wrapped bus (shut down with this one).
    config : dict
        Fault description (module docstring); unknown keys are rejected.
    node_of : callable, optional
        ``(arbitration_id, data) -> node id``.
    clock : callable
        Monotonic clock [s].
    owns_bus : bool
        Shut the wrapped bus down with this one.
    armed : bool
        Inject from the start; if False, traffic passes untouched until
        :meth:`arm` (the real-time loop arms the bus after its startup handshake).
    """

    def __init__(
        self,
        bus: can.BusABC,
        config: Mapping[str, Any],
        node_of: Callable[[int, bytes], int] | None = None,
        clock: Callable[[], float] = time.monotonic,
        owns_bus: bool = True,
        armed: bool = True,
    ):
        cfg = dict(config)
        seed = cfg.pop("seed", 0)
        events = cfg.pop("events", [])
        self._base = _check(cfg, "(top level)")
        self._events = []
        for i, ev in enumerate(events):
            ev = dict(ev)
            if "at_s" not in ev:
                raise FaultConfigError(f"fault config events[{i}]: missing at_s")
            at = float(ev.pop("at_s"))
            self._events.append((at, _check(ev, f"events[{i}]")))
        self._events.sort(key=lambda e: e[0])
        self.inner = bus
        self.owns_bus = owns_bus
        self.armed = armed
        self.node_of = node_of or (lambda arb, data: arb)
        self.clock = clock
        self.rng = np.random.default_rng(seed)
        self._delayed: list[tuple[float, int, can.Message]] = []
        self._seq = 0
        self.counts = {"passed": 0, "dropped": 0, "silenced": 0, "corrupted": 0, "delayed": 0, "stopped": 0, "bus_off": 0}
        self.restart_clock()
        super().__init__(channel=getattr(bus, "channel", None) or "faults", can_filters=None)
        self.channel_info = f"faults({getattr(bus, 'channel_info', '?')})"

    def restart_clock(self) -> None:
        """Let the fault script's time start now."""
        self.t0 = self.clock()

    def arm(self) -> None:
        """Start injecting now (the script's time starts now too)."""
        self.restart_clock()
        self.armed = True

    # -------------------------------------------------------------- the script
    def active(self, now: float | None = None) -> dict[str, Any]:
        """The fault settings in force at ``now`` (default: the clock)."""
        t = (self.clock() if now is None else now) - self.t0
        cfg = dict(self._base)
        for at, ev in self._events:
            if at <= t:
                cfg.update(ev)
        return cfg

    def _stopped(self, cfg: Mapping[str, Any], t: float) -> tuple[bool, bool]:
        stop = cfg.get("stop_after_s")
        off = cfg.get("bus_off_after_s")
        return (stop is not None and t >= stop), (off is not None and t >= off)

    def _damage(self, msg: can.Message, cfg: Mapping[str, Any]) -> can.Message | None:
        """Drop, silence or corrupt ``msg``; None when it is lost."""
        silent = cfg.get("silent_nodes")
        if silent and self.node_of(msg.arbitration_id, bytes(msg.data)) in silent:
            self.counts["silenced"] += 1
            return None
        if cfg.get("drop_rate", 0.0) and self.rng.random() < cfg["drop_rate"]:
            self.counts["dropped"] += 1
            return None
        if cfg.get("corrupt_rate", 0.0) and msg.dlc and self.rng.random() < cfg["corrupt_rate"]:
            data = bytearray(msg.data)
            i = int(self.rng.integers(len(data)))
            data[i] ^= int(self.rng.integers(1, 256))
            msg = can.Message(
                timestamp=msg.timestamp,
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                data=bytes(data),
                is_rx=msg.is_rx,
                channel=msg.channel,
            )
            self.counts["corrupted"] += 1
        return msg

    # ------------------------------------------------------------------ BusABC
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self.armed:
            self.inner.send(msg, timeout)
            return
        now = self.clock()
        cfg = self.active(now)
        stopped, off = self._stopped(cfg, now - self.t0)
        if off:
            self.counts["bus_off"] += 1
            raise can.CanOperationError("bus off (injected fault)")
        if stopped:
            self.counts["stopped"] += 1
            return
        if cfg.get("direction", "rx") in ("tx", "both"):
            out = self._damage(msg, cfg)
            if out is None:
                return
            msg = out
        self.counts["passed"] += 1
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self.armed:
            return self.inner.recv(timeout), False
        # waiting and delays run on the real monotonic clock; the script on self.clock
        real = time.monotonic
        deadline = None if timeout is None else real() + timeout
        while True:
            now = real()
            t_script = self.clock()
            cfg = self.active(t_script)
            stopped, off = self._stopped(cfg, t_script - self.t0)
            if self._delayed and self._delayed[0][0] <= now:
                _, _, msg = heapq.heappop(self._delayed)
                if not (stopped or off):
                    self.counts["passed"] += 1
                    return msg, False
                continue
            wait = None if deadline is None else max(0.0, deadline - now)
            if self._delayed:
                until = max(0.0, self._delayed[0][0] - now)
                wait = until if wait is None else min(wait, until)
            msg = self.inner.recv(timeout=wait)
            if msg is None:
                if deadline is not None and real() >= deadline and not (self._delayed and self._delayed[0][0] <= real()):
                    return None, False
                continue
            if off:
                self.counts["bus_off"] += 1
                continue
            if stopped:
                self.counts["stopped"] += 1
                continue
            if cfg.get("direction", "rx") in ("rx", "both"):
                msg = self._damage(msg, cfg)
                if msg is None:
                    continue
            delay = float(cfg.get("delay_s", 0.0) or 0.0)
            jitter = float(cfg.get("jitter_s", 0.0) or 0.0)
            if jitter:
                delay += float(self.rng.random()) * jitter
            if delay > 0.0:
                self.counts["delayed"] += 1
                self._seq += 1
                heapq.heappush(self._delayed, (real() + delay, self._seq, msg))
                continue
            self.counts["passed"] += 1
            return msg, False

    @property
    def state(self) -> can.BusState:
        now = self.clock()
        _, off = self._stopped(self.active(now), now - self.t0)
        return can.BusState.ERROR if off else can.BusState.ACTIVE

    def shutdown(self) -> None:
        super().shutdown()
        if self.owns_bus:
            self.inner.shutdown()
