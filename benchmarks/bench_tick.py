"""The 800 Hz tick of the obstacle scenario, this tree against a git revision, in the same run.

A refactor of the component contract or the master must not make the 800 Hz
tick slower. This benchmark measures the native path of the HTDA variant of
scenarios/yang2024-obstacle.toml (plant with the human leg, person, sensing,
gate, HTDA at 80 Hz, hybrid at 800 Hz, supervisor, CFP probe) in this working
tree and in a checkout of ``--against REV`` (a temporary ``git worktree``),
each measurement in a fresh interpreter whose ``sys.path`` starts with that
tree. The two trees alternate (A B B A A B ...) so that a machine whose load
drifts during the run affects both alike; the table keeps the best and the
median of each and their ratio (this tree over the revision: below 1 is faster).

Run: ``.venv/bin/python benchmarks/bench_tick.py [--against REV] [--repeat N] [--stop S]``
(default: ``--against HEAD~1 --repeat 5 --stop 2``). Measure on an otherwise idle
machine; a ratio within a few percent of 1 is measurement noise.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Runs inside the measured tree: build the scenario's system, run the master, print us per tick.
_PROBE = r"""
import json, sys, time
from pathlib import Path
root, stop = Path(sys.argv[1]), float(sys.argv[2])
from cosim.scenario import load_scenario
from cosim.scenario.runner import build_system
from cosim.master import Master
scn = load_scenario(root / "scenarios" / "yang2024-obstacle.toml", {"scenario.stop_time": stop}, variant="htda")
system = build_system(scn, fmu=False)[0]
m = Master(system, record=list(scn.record.signals), record_interval_ns=scn.record.interval_ns)
m.initialize(scn.stop_ns)
t0 = time.perf_counter()
m.run(scn.stop_ns)
wall = time.perf_counter() - t0
import cosim
print(json.dumps({"us_per_tick": wall / (scn.stop_ns // 1_250_000) * 1e6, "cosim": cosim.__file__}))
"""


def measure(tree: Path, stop: float) -> float:
    """One run of the scenario in ``tree`` [us per 800 Hz tick]."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(tree), str(stop)],
        cwd=tree, env=env, capture_output=True, text=True, check=False,
    )
    if out.returncode != 0:
        raise SystemExit(f"bench_tick: the run in {tree} failed:\n{out.stderr.strip()}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    if not res["cosim"].startswith(str(tree)):
        raise SystemExit(f"bench_tick: {tree} imported cosim from {res['cosim']}, not from the tree")
    return res["us_per_tick"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="HEAD~1", help="git revision to compare with (default HEAD~1)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per tree, alternating (default 5)")
    ap.add_argument("--stop", type=float, default=2.0, help="simulated time per run [s] (default 2)")
    args = ap.parse_args(argv)
    rev = subprocess.run(["git", "rev-parse", "--short", args.against], cwd=ROOT, capture_output=True, text=True)
    if rev.returncode != 0:
        raise SystemExit(f"bench_tick: --against {args.against!r}: not a git revision of {ROOT}")
    rev_id = rev.stdout.strip()
    with tempfile.TemporaryDirectory(prefix="bench_tick_") as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), rev_id], cwd=ROOT, check=True)
        try:
            times: dict[str, list[float]] = {"tree": [], "base": []}
            trees = {"tree": ROOT, "base": base}
            for i in range(args.repeat):
                order = ("tree", "base") if i % 2 == 0 else ("base", "tree")
                for name in order:
                    times[name].append(measure(trees[name], args.stop))
                print(f"  run {i + 1}/{args.repeat}: tree {times['tree'][-1]:.1f} us, {rev_id} {times['base'][-1]:.1f} us",
                      flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False)
    best = {k: min(v) for k, v in times.items()}
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"\n800 Hz tick of yang2024-obstacle (htda, native, {args.stop:g} s, {args.repeat} runs each, alternating)")
    print(f"{'':>22} {'best [us]':>10} {'median [us]':>12}")
    print(f"{'this tree':>22} {best['tree']:>10.1f} {med['tree']:>12.1f}")
    print(f"{rev_id:>22} {best['base']:>10.1f} {med['base']:>12.1f}")
    print(f"{'ratio tree / ' + rev_id:>22} {best['tree'] / best['base']:>10.3f} {med['tree'] / med['base']:>12.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
