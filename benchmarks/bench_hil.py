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
from cosim.hil.node import DampedJointPlant, run_virtual_mit_node, start_hub_with_mit_node  # noqa: E402
from cosim.hil.protocols.mit_protocol import MitProtocol  # noqa: E402
from cosim.hil.realtime import LoopConfig, RealTimeLoop, WatchdogConfig  # noqa: E402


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


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="run length [s] (the issue asks for 60)")
    ap.add_argument("--joints", type=int, default=2, help="joints on the bus (one leg: 2)")
    ap.add_argument("--layout", choices=("hub", "separate"), default="hub")
    ap.add_argument("--spin", action="store_true", help="hub polls without sleeping")
    ap.add_argument("--no-fifo", action="store_true", help="do not attempt SCHED_FIFO")
    ap.add_argument("--node-fifo", action="store_true", help="attempt SCHED_FIFO for the hub/node process too")
    ap.add_argument("--window", type=float, default=0.7, help="receive window [fraction of the period]")
    ap.add_argument("--json", type=Path, help="also write the summary here")
    args = ap.parse_args(argv)
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)

    ctx = multiprocessing.get_context("spawn")
    opts = {"model": "AK80-9", "motor_ids": tuple(range(1, args.joints + 1))}
    plant = functools.partial(DampedJointPlant, n_joints=args.joints, inertia=0.05, damping=0.5)
    procs = []
    if args.layout == "hub":
        proc, stop, port, stats = start_hub_with_mit_node(
            opts, plant, ctx=ctx, spin=args.spin, realtime_priority=9 if args.node_fifo else None
        )
        procs.append((proc, stop))
    else:
        hub_proc, hub_stop, port = start_hub_process(ctx)
        procs.append((hub_proc, hub_stop))
        stop, ready, stats = ctx.Event(), ctx.Event(), ctx.Queue()
        node = ctx.Process(target=run_virtual_mit_node, args=(BusConfig.socketcand(port), opts, plant, stop, ready, stats), daemon=True)
        node.start()
        ready.wait(30)
        procs.insert(0, (node, stop))
    bus = open_bus(BusConfig.socketcand(port))
    cfg = LoopConfig(
        realtime_priority=None if args.no_fifo else 10,
        torque_limit=10.0,
        receive_window=args.window,
        watchdog=WatchdogConfig(feedback_timeout_s=0.02),
    )
    loop = RealTimeLoop(bus, MitProtocol(**opts), PDController(args.joints), cfg)
    t_wall = time.perf_counter()
    try:
        result = loop.run(args.duration)
    finally:
        bus.shutdown()
        for p, s in procs:
            s.set()
        node_stats = stats.get(timeout=30)
        for p, _ in procs:
            p.join(10)
    wall = time.perf_counter() - t_wall
    s = result.summary()
    s.update(layout=args.layout, hub_spin=args.spin, joints=args.joints, duration_s=args.duration, wall_s=wall, node=node_stats)
    T_us = 1e6 / 800.0
    rows = [
        ("deadline misses [% of cycles]", f"{s['deadline_miss_pct']:.3f}", "", "< 0.5"),
        ("wake-up jitter [us]", f"{s['wakeup_jitter_median_us']:.1f}", f"{s['wakeup_jitter_p99_us']:.1f}", "p99 < 250"),
        ("round trip [us]", f"{s['round_trip_median_us']:.1f}", f"{s['round_trip_p99_us']:.1f}", f"< {args.window * T_us:.0f} (receive window)"),
        ("controller compute [us/cycle]", f"{s['compute_median_us']:.1f}", f"{s['compute_p99_us']:.1f}", f"< {0.2 * T_us:.0f}"),
    ]
    print(f"HIL benchmark: {args.joints} MIT joints at 800 Hz, {s['cycles']} cycles ({args.duration:g} s), "
          f"layout={args.layout}, hub spin={args.spin}, node FIFO={args.node_fifo}, window {args.window:g} T, {s['scheduler']}, bus load {s['bus_load']:.1%}")
    print(f"{'metric':34s} {'median':>10s} {'p99':>10s}   target")
    for name, med, p99, target in rows:
        print(f"{name:34s} {med:>10s} {p99:>10s}   {target}")
    c = s
    print(f"replies on time {c['replies_on_time']}, late {c['replies_late']}, missing {c['replies_missing']}, "
          f"skipped cycles {c['skipped_cycles']}, watchdog trips {c['watchdog_trips']}, node replies {node_stats['replies']}")
    if args.json:
        args.json.write_text(json.dumps({k: v for k, v in s.items()}, indent=2, default=str))
    return s


if __name__ == "__main__":
    main()
