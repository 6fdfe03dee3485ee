"""Benchmark of the human leg: microseconds per 800 Hz step, native.

Prints, for each case, the median and 99th percentile of the time of one
update (set the four inputs + do_step) over several thousand steps of a
walking leg, against the target of 50 us. The machine is shared, so each
case runs REPEATS times and the repetition with the lowest median is
reported (the least disturbed one). Run with

    .venv/bin/python benchmarks/bench_human.py
"""

from __future__ import annotations

import math
import statistics
import time

from fmus.human_leg import HumanLeg, TwoLegHuman
from human_models.leg import make_leg

PERIOD = 1_250_000
TARGET_US = 50.0
STEPS = 8000
WARMUP = 800
REPEATS = 3


def _percentile(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def _inputs(k):
    t = k * PERIOD * 1e-9
    w = 2 * math.pi / 1.885
    return 0.3 * math.sin(w * t), 0.5 + 0.4 * math.sin(w * t - 1.0), 0.3 * w * math.cos(w * t), 0.4 * w * math.cos(w * t - 1.0)


def bench_component(cls, params, suffixes):
    c = cls()
    c.set_many(params)
    c.initialize(0)
    names = [[f"{n}{s}" for n in ("q_hip", "q_knee", "qd_hip", "qd_knee")] for s in suffixes]
    times = []
    for k in range(WARMUP + STEPS):
        u = _inputs(k)
        t0 = time.perf_counter_ns()
        for group in names:
            for name, value in zip(group, u):
                c.set_input(name, value)
        c.do_step(k * PERIOD, PERIOD)
        t1 = time.perf_counter_ns()
        if k >= WARMUP:
            times.append((t1 - t0) / 1000.0)
    c.terminate()
    return times


def bench_core(**kw):
    leg = make_leg(1.75, 70.0, **kw)
    times = []
    for k in range(WARMUP + STEPS):
        u = _inputs(k)
        t0 = time.perf_counter_ns()
        leg.step(*u)
        t1 = time.perf_counter_ns()
        if k >= WARMUP:
            times.append((t1 - t0) / 1000.0)
    return times


def main() -> None:

    cases = [
        ("HumanLeg component, normal gait", lambda: bench_component(HumanLeg, {}, [""]), TARGET_US),
        ("HumanLeg component, obstacle intention", lambda: bench_component(HumanLeg, {"intention_kind": 1}, [""]), TARGET_US),
        (
            "HumanLeg component, step length +0.10 m",
            lambda: bench_component(HumanLeg, {"intention_kind": 2, "step_length_change": 0.1}, [""]),
            TARGET_US,
        ),
        ("HumanLeg component, stroke preset SS#1", lambda: bench_component(HumanLeg, {"subject": 4, "side": 0}, [""]), TARGET_US),
        ("HumanLeg component, tremor on", lambda: bench_component(HumanLeg, {"tremor_amplitude": 0.1}, [""]), TARGET_US),
        ("HumanLegModel core, normal gait", lambda: bench_core(), TARGET_US),
        ("HumanLegModel core, 4 muscle substeps", lambda: bench_core(substeps=4), None),
        ("TwoLegHuman component (both legs)", lambda: bench_component(TwoLegHuman, {}, ["_l", "_r"]), 2 * TARGET_US),
    ]
    print(f"human leg, {STEPS} steps of 1.25 ms each after {WARMUP} warm-up steps, native Python, best of {REPEATS}")
    print(f"{'case':44s} {'median us':>10s} {'p99 us':>10s} {'target us':>10s}  verdict")
    for name, run, target in cases:
        runs = [run() for _ in range(REPEATS)]
        times = min(runs, key=statistics.median)
        med, p99 = statistics.median(times), _percentile(times, 0.99)
        if target is None:
            print(f"{name:44s} {med:10.1f} {p99:10.1f} {'-':>10s}  (info)")
        else:
            verdict = "meets" if med <= target else "MISSES"
            print(f"{name:44s} {med:10.1f} {p99:10.1f} {target:10.1f}  {verdict} (median)")


if __name__ == "__main__":
    main()
