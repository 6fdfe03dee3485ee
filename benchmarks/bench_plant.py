"""Microseconds per 1/800 s step of the Exudyn robot plants and the cuff sensing (native components).

Run: ``.venv/bin/python benchmarks/bench_plant.py [--steps N] [--profile NAME] [--no-fmu]``.

Each plant case sets its torque inputs every step (as a master would), then
times ``do_step`` alone with ``time.perf_counter_ns``. The first case is the
plant as configured in ``scenarios/yang2024-obstacle.toml`` (HTDA variant),
replaying the inputs the full scenario gave it over its first seconds, so
the foot really walks, touches the ground and meets the box; the others
drive the torque inputs with sines.

Baseline in the same run: **Exudyn alone**, the same system advanced by
Exudyn's ``SolveSteps`` with a pre-step function that does nothing (no cuff
or contact forces, no outputs): the floor that no Python-side work can go
below. ``ratio`` is the component's median over that floor.

Targets: issue 8, the obstacle scenario's plant <= 40 us and the sensing
"a few" us (5 us here); issue 3, robot alone <= 20 us, robot + human +
cuffs + contact <= 50 us. The sensing line compares the component with
its former array path (``interaction_from_cuffs``, arrays in and out) in
the same run.

Set ``EXUDYN_MODULE=fast`` in the environment to load Exudyn's build without
range checks (``exudynCPPfast``; AVX2, results differ in the last bits),
which lowers the Exudyn share. ``--profile NAME`` prints a cProfile table
for one case.
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus.plant import LLRR2HumanPlant, LLRR2Plant, WLLRR4HumanPlant, WLLRR4Plant  # noqa: E402

SCENARIO = ROOT / "scenarios" / "yang2024-obstacle.toml"
OBSTACLE_CASE = "llrr2_human, yang2024-obstacle inputs"

CASES = {
    # (class, parameters, target us); the obstacle case takes its parameters and inputs from the scenario
    OBSTACLE_CASE: (LLRR2HumanPlant, None, 40.0),
    "llrr2 robot alone": (LLRR2Plant, {}, 20.0),
    "llrr2 robot alone, substeps=1": (LLRR2Plant, {"substeps": 1}, 20.0),
    "llrr2 + human + cuffs + contact": (LLRR2HumanPlant, {"ground_height": 0.90, "obstacle_1_height": 0.1}, 50.0),
    "llrr2 + human ..., substeps=1": (
        LLRR2HumanPlant, {"ground_height": 0.90, "obstacle_1_height": 0.1, "substeps": 1}, 50.0),
    "wllrr4 robot alone": (WLLRR4Plant, {}, None),
    "wllrr4 + humans + cuffs + contact": (WLLRR4HumanPlant, {"ground_height": 0.90}, None),
}

SENSING_TARGET = 5.0  # [us]

FMU_CASES = {
    "FMU llrr2 robot alone": ("llrr2", {}),
    "FMU llrr2 + human + cuffs + contact": ("llrr2_human", {"ground_height": 0.90, "obstacle_1_height": 0.1}),
}


def record_obstacle_scenario(stop: float) -> dict:
    """Parameters and per-step inputs of the plant and the sensing in the obstacle scenario (HTDA)."""
    from cosim.master import Master
    from cosim.scenario import load_scenario
    from cosim.scenario.runner import build_system

    scn = load_scenario(SCENARIO, {"scenario.stop_time": stop}, variant="htda")
    system, _ = build_system(scn)
    rec: dict = {}
    for name in ("plant", "sensing"):
        c = system.components[name]
        rec[name] = {"params": dict(c.p), "inputs": []}

        def recording(t, dt, f=c._do_step, c=c, inputs=rec[name]["inputs"]):
            inputs.append(list(c.u))
            f(t, dt)

        c._do_step = recording
    m = Master(system)
    m.initialize(scn.stop_ns)
    m.run(scn.stop_ns)
    for c in system.components.values():
        c.terminate()
    return rec


def _make(cls, params):
    c = cls()
    c.set_many(params)
    c.initialize(0)
    return c


def _sine_inputs(c, steps: int) -> list[list[float]]:
    n = len(c.input_ports)
    return [[8.0 * math.sin(0.02 * k + i) for i in range(n)] for k in range(steps)]


def _run(c, inputs, warm_up: int, step=None) -> np.ndarray:
    """Per-step times [us] of ``step`` (default ``c.do_step``) after ``warm_up`` untimed steps."""
    t, dt = 0, c.period_ns
    times = np.empty(len(inputs) - warm_up)
    clock = time.perf_counter_ns
    for k, u in enumerate(inputs):
        c.u[:] = u
        if step is None:
            t0 = clock()
            c.do_step(t, dt)
            t1 = clock()
        else:
            t0 = clock()
            step(t, dt)
            t1 = clock()
        if k >= warm_up:
            times[k - warm_up] = t1 - t0
        t += dt
    return times * 1e-3


def bench(cls, params, inputs, warm_up: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Per-step times [us] of the component and of Exudyn alone on the same system."""
    c = _make(cls, params)
    us = _run(c, inputs, warm_up)
    c.check_outputs_finite()
    c.terminate()
    # Exudyn alone: same system and step, no Python work per substep
    c = _make(cls, params)
    plant = c.plant
    if plant.human is not None:
        plant.mbs.SetPreStepUserFunction(lambda mbs, t: True)
    it, solver, mbs, ss = plant.solver.it, plant.solver, plant.mbs, plant.settings
    start = c._start_ns

    def solve(t, dt):
        it.endTime = (t + dt - start) * 1e-9
        solver.SolveSteps(mbs, ss)

    floor = _run(c, inputs, warm_up, solve)
    c.terminate()
    return us, floor


def bench_sensing(params, inputs, warm_up: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Per-step times [us] of the sensing component and of its former array path."""
    from controllers.interaction_sensing import interaction_from_cuffs
    from fmus.sensing import CuffInteraction

    c = _make(CuffInteraction, params)
    us = _run(c, inputs, warm_up)
    geo = c._geo
    u, y = c.u, c.y

    def array_path(t, dt):  # the component's step before issue 8: arrays in and out
        tau, f = interaction_from_cuffs(geo, u[4], u[5], (u[0], u[1]), (u[2], u[3]))
        y[0], y[1], y[2], y[3] = float(tau[0]), float(tau[1]), float(f[0]), float(f[1])
        y[4] = math.hypot(y[2], y[3])

    base = _run(c, inputs, warm_up, array_path)
    c.terminate()
    return us, base


def profile(name: str, steps: int, rec: dict | None) -> None:
    cls, params, _ = CASES[name]
    if params is None:
        params, inputs = rec["plant"]["params"], rec["plant"]["inputs"]
    else:
        inputs = _sine_inputs(cls(), steps)
    c = _make(cls, params)
    prof = cProfile.Profile()
    prof.runcall(_run, c, inputs, 0)
    c.terminate()
    pstats.Stats(prof).sort_stats("tottime").print_stats(15)


def _row(name, us, floor, target) -> str:
    med, p99 = float(np.median(us)), float(np.percentile(us, 99))
    verdict = "-" if target is None else ("meets" if med <= target else "MISSES")
    tgt = "-" if target is None else f"{target:.0f}"
    fl = float(np.median(floor))
    return f"{name:40s} {med:9.1f} {p99:9.1f} {fl:12.1f} {med / fl:6.2f} {tgt:>7s}  {verdict}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000,
                    help="timed steps per case (the scenario replay: at most 6 s of it)")
    ap.add_argument("--profile", choices=sorted(CASES), default=None)
    ap.add_argument("--no-fmu", action="store_true", help="skip the exported-FMU cases")
    args = ap.parse_args()
    warm_up = 200
    # the scenario's first seconds: ground contact every stride from the start, the first box at ~3.4 s
    stop = min(6.0, (args.steps + warm_up) * 1.25e-3)
    rec = record_obstacle_scenario(stop) if args.profile in (None, OBSTACLE_CASE) else None
    if args.profile:
        profile(args.profile, args.steps, rec)
        return
    import exudyn

    print(f"exudyn {exudyn.__version__} ({exudyn._compiledModuleName}), steps of 1.25 ms; "
          f"obstacle case: the scenario's first {stop:g} s")
    print(f"{'case':40s} {'median us':>9s} {'p99 us':>9s} {'Exudyn alone':>12s} {'ratio':>6s} {'target':>7s}  verdict")
    for name, (cls, params, target) in CASES.items():
        if params is None:
            params, inputs = rec["plant"]["params"], rec["plant"]["inputs"]
        else:
            inputs = _sine_inputs(cls(), args.steps + warm_up)
        us, floor = bench(cls, params, inputs, warm_up)
        print(_row(name, us, floor, target))
    us, base = bench_sensing(rec["sensing"]["params"], rec["sensing"]["inputs"], warm_up)
    med, b = float(np.median(us)), float(np.median(base))
    print(f"\n{'sensing (cuff_interaction), same replay':40s} {'median us':>9s} {'p99 us':>9s} {'array path':>12s} "
          f"{'ratio':>6s} {'target':>7s}")
    print(f"{'':40s} {med:9.1f} {float(np.percentile(us, 99)):9.1f} {b:12.1f} {med / b:6.2f} "
          f"{SENSING_TARGET:7.0f}  {'meets' if med <= SENSING_TARGET else 'MISSES'}")
    if args.no_fmu:
        return
    import tempfile
    from functools import partial

    from cosim.fmi.export import export_component
    from cosim.fmi.importer import FMUComponent

    print()
    with tempfile.TemporaryDirectory(prefix="bench_plant_") as tmp:
        for name, (spec, params) in FMU_CASES.items():
            fmu = export_component(spec, tmp)
            cls = partial(FMUComponent, fmu)
            c = _make(cls, params)
            inputs = _sine_inputs(c, args.steps + warm_up)
            us = _run(c, inputs, warm_up)
            c.terminate()
            print(f"{name:40s} {float(np.median(us)):9.1f} {float(np.percentile(us, 99)):9.1f}")


if __name__ == "__main__":
    main()
