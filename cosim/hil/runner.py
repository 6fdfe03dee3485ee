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

Every other component runs on the controller side, stepped by the master
one base tick per real-time cycle; the plant is replaced there by a
feedback source of the same name whose outputs are the newest CAN feedback,
so recorded signals and criteria keep their names. Connections into the
plant's ``tau_<joint>`` become torque commands in MIT frames; connections
out of its ``q_``, ``qd_`` and ``tau_applied_<joint>`` outputs come from the
replies. Any other signal crossing between the plant and the controller is
refused (no actuator frame carries it), with a message naming it.

With ``--bus virtual`` (default) a virtual actuator node in its own process
hosts the plant component itself (built from the same scenario) behind a
socketcand-compatible hub on 127.0.0.1; with a bus file (TOML:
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
from ..registry import resolve_class
from ..scenario.config import Scenario, load_scenario
from ..scenario.recorder import CSVSink, package_versions, read_csv, write_manifest
from ..scenario.runner import _judge_run, _set_parameter, build_system
from ..timebase import hz_to_period_ns

__all__ = ["HILSpec", "run_hil", "ScenarioJointPlant"]

HIL_KEYS = {"plant", "joints", "motor_ids", "model", "rate_hz", "feedback_timeout", "safe_state", "command_timeout"}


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
        if raw["plant"] not in {c.name for c in scn.components}:
            raise ScenarioError(f"{where}.plant = {raw['plant']!r} is not a component of the scenario")
        return cls(
            raw["plant"], joints, ids, raw.get("model", "AK10-9"), float(raw.get("rate_hz", 800.0)),
            float(raw.get("feedback_timeout", 0.01)), raw.get("safe_state", "damping"),
            float(raw.get("command_timeout", 0.05)),
        )


class ScenarioJointPlant:
    """The scenario's plant component as the virtual node's joint plant (``step(tau, dt)``).

    Built inside the node process from the scenario file (Exudyn systems
    cannot be pickled); advanced by the node's wall-clock substeps, each a
    whole number of nanoseconds.
    """

    def __init__(self, scenario_path: str, overrides: dict | None, variant: str | None, plant: str, joints: tuple[str, ...]):
        scn = load_scenario(scenario_path, overrides, variant)
        spec = next(c for c in scn.components if c.name == plant)
        cls = resolve_class(spec.type, what=f"hil plant {plant}")
        comp = cls(name=plant, period_ns=spec.period_ns)
        for pname, pv in spec.parameters.items():
            _set_parameter(comp, pname, pv, f"scenario {scn.label}")
        for ref, value in scn.inputs.items():
            cname, _, port = ref.partition(".")
            if cname == plant:
                comp.set(port, value)
        comp.initialize(0)
        self.comp = comp
        self._tau = [comp.input_index[f"tau_{j}"] for j in joints]
        oi = comp.output_index
        self._q = [oi[f"q_{j}"] for j in joints]
        self._qd = [oi[f"qd_{j}"] for j in joints]
        self._ta = [oi[f"tau_applied_{j}"] for j in joints]
        self._t_ns = 0
        self._rest = 0.0

    def _read(self):
        y = self.comp.y
        return (np.array([y[i] for i in self._q]), np.array([y[i] for i in self._qd]), np.array([y[i] for i in self._ta]))

    def step(self, tau: np.ndarray, dt: float):
        u = self.comp.u
        for i, v in zip(self._tau, tau):
            u[i] = float(v)
        total = dt * 1e9 + self._rest
        dt_ns = int(total)
        self._rest = total - dt_ns
        if dt_ns > 0:
            self.comp.do_step(self._t_ns, dt_ns)
            self._t_ns += dt_ns
        return self._read()


def _plant_factory(scenario_path, overrides, variant, plant, joints):
    return ScenarioJointPlant(scenario_path, overrides, variant, plant, joints)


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
    plant = system.components[spec.plant]
    allowed_out = {f"{k}_{j}": (k, n) for n, j in enumerate(spec.joints) for k in ("q", "qd", "tau_applied")}
    allowed_in = {f"tau_{j}": n for n, j in enumerate(spec.joints)}
    for name in list(allowed_in) + list(allowed_out):
        if name not in plant.ports:
            raise HILError(f"scenario {label}: hil plant {spec.plant} has no port {name!r} for joint mapping")
    feedback, commands = [], []
    for c in system.connections:
        if c.src == spec.plant and c.dst != spec.plant:
            if c.src_port not in allowed_out:
                raise HILError(
                    f"scenario {label}: connection {c} crosses the CAN bus but no actuator frame carries "
                    f"{spec.plant}.{c.src_port} (only q_, qd_, tau_applied_<joint>)"
                )
            feedback.append(c)
        elif c.dst == spec.plant and c.src != spec.plant:
            if c.dst_port not in allowed_in:
                raise HILError(
                    f"scenario {label}: connection {c} crosses the CAN bus but no actuator frame carries "
                    f"{spec.plant}.{c.dst_port} (only tau_<joint> commands)"
                )
            commands.append(c)
    return plant, allowed_out, allowed_in, feedback, commands


def run_hil(
    scenario: str | Path,
    out_dir: str | Path,
    bus: str = "virtual",
    overrides: dict | None = None,
    variant: str | None = None,
    duration: float | None = None,
) -> dict:
    """Run the scenario's controller in real time against the bus; return the manifest."""
    from .bus import BusConfig, open_bus
    from .node import start_hub_with_mit_node
    from .protocols.mit_protocol import MitProtocol
    from .realtime import LoopConfig, RealTimeLoop, WatchdogConfig
    from .trace import TraceRecorder

    # python-can's socketcand client logs every frame that spans two TCP reads
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    scenario = str(Path(scenario).resolve())
    scn = load_scenario(scenario, overrides, variant)
    spec = HILSpec.from_scenario(scn)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    full, checksums = build_system(scn)
    plant, allowed_out, allowed_in, feedback, commands = _split(full, spec, scn.label)
    period_ns = hz_to_period_ns(spec.rate_hz, "hil.rate_hz")

    # controller side: every component but the plant, plus the feedback source
    ctrl = System(f"scenario {scn.label} (controller side)")
    used = sorted({c.src_port for c in feedback})
    src = FeedbackSource(spec.plant, tuple(plant.ports[p] for p in used), period_ns)
    ctrl.add(src)
    for name, comp in full.components.items():
        if name != spec.plant:
            ctrl.add(comp)
    for c in full.connections:
        if c.dst == spec.plant:
            continue
        ctrl.connect(f"{c.src}.{c.src_port}", f"{c.dst}.{c.dst_port}")
    for (cname, pname), v in full.input_values.items():
        if cname != spec.plant:
            ctrl.input_values[(cname, pname)] = v
    for key, fn in full.stimuli.items():
        if key[0] != spec.plant:
            ctrl.stimuli[key] = fn
    stop_ns = scn.stop_ns if duration is None else round(duration * 1e9)
    record = [r for r in (scn.record.signals or []) if r.split(".")[0] != spec.plant or r.split(".")[1] in used] or None
    sink = CSVSink(out / "results.csv")
    master = Master(ctrl, method=scn.method, record=record, record_interval_ns=scn.record.interval_ns, sink=sink)
    n_ticks = stop_ns // period_ns
    fb_map = [(src.output_index[p], allowed_out[p]) for p in used]
    cmd_map = [(full.components[c.src].y, full.components[c.src].output_index[c.src_port], allowed_in[c.dst_port]) for c in commands]
    state = {"k": 0, "cmd": np.zeros(len(spec.joints)), "error": None}

    def controller(t: float, fb) -> np.ndarray:
        if state["error"] is not None or state["k"] >= n_ticks:
            return state["cmd"]
        y = src.y
        for i, (kind, j) in fb_map:
            y[i] = float(fb.q[j] if kind == "q" else fb.qd[j] if kind == "qd" else fb.tau[j])
        try:
            if state["k"] == 0 and not master._initialized:
                master.initialize(stop_ns)
                if master.base_ns != period_ns:
                    raise HILError(f"scenario {scn.label}: controller-side base tick {master.base_ns} ns is not the loop period {period_ns} ns")
            master.tick(state["k"])
        except Exception as exc:  # the loop goes to its safe state; the error is reported after
            state["error"] = exc
            return np.zeros(len(spec.joints))
        state["k"] += 1
        cmd = state["cmd"]
        for lst, i, j in cmd_map:
            cmd[j] = lst[i]
        return cmd

    protocol_options = {"model": spec.model, "motor_ids": spec.motor_ids}
    protocol = MitProtocol(**protocol_options)
    node = None
    if bus == "virtual":
        from functools import partial

        factory = partial(_plant_factory, scenario, overrides, variant, spec.plant, spec.joints)
        node = start_hub_with_mit_node(protocol_options, factory, command_timeout_s=spec.command_timeout)
        proc, stop_event, port, _stats = node
        config = BusConfig("socketcand", "vcan0", 1_000_000, (("host", "127.0.0.1"), ("port", port)))
    else:
        try:
            raw = tomllib.loads(Path(bus).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise HILError(f"hil bus file {bus}: {exc}") from exc
        config = BusConfig.from_dict(raw)
    trace = TraceRecorder(out / "trace.asc")
    loop_cfg = LoopConfig(
        rate_hz=spec.rate_hz, realtime_priority=10,
        watchdog=WatchdogConfig(feedback_timeout_s=spec.feedback_timeout, safe_state=spec.safe_state),
    )
    wall0 = _time.perf_counter()
    can_bus = open_bus(config)
    status, error = "completed", ""
    try:
        loop = RealTimeLoop(can_bus, protocol, controller, loop_cfg, trace=trace)
        result = loop.run(n_ticks / spec.rate_hz)
        stats = result.summary()
    except CosimError as exc:
        status, error, stats = "failed", str(exc), {}
    finally:
        can_bus.shutdown()
        if node is not None:
            node[1].set()
            node[0].join(timeout=5)
        master.terminate()
        trace.close()
    if state["error"] is not None:
        status, error = "failed", f"controller side at t={state['k'] * period_ns / 1e9:.6g} s: {state['error']}"
    elif stats.get("watchdog_tripped"):
        status, error = "failed", f"watchdog tripped at t={stats.get('trip_time_s')} s (feedback lost)"
    info = master.info
    info.status = status
    info.reached_ns = state["k"] * period_ns
    try:
        data = read_csv(out / "results.csv")
    except (OSError, ValueError, StopIteration):
        data = None
    metrics, verdicts = _judge_run(scn, data, info, variant)
    manifest = {
        "scenario": scn.name, "file": scenario, "mode": "hil", "bus": bus if bus != "virtual" else "virtual (hub + node on 127.0.0.1)",
        "resolved": scn.raw, "status": status, "error": error or None, "stop_time_s": stop_ns / 1e9,
        "reached_time_s": info.reached_ns / 1e9, "wall_time_s": _time.perf_counter() - wall0, "loop": stats,
        "metrics": metrics, "verdicts": [v.as_dict() for v in verdicts], "results": "results.csv", "trace": "trace.asc",
        "fmu_checksums": checksums, "versions": package_versions(), "seed": scn.seed,
    }
    write_manifest(out / "manifest.json", manifest)
    return manifest
