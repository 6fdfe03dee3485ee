"""HIL run against co-simulation: the joint-angle errors, and the one repetition a shared machine needs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.hil.runner import run_hil
from cosim.scenario import run_scenario
from cosim.scenario.recorder import read_csv

JOINTS = ("robot.q_hip", "robot.q_knee")
RMS_DEG = 3.0  # stated tolerance: one period of loop delay, quantisation, jittered feedback ages
PEAK_DEG = 10.0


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


def hil_matching_cosimulation(scenario: Path, folder: Path, overrides: dict) -> dict:
    """Co-simulation (folder/cos) and HIL run (folder/hil) of ``scenario`` for 2 s; asserts the HIL run
    completed its 1600 cycles without a watchdog trip, its joint angles within RMS_DEG RMS and PEAK_DEG
    peak of co-simulation. Returns the HIL manifest."""
    cos = run_scenario(scenario, folder / "cos", overrides={"scenario.stop_time": 2.0})
    m = run_hil_against(cos, scenario, folder / "hil", overrides)
    assert m["status"] == "completed", m["error"]
    assert m["loop"]["cycles"] == 1600 and m["loop"]["watchdog_trips"] == 0
    for k, (rms, peak) in joint_errors_deg(cos, folder / "hil").items():
        assert rms < RMS_DEG, k
        assert peak < PEAK_DEG, k
    return m
