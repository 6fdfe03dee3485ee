"""``cosim hil``: a scenario's controller in real time against actuators on a CAN bus.

The scenario's ``[hil]`` table says which component is the robot (the plant
side) and how its joints map to actuators::

    [hil]
    plant = "robot"            # the component that the drives stand for
    joints = ["hip", "knee"]   # plant ports tau_<joint> (commands) and q_/qd_/tau_applied_<joint> (feedback)
    motor_ids = [1, 2]
    model = "AK10-9"           # MIT actuator model (cosim.hil.protocols.mit), one or one per joint
    rate_hz = 800
    feedback_timeout = 0.01    # watchdog [s]
    safe_state = "damping"     # or "torque_off"
    sensor_timeout = 0.01      # sensor-frame watchdog [s] (default: feedback_timeout)
    offload = ["interaction"]  # slow controller-side components in a worker process (cosim.hil.offload)
    offload_timeout = 0.1      # [s] longest wait for a late worker step
    protocol = "mit"           # actuator protocol by name (cosim.hil.protocols); [hil.protocol_options]

Several components can make up the plant side (a robot and the simulated
person wearing it): ``plant = ["plant", "person"]``; the **first** is the
robot whose ``tau_/q_/qd_/tau_applied_<joint>`` ports map to the actuators.
In the virtual node they run as one sub-system under the framework's
:class:`~cosim.master.Master` (their connections among themselves, their
fixed inputs and stimuli from the scenario), advanced in whole base ticks of
its period as the node's wall clock goes on (catching up after a stall), from
the first motor command on (the plant's t = 0 is the controller's first
cycle). With ``plant_clock = "commands"`` the plant side advances one base
tick per command round instead (a drive that integrates one control period
per command, like a SYNC-driven one): the plant's time is the controller's,
whatever stalls the host has, and the controller takes exactly one tick per
cycle; the default ``"wall"`` follows the node's wall clock.

Sensor signals: with ``sensor_frames = true`` (and optionally
``sensor_base_id``, default 0x200) every other signal crossing from the
plant side to the controller (the cuff forces, say) becomes a *sensor
signal*, sent by the node in the frames of :mod:`cosim.hil.sensors` with
every reply round and counted in the bus-load check; the manifest lists them
under ``sensor_signals``. Plant-side signals in ``[record]`` that the
controller does not receive are recorded by the node itself (in plant time)
and merged into ``results.csv`` by row time (``node_recorded``).

Every other component runs on the controller side, stepped by the master
one base tick per real-time cycle (after cycles the loop skipped, up to 8
more per cycle until it has caught up with the wall clock, which the node's
plant follows: ``controller_catch_up_ticks`` in the loop statistics); the plant is replaced there by a
feedback source of the same name whose outputs are the newest CAN feedback,
so recorded signals and criteria keep their names. Connections into the
plant's ``tau_<joint>`` become torque commands in the protocol's frames; connections
out of its ``q_``, ``qd_`` and ``tau_applied_<joint>`` outputs come from the
replies. Any other signal crossing between the plant and the controller is
refused (no actuator frame carries it), with a message naming it.

With ``--bus virtual`` (default) a virtual actuator node in its own process
hosts the plant side itself (built from the same scenario), speaking the
scenario's protocol (``mit``, ``cia402``: :class:`cosim.hil.cia402.VirtualCia402Node`, or ``sca``:
:class:`cosim.hil.sca.VirtualScaNode`), behind a
socketcand-compatible hub on 127.0.0.1 (under ``SCHED_FIFO`` like the loop
where permitted; both processes run without Python's cyclic garbage
collector during the run); with a bus file (TOML:
``interface``, ``channel``, ``bitrate``, ``[options]``) the same loop drives
real drives on that bus and no node is started.

Results: ``results.csv`` and ``manifest.json`` as for ``cosim run`` (the
manifest adds the loop's deadline, jitter and round-trip statistics), and
``trace.asc`` with every frame sent and received.
"""

from __future__ import annotations

import logging
import time as _time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..component import Component
from ..errors import CosimError, HILError, ScenarioError
from ..master import Master, System
from ..ports import Port
from ..scenario.config import Scenario, load_scenario
from ..scenario.recorder import CSVSink, package_versions, read_csv, write_manifest
from ..scenario.runner import _judge_run, build_system
from ..timebase import hz_to_period_ns

__all__ = ["HILSpec", "run_hil", "ScenarioJointPlant"]

VIRTUAL_NODE_PROTOCOLS = ("mit", "cia402", "sca")  # what the virtual node of --bus virtual speaks

HIL_KEYS = {
    "plant", "joints", "motor_ids", "model", "rate_hz", "feedback_timeout", "safe_state", "command_timeout",
    "sensor_frames", "sensor_base_id", "plant_clock", "sensor_timeout", "offload", "offload_timeout",
    "protocol", "protocol_options",
}


@dataclass(frozen=True)
class HILSpec:
    plant: str
    joints: tuple[str, ...]
    motor_ids: tuple[int, ...]
    model: Any
    rate_hz: float = 800.0
    feedback_timeout: float = 0.01
    safe_state: str = "damping"
    command_timeout: float = 0.05
    plant_side: tuple[str, ...] = ()
    sensor_frames: bool = False
    sensor_base_id: int = 0x200
    plant_clock: str = "wall"
    sensor_timeout: float | None = None
    offload: tuple[str, ...] = ()
    offload_timeout: float = 0.1
    protocol: str = "mit"
    protocol_options: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def from_scenario(cls, scn: Scenario) -> "HILSpec":
        where = f"scenario {scn.label}: hil"
        raw = scn.raw.get("hil")
        if not isinstance(raw, dict) or not raw:
            raise ScenarioError(f"{where}: the scenario has no [hil] table (plant, joints, motor_ids, model)")
        unknown = sorted(set(raw) - HIL_KEYS)
        if unknown:
            raise ScenarioError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(HIL_KEYS))}")
        for k in ("plant", "joints"):
            if k not in raw:
                raise ScenarioError(f"{where}: missing {k!r}")
        joints = tuple(raw["joints"])
        ids = tuple(raw.get("motor_ids", range(1, len(joints) + 1)))
        if len(ids) != len(joints):
            raise ScenarioError(f"{where}: {len(joints)} joints but {len(ids)} motor_ids")
        if raw.get("safe_state", "damping") not in ("damping", "torque_off"):
            raise ScenarioError(f"{where}.safe_state = {raw['safe_state']!r}: use damping or torque_off")
        plants = raw["plant"]
        plants = (plants,) if isinstance(plants, str) else tuple(plants)
        if not plants or len(set(plants)) != len(plants):
            raise ScenarioError(f"{where}.plant = {raw['plant']!r}: give one component or a list of distinct ones")
        names = {c.name for c in scn.components}
        for p in plants:
            if p not in names:
                raise ScenarioError(f"{where}.plant = {p!r} is not a component of the scenario")
        if raw.get("plant_clock", "wall") not in ("wall", "commands"):
            raise ScenarioError(f"{where}.plant_clock = {raw['plant_clock']!r}: use wall or commands")
        if not isinstance(raw.get("sensor_frames", False), bool):
            raise ScenarioError(f"{where}.sensor_frames = {raw['sensor_frames']!r}: use true or false")
        offload = raw.get("offload", [])
        offload = (offload,) if isinstance(offload, str) else offload
        if not isinstance(offload, (list, tuple)) or not all(isinstance(o, str) for o in offload):
            raise ScenarioError(f"{where}.offload = {raw['offload']!r}: give a list of component names")
        for o in offload:
            if o not in names:
                raise ScenarioError(f"{where}.offload = {o!r} is not a component of the scenario")
            if o in plants:
                raise ScenarioError(f"{where}.offload = {o!r} is on the plant side (hil.plant); offload controller-side components")
        for k in ("feedback_timeout", "sensor_timeout", "offload_timeout", "command_timeout"):
            v = raw.get(k)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0):
                raise ScenarioError(f"{where}.{k} = {v!r}: expected a time > 0 s")
        feedback_timeout = float(raw.get("feedback_timeout", 0.01))
        from .protocols import known_protocols

        protocol = raw.get("protocol", "mit")
        if protocol not in known_protocols():
            raise ScenarioError(f"{where}.protocol = {protocol!r}: known actuator protocols: {', '.join(known_protocols())}")
        popts = raw.get("protocol_options", {})
        if not isinstance(popts, dict):
            raise ScenarioError(f"{where}.protocol_options = {popts!r}: expected a table")
        return cls(
            plants[0], joints, ids, raw.get("model", "AK10-9"), float(raw.get("rate_hz", 800.0)),
            feedback_timeout, raw.get("safe_state", "damping"),
            float(raw.get("command_timeout", 0.05)), plants, bool(raw.get("sensor_frames", False)),
            int(raw.get("sensor_base_id", 0x200)), raw.get("plant_clock", "wall"),
            float(raw.get("sensor_timeout", feedback_timeout)), tuple(offload), float(raw.get("offload_timeout", 0.1)),
            protocol, tuple(sorted(popts.items())),
        )


class _DeferredCSVSink(CSVSink):
    """A CSV sink that keeps the rows' numbers during the run and formats them at the end.

    Formatting a row (``repr`` of every value) costs ~40 us; in the real-time
    loop it falls in the cycles that record (with an 80 Hz record interval,
    the same cycles as an 80 Hz layer's step).
    """

    def __init__(self, path) -> None:
        super().__init__(path, flush_every=1 << 40)
        self._raw: list[tuple[int, list]] = []

    def write(self, t_ns: int, values: list[float]) -> None:
        self._raw.append((t_ns, values))

    def close(self) -> None:
        for t_ns, values in self._raw:
            super().write(t_ns, values)
        self._raw = []
        super().close()


class _ListSink:
    """Keeps recorded rows in memory (the node's plant-side recording)."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.units: list[str] = []
        self.rows: list[tuple[int, list[float]]] = []

    def open(self, names: list[str], units: list[str]) -> None:
        self.names, self.units = list(names), list(units)

    def write(self, t_ns: int, values: list[float]) -> None:
        self.rows.append((int(t_ns), [float(v) for v in values]))

    def close(self) -> None:
        pass


class ScenarioJointPlant:
    """The scenario's plant side as the virtual node's joint plant (``step(tau, dt)``).

    Built inside the node process from the scenario file (Exudyn systems
    cannot be pickled): the plant-side components (``plant_side``, the first
    is the actuated robot) with their connections among themselves, fixed
    inputs and stimuli, run by a :class:`~cosim.master.Master` in whole base
    ticks of the sub-system (components with a fixed period, e.g. the human
    leg, reject any other step size).

    Timing: tick ``m`` (from ``m T`` to ``(m+1) T``) takes the torque in
    effect at its start, as in co-simulation. It is *computed early* --
    :meth:`prepare`, called by the node right after its replies, runs the
    next tick under the torque just commanded -- and *published on time*:
    :meth:`step`, which accumulates the node's wall-clock substeps, makes
    its outputs visible (to replies and sensor frames) once the clock has
    reached ``(m+1) T``. The tick's cost is then off the reply path. Ticks
    not prepared in time (after a stall) are run in :meth:`step` under the
    current torque, catching up to the clock.

    Parameters
    ----------
    scenario_path, overrides, variant
        The scenario, as given to :func:`run_hil`.
    plant : str or sequence of str
        The plant-side components; the first has the joint ports.
    joints : tuple of str
        Joint names (``tau_<joint>`` inputs; ``q_``, ``qd_``, ``tau_applied_<joint>`` outputs).
    sensor_names : sequence of str
        ``"component.port"`` outputs sent in sensor frames.
    record_names : sequence of str
        ``"component.port"`` signals recorded here (returned by :meth:`recorded`).
    sensor_base_id : int
        Id of the first sensor frame.
    clock : str
        ``"wall"`` (above) or ``"commands"``: one tick per command round --
        :meth:`prepare` runs the tick under the new torque and publishes it
        at once (the next round's replies carry it), :meth:`step` does not
        advance; the plant's time is then the number of rounds times the
        period, immune to host stalls.
    """

    def __init__(
        self, scenario_path: str, overrides: dict | None, variant: str | None, plant, joints: tuple[str, ...],
        sensor_names: tuple[str, ...] = (), record_names: tuple[str, ...] = (), sensor_base_id: int = 0x200,
        clock: str = "wall",
    ):
        from .sensors import SensorFrameCodec

        plants = (plant,) if isinstance(plant, str) else tuple(plant)
        scn = load_scenario(scenario_path, overrides, variant)
        full, _ = build_system(scn)
        sub = System(f"scenario {scn.label} (plant side)")
        for name in plants:
            sub.add(full.components[name])
        side = set(plants)
        for c in full.connections:
            if c.src in side and c.dst in side:
                sub.connect(f"{c.src}.{c.src_port}", f"{c.dst}.{c.dst_port}")
        for key, v in full.input_values.items():
            if key[0] in side:
                sub.input_values[key] = v
        for key, fn in full.stimuli.items():
            if key[0] in side:
                sub.stimuli[key] = fn
        comp = full.components[plants[0]]
        for j in joints:  # driven by the bus; a placeholder value for the graph check
            sub.input_values[(plants[0], f"tau_{j}")] = 0.0
            comp.u[comp.input_index[f"tau_{j}"]] = 0.0
        self.sink = _ListSink()
        rec_interval = scn.record.interval_ns
        self.master = Master(sub, method=scn.method, record=list(record_names), record_interval_ns=rec_interval, sink=self.sink)
        hyper = sub.hyperperiod_ns()
        self.master.initialize(hyper * (-(-3_600_000_000_000 // hyper)))  # any stop time: the node runs until told
        self.base_ns = self.master.base_ns
        self.comp = comp
        self._tau = [comp.input_index[f"tau_{j}"] for j in joints]
        oi = comp.output_index
        self._q = [oi[f"q_{j}"] for j in joints]
        self._qd = [oi[f"qd_{j}"] for j in joints]
        self._ta = [oi[f"tau_applied_{j}"] for j in joints]
        self._sensor_get = []
        for ref in sensor_names:
            cname, _, port = ref.partition(".")
            c = sub.components[cname]
            self._sensor_get.append((c.y, c.output_index[port]))
        self.codec = SensorFrameCodec(sensor_names, sensor_base_id) if sensor_names else None
        self.clock = clock
        self._k = 0  # ticks computed
        self._pub = 0  # ticks published
        self._t_ns = 0.0  # node clock since the first command [ns]
        self.error: str | None = None
        self._out = self._snapshot()
        self._pending = None

    def _snapshot(self):
        y = self.comp.y
        return (
            np.array([y[i] for i in self._q]), np.array([y[i] for i in self._qd]), np.array([y[i] for i in self._ta]),
            [y[i] for y, i in self._sensor_get],
        )

    def _tick(self, tau) -> None:
        u = self.comp.u
        for i, v in zip(self._tau, tau):
            u[i] = float(v)
        try:
            self.master.tick(self._k)
        except Exception as exc:  # freeze the plant; reported with the recording
            self.error = f"plant side at t={self._k * self.base_ns / 1e9:.6g} s: {type(exc).__name__}: {exc}"
            return
        self._k += 1
        self._pending = self._snapshot()

    def prepare(self, tau: np.ndarray) -> None:
        """Compute the next tick now under ``tau`` [N.m] (published when its time comes)."""
        if self.error is None and self._k == self._pub:
            self._tick(tau)
            if self.clock == "commands" and self.error is None:
                self._pub += 1
                self._out = self._pending

    def step(self, tau: np.ndarray, dt: float):
        if dt > 0.0 and self.error is None and self.clock == "wall":
            self._t_ns += dt * 1e9
            base = self.base_ns
            while (self._pub + 1) * base <= self._t_ns + 1.0:  # 1 ns of rounding tolerated
                if self._k == self._pub:
                    self._tick(tau)
                    if self.error is not None:
                        break
                self._pub += 1
                self._out = self._pending
        return self._out[0], self._out[1], self._out[2]

    def sensor_frames(self) -> list:
        """The sensor frames of the published plant outputs (:mod:`cosim.hil.sensors`)."""
        if self.codec is None:
            return []
        return self.codec.encode(self._out[3])

    def recorded(self) -> dict:
        """The plant-side recording: names, units, rows ``(t_ns, values)``, ticks run and any error."""
        return {
            "names": self.sink.names, "units": self.sink.units, "rows": self.sink.rows,
            "ticks": self._pub, "base_ns": self.base_ns, "error": self.error,
        }


def _plant_factory(scenario_path, overrides, variant, plant, joints, sensor_names=(), record_names=(), sensor_base_id=0x200, clock="wall"):
    return ScenarioJointPlant(scenario_path, overrides, variant, plant, joints, sensor_names, record_names, sensor_base_id, clock)


class FeedbackSource(Component):
    """Stands in for the plant on the controller side; its outputs are the newest CAN feedback.

    Ports
    -----
    The plant's output ports that the controller reads (q_<joint> [rad],
    qd_<joint> [rad/s], tau_applied_<joint> [N.m]).
    """

    def __init__(self, name: str, ports: tuple[Port, ...], period_ns: int):
        self.PORTS = ports
        super().__init__(name, period_ns)

    def _do_step(self, t_ns: int, dt_ns: int) -> None:
        pass  # the real-time loop writes self.y before each tick


def _split(system: System, spec: HILSpec, label: str):
    """Sort the connections crossing between the plant side and the controller side."""
    plant = system.components[spec.plant]
    side = set(spec.plant_side or (spec.plant,))
    allowed_out = {f"{k}_{j}": (k, n) for n, j in enumerate(spec.joints) for k in ("q", "qd", "tau_applied")}
    allowed_in = {f"tau_{j}": n for n, j in enumerate(spec.joints)}
    for name in list(allowed_in) + list(allowed_out):
        if name not in plant.ports:
            raise HILError(f"scenario {label}: hil plant {spec.plant} has no port {name!r} for joint mapping")
    feedback, commands, sensors = [], [], []
    hint = "" if spec.sensor_frames else "; set [hil] sensor_frames = true to send it in a sensor frame"
    for c in system.connections:
        if c.src in side and c.dst not in side:
            if c.src == spec.plant and c.src_port in allowed_out:
                feedback.append(c)
            elif spec.sensor_frames:
                sensors.append(c)
            else:
                raise HILError(
                    f"scenario {label}: connection {c} crosses the CAN bus but no actuator frame carries "
                    f"{c.src}.{c.src_port} (only q_, qd_, tau_applied_<joint>{hint})"
                )
        elif c.dst in side and c.src not in side:
            if c.dst != spec.plant or c.dst_port not in allowed_in:
                raise HILError(
                    f"scenario {label}: connection {c} crosses the CAN bus but no actuator frame carries "
                    f"{c.dst}.{c.dst_port} (only tau_<joint> commands)"
                )
            commands.append(c)
    return plant, allowed_out, allowed_in, feedback, commands, sensors


def _merge_node_record(path: Path, record: dict, period_ns: int) -> list[str]:
    """Append the node's plant-side columns to the controller-side CSV by row time; return their names."""
    import csv

    names, units, rows = record.get("names") or [], record.get("units") or [], record.get("rows") or []
    if not names:
        return []
    by_t = {int(t): v for t, v in rows}
    with open(path, newline="") as f:
        table = list(csv.reader(f))
    header, body = table[0], table[1:]
    header += [f"{n} [{u}]" for n, u in zip(names, units)]
    nan = ["nan"] * len(names)
    for r in body:
        v = by_t.get(int(round(float(r[0]) * 1e9)))
        r += nan if v is None else [repr(float(x)) for x in v]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        csv.writer(f).writerows([header] + body)
    tmp.replace(path)
    return list(names)


def run_hil(
    scenario: str | Path,
    out_dir: str | Path,
    bus: str = "virtual",
    overrides: dict | None = None,
    variant: str | None = None,
    duration: float | None = None,
) -> dict:
    """Run the scenario's controller in real time against the bus; return the manifest."""
    from .offload import OffloadWorker

    # python-can's socketcand client logs every frame that spans two TCP reads
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    scenario = str(Path(scenario).resolve())
    scn = load_scenario(scenario, overrides, variant)
    spec = HILSpec.from_scenario(scn)
    side = tuple(spec.plant_side or (spec.plant,))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    full, checksums = build_system(scn)
    plant, allowed_out, allowed_in, feedback, commands, sensors = _split(full, spec, scn.label)
    period_ns = hz_to_period_ns(spec.rate_hz, "hil.rate_hz")
    # slow controller-side components in a worker process (cosim.hil.offload); started
    # first, so that it builds its components while this process builds the rest
    worker = OffloadWorker(scenario, overrides, variant, spec.offload, spec.offload_timeout) if spec.offload else None
    try:
        return _run_hil(
            scn, spec, scenario, overrides, variant, duration, bus, out, full, checksums, side, period_ns,
            plant, allowed_out, allowed_in, feedback, commands, sensors, worker,
        )
    finally:
        if worker is not None:
            worker.close()


def _run_hil(
    scn, spec, scenario, overrides, variant, duration, bus, out, full, checksums, side, period_ns,
    plant, allowed_out, allowed_in, feedback, commands, sensors, worker,
) -> dict:
    from .bus import BusConfig, open_bus
    from .node import start_hub_with_mit_node
    from .offload import check_offloadable, collect_due, offloaded_stand_in
    from .protocols.mit_protocol import MitProtocol
    from .realtime import LoopConfig, RealTimeLoop, WatchdogConfig
    from .sensors import SensorFrameCodec, SensorFrameReceiver
    from .trace import TraceRecorder

    protocol_options = {"model": spec.model, "motor_ids": spec.motor_ids}
    if spec.protocol == "mit":
        protocol = MitProtocol(**protocol_options, **dict(spec.protocol_options))
    else:  # a registered protocol by name (e.g. cia402: node ids = motor_ids)
        from .protocols import get_protocol

        if bus == "virtual" and spec.protocol not in VIRTUAL_NODE_PROTOCOLS:
            raise HILError(
                f"scenario {scn.label}: hil.protocol = {spec.protocol!r}: the virtual node speaks "
                f"{', '.join(VIRTUAL_NODE_PROTOCOLS)} only; run it against drives on a bus file (--bus BUS.toml)"
            )
        key = "node_ids" if spec.protocol == "cia402" else "motor_ids"
        protocol_options = {key: spec.motor_ids, **dict(spec.protocol_options)}
        try:
            protocol = get_protocol(spec.protocol, **protocol_options)
        except TypeError as exc:
            raise HILError(f"scenario {scn.label}: hil.protocol_options for {spec.protocol!r}: {exc}") from exc

    # what the controller side receives, per plant-side component
    used: dict[str, list[str]] = {}
    for c in feedback + sensors:
        used.setdefault(c.src, [])
        if c.src_port not in used[c.src]:
            used[c.src].append(c.src_port)
    for ports in used.values():
        ports.sort()
    sensor_names = tuple(sorted({f"{c.src}.{c.src_port}" for c in sensors}))

    # controller side: every component but the plant side, plus feedback sources
    ctrl = System(f"scenario {scn.label} (controller side)")
    sources: dict[str, FeedbackSource] = {}
    for name, ports in used.items():
        sources[name] = ctrl.add(FeedbackSource(name, tuple(full.components[name].ports[p] for p in ports), period_ns))
    stand_ins = []
    for name, comp in full.components.items():
        if name in spec.offload:
            stand_ins.append(ctrl.add(offloaded_stand_in(comp, worker)))
        elif name not in side:
            ctrl.add(comp)
    for c in full.connections:
        if c.dst in side:
            continue
        ctrl.connect(f"{c.src}.{c.src_port}", f"{c.dst}.{c.dst_port}")
    for (cname, pname), v in full.input_values.items():
        if cname not in side:
            ctrl.input_values[(cname, pname)] = v
    for key, fn in full.stimuli.items():
        if key[0] not in side:
            ctrl.stimuli[key] = fn
    stop_ns = scn.stop_ns if duration is None else round(duration * 1e9)

    def on_ctrl(ref: str) -> bool:
        cname, _, port = ref.partition(".")
        return cname not in side or port in used.get(cname, ())

    if scn.record.signals:
        record = [r for r in scn.record.signals if on_ctrl(r)] or None
        node_record = tuple(r for r in scn.record.signals if not on_ctrl(r))
    else:
        record = None
        node_record = tuple(
            f"{n}.{p.name}" for n in side if n != spec.plant or len(side) > 1
            for p in full.components[n].output_ports if p.name not in used.get(n, ())
        ) if spec.sensor_frames else ()
    if stand_ins:
        check_offloadable(ctrl, spec.offload, period_ns, scn.method, scn.label)
    # rows are formatted and written at the end (a flush during the loop costs a cycle)
    sink = _DeferredCSVSink(out / "results.csv")
    master = Master(ctrl, method=scn.method, record=record, record_interval_ns=scn.record.interval_ns, sink=sink)
    n_ticks = stop_ns // period_ns
    src = sources.get(spec.plant)
    fb_map = [(src.output_index[p], allowed_out[p]) for p in used.get(spec.plant, ()) if p in allowed_out] if src else []
    cmd_map = [(full.components[c.src].y, full.components[c.src].output_index[c.src_port], allowed_in[c.dst_port]) for c in commands]
    state = {"k": 0, "cmd": np.zeros(len(spec.joints)), "error": None, "caught_up": 0, "first_ticks_s": [], "slow": [], "loop": None}

    codec = None
    sensor_slots: list[tuple[list, int]] = []
    if sensor_names:
        frame_ids = getattr(protocol, "frame_ids", None)
        protocol_ids = set(frame_ids()) if callable(frame_ids) else {*spec.motor_ids, 0}
        codec = SensorFrameCodec(sensor_names, spec.sensor_base_id)
        clash = sorted(protocol_ids & set(codec.ids))
        if clash:
            raise HILError(
                f"scenario {scn.label}: hil.sensor_base_id {spec.sensor_base_id:#x}: sensor frame id {clash[0]:#x} "
                f"is a frame id of the {spec.protocol} actuators"
            )
        for ref in sensor_names:
            cname, _, port = ref.partition(".")
            sensor_slots.append((sources[cname].y, sources[cname].output_index[port]))

    def store_sensor(i: int, v: float) -> None:
        lst, idx = sensor_slots[i]
        lst[idx] = v

    receiver = SensorFrameReceiver(codec, store_sensor) if codec is not None else None

    period_s = period_ns / 1e9
    # ticks at which the controller side's slower components step (an 80 Hz layer: every 10th)
    slower = [c.period_ns for c in ctrl.components.values() if c.period_ns > period_ns]
    slow_every = min(slower) // period_ns if slower else None
    # extra ticks per cycle after skipped cycles (none when the plant counts command rounds)
    max_catch_up = 8 if spec.plant_clock == "wall" else 0

    def controller(t: float, fb) -> np.ndarray:
        if state["error"] is not None or state["k"] >= n_ticks:
            return state["cmd"]
        if src is not None:
            y = src.y
            for i, (kind, j) in fb_map:
                y[i] = float(fb.q[j] if kind == "q" else fb.qd[j] if kind == "qd" else fb.tau[j])
        # tick 0 before cycle 0 (t = 0), tick k + 1 in cycle k; after skipped cycles
        # the controller catches up with the wall clock (the node's plant follows it)
        target = 1 if t <= 0.0 or not max_catch_up else min(n_ticks, int(t / period_s) + 2, state["k"] + 1 + max_catch_up)
        t_call = _time.perf_counter()
        if t > 0.0 and slow_every is not None and state["loop"] is not None:
            # cycles in which a slower component steps (for the statistics)
            if any((state["k"] + i) % slow_every == 0 for i in range(max(1, target - state["k"]))):
                state["slow"].append(state["loop"].cycle)
        try:
            while True:
                if stand_ins:  # offloaded steps' outputs, before the tick that publishes them
                    collect_due(stand_ins, state["k"] * period_ns)
                master.tick(state["k"])
                state["k"] += 1
                if state["k"] >= target:
                    break
                state["caught_up"] += 1
        except Exception as exc:  # the loop goes to its safe state; the error is reported after
            state["error"] = exc
            return np.zeros(len(spec.joints))
        if state["k"] <= 3:
            state["first_ticks_s"].append(_time.perf_counter() - t_call)
        cmd = state["cmd"]
        for lst, i, j in cmd_map:
            cmd[j] = lst[i]
        return cmd

    # initialize the controller side before the loop (it can take a good part of a
    # second), from the plant side's initial outputs: a local copy of the plant side
    # is built and initialized for them, as the node does
    t_init = _time.perf_counter()
    local = _plant_factory(scenario, overrides, variant, side if len(side) > 1 else spec.plant, spec.joints)
    for name, source in sources.items():
        comp = local.master.system.components[name]
        for p in used[name]:
            source.y[source.output_index[p]] = comp.y[comp.output_index[p]]
    local.master.terminate()
    del local
    master.initialize(stop_ns)
    # from here on results.csv is open: an error before the loop (a bad bus file, a node
    # that does not start) closes it with what it has and stops what was started
    node = None
    trace = None
    try:
        if master.base_ns != period_ns:
            raise HILError(f"scenario {scn.label}: controller-side base tick {master.base_ns} ns is not the loop period {period_ns} ns")
        init_s = _time.perf_counter() - t_init
        node_stats: dict = {}
        if bus == "virtual":
            from functools import partial

            factory = partial(
                _plant_factory, scenario, overrides, variant, side if len(side) > 1 else spec.plant, spec.joints,
                sensor_names, node_record, spec.sensor_base_id, spec.plant_clock,
            )
            node = start_hub_with_mit_node(
                protocol_options, factory, command_timeout_s=spec.command_timeout, hold_until_command=True,
                realtime_priority=10,  # as the loop: the node must not starve behind it (quiet fallback)
                disable_gc=True, protocol=spec.protocol,
            )
            proc, stop_event, port, node_stats_q = node
            opts = (("host", "127.0.0.1"), ("port", port))
            if spec.protocol != "mit":
                # CiA 402 sends RPDOs that get no reply of their own, then the SYNC (SCA: current set
                # points, then the CVP reads): without TCP_NODELAY the client's Nagle holds the frame
                # that asks for the reply until the hub's delayed ACK (40 ms) and the node answers in
                # bursts (MIT: a reply to every frame carries the ACK)
                opts += (("tcp_tune", True),)
            config = BusConfig("socketcand", "vcan0", 1_000_000, opts)
        else:
            try:
                raw = tomllib.loads(Path(bus).read_text())
            except (OSError, tomllib.TOMLDecodeError) as exc:
                raise HILError(f"hil bus file {bus}: {exc}") from exc
            config = BusConfig.from_dict(raw)
        trace = TraceRecorder(out / "trace.asc")
        loop_cfg = LoopConfig(
            rate_hz=spec.rate_hz, realtime_priority=10,
            watchdog=WatchdogConfig(
                feedback_timeout_s=spec.feedback_timeout, safe_state=spec.safe_state,
                sensor_timeout_s=spec.sensor_timeout if receiver is not None else None,
            ),
        )
        wall0 = _time.perf_counter()
        can_bus = open_bus(config)
    except BaseException:
        if node is not None:
            node[1].set()
            node[0].join(timeout=5)
        if trace is not None:
            trace.close()
        master.terminate()
        raise
    # no cyclic garbage collection during the loop (a full collection can pause it for
    # tens of ms); reference counting still frees everything else
    import gc

    gc.collect()
    gc.freeze()
    gc_was_enabled = gc.isenabled()
    gc.disable()
    status, error = "completed", ""
    try:
        loop = RealTimeLoop(
            can_bus, protocol, controller, loop_cfg, trace=trace,
            on_foreign=receiver.accept if receiver is not None else None,
            extra_frames=codec.frames_per_cycle() if codec is not None else (),
            sensor_clock=receiver.oldest_frame_time if receiver is not None else None,
        )
        state["loop"] = loop
        if spec.plant_clock == "commands":
            # skipped cycles cost ticks here: run on until the controller has taken them all
            result = loop.run(1.5 * n_ticks / spec.rate_hz + 1.0, until=lambda: state["k"] >= n_ticks or state["error"] is not None)
        else:
            result = loop.run(n_ticks / spec.rate_hz)
        stats = result.summary()
        if slow_every is not None:
            slow = np.zeros(result.n_cycles, dtype=bool)
            idx = np.array(state["slow"], dtype=int)
            slow[idx[(idx >= 0) & (idx < result.n_cycles)]] = True
            miss, comp = result.missed[: result.n_cycles], result.compute[: result.n_cycles]
            stats["slow_cycles"] = int(slow.sum())
            stats["slow_cycle_deadline_miss_pct"] = 100.0 * float(miss[slow].mean()) if slow.any() else 0.0
            stats["other_cycle_deadline_miss_pct"] = 100.0 * float(miss[~slow].mean()) if (~slow).any() else 0.0
            for name, sel in (("slow_cycle", slow), ("other_cycle", ~slow)):
                c = comp[sel]
                c = c[np.isfinite(c)]
                stats[f"{name}_compute_median_us"] = float(np.median(c)) * 1e6 if c.size else float("nan")
                stats[f"{name}_compute_p99_us"] = float(np.percentile(c, 99)) * 1e6 if c.size else float("nan")
    except CosimError as exc:
        status, error, stats = "failed", str(exc), {}
    finally:
        if gc_was_enabled:
            gc.enable()
        gc.unfreeze()
        can_bus.shutdown()
        if node is not None:
            node[1].set()
            try:
                node_stats = node[3].get(timeout=30.0)
            except Exception:  # the node died: no statistics
                node_stats = {}
            node[0].join(timeout=5)
        master.terminate()
        trace.close()
    plant_record = node_stats.pop("plant_record", None) or {}
    if state["error"] is not None:
        status, error = "failed", f"controller side at t={state['k'] * period_ns / 1e9:.6g} s: {state['error']}"
    elif plant_record.get("error"):
        status, error = "failed", plant_record["error"]
    elif stats.get("watchdog_tripped"):
        why = "sensor frames stale" if stats.get("trip_reason") == "sensor" else "feedback lost"
        status, error = "failed", f"watchdog tripped at t={stats.get('trip_time_s')} s ({why})"
    info = master.info
    info.status = status
    info.reached_ns = state["k"] * period_ns
    merged: list[str] = []
    if plant_record and (out / "results.csv").exists():
        merged = _merge_node_record(out / "results.csv", plant_record, period_ns)
    try:
        data = read_csv(out / "results.csv")
    except (OSError, ValueError, StopIteration):
        data = None
    metrics, verdicts = _judge_run(scn, data, info, variant)
    node_info = {k: v for k, v in node_stats.items()}
    if plant_record:
        node_info["plant_ticks"] = plant_record.get("ticks")
        node_info["plant_base_tick_ns"] = plant_record.get("base_ns")
    if stats:
        stats["controller_ticks"] = state["k"]
        stats["controller_catch_up_ticks"] = state["caught_up"]
        stats["controller_init_s"] = init_s
        stats["controller_first_ticks_s"] = state["first_ticks_s"]
        if stand_ins:
            stats["offload"] = {s.name: s.stats() for s in stand_ins}
    manifest = {
        "scenario": scn.name, "file": scenario, "mode": "hil", "bus": bus if bus != "virtual" else "virtual (hub + node on 127.0.0.1)",
        "resolved": scn.raw, "extends": list(scn.files[:-1]), "provenance": scn.provenance, "status": status, "error": error or None, "stop_time_s": stop_ns / 1e9,
        "reached_time_s": info.reached_ns / 1e9, "wall_time_s": _time.perf_counter() - wall0, "loop": stats,
        "plant_side": list(side), "plant_clock": spec.plant_clock, "sensor_signals": list(sensor_names),
        "sensor_frame_ids": list(codec.ids) if codec is not None else [], "node_recorded": merged, "node": node_info,
        "metrics": metrics, "verdicts": [v.as_dict() for v in verdicts], "results": "results.csv", "trace": "trace.asc",
        "fmu_checksums": checksums, "versions": package_versions(), "seed": scn.seed,
    }
    write_manifest(out / "manifest.json", manifest)
    return manifest
