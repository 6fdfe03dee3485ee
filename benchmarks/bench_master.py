"""Master overhead per component step: native path, FMU path, fmpy's hand loop, ecospy.

A chain of N cheap components (integrators y' = k u, each fed by the one
before) is run for a fixed number of steps:

* native: our master stepping the Python Integrator components;
* FMU path: our master stepping the C integrator FMU (tests/fmu_sources,
  compiled here), so the FMU's own work is negligible and the master's cost
  shows;
* fmpy hand loop: the same FMUs driven by a plain Python loop with fmpy's
  ``setReal``/``doStep``/``getReal`` (the baseline);
* ecospy (a C++ master), when it is installed.

Targets: FMU path at most 0.5 x the fmpy hand loop; native at most 1 us per
component step. Run: ``.venv/bin/python benchmarks/bench_master.py``.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fmu_sources"))

from build_c_fmu import build_c_fmu  # noqa: E402

from cosim.fmi import FMUComponent  # noqa: E402
from cosim.master import Master, System  # noqa: E402
from fmus.examples import Integrator  # noqa: E402

N = 10
PERIOD = 1_250_000
TICKS = 4000
REPEAT = 5


def chain(make) -> System:
    s = System("chain")
    for i in range(N):
        c = s.add(make(f"c{i}"))
        c.set("k", 0.5)
        if i:
            s.connect(f"c{i - 1}.y", f"c{i}.u")
    s.set_input("c0.u", 1.0)
    return s


def run_master(make) -> tuple[float, list]:
    s = chain(make)
    m = Master(s, record=[f"c{N - 1}.y"], record_interval_ns=PERIOD * TICKS)
    t0 = time.perf_counter()
    m.run(PERIOD * TICKS)
    return time.perf_counter() - t0, m.rows[-1][1]


def own_step_cost() -> float:
    """Cost of Integrator._do_step alone (to split the native time)."""
    c = Integrator(name="x", period_ns=PERIOD)
    c.initialize(0)
    n = 200_000
    f = c._do_step
    t0 = time.perf_counter()
    for k in range(n):
        f(k, PERIOD)
    return (time.perf_counter() - t0) / n


def fmpy_hand_loop(fmu: Path) -> tuple[float, float]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    unzip = extract(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmus = []
    for i in range(N):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"c{i}")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.setReal([vr["k"]], [0.5])
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append(f)
    vu, vy = [vr["u"]], [vr["y"]]
    h = PERIOD / 1e9
    outs = [0.0] * N
    t0 = time.perf_counter()
    for k in range(TICKS):
        t = k * h
        for i, f in enumerate(fmus):
            f.setReal(vu, [1.0 if i == 0 else outs[i - 1]])
            f.doStep(t, h)
            outs[i] = f.getReal(vy)[0]
    wall = time.perf_counter() - t0
    for f in fmus:
        f.terminate()
        f.freeInstance()
    return wall, outs[-1]


def ecospy_loop(fmu: Path) -> tuple[float, float] | None:
    """The same chain in ecospy (needs Debian's libtbb12); None when it is not installed."""
    try:
        from ecospy import EcosSimulation, EcosSimulationStructure
    except Exception:
        return None
    ss = EcosSimulationStructure()
    for i in range(N):
        ss.add_model(f"c{i}", str(fmu))
    for i in range(1, N):
        ss.make_real_connection(f"c{i - 1}::y", f"c{i}::u")
    ss.add_parameter_set("init", {**{f"c{i}::k": 0.5 for i in range(N)}, "c0::u": 1.0})
    with EcosSimulation(structure=ss, step_size=PERIOD / 1e9) as sim:
        sim.init(parameter_set="init")
        t0 = time.perf_counter()
        sim.step(TICKS)
        wall = time.perf_counter() - t0
        return wall, sim.get_real(f"c{N - 1}::y")


def best(fn, *a):
    walls = []
    res = None
    for _ in range(REPEAT):
        w, res = fn(*a)
        walls.append(w)
    return min(walls), statistics.median(walls), res


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_c_fmu("c_integrator", Path(tmp))
        steps = N * TICKS
        nat = best(run_master, lambda n: Integrator(name=n, period_ns=PERIOD))
        fm = best(run_master, lambda n: FMUComponent(fmu, name=n, period_ns=PERIOD))
        hand = best(fmpy_hand_loop, fmu)
        own = own_step_cost()
        eco = best(ecospy_loop, fmu) if ecospy_loop(fmu) is not None else None
    us = lambda w: w / steps * 1e6  # noqa: E731
    print(f"chain of {N} integrators, {TICKS} steps each ({steps} component steps); best of {REPEAT} runs\n")
    print(f"{'path':34s} {'us/comp step':>13s} {'ratio vs fmpy loop':>19s} {'target':>16s}")
    print(f"{'fmpy hand loop (baseline)':34s} {us(hand[0]):13.2f} {1.0:19.2f} {'':>16s}")
    print(f"{'cosim master, FMU path':34s} {us(fm[0]):13.2f} {fm[0] / hand[0]:19.2f} {'<= 0.50 x':>16s}")
    print(f"{'cosim master, native path':34s} {us(nat[0]):13.2f} {nat[0] / hand[0]:19.2f} {'<= 1.00 us':>16s}")
    print(f"{'  of which component _do_step':34s} {own * 1e6:13.2f}")
    print(f"{'  master overhead (native)':34s} {us(nat[0]) - own * 1e6:13.2f}")
    if eco is None:
        print(f"{'ecospy (C++ master)':34s} {'not installed':>13s}")
    else:
        print(f"{'ecospy (C++ master)':34s} {us(eco[0]):13.2f} {eco[0] / hand[0]:19.2f}   (Jacobi: y = {eco[2]:.12g})")
    same = abs(nat[2][0] - fm[2][0]) < 1e-12 and abs(fm[2][0] - hand[2]) < 1e-12
    print(f"\nfinal outputs agree across paths: {same} ({nat[2][0]:.12g}, {fm[2][0]:.12g}, {hand[2]:.12g})")


if __name__ == "__main__":
    main()
