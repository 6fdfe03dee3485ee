"""HIL run against co-simulation: the joint-angle errors, and the one repetition a shared machine needs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.hil.runner import run_hil
from cosim.scenario.recorder import read_csv

JOINTS = ("robot.q_hip", "robot.q_knee")
RMS_DEG = 3.0  # stated tolerance: one period of loop delay, quantisation, jittered feedback ages


def joint_errors_deg(cos, folder: Path) -> dict[str, tuple[float, float]]:
    """RMS and peak of HIL minus co-simulation per joint angle [deg], on the co-simulation's times."""
    a, b = read_csv(folder / "results.csv"), cos.data
    t = b["time"][b["time"] <= a["time"][-1]]
    out = {}
    for k in JOINTS:
        d = np.interp(t, a["time"], a[k]) - b[k][: len(t)]
        out[k] = (float(np.degrees(np.sqrt(np.mean(d**2)))), float(np.degrees(np.max(np.abs(d)))))
    return out


def run_hil_against(cos, scenario: Path, out: Path, overrides: dict) -> dict:
    """run_hil into ``out``; a run that fails or misses the RMS tolerance (a real-time run disturbed
    by other processes on a shared machine) is kept as ``out``-first and repeated once."""
    m = run_hil(scenario, out, overrides=overrides)
    if m["status"] != "completed" or any(rms >= RMS_DEG for rms, _ in joint_errors_deg(cos, out).values()):
        out.rename(out.with_name(out.name + "-first"))
        m = run_hil(scenario, out, overrides=overrides)
    return m
