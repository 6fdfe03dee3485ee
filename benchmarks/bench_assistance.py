"""Per-update time of the assistance-layer components (800 Hz), median and p99 [us].

Run: ``.venv/bin/python benchmarks/bench_assistance.py [n_updates]``.
Each component is stepped through ``do_step`` (the public call the master
makes, lifecycle checks included) with inputs that change every step, as
in a gait; the hybrid controller's target is 100 us p99 (8 % of 1.25 ms).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from controllers.dmp import ReferenceGait
from controllers.twolink import TwoLinkModel
from fmus.assistance import (
    DMPGaitGenerator,
    HybridController,
    LADRCController,
    PDJointController,
    Regulator,
    SafetySupervisor,
)

P_NS = 1_250_000
TARGETS_US = {"HybridController": 100.0}


def gait_inputs(n: int, period: float = 1.2):
    gait = ReferenceGait()
    model = TwoLinkModel()
    s = (np.arange(n) * 1.25e-3 / period) % 1.0
    q = gait.angles(s)
    qd = gait.derivative(s, 1) / period
    rng = np.random.default_rng(0)
    q_meas = q + rng.normal(0, 0.01, q.shape)
    des = np.array([model.ankle_position(x) for x in q])
    des_v = np.array([model.ankle_jacobian(x) @ v for x, v in zip(q, qd)])
    return q, qd, q_meas, des, des_v


def bench(component, names, values, n):
    component.initialize(0)
    idx = [component.input_index[nm] for nm in names]
    u = component.u
    times = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        row = values[k]
        for i, v in zip(idx, row):
            u[i] = v
        t0 = clock()
        component.do_step(k * P_NS, P_NS)
        times[k] = clock() - t0
    component.terminate()
    return times[n // 10:] * 1e-3  # drop warm-up, us


def main(n: int = 20000) -> None:
    q, qd, q_meas, des, des_v = gait_inputs(n)
    held = (np.arange(n) // 10) * 10  # the 80 Hz interaction layer holds des for 10 steps
    hybrid_ports = ("q_hip", "q_knee", "qd_hip", "qd_knee", "des_x", "des_y", "des_vx", "des_vy")
    cases = [
        ("HybridController", HybridController(), hybrid_ports,
         np.column_stack([q_meas, qd, des[held], des_v[held]]).tolist()),
        ("  des every step", HybridController(), hybrid_ports, np.column_stack([q_meas, qd, des, des_v]).tolist()),
        ("PDJointController", PDJointController(),
         ("q_d_hip", "q_d_knee", "qd_d_hip", "qd_d_knee", "q_hip", "q_knee", "qd_hip", "qd_knee"),
         np.column_stack([q, qd, q_meas, qd]).tolist()),
        ("LADRCController", LADRCController(), ("q_d_hip", "q_d_knee", "q_hip", "q_knee"),
         np.column_stack([q, q_meas]).tolist()),
        ("SafetySupervisor", SafetySupervisor(),
         ("tau_cmd_hip", "tau_cmd_knee", "q_hip", "q_knee", "qd_hip", "qd_knee", "F_int"),
         np.column_stack([80 * np.sin(q * 7), 30 * np.cos(q[:, 1]), q, qd, 100 + 100 * np.sin(q[:, 0])]).tolist()),
        ("DMPGaitGenerator", DMPGaitGenerator(), ("r0",), np.ones((n, 1)).tolist()),
        ("Regulator", Regulator(), ("tau_int_hip", "tau_int_knee"), (15 * np.sin(q * 5)).tolist()),
    ]
    print(f"{'component':<20} {'median [us]':>12} {'p99 [us]':>10} {'max [us]':>10} {'target p99':>11}  verdict")
    for label, comp, names, values in cases:
        t = bench(comp, names, values, n)
        med, p99, mx = np.median(t), np.percentile(t, 99), t.max()
        target = TARGETS_US.get(label)
        tgt = f"{target:.0f}" if target else "-"
        verdict = "" if target is None else ("ok" if p99 <= target else "MISSED")
        print(f"{label:<20} {med:12.1f} {p99:10.1f} {mx:10.1f} {tgt:>11}  {verdict}")
    print(f"({n} updates each, first 10 % dropped; one 800 Hz period is {P_NS / 1e3:.0f} us)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
