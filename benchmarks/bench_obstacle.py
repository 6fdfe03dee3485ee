"""Performance report: the full obstacle scenario and sweep throughput.

Measures, each against its baseline in the same run:

* the HTDA variant of scenarios/yang2024-obstacle.toml (plant with human,
  human model, hybrid controller at 800 Hz, HTDA at 80 Hz, supervisor):
  real-time factor on the native path and with every component as its
  exported FMU (targets: >= 20x and >= 10x on one core), with the cost of
  each component's step;
* where a tick's time goes against the 20x / 10x budgets (62.5 / 125 us per
  800 Hz tick): the floor that no work inside the components can go below
  (Exudyn's own step, the master with every other step a no-op, the plant's
  unavoidable Exudyn calls) and, for the FMU path, what the FMU calls add
  (each component's FMU step minus its native step, same run);
* sweep throughput (runs per minute, 4 s runs of the same scenario) with 1
  and 2 local workers and with a local Dask cluster of 1 and 2 workers
  (target: 2 workers >= 1.8 x 1), on started and warmed-up workers;
  measure it on an otherwise idle machine.

Run: ``.venv/bin/python benchmarks/bench_obstacle.py [--quick] [--repeat N] [--native-only] [--no-sweeps]``.
``--repeat N`` keeps the best of N runs of each path (the machine is shared:
single runs vary by 10-20 %); ``--native-only`` skips the FMU path and the sweeps, ``--no-sweeps`` the sweeps.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "yang2024-obstacle.toml"
SWEEP_SCENARIO = SCENARIO


def _system(fmu: bool, stop: float):
    """The scenario (HTDA variant, ``stop`` s) and its built system."""
    from cosim.scenario import load_scenario
    from cosim.scenario.runner import build_system

    scn = load_scenario(SCENARIO, {"scenario.stop_time": stop}, variant="htda")
    return scn, build_system(scn, fmu=fmu)[0]


def _run_timed(scn, system) -> float:
    """Wall time [s] of the master's run of ``system``, recording as the scenario says."""
    from cosim.master import Master

    m = Master(system, record=list(scn.record.signals), record_interval_ns=scn.record.interval_ns)
    m.initialize(scn.stop_ns)
    t0 = time.perf_counter()
    m.run(scn.stop_ns)
    return time.perf_counter() - t0


def run_rtf(fmu: bool, stop: float) -> tuple[float, dict[str, float], int]:
    scn, system = _system(fmu, stop)
    cost: dict[str, float] = {}
    for name, c in system.components.items():
        f = c._do_step

        def timed(t, dt, f=f, name=name):
            t0 = time.perf_counter()
            f(t, dt)
            cost[name] = cost.get(name, 0.0) + time.perf_counter() - t0

        c._do_step = timed
    return stop / _run_timed(scn, system), cost, scn.stop_ns // 1_250_000


def run_floor(stop: float, plant_io: bool = False) -> tuple[float, float, int]:
    """The least a tick of this system can cost with these tools: [us per 800 Hz tick].

    The scenario's system under the same master with the same recording, but
    every component's step does nothing except the plant's, which advances
    the same Exudyn system by Exudyn's ``SolveSteps`` alone (the pre-step
    function that computes cuff and contact forces replaced by one that does
    nothing, no outputs read). With ``plant_io`` the plant also makes the
    Exudyn calls its step cannot do without, with no arithmetic between them:
    per substep the pre-step function writes the joint-force vector and,
    from the second substep on, reads the state (coordinates and velocities,
    for the cuff and contact forces; the first substep uses the state read
    after the last step, as the plant does); after the step it reads
    coordinates, velocities and accelerations (its outputs). Returns (whole tick, Exudyn's share, ticks):
    no Python work inside the components can make a tick cheaper than this.
    """
    scn, system = _system(False, stop)
    exudyn_s = [0.0]
    clock = time.perf_counter
    for name, c in system.components.items():
        if name != "plant":
            c._do_step = lambda t, dt: None
            continue

        def solve(t, dt, c=c, ctx=[]):
            if not ctx:  # the plant's Exudyn system exists once it is initialised
                plant = c.plant
                sd, tree, forces = plant.sd, plant.robot_tree, plant._motor_c + plant.tau_human

                first = [True]

                def pre_step(mbs, t):
                    # as the plant: the first substep reuses the state read at the end of the last step
                    if not first[0]:
                        sd.GetODE2Coordinates().tolist(), sd.GetODE2Coordinates_t().tolist()
                    first[0] = False
                    mbs.SetObjectParameter(tree, "jointForceVector", forces)
                    return True

                plant.mbs.SetPreStepUserFunction(pre_step if plant_io else (lambda mbs, t: True))
                ctx.extend((plant.solver.it, plant.solver, plant.mbs, plant.settings, c._start_ns, sd, first))
            it, solver, mbs, ss, start, sd, _ = ctx
            t0 = clock()
            it.endTime = (t + dt - start) * 1e-9
            solver.SolveSteps(mbs, ss)
            t1 = clock()
            exudyn_s[0] += t1 - t0
            if plant_io:
                sd.GetODE2Coordinates().tolist(), sd.GetODE2Coordinates_t().tolist()
                sd.GetODE2Coordinates_tt().tolist()
                ctx[-1][0] = True

        c._do_step = solve
    wall = _run_timed(scn, system)
    ticks = scn.stop_ns // 1_250_000
    for c in system.components.values():
        c.terminate()
    return wall / ticks * 1e6, exudyn_s[0] / ticks * 1e6, ticks


def sweep_throughput(executor: str, workers: int, runs: int) -> float:
    """Runs per minute on a started, warmed-up executor (worker start-up is not part of throughput)."""
    from cosim.sweep import run_sweep
    from cosim.sweep.runner import make_executor

    # the obstacle scenario's HTDA variant, 4 s per run, differing in the walking speed
    plan = [
        {"scenario.stop_time": 4.0, "components.plant.parameters.walking_speed": 0.45 + 0.01 * i}
        for i in range(runs)
    ]
    with make_executor(executor, workers) as ex, tempfile.TemporaryDirectory() as tmp:
        ex.warm_up(SWEEP_SCENARIO, variant="htda")
        t0 = time.perf_counter()
        res = run_sweep(SWEEP_SCENARIO, plan, Path(tmp), executor=ex, variant="htda")
        wall = time.perf_counter() - t0
    assert res.complete
    return runs / wall * 60.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--repeat", type=int, default=1, help="best of N runs per path (real-time factor and costs)")
    ap.add_argument("--native-only", action="store_true", help="only the native path, no FMU path, no sweeps")
    ap.add_argument("--no-sweeps", action="store_true", help="real-time factors and costs only")
    args = ap.parse_args()
    stop = 3.0 if args.quick else 6.0
    print(f"obstacle scenario, HTDA variant, {stop:g} s simulated\n")
    print(f"{'path':10s} {'real-time factor':>17s} {'target':>8s}")
    rows = {}
    for fmu in (False,) if args.native_only else (False, True):
        runs = [run_rtf(fmu, stop) for _ in range(max(1, args.repeat))]
        rtf, ticks = max(r[0] for r in runs), runs[0][2]
        cost = {name: min(r[1][name] for r in runs) for name in runs[0][1]}  # least disturbed run per component
        rows[fmu] = (rtf, cost, ticks)
        print(f"{'FMU' if fmu else 'native':10s} {rtf:16.1f}x {'>= 10x' if fmu else '>= 20x':>8s}")
    print(f"\nper-component step cost [us per 800 Hz tick]   native    FMU   FMU/native")
    nat, fm = rows[False][1], rows[True][1] if True in rows else {}
    ticks = rows[False][2]
    for name in sorted(nat, key=lambda n: -nat[n]):
        a, b = nat[name] / ticks * 1e6, fm.get(name, float("nan")) / ticks * 1e6
        print(f"  {name:44s} {a:7.1f} {b:7.1f} {b / a:8.2f}")
    bare, exu = min(run_floor(stop)[:2] for _ in range(max(1, args.repeat)))
    floor = min(run_floor(stop, plant_io=True)[0] for _ in range(max(1, args.repeat)))
    tick = {fmu: 1250.0 / rows[fmu][0] for fmu in rows}  # [us] wall per 800 Hz tick
    print("\nwhere a tick's time goes [us per 800 Hz tick]        native      FMU")
    print(f"  budget at the target (1250 us / 20, / 10)          {62.5:7.1f} {125.0:8.1f}")
    print(f"  measured tick                                      {tick[False]:7.1f} {tick.get(True, float('nan')):8.1f}")
    print(f"  floor: Exudyn's SolveSteps alone (robot + human)   {exu:7.1f} {exu:8.1f}")
    print(f"  floor: + master with every other step a no-op      {bare:7.1f} {bare:8.1f}")
    print(f"  floor: + the plant's Exudyn calls (state, forces)  {floor:7.1f} {floor:8.1f}")
    if True in rows:
        # what the FMU interface adds per tick: each component's FMU step minus its native step
        over = sum(fm[n] - nat[n] for n in nat) / ticks * 1e6
        print(f"  FMU calls (fmpy -> pythonfmu -> Python), all steps {'':7s} {over:8.1f}")
        print(f"  floor of the path                                  {floor:7.1f} {floor + over:8.1f}")
    print(f"  => left for all components' own work at the target {62.5 - floor:7.1f} "
          f"{125.0 - floor - (over if True in rows else 0.0):8.1f}")
    print(f"     their work today (measured tick - floor)        {tick[False] - floor:7.1f} "
          f"{tick.get(True, float('nan')) - floor - (over if True in rows else 0.0):8.1f}")
    if args.native_only or args.no_sweeps:
        return
    runs = 6 if args.quick else 12
    print(f"\nsweep throughput, {runs} runs of {SWEEP_SCENARIO.name} (4 s simulated each) [runs/min]")
    print(f"{'executor':10s} {'1 worker':>9s} {'2 workers':>10s} {'ratio':>7s} {'target':>8s}")
    for ex in ("local", "dask"):
        one = sweep_throughput(ex, 1, runs)
        two = sweep_throughput(ex, 2, runs)
        print(f"{ex:10s} {one:9.1f} {two:10.1f} {two / one:7.2f} {'>= 1.8':>8s}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
