"""Microseconds per 1/800 s step of the Exudyn robot plants (native components).

Run: ``.venv/bin/python benchmarks/bench_plant.py [--steps N] [--profile NAME]``.

Each case sets its torque inputs every step (as a master would), then times
``do_step`` alone with ``time.perf_counter_ns``. Targets (issue 3): robot
alone <= 20 us, robot + human + cuffs + contact <= 50 us.

Set ``EXUDYN_MODULE=fast`` in the environment to load Exudyn's build without
range checks (``exudynCPPfast``), which roughly halves the solver's share.
``--profile NAME`` prints a cProfile table for one case.
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import time

import numpy as np

from fmus.plant import LLRR2HumanPlant, LLRR2Plant, WLLRR4HumanPlant, WLLRR4Plant

CASES = {
    "llrr2 robot alone": (LLRR2Plant, {}, 20.0),
    "llrr2 robot alone, substeps=1": (LLRR2Plant, {"substeps": 1}, 20.0),
    "llrr2 + human + cuffs + contact": (LLRR2HumanPlant, {"ground_height": 0.90, "obstacle_1_height": 0.1}, 50.0),
    "llrr2 + human ..., substeps=1": (
        LLRR2HumanPlant, {"ground_height": 0.90, "obstacle_1_height": 0.1, "substeps": 1}, 50.0),
    "wllrr4 robot alone": (WLLRR4Plant, {}, None),
    "wllrr4 + humans + cuffs + contact": (WLLRR4HumanPlant, {"ground_height": 0.90}, None),
}


FMU_CASES = {
    "FMU llrr2 robot alone": ("llrr2", {}),
    "FMU llrr2 + human + cuffs + contact": ("llrr2_human", {"ground_height": 0.90, "obstacle_1_height": 0.1}),
}


def _make(cls, params):
    c = cls()
    c.set_many(params)
    c.initialize(0)
    inputs = [p.name for p in c.input_ports]
    return c, inputs


def _drive(c, inputs, k):
    for i, name in enumerate(inputs):
        c.set_input(name, 8.0 * math.sin(0.02 * k + i))


def bench(cls, params, steps: int) -> np.ndarray:
    c, inputs = _make(cls, params)
    t, dt = 0, c.period_ns
    for k in range(200):  # warm-up
        _drive(c, inputs, k)
        c.do_step(t, dt)
        t += dt
    times = np.empty(steps)
    clock = time.perf_counter_ns
    for k in range(steps):
        _drive(c, inputs, k)
        t0 = clock()
        c.do_step(t, dt)
        times[k] = clock() - t0
        t += dt
    c.check_outputs_finite()
    c.terminate()
    return times * 1e-3


def profile(name: str, steps: int) -> None:
    cls, params, _ = CASES[name]
    c, inputs = _make(cls, params)
    state = {"t": 0}

    def run():
        for k in range(steps):
            _drive(c, inputs, k)
            c.do_step(state["t"], c.period_ns)
            state["t"] += c.period_ns

    prof = cProfile.Profile()
    prof.runcall(run)
    pstats.Stats(prof).sort_stats("tottime").print_stats(15)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--profile", choices=sorted(CASES), default=None)
    ap.add_argument("--no-fmu", action="store_true", help="skip the exported-FMU cases")
    args = ap.parse_args()
    if args.profile:
        profile(args.profile, args.steps)
        return
    import exudyn

    print(f"exudyn {exudyn.__version__} ({exudyn._compiledModuleName}), {args.steps} steps of 1.25 ms")
    print(f"{'case':38s} {'median us':>10s} {'p99 us':>10s} {'target us':>10s}  verdict")
    for name, (cls, params, target) in CASES.items():
        us = bench(cls, params, args.steps)
        med, p99 = float(np.median(us)), float(np.percentile(us, 99))
        verdict = "-" if target is None else ("meets" if med <= target else "MISSES")
        tgt = "-" if target is None else f"{target:.0f}"
        print(f"{name:38s} {med:10.1f} {p99:10.1f} {tgt:>10s}  {verdict}")
    if args.no_fmu:
        return
    import tempfile
    from functools import partial

    from cosim.fmi.export import export_component
    from cosim.fmi.importer import FMUComponent

    with tempfile.TemporaryDirectory(prefix="bench_plant_") as tmp:
        for name, (spec, params) in FMU_CASES.items():
            fmu = export_component(spec, tmp)
            us = bench(partial(FMUComponent, fmu), params, args.steps)
            print(f"{name:38s} {float(np.median(us)):10.1f} {float(np.percentile(us, 99)):10.1f} {'-':>10s}  -")


if __name__ == "__main__":
    main()
