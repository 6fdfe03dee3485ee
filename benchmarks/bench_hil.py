"""HIL benchmark: the 800 Hz real-time loop over the cross-process virtual CAN bus.

The controller (a joint PD in numpy) runs in this process against the
virtual MIT node (AK80-9 drives, damped joints) in another process, through
the socketcand-compatible hub on 127.0.0.1, with python-can's stock
socketcand client. Prints deadline misses, wake-up jitter, round trip and
controller compute time per cycle against their targets.

    .venv/bin/python benchmarks/bench_hil.py                 # 10 s
    .venv/bin/python benchmarks/bench_hil.py --duration 60   # the issue's 60 s run
    .venv/bin/python benchmarks/bench_hil.py --layout separate --spin

``--layout hub`` (default) runs the node inside the hub's process (one
process hop each way); ``separate`` runs hub and node as two processes (two
hops). ``--spin`` lets the hub poll without sleeping (one busy core).

Pacing as ``cosim hil`` runs it (the default): the loop under SCHED_FIFO 10
where permitted, with the cyclic garbage collector frozen and off for the
run (``LoopConfig.freeze_gc``); the hub/node process under SCHED_FIFO 9 and
without the cyclic collector too. ``--compare`` measures the previous
pacing (loop collector on, node under SCHED_OTHER with its collector on)
against that one, interleaved in ``--rounds`` segments of ``duration /
rounds`` each so that both see the same machine load, and prints both with
their ratio:

    .venv/bin/python benchmarks/bench_hil.py --compare --duration 60 --rounds 4

``--obstacle N`` runs the HTDA obstacle scenario as HIL
(scenarios/hil-yang2024-obstacle.toml, 6 s each) N times with the 80 Hz
interaction layer inside the loop (``hil.offload = []``) and N times with it
offloaded to its worker process (the scenario's setting), alternately, and
prints the deadline misses of both:

    .venv/bin/python benchmarks/bench_hil.py --obstacle 3

``--protocols`` runs ``cosim hil scenarios/hil-llrr2-pd.toml`` over MIT
(the baseline), over CiA 402 (RPDO + SYNC per cycle, two TPDOs back per
drive) and over INNFOS SCA (one current command per drive, one
current-velocity-position reply each), ``--rounds`` rotating runs of
``duration / rounds`` each:

    .venv/bin/python benchmarks/bench_hil.py --protocols --duration 40 --rounds 4
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim.hil.bus import BusConfig, open_bus  # noqa: E402
from cosim.hil.hub import start_hub_process  # noqa: E402
from cosim.hil.virtual_node import DampedJointPlant, run_virtual_node, start_hub_with_node  # noqa: E402
from cosim.hil.protocols.mit.protocol import MitProtocol  # noqa: E402
from cosim.hil.realtime import LoopConfig, RealTimeLoop, WatchdogConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OBSTACLE = ROOT / "scenarios" / "hil-yang2024-obstacle.toml"


class PDController:
    """Joint PD to a 0.5 Hz sine: what a tracking controller costs, minus its model."""

    def __init__(self, n):
        self.tau = np.zeros(n)
        self.kp, self.kd = 20.0, 0.8

    def __call__(self, t, fb):
        ref = 0.3 * np.sin(2 * np.pi * 0.5 * t)
        dref = 0.3 * 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * t)
        np.subtract(ref, fb.q, out=self.tau)
        self.tau *= self.kp
        self.tau += self.kd * (dref - fb.qd)
        return self.tau


def run_segment(args, duration: float, tuned: bool, ctx) -> tuple[dict, dict]:
    """One run of the loop against a fresh node; ``tuned``: the current pacing, else the previous one."""
    opts = {"model": "AK80-9", "motor_ids": tuple(range(1, args.joints + 1))}
    plant = functools.partial(DampedJointPlant, n_joints=args.joints, inertia=0.05, damping=0.5)
    node_fifo = tuned or args.node_fifo
    procs = []
    if args.layout == "hub":
        proc, stop, port, stats = start_hub_with_node(
            "mit", opts, plant, ctx=ctx, spin=args.spin, realtime_priority=9 if node_fifo else None, disable_gc=tuned,
        )
        procs.append((proc, stop))
    else:
        hub_proc, hub_stop, port = start_hub_process(ctx)
        procs.append((hub_proc, hub_stop))
        stop, ready, stats = ctx.Event(), ctx.Event(), ctx.Queue()
        node = ctx.Process(target=run_virtual_node, args=(BusConfig.socketcand(port), "mit", opts, plant, stop, ready, stats), daemon=True)
        node.start()
        ready.wait(30)
        procs.insert(0, (node, stop))
    bus = open_bus(BusConfig.socketcand(port))
    cfg = LoopConfig(
        realtime_priority=None if args.no_fifo else 10,
        torque_limit=10.0,
        receive_window=args.window,
        watchdog=WatchdogConfig(feedback_timeout_s=0.02),
        freeze_gc=tuned,
    )
    loop = RealTimeLoop(bus, MitProtocol(**opts), PDController(args.joints), cfg)
    try:
        result = loop.run(duration)
    finally:
        bus.shutdown()
        for p, s in procs:
            s.set()
        node_stats = stats.get(timeout=30)
        for p, _ in procs:
            p.join(10)
    return result.summary(), node_stats


def _merge(parts: list[dict]) -> dict:
    """Pool the segments of one configuration: misses summed, percentiles as the worst segment's."""
    out = dict(parts[0])
    cycles = sum(p["cycles"] for p in parts)
    misses = sum(p["deadline_misses"] for p in parts)
    out.update(cycles=cycles, deadline_misses=misses, deadline_miss_pct=100.0 * misses / max(cycles, 1))
    for k in ("replies_on_time", "replies_late", "replies_missing", "skipped_cycles", "watchdog_trips"):
        out[k] = sum(p[k] for p in parts)
    for k in ("wakeup_jitter_median_us", "round_trip_median_us", "compute_median_us"):
        out[k] = float(np.median([p[k] for p in parts]))
    for k in ("wakeup_jitter_p99_us", "round_trip_p99_us", "compute_p99_us"):
        out[k] = max(p[k] for p in parts)
    return out


def _rows(s: dict, window: float) -> list[tuple[str, str, str, str]]:
    T_us = 1e6 / 800.0
    return [
        ("deadline misses [% of cycles]", f"{s['deadline_miss_pct']:.3f}", "", "< 0.5"),
        ("wake-up jitter [us]", f"{s['wakeup_jitter_median_us']:.1f}", f"{s['wakeup_jitter_p99_us']:.1f}", "p99 < 250"),
        ("round trip [us]", f"{s['round_trip_median_us']:.1f}", f"{s['round_trip_p99_us']:.1f}", f"< {window * T_us:.0f} (receive window)"),
        ("controller compute [us/cycle]", f"{s['compute_median_us']:.1f}", f"{s['compute_p99_us']:.1f}", f"< {0.2 * T_us:.0f}"),
    ]


def compare(args, ctx) -> dict:
    seg = args.duration / args.rounds
    parts = {False: [], True: []}
    for r in range(args.rounds):
        for tuned in ((False, True) if r % 2 == 0 else (True, False)):
            parts[tuned].append(run_segment(args, seg, tuned, ctx)[0])
    before, after = _merge(parts[False]), _merge(parts[True])
    print(f"HIL pacing, before/after: {args.joints} MIT joints at 800 Hz, {args.rounds} interleaved segments of {seg:g} s "
          f"per configuration ({before['cycles']} cycles each), {before['scheduler']}")
    print("  before: loop with the cyclic GC on, node SCHED_OTHER with its GC on (the previous pacing)")
    print("  after:  loop gc.freeze() + gc.disable() for the run, node SCHED_FIFO 9 without GC (as cosim hil)")
    print(f"{'metric':34s} {'before':>10s} {'after':>10s} {'after/before':>13s}")
    keys = [("deadline misses [% of cycles]", "deadline_miss_pct"), ("skipped cycles", "skipped_cycles"),
            ("replies missing the window", "replies_missing"), ("wake-up jitter p99 [us]", "wakeup_jitter_p99_us"),
            ("round trip median [us]", "round_trip_median_us"), ("round trip p99 [us]", "round_trip_p99_us"),
            ("controller compute p99 [us]", "compute_p99_us")]
    for name, k in keys:
        b, a = before[k], after[k]
        ratio = f"{a / b:.2f}" if b else "-"
        print(f"{name:34s} {b:>10.3f} {a:>10.3f} {ratio:>13s}")
    return {"before": before, "after": after}


def obstacle(args) -> dict:
    """The obstacle HIL run with the 80 Hz layer inline vs offloaded, alternately."""
    import tempfile

    from cosim.hil.runner import run_hil

    keys = ("deadline_miss_pct", "slow_cycle_deadline_miss_pct", "other_cycle_deadline_miss_pct", "skipped_cycles",
            "slow_cycle_compute_median_us", "slow_cycle_compute_p99_us", "other_cycle_compute_p99_us", "replies_late")
    runs = {"inline": [], "offloaded": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.obstacle):
            for mode in (("inline", "offloaded") if i % 2 == 0 else ("offloaded", "inline")):
                ov = {"hil.feedback_timeout": 0.25}
                if mode == "inline":
                    ov["hil.offload"] = []
                m = run_hil(OBSTACLE, Path(tmp) / f"{mode}{i}", overrides=ov)
                loop = dict(m["loop"] or {})
                loop["status"] = m["status"]
                runs[mode].append(loop)
    print(f"Obstacle HIL run (HTDA at 80 Hz + hybrid at 800 Hz, 6 s, 4800 cycles), {args.obstacle} runs per mode, alternating;")
    print("slow cycles = the cycles in which the 80 Hz layer steps (every 10th); times in us, p99 over each run, then the median over runs")
    print(f"{'metric':36s} {'inline':>16s} {'offloaded':>16s}")
    for k in keys:
        vals = {mode: [r.get(k, float('nan')) for r in rs] for mode, rs in runs.items()}
        def fmt(v):
            return f"{np.median(v):8.2f} [{min(v):.1f}-{max(v):.1f}]" if k.endswith("pct") else f"{np.median(v):16.1f}"
        print(f"{k:36s} {fmt(vals['inline']):>16s} {fmt(vals['offloaded']):>16s}")
    w = [r["offload"]["interaction"] for r in runs["offloaded"] if r.get("offload")]
    if w:
        print(f"offloaded: worker compute median {np.median([x['worker_compute_median_us'] for x in w]):.0f} us, "
              f"p99 {np.median([x['worker_compute_p99_us'] for x in w]):.0f} us; loop cost (send + collect) median "
              f"{np.median([x['loop_cost_median_us'] for x in w]):.0f} us, p99 {np.median([x['loop_cost_p99_us'] for x in w]):.0f} us; "
              f"waits for the worker {sum(x['waits'] for x in w)} of {sum(x['steps'] for x in w)} steps")
    print("status:", {mode: [r["status"] for r in rs] for mode, rs in runs.items()})
    return runs


def protocols(args) -> dict:
    """scenarios/hil-llrr2-pd.toml through `cosim hil` over MIT, CiA 402 and SCA, in rotating order."""
    import tempfile

    from cosim.hil.runner import run_hil

    scn = ROOT / "scenarios" / "hil-llrr2-pd.toml"
    base = {"scenario.stop_time": args.duration / max(args.rounds, 1), "hil.feedback_timeout": 0.25}
    # CiA 402 torque mode: the PD's 60 N.m must fit the drive's max torque (per mille of rated)
    cia = {**base, "hil.protocol": "cia402", "hil.protocol_options": {"rated_torque": 20.0, "max_torque_per_mille": 3000}}
    # SCA: the PD's 60 N.m fits the PR60-100-80's 108 N.m peak torque
    sca = {**base, "hil.protocol": "sca", "hil.protocol_options": {"model": "PR60-100-80"}}
    overrides = {"mit": base, "cia402": cia, "sca": sca}
    names = list(overrides)
    runs = {name: [] for name in names}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for name in names[r % 3:] + names[:r % 3]:  # each protocol first, second and last in turn
                m = run_hil(scn, Path(tmp) / f"{name}{r}", overrides=overrides[name])
                loop = dict(m["loop"] or {})
                loop["status"] = m["status"]
                runs[name].append(loop)
    merged = {k: _merge(v) for k, v in runs.items()}
    print(f"cosim hil scenarios/hil-llrr2-pd.toml (2 joints, 800 Hz) against the virtual node, {args.rounds} "
          f"rotating runs of {base['scenario.stop_time']:g} s per protocol")
    print(f"{'metric':34s} {'MIT (baseline)':>15s} {'CiA 402':>10s} {'CiA/MIT':>8s} {'SCA':>10s} {'SCA/MIT':>8s}")
    for name, k in [("deadline misses [% of cycles]", "deadline_miss_pct"), ("replies missing the window", "replies_missing"),
                    ("round trip median [us]", "round_trip_median_us"), ("round trip p99 [us]", "round_trip_p99_us"),
                    ("controller compute median [us]", "compute_median_us")]:
        b, a, c = merged["mit"][k], merged["cia402"][k], merged["sca"][k]
        ratio = (lambda v: v / b if b else float("nan"))
        print(f"{name:34s} {b:>15.3f} {a:>10.3f} {ratio(a):>8.2f} {c:>10.3f} {ratio(c):>8.2f}")
    print("status:", {k: [r["status"] for r in v] for k, v in runs.items()})
    return merged


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="run length [s] (the issue asks for 60)")
    ap.add_argument("--joints", type=int, default=2, help="joints on the bus (one leg: 2)")
    ap.add_argument("--layout", choices=("hub", "separate"), default="hub")
    ap.add_argument("--spin", action="store_true", help="hub polls without sleeping")
    ap.add_argument("--no-fifo", action="store_true", help="do not attempt SCHED_FIFO for the loop")
    ap.add_argument("--node-fifo", action="store_true", help="(kept for old command lines: the tuned pacing always attempts it)")
    ap.add_argument("--window", type=float, default=0.7, help="receive window [fraction of the period]")
    ap.add_argument("--compare", action="store_true", help="previous pacing vs the current one, interleaved")
    ap.add_argument("--rounds", type=int, default=4, help="segments per configuration with --compare")
    ap.add_argument("--obstacle", type=int, default=0, metavar="N", help="obstacle HIL runs per mode (inline vs offloaded)")
    ap.add_argument("--protocols", action="store_true",
                    help="cosim hil of hil-llrr2-pd over MIT vs CiA 402 vs SCA (--duration split into --rounds runs each)")
    ap.add_argument("--json", type=Path, help="also write the summary here")
    args = ap.parse_args(argv)
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    ctx = multiprocessing.get_context("spawn")
    if args.obstacle:
        out = obstacle(args)
    elif args.protocols:
        out = protocols(args)
    elif args.compare:
        out = compare(args, ctx)
    else:
        t_wall = time.perf_counter()
        s, node_stats = run_segment(args, args.duration, True, ctx)
        s.update(layout=args.layout, hub_spin=args.spin, joints=args.joints, duration_s=args.duration,
                 wall_s=time.perf_counter() - t_wall, node=node_stats)
        print(f"HIL benchmark: {args.joints} MIT joints at 800 Hz, {s['cycles']} cycles ({args.duration:g} s), "
              f"layout={args.layout}, hub spin={args.spin}, window {args.window:g} T, loop {s['scheduler']}, "
              f"node SCHED_FIFO 9 (if permitted), GC frozen, bus load {s['bus_load']:.1%}")
        print(f"{'metric':34s} {'median':>10s} {'p99':>10s}   target")
        for name, med, p99, target in _rows(s, args.window):
            print(f"{name:34s} {med:>10s} {p99:>10s}   {target}")
        print(f"replies on time {s['replies_on_time']}, late {s['replies_late']}, missing {s['replies_missing']}, "
              f"skipped cycles {s['skipped_cycles']}, watchdog trips {s['watchdog_trips']}, node replies {node_stats['replies']}")
        out = s
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=str))
    return out


if __name__ == "__main__":
    main()
