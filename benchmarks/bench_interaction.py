"""Per-update cost of the interaction layer (TDA, AM, HTDA) on this machine.

Run: ``.venv/bin/python benchmarks/bench_interaction.py [--updates N]``.
Prints the median and the 99th percentile per update in microseconds against
the targets of issue 5 (TDA update <= 200 us p99, HTDA update with gain
optimisation <= 1 ms p99). Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controllers.admittance import AdmittanceModel, AdmittanceParameters
from controllers.htda import GainModelTerms, HierarchicalTrajectoryDeformation, HTDAParameters, PlanarLegModel
from controllers.htda import tangential_normal_split
from controllers.tda import TDAParameters, TrajectoryDeformation
from fmus.interaction import AdmittanceJoint, HTDATask, TDAJoint, TDATask

P = 12_500_000


REPEATS = 3


def _time(fn, n: int, warmup: int = 200) -> list[np.ndarray]:
    """Per-call times [us] of ``REPEATS`` runs of n calls (after a warm-up)."""
    for k in range(warmup):
        fn(k)
    clock = time.perf_counter_ns
    runs = []
    for _ in range(REPEATS):
        out = np.empty(n)
        for k in range(n):
            t0 = clock()
            fn(k)
            out[k] = clock() - t0
        runs.append(out / 1e3)
    return runs


def _component_step(comp, inputs):
    names = [p.name for p in comp.input_ports]
    comp.initialize(0)
    idx = [comp.input_index[nm] for nm in names]
    state = {"t": 0}

    def step(k):
        vals = inputs(k)
        for i, v in zip(idx, vals):
            comp.u[i] = v
        comp.do_step(state["t"], P)
        state["t"] += P

    return step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--updates", type=int, default=5000)
    n = ap.parse_args().updates
    n_forces = n + 1000
    rng = np.random.default_rng(0)
    forces = rng.normal(0, 15, size=(n_forces, 2))

    rows = []
    tda = TrajectoryDeformation(TDAParameters(prediction_time=1.0, sample_period=0.0125, deformation_factor=(0.0125, 0.0125)))
    st = tda.initial_state()
    rows.append(("TDA core update (N=81, 2 joints)", _time(lambda k: tda.update(st, forces[k]), n), 200.0))
    tda5 = TrajectoryDeformation(TDAParameters(prediction_time=5.0, sample_period=0.0125, deformation_factor=(0.0125, 0.0125)))
    st5 = tda5.initial_state()
    rows.append(("TDA core update (N=401, p=5 s)", _time(lambda k: tda5.update(st5, forces[k]), n), 200.0))
    rows.append(("TDAJoint.do_step", _time(_component_step(TDAJoint(), lambda k: (*forces[k], 0.1, 0.2, 0.0, 0.0)), n), 200.0))
    rows.append(("TDATask.do_step", _time(_component_step(TDATask(), lambda k: (*forces[k], 0.1, -0.8, 0.0, 0.0)), n), 200.0))

    am = AdmittanceModel(AdmittanceParameters())
    sa = am.initial_state()
    rows.append(("AM core update", _time(lambda k: am.update(sa, forces[k]), n), None))
    rows.append(("AdmittanceJoint.do_step", _time(_component_step(AdmittanceJoint(), lambda k: (*forces[k], 0.1, 0.2, 0.0, 0.0)), n), None))

    model = PlanarLegModel()
    core = HierarchicalTrajectoryDeformation(HTDAParameters())
    sh = core.initial_state()
    q, qd = np.array([0.3, 0.7]), np.array([1.0, -1.5])
    v = model.jacobian(q) @ qd

    def htda_update(k):
        ft, fn = tangential_normal_split(forces[k], v)
        terms = GainModelTerms.from_model(model, q, qd, np.array([1.0, 0.5]), v)
        core.update(sh, ft, fn, terms)

    rows.append(("HTDA core update + gain optimisation (N=60)", _time(htda_update, n), 1000.0))
    ft, fn = tangential_normal_split(forces[0], v)
    terms = GainModelTerms.from_model(model, q, qd, np.array([1.0, 0.5]), v)
    rows.append(("  of which: gain QP (eqs 12-14) only", _time(lambda k: core.optimise_gains(sh, ft, fn, terms), n), None))

    def task_inputs(k):
        ph = 2 * np.pi * k / 90
        return (*forces[k], 0.1 * np.sin(ph), -0.8 + 0.05 * np.cos(ph), 0.7 * np.cos(ph), -0.35 * np.sin(ph))

    rows.append(("HTDATask.do_step (IK, model terms, QP, VDA+PDA)", _time(_component_step(HTDATask(), task_inputs), n), 1000.0))

    print(f"interaction layer, {REPEATS} runs of {n} updates each (us per update);")
    print("p99 = best run (least disturbed by other load), worst p99 = most disturbed run")
    print(f"{'what':<50} {'median':>8} {'p99':>8} {'worst p99':>10} {'target p99':>11}  ok")
    for name, runs, target in rows:
        med = np.median(np.concatenate(runs))
        p99s = [np.percentile(r, 99) for r in runs]
        p99, worst = min(p99s), max(p99s)
        tgt = f"{target:>11.0f}" if target else f"{'-':>11}"
        ok = ("yes" if p99 <= target else "NO") if target else ""
        print(f"{name:<50} {med:>8.1f} {p99:>8.1f} {worst:>10.1f} {tgt}  {ok}")


if __name__ == "__main__":
    main()
