"""The component contract.

Description and instance
------------------------
A component declares, once, on its class:

* ``PORTS``: its inputs, outputs and parameters (:class:`cosim.ports.Port`),
  each with a unit; :func:`~cosim.ports.inp_group`,
  :func:`~cosim.ports.out_group` and :func:`~cosim.ports.par_group` declare
  a named group of scalar ports at once (``q`` -> ``q_hip``, ``q_knee``);
* ``PERIOD_NS``: its default communication period [ns] (a scenario may set
  another);
* ``FEEDTHROUGH``: for each output, the inputs it depends on directly (an
  output that is absent depends only on the state). Keys and values may name
  groups: ``{"tau": ("q", "qd")}`` makes every ``tau_*`` depend on every
  ``q_*`` and ``qd_*``;
* ``CAN_SAVE_STATE``: whether :meth:`Component.save_state` works;
* ``FIXED_STEP``: whether the component only runs at its own period.

From these the class builds, once, a frozen :class:`ComponentSpec`
(``Cls.describe()``): the ports by causality, the groups, the feedthrough
expanded to scalar names, and the two port maps ``U`` and ``Y``. Every
instance keeps a reference to it in ``self.spec`` (Drake's System vs
Context: the spec is shared, the instance holds only the values). The FMI
variables are the scalar ports; groups never reach an FMU, a scenario file or
a result.

Ports by name
-------------
``self.u`` (inputs) and ``self.y`` (outputs) are plain lists in port order;
``self.U`` and ``self.Y`` say where each port and each group sits in them,
resolved once per class (:class:`PortMap`)::

    u, y, U, Y = self.u, self.y, self.U, self.Y
    q_hip = u[U.q_hip]          # one input [its unit]
    q = u[U.q]                  # a group: the list of its members, in declaration order
    y[Y.tau_hip] = v            # one output
    y[Y.tau] = (a, b)           # a whole group: exactly as many values as members

A shell never writes a position (``u[3]``, ``y[0:2]``, ``y[j + 1]``):
tests/core/test_port_literals.py fails on one. ``self.p`` is the parameter dict, by scalar name.

Why lists and maps, not attribute views: the master and the FMU slave copy
values between components by index on every tick, and CPython 3.11 indexes
an exact ``list`` on its fast path but a ``list`` subclass with properties
through the generic slot: measured here (best of 25), a plain list reads in
18 ns, a subclass by index in 83 ns and by a property in 99 ns (writes 18 /
41 / 160 ns), which made the obstacle scenario's 800 Hz tick 8 % slower. A
map's slot read is an attribute load on a ``__slots__`` instance (about as
cheap as the index itself), so ``u[U.q_hip]`` costs what ``u[0]`` cost plus
one slot load.

Lifecycle
---------
The lifecycle follows FMI co-simulation and is enforced here::

    instantiate -> set(parameters, start values) -> initialize(t0)
      -> (set_input ..., do_step(t, dt), get_output ...)* -> terminate

Calls out of order raise :class:`cosim.errors.LifecycleError`; ``terminate``
is safe to call twice. When a hook (``_initialize``, ``_do_step``,
``_get_state``, ``_set_state``) raises, the exception propagates unchanged and
the component is FAILED: every further call except ``terminate`` is refused
with a :class:`~cosim.errors.LifecycleError` naming the component and the
first error (:attr:`Component.failure`).

Subclasses implement only the private hooks ``_initialize``, ``_do_step``
and, optionally, ``_get_state``/``_set_state`` (by default a copy of
``self._state``, the usual place for a core's state object) and
``_terminate``; they read inputs from ``self.u`` and parameters from
``self.p`` and write outputs into ``self.y``.

Binding
-------
A master calls :meth:`Component.bind` once, after ``initialize``: it checks
the lifecycle (STEPPING) and the period (a FIXED_STEP component runs only at
its own), and returns the public step ``step(t_ns)``, which advances the
component from ``t_ns`` to ``t_ns + period_ns``. It does no time check (the
master's schedule guarantees that ``t_ns`` is the component's time), only
what the FAILED state needs; after a failure or ``terminate`` it refuses.
:meth:`Component.do_step` is the checked call for everyone else.

Timing semantics of one component: after ``initialize(t0)`` the outputs hold
their values at ``t0``. ``do_step(t, dt)`` advances the component from ``t``
to ``t + dt`` with the inputs held constant at the values set before the call
(zero-order hold); afterwards the outputs are those at ``t + dt``.

Example
-------
::

    from cosim.component import Component
    from cosim.ports import inp_group, out_group, par

    class JointPD(Component):
        # tau = kp (q_ref - q) - kd qd, per joint
        JOINTS = ("hip", "knee")
        PORTS = (
            *inp_group("q_ref", JOINTS, "rad", 0.0, "reference angle"),
            *inp_group("q", JOINTS, "rad", 0.0, "measured angle"),
            *inp_group("qd", JOINTS, "rad/s", 0.0, "measured velocity"),
            *out_group("tau", JOINTS, "N.m", 0.0, "joint torque command"),
            par("kp", "N.m/rad", 50.0, "stiffness"),
            par("kd", "N.m.s/rad", 2.0, "damping"),
        )
        FEEDTHROUGH = {"tau": ("q_ref", "q", "qd")}  # every tau_* on every q_ref_*, q_*, qd_*

        def _initialize(self, start_ns):
            self._compute()

        def _do_step(self, t_ns, dt_ns):
            self._compute()

        def _compute(self):
            u, kp, kd = self.u, self.p["kp"], self.p["kd"]
            U = self.U
            self.y[self.Y.tau] = [kp * (r - q) - kd * v for r, q, v in zip(u[U.q_ref], u[U.q], u[U.qd])]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Any, Callable, ClassVar, Iterable, Mapping

from .errors import LifecycleError, ParameterError, PortError, StepError
from .ports import Causality, Port, check_value

__all__ = ["Component", "ComponentSpec", "Lifecycle", "PortMap"]

class Lifecycle(str, Enum):
    INSTANTIATED = "instantiated"
    STEPPING = "stepping"
    FAILED = "failed"
    TERMINATED = "terminated"


# ------------------------------------------------------------------ port maps
class PortMap:
    """Where each port of one kind sits in its value list: ``U.q_hip`` -> 0, ``U.q`` -> slice(0, 2).

    One generated subclass per component class and kind (inputs, outputs), with a slot per
    scalar port (its index) and per group (the slice of its members, which are contiguous);
    the instance is frozen once built. Read as ``u[U.q_hip]`` or ``y[Y.tau] = (a, b)``.
    """

    __slots__ = ()

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is frozen; {name} cannot be set")

    def __repr__(self) -> str:
        items = ", ".join(f"{n}={getattr(self, n)!r}" for n in type(self).__slots__)
        return f"<{type(self).__name__} {items}>"


def _port_map(label: str, kind: str, ports: tuple[Port, ...], groups: Mapping[str, tuple[str, ...]]) -> PortMap:
    """The frozen :class:`PortMap` of ``ports`` (a ``kind`` of ``label``) and their ``groups``."""
    index = {p.name: i for i, p in enumerate(ports)}
    where: dict[str, int | slice] = dict(index)
    for g, members in groups.items():
        idx = [index[m] for m in members]
        if idx != list(range(idx[0], idx[0] + len(idx))):
            raise PortError(f"{label}: the {kind[:-1]}s of group {g} ({', '.join(members)}) are not declared together")
        where[g] = slice(idx[0], idx[0] + len(idx))
    cls = type(f"{kind.capitalize()}Map", (PortMap,), {"__slots__": tuple(where), "__doc__": PortMap.__doc__})
    m = cls()
    for name, at in where.items():
        object.__setattr__(m, name, at)
    return m


# ------------------------------------------------------------------------ spec
@dataclass(frozen=True, eq=False)
class ComponentSpec:
    """The frozen description of a component class, shared by its instances.

    Built once per class by :meth:`Component.describe` from its class
    attributes; never changed afterwards.

    Attributes
    ----------
    label : str
        ``component class <name>``; the start of every message about it.
    ports : tuple of Port
        Every port, in declaration order (scalar; groups expanded).
    inputs, outputs, parameters : tuple of Port
        The ports by causality, in declaration order.
    by_name : Mapping[str, Port]
        Every port by name.
    input_index, output_index : Mapping[str, int]
        Position of an input in ``u`` and of an output in ``y``.
    groups : Mapping[str, tuple of str]
        Each port group's scalar port names, in declaration order.
    period_ns : int
        Default communication period [ns].
    feedthrough : Mapping[str, tuple of str]
        Output -> the inputs it depends on directly, scalar names only.
    can_save_state : bool
        Whether save/restore of the state works.
    fixed_step : bool
        Whether the component runs only at its own period.
    U, Y : PortMap
        Where each input (each output) and each group sits in ``u`` (``y``).
    """

    label: str
    ports: tuple[Port, ...]
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    parameters: tuple[Port, ...]
    by_name: Mapping[str, Port]
    input_index: Mapping[str, int]
    output_index: Mapping[str, int]
    groups: Mapping[str, tuple[str, ...]]
    period_ns: int
    feedthrough: Mapping[str, tuple[str, ...]]
    can_save_state: bool
    fixed_step: bool
    U: PortMap
    Y: PortMap

    @classmethod
    def from_declaration(
        cls,
        label: str,
        ports: Iterable[Port],
        period_ns: int,
        feedthrough: Mapping[str, Iterable[str] | str],
        can_save_state: bool,
        fixed_step: bool,
    ) -> ComponentSpec:
        """Check a declaration and build its spec.

        Raises
        ------
        PortError
            Naming ``label`` and the port, group or feedthrough entry at fault.
        """
        flat: list[Port] = []
        for p in ports:  # a group helper's tuple may be given unspliced
            if isinstance(p, Port):
                flat.append(p)
            elif isinstance(p, tuple) and all(isinstance(q, Port) for q in p):
                flat.extend(p)
            else:
                raise PortError(f"{label}: PORTS holds {p!r}, which is not a Port")
        ports = tuple(flat)
        names = [p.name for p in ports]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise PortError(f"{label}: duplicate port names {dup}")
        by_name = {p.name: p for p in ports}
        inputs = tuple(p for p in ports if p.causality is Causality.INPUT)
        outputs = tuple(p for p in ports if p.causality is Causality.OUTPUT)
        parameters = tuple(p for p in ports if p.causality is Causality.PARAMETER)
        groups: dict[str, list[str]] = {}
        causality_of: dict[str, Causality] = {}
        for p in ports:
            if not p.group:
                continue
            if p.group in by_name:
                raise PortError(f"{label}: group {p.group!r} has the name of a port")
            if causality_of.setdefault(p.group, p.causality) is not p.causality:
                raise PortError(
                    f"{label}: group {p.group} mixes {causality_of[p.group].value}s and {p.causality.value}s "
                    f"(port {p.name})"
                )
            groups.setdefault(p.group, []).append(p.name)
        frozen_groups = {g: tuple(m) for g, m in groups.items()}
        in_groups = {g: m for g, m in frozen_groups.items() if causality_of[g] is Causality.INPUT}
        out_groups = {g: m for g, m in frozen_groups.items() if causality_of[g] is Causality.OUTPUT}
        input_index = {p.name: i for i, p in enumerate(inputs)}
        output_index = {p.name: i for i, p in enumerate(outputs)}
        ft: dict[str, tuple[str, ...]] = {}
        for key, deps in feedthrough.items():
            if key in out_groups:
                keys = out_groups[key]
            elif key in output_index:
                keys = (key,)
            else:
                raise PortError(f"{label}: FEEDTHROUGH names unknown output {key!r}")
            if isinstance(deps, str):
                deps = (deps,)
            expanded: list[str] = []
            for d in deps:
                if d in in_groups:
                    members = in_groups[d]
                elif d in input_index:
                    members = (d,)
                else:
                    raise PortError(f"{label}: FEEDTHROUGH of {key} names unknown input {d!r}")
                expanded.extend(m for m in members if m not in expanded)
            for k in keys:
                old = ft.get(k, ())
                ft[k] = old + tuple(m for m in expanded if m not in old)
        return cls(
            label=label,
            ports=ports,
            inputs=inputs,
            outputs=outputs,
            parameters=parameters,
            by_name=MappingProxyType(by_name),
            input_index=MappingProxyType(input_index),
            output_index=MappingProxyType(output_index),
            groups=MappingProxyType(frozen_groups),
            period_ns=period_ns,
            feedthrough=MappingProxyType(ft),
            can_save_state=bool(can_save_state),
            fixed_step=bool(fixed_step),
            U=_port_map(label, "inputs", inputs, in_groups),
            Y=_port_map(label, "outputs", outputs, out_groups),
        )


_DECLARATION = ("PORTS", "PERIOD_NS", "FEEDTHROUGH", "CAN_SAVE_STATE", "FIXED_STEP")
_SPEC_ATTR = "_component_spec_"


class Component:
    """Base class of every native component.

    Parameters
    ----------
    name : str
        Instance name, used in every message.
    period_ns : int, optional
        Communication period [ns]; defaults to the class's ``PERIOD_NS``.

    Attributes
    ----------
    spec : ComponentSpec
        The class's frozen description (an instance that sets ``PORTS`` or
        ``FEEDTHROUGH`` itself, like an imported FMU, gets its own).
    u, y : list
        Input and output values in port order (plain lists).
    U, Y : PortMap
        Where each input / output and each group sits in ``u`` / ``y``.
    p : dict
        Parameter values by name.
    failure : str
        The first error of a FAILED component (``""`` otherwise).
    """

    PORTS: ClassVar[tuple[Port, ...]] = ()
    PERIOD_NS: ClassVar[int] = 1_250_000
    FEEDTHROUGH: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    CAN_SAVE_STATE: ClassVar[bool] = False
    #: True for a component built for its period (discrete filters, delay lines):
    #: ``do_step`` then refuses any other step size.
    FIXED_STEP: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.describe()  # a faulty declaration is an error where the class is defined

    @classmethod
    def describe(cls) -> ComponentSpec:
        """The class's :class:`ComponentSpec`, built on first use and cached on the class."""
        spec = cls.__dict__.get(_SPEC_ATTR)
        if spec is None:
            spec = ComponentSpec.from_declaration(
                f"component class {cls.__qualname__}",
                cls.PORTS,
                cls.PERIOD_NS,
                cls.FEEDTHROUGH,
                cls.CAN_SAVE_STATE,
                cls.FIXED_STEP,
            )
            setattr(cls, _SPEC_ATTR, spec)
        return spec

    def __init__(self, name: str | None = None, period_ns: int | None = None):
        self.name = name or type(self).__name__
        self.period_ns = int(period_ns if period_ns is not None else self.PERIOD_NS)
        if self.period_ns <= 0:
            raise ParameterError(f"component {self.name}: period {self.period_ns} ns must be positive")
        # Declared per instance (an imported FMU)? Compared by identity, not through self.__dict__:
        # reading an instance's __dict__ in CPython 3.11 gives up its inline attribute values, and
        # every later attribute read on it (each step's self.u, self.p, ...) takes the slow path.
        cls = type(self)
        if any(getattr(self, k) is not getattr(cls, k) for k in _DECLARATION):
            spec = ComponentSpec.from_declaration(
                f"component {self.name}",
                self.PORTS,
                self.PERIOD_NS,
                self.FEEDTHROUGH,
                self.CAN_SAVE_STATE,
                self.FIXED_STEP,
            )
        else:
            spec = type(self).describe()
        self.spec = spec
        self.ports: Mapping[str, Port] = spec.by_name
        self.input_ports = spec.inputs
        self.output_ports = spec.outputs
        self.parameter_ports = spec.parameters
        self.input_index = spec.input_index
        self.output_index = spec.output_index
        self.feedthrough = spec.feedthrough
        self.p: dict[str, Any] = {p.name: p.start for p in spec.parameters}
        self.U, self.Y = spec.U, spec.Y
        self.u: list[Any] = [p.start for p in spec.inputs]
        self.y: list[Any] = [p.start for p in spec.outputs]
        self.time_ns = 0
        self.lifecycle = Lifecycle.INSTANTIATED
        self.failure = ""
        self._disarm: list[Callable[[], None]] = []

    # ----------------------------------------------------------- description
    def port(self, name: str) -> Port:
        """The port called ``name``; an unknown name lists the known ones."""
        try:
            return self.ports[name]
        except KeyError:
            known = ", ".join(self.ports) or "(none)"
            raise PortError(f"component {self.name}: no port {name!r}; known ports: {known}") from None

    # ------------------------------------------------------------- lifecycle
    def _refuse_if_failed(self, call: str) -> None:
        if self.lifecycle is Lifecycle.FAILED:
            raise LifecycleError(f"component {self.name}: {call} refused: the component failed: {self.failure}")

    def _fail(self, hook: str, exc: BaseException) -> None:
        """Enter FAILED after ``hook`` raised ``exc``; the first error is kept."""
        if self.lifecycle in (Lifecycle.FAILED, Lifecycle.TERMINATED):
            return
        self.failure = f"{hook} at t={self.time_ns / 1e9:.9g} s raised {type(exc).__name__}: {exc}"
        self.lifecycle = Lifecycle.FAILED
        self._disarm_steps()

    def _disarm_steps(self) -> None:
        for disarm in self._disarm:
            disarm()
        self._disarm.clear()

    def set(self, name: str, value: Any) -> None:
        """Set a parameter (before ``initialize``) or an input's value."""
        self._refuse_if_failed("set")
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
        """Leave the configuration phase; outputs then hold their values at ``start_ns`` [ns]."""
        self._refuse_if_failed("initialize")
        if self.lifecycle is not Lifecycle.INSTANTIATED:
            raise LifecycleError(f"component {self.name}: initialize called in state {self.lifecycle.value}")
        self.time_ns = int(start_ns)
        try:
            self._initialize(self.time_ns)
        except BaseException as exc:
            self._fail("initialize", exc)
            raise
        self.lifecycle = Lifecycle.STEPPING

    def set_input(self, name: str, value: Any) -> None:
        """Set an input value (held over the next step)."""
        self._refuse_if_failed("set_input")
        port = self.port(name)
        if port.causality is not Causality.INPUT:
            raise PortError(f"component {self.name}: {name} is a {port.causality.value}, not an input")
        self._require_alive("set_input")
        self.u[self.input_index[name]] = value

    def get(self, name: str) -> Any:
        """Value of any port: output, input or parameter."""
        self._refuse_if_failed("get")
        port = self.port(name)
        if port.causality is Causality.OUTPUT:
            return self.y[self.output_index[name]]
        if port.causality is Causality.INPUT:
            return self.u[self.input_index[name]]
        return self.p[name]

    get_output = get

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        """Advance from ``t_ns`` to ``t_ns + dt_ns`` [ns] with the inputs held (every argument checked)."""
        self._refuse_if_failed("do_step")
        if self.lifecycle is not Lifecycle.STEPPING:
            raise LifecycleError(f"component {self.name}: do_step called in state {self.lifecycle.value}")
        if t_ns != self.time_ns:
            raise LifecycleError(
                f"component {self.name}: do_step at t={t_ns} ns but the component is at {self.time_ns} ns"
            )
        if dt_ns <= 0:
            raise StepError(f"component {self.name}: step size {dt_ns} ns must be positive")
        self._check_fixed_step(dt_ns)
        try:
            self._do_step(t_ns, dt_ns)
        except BaseException as exc:
            self._fail("do_step", exc)
            raise
        self.time_ns = t_ns + dt_ns

    def _check_fixed_step(self, dt_ns: int) -> None:
        if self.spec.fixed_step and dt_ns != self.period_ns:
            raise StepError(
                f"component {self.name}: step {dt_ns} ns differs from its period {self.period_ns} ns "
                "(it is built for that period)"
            )

    def bind(self, period_ns: int) -> Callable[[int], None]:
        """Check once what a fixed schedule keeps true and return the public step for it.

        Parameters
        ----------
        period_ns : int
            The step the caller will always take [ns].

        Returns
        -------
        callable
            ``step(t_ns)``: advance from ``t_ns`` to ``t_ns + period_ns`` [ns].
            The caller guarantees that ``t_ns`` is the component's time (a
            master's schedule does); the step checks nothing else, so it is
            as fast as the hook. A hook that raises makes the component
            FAILED; after that, or after ``terminate``, the step refuses with
            a :class:`LifecycleError`.

        Raises
        ------
        LifecycleError
            If the component is not STEPPING (initialize it first).
        StepError
            If ``period_ns`` is not positive, or differs from the period of a
            FIXED_STEP component.
        """
        self._refuse_if_failed("bind")
        if self.lifecycle is not Lifecycle.STEPPING:
            raise LifecycleError(f"component {self.name}: bind called in state {self.lifecycle.value}")
        if period_ns <= 0:
            raise StepError(f"component {self.name}: step size {period_ns} ns must be positive")
        self._check_fixed_step(period_ns)
        hook = self._do_step  # looked up once: an instance may wrap its hook before binding
        comp = self

        def step(t_ns: int) -> None:
            try:
                hook(t_ns, period_ns)
            except BaseException as exc:
                comp._fail("do_step", exc)
                raise
            comp.time_ns = t_ns + period_ns

        def refuse(t_ns: int, dt_ns: int) -> None:
            comp._refuse_if_failed("do_step")
            raise LifecycleError(f"component {comp.name}: do_step called in state {comp.lifecycle.value}")

        def disarm() -> None:
            nonlocal hook
            hook = refuse

        self._disarm.append(disarm)
        step.__qualname__ = f"{type(self).__qualname__}.bound_step"
        return step

    def save_state(self) -> Any:
        """A copy of the full mutable state (for rollback and sweeps)."""
        self._refuse_if_failed("save_state")
        if not self.spec.can_save_state:
            raise LifecycleError(f"component {self.name}: cannot save its state (CAN_SAVE_STATE is False)")
        if self.lifecycle is not Lifecycle.STEPPING:
            raise LifecycleError(f"component {self.name}: save_state called in state {self.lifecycle.value}")
        try:
            state = self._get_state()
        except BaseException as exc:
            self._fail("get_state", exc)
            raise
        return (self.time_ns, list(self.u), list(self.y), state)

    def restore_state(self, state: Any) -> None:
        """Restore a state returned by :meth:`save_state`."""
        self._refuse_if_failed("restore_state")
        if not self.spec.can_save_state:
            raise LifecycleError(f"component {self.name}: cannot restore its state (CAN_SAVE_STATE is False)")
        if self.lifecycle is not Lifecycle.STEPPING:
            raise LifecycleError(f"component {self.name}: restore_state called in state {self.lifecycle.value}")
        t, u, y, s = state
        self.time_ns, self.u[:], self.y[:] = t, u, y
        try:
            self._set_state(s)
        except BaseException as exc:
            self._fail("set_state", exc)
            raise

    def terminate(self) -> None:
        """Release resources; safe to call twice, and the one call a FAILED component accepts."""
        if self.lifecycle is Lifecycle.TERMINATED:
            return
        try:
            self._terminate()
        finally:
            self.lifecycle = Lifecycle.TERMINATED
            self._disarm_steps()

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
