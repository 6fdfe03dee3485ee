"""The component contract.

A component declares, once, on its class:

* ``PORTS``: its inputs, outputs and parameters (:class:`cosim.ports.Port`),
  each with a unit;
* ``PERIOD_NS``: its default communication period [ns] (a scenario may set
  another);
* ``FEEDTHROUGH``: for each output, the inputs it depends on directly (an
  output that is absent depends only on the state);
* ``CAN_SAVE_STATE``: whether :meth:`Component.save_state` works;
* ``FIXED_STEP``: whether the component only runs at its own period.

The lifecycle follows FMI co-simulation and is enforced here::

    instantiate -> set(parameters, start values) -> initialize(t0)
      -> (set_input ..., do_step(t, dt), get_output ...)* -> terminate

Calls out of order raise :class:`cosim.errors.LifecycleError`; ``terminate``
is safe to call twice. Subclasses implement only the private hooks
``_initialize``, ``_do_step`` and, optionally, ``_get_state``/``_set_state``
(by default a copy of ``self._state``, the usual place for a core's state
object) and ``_terminate``; they read inputs from ``self.u`` and parameters from
``self.p`` and write outputs into ``self.y`` (lists in port order).

Timing semantics of one component: after ``initialize(t0)`` the outputs hold
their values at ``t0``. ``do_step(t, dt)`` advances the component from ``t``
to ``t + dt`` with the inputs held constant at the values set before the call
(zero-order hold); afterwards the outputs are those at ``t + dt``.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Any, ClassVar, Mapping

from .errors import LifecycleError, ParameterError, PortError, StepError
from .ports import Causality, Port, check_value

__all__ = ["Component", "Lifecycle"]


class Lifecycle(str, Enum):
    INSTANTIATED = "instantiated"
    STEPPING = "stepping"
    TERMINATED = "terminated"


class Component:
    """Base class of every native component.

    Parameters
    ----------
    name : str
        Instance name, used in every message.
    period_ns : int, optional
        Communication period [ns]; defaults to the class's ``PERIOD_NS``.
    """

    PORTS: ClassVar[tuple[Port, ...]] = ()
    PERIOD_NS: ClassVar[int] = 1_250_000
    FEEDTHROUGH: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    CAN_SAVE_STATE: ClassVar[bool] = False
    #: True for a component built for its period (discrete filters, delay lines):
    #: ``do_step`` then refuses any other step size.
    FIXED_STEP: ClassVar[bool] = False

    def __init__(self, name: str | None = None, period_ns: int | None = None):
        self.name = name or type(self).__name__
        self.period_ns = int(period_ns if period_ns is not None else self.PERIOD_NS)
        if self.period_ns <= 0:
            raise ParameterError(f"component {self.name}: period {self.period_ns} ns must be positive")
        ports = self.PORTS
        names = [p.name for p in ports]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise PortError(f"component {self.name}: duplicate port names {dup}")
        self.ports: dict[str, Port] = {p.name: p for p in ports}
        self.input_ports = tuple(p for p in ports if p.causality is Causality.INPUT)
        self.output_ports = tuple(p for p in ports if p.causality is Causality.OUTPUT)
        self.parameter_ports = tuple(p for p in ports if p.causality is Causality.PARAMETER)
        self.input_index = {p.name: i for i, p in enumerate(self.input_ports)}
        self.output_index = {p.name: i for i, p in enumerate(self.output_ports)}
        for o, deps in self.FEEDTHROUGH.items():
            if o not in self.output_index:
                raise PortError(f"component {self.name}: FEEDTHROUGH names unknown output {o!r}")
            for d in deps:
                if d not in self.input_index:
                    raise PortError(f"component {self.name}: FEEDTHROUGH of {o} names unknown input {d!r}")
        self.p: dict[str, Any] = {p.name: p.start for p in self.parameter_ports}
        self.u: list[Any] = [p.start for p in self.input_ports]
        self.y: list[Any] = [p.start for p in self.output_ports]
        self.time_ns = 0
        self.lifecycle = Lifecycle.INSTANTIATED

    # ----------------------------------------------------------- description
    def port(self, name: str) -> Port:
        """The port called ``name``; an unknown name lists the known ones."""
        try:
            return self.ports[name]
        except KeyError:
            known = ", ".join(self.ports) or "(none)"
            raise PortError(f"component {self.name}: no port {name!r}; known ports: {known}") from None

    # ------------------------------------------------------------- lifecycle
    def set(self, name: str, value: Any) -> None:
        """Set a parameter (before ``initialize``) or an input's value."""
        port = self.port(name)
        if port.causality is Causality.OUTPUT:
            raise PortError(f"component {self.name}: {name} is an output and cannot be set")
        v = check_value(self.name, port, value)
        if port.causality is Causality.PARAMETER:
            if self.lifecycle is not Lifecycle.INSTANTIATED:
                raise LifecycleError(
                    f"component {self.name}: parameter {name} can only be set before initialize "
                    f"(state is {self.lifecycle.value})"
                )
            self.p[name] = v
        else:
            self._require_alive("set")
            self.u[self.input_index[name]] = v

    def set_many(self, values: Mapping[str, Any]) -> None:
        """Set several parameters or inputs."""
        for k, v in values.items():
            self.set(k, v)

    def initialize(self, start_ns: int = 0) -> None:
        """Leave the configuration phase; outputs then hold their values at ``start_ns``."""
        if self.lifecycle is not Lifecycle.INSTANTIATED:
            raise LifecycleError(f"component {self.name}: initialize called in state {self.lifecycle.value}")
        self.time_ns = int(start_ns)
        self._initialize(self.time_ns)
        self.lifecycle = Lifecycle.STEPPING

    def set_input(self, name: str, value: Any) -> None:
        """Set an input value (held over the next step)."""
        port = self.port(name)
        if port.causality is not Causality.INPUT:
            raise PortError(f"component {self.name}: {name} is a {port.causality.value}, not an input")
        self._require_alive("set_input")
        self.u[self.input_index[name]] = value

    def get(self, name: str) -> Any:
        """Value of any port: output, input or parameter."""
        port = self.port(name)
        if port.causality is Causality.OUTPUT:
            return self.y[self.output_index[name]]
        if port.causality is Causality.INPUT:
            return self.u[self.input_index[name]]
        return self.p[name]

    get_output = get

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        """Advance from ``t_ns`` to ``t_ns + dt_ns`` [ns] with the inputs held."""
        if self.lifecycle is not Lifecycle.STEPPING:
            raise LifecycleError(f"component {self.name}: do_step called in state {self.lifecycle.value}")
        if t_ns != self.time_ns:
            raise LifecycleError(
                f"component {self.name}: do_step at t={t_ns} ns but the component is at {self.time_ns} ns"
            )
        if dt_ns <= 0:
            raise StepError(f"component {self.name}: step size {dt_ns} ns must be positive")
        if self.FIXED_STEP and dt_ns != self.period_ns:
            raise StepError(
                f"component {self.name}: step {dt_ns} ns differs from its period {self.period_ns} ns "
                "(it is built for that period)"
            )
        self._do_step(t_ns, dt_ns)
        self.time_ns = t_ns + dt_ns

    def save_state(self) -> Any:
        """A copy of the full mutable state (for rollback and sweeps)."""
        if not self.CAN_SAVE_STATE:
            raise LifecycleError(f"component {self.name}: cannot save its state (CAN_SAVE_STATE is False)")
        if self.lifecycle is not Lifecycle.STEPPING:
            raise LifecycleError(f"component {self.name}: save_state called in state {self.lifecycle.value}")
        return (self.time_ns, list(self.u), list(self.y), self._get_state())

    def restore_state(self, state: Any) -> None:
        """Restore a state returned by :meth:`save_state`."""
        if not self.CAN_SAVE_STATE:
            raise LifecycleError(f"component {self.name}: cannot restore its state (CAN_SAVE_STATE is False)")
        if self.lifecycle is not Lifecycle.STEPPING:
            raise LifecycleError(f"component {self.name}: restore_state called in state {self.lifecycle.value}")
        t, u, y, s = state
        self.time_ns, self.u[:], self.y[:] = t, u, y
        self._set_state(s)

    def terminate(self) -> None:
        """Release resources; safe to call twice."""
        if self.lifecycle is Lifecycle.TERMINATED:
            return
        try:
            self._terminate()
        finally:
            self.lifecycle = Lifecycle.TERMINATED

    def _require_alive(self, call: str) -> None:
        if self.lifecycle is Lifecycle.TERMINATED:
            raise LifecycleError(f"component {self.name}: {call} called after terminate")

    def check_outputs_finite(self) -> None:
        """Raise :class:`StepError` naming the first NaN or Inf output."""
        for port, v in zip(self.output_ports, self.y):
            if isinstance(v, float) and not math.isfinite(v):
                raise StepError(
                    f"component {self.name}: output {port.name} = {v} at t={self.time_ns / 1e9:.9g} s"
                )

    # ----------------------------------------------------------------- hooks
    def _initialize(self, start_ns: int) -> None:
        """Build the core from ``self.p`` and set ``self.y`` to the values at ``start_ns``."""

    def _do_step(self, t_ns: int, dt_ns: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _get_state(self) -> Any:
        """A copy of the mutable state; by default of ``self._state`` (a core's state object with ``copy()``)."""
        state = getattr(self, "_state", None)
        return None if state is None else state.copy()

    def _set_state(self, state: Any) -> None:
        if state is not None:
            self._state = state.copy()

    def _terminate(self) -> None:
        pass

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} period={self.period_ns} ns {self.lifecycle.value}>"
