"""Slow controller-side components in a worker process (cosim.hil.offload).

The claim of docs/hil.md: an offloaded component's outputs reach the fast
components at exactly the tick they would in co-simulation (one slow period
after the sample), so a master run with the HTDA layer in the worker gives
the same numbers as the in-process run, bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.errors import HILError, ScenarioError
from cosim.hil.offload import OffloadWorker, check_offloadable, collect_due, offloaded_stand_in
from cosim.hil.split import HILSpec
from cosim.master import Master
from cosim.scenario.config import load_scenario
from cosim.scenario.runner import build_system

ROOT = Path(__file__).resolve().parents[2]
SCN = str(ROOT / "scenarios" / "hil-yang2024-obstacle.toml")
# 3.5 s: the first raised swing (toe-off 3.016 s) deforms the path, so HTDA's
# gain optimisation and both VDA and PDA are exercised
SHORT = {"scenario.stop_time": 3.5}
SIGNALS = ["interaction.des_x", "interaction.des_y", "interaction.deformation_y", "interaction.mu",
           "assist.tau_hip", "assist.tau_knee", "plant.q_hip", "plant.q_knee"]


def _run(offload: bool):
    scn = load_scenario(SCN, SHORT)
    system, _ = build_system(scn)
    worker, stand_ins = None, []
    if offload:
        worker = OffloadWorker(SCN, SHORT, None, ["interaction"], timeout_s=5.0)
        stand_ins.append(offloaded_stand_in(system.components["interaction"], worker))
        system.components["interaction"] = stand_ins[0]
    try:
        m = Master(system, method=scn.method, record=SIGNALS)
        m.initialize(scn.stop_ns)
        if offload:
            check_offloadable(system, ["interaction"], m.base_ns, scn.method, scn.label)
        for k in range(scn.stop_ns // m.base_ns):
            collect_due(stand_ins, k * m.base_ns)
            m.tick(k)
        m.terminate()
        return np.array([r[1] for r in m.rows]), (stand_ins[0].stats() if offload else None)
    finally:
        if worker is not None:
            worker.close()


def test_offloaded_htda_reproduces_the_in_process_run_exactly():
    inline, _ = _run(False)
    off, stats = _run(True)
    assert inline.shape == off.shape == (2800, len(SIGNALS))
    assert np.max(np.abs(inline[:, 2])) > 0.01  # the path was deformed by more than 1 cm: HTDA was active
    assert_allclose(off, inline, rtol=0, atol=0)
    assert stats["steps"] == 280 and stats["worker_compute_median_us"] > 0.0


def test_offload_refuses_same_period_consumer_and_fast_components():
    scn = load_scenario(SCN)
    system, _ = build_system(scn)
    system.components["assist"].period_ns = system.components["interaction"].period_ns
    with pytest.raises(HILError, match="hil.offload 'interaction': output des_[a-z]+ feeds assist.des_[a-z]+ at the same period 12500000 ns"):
        check_offloadable(system, ["interaction"], 1_250_000, "gauss-seidel", "x.toml")
    check_offloadable(system, ["interaction"], 1_250_000, "jacobi", "x.toml")  # held values only: fine
    with pytest.raises(HILError, match=r"hil.offload 'safety': its period 1250000 ns is not at least two loop periods \(2500000 ns\)"):
        check_offloadable(system, ["safety"], 1_250_000, "gauss-seidel", "x.toml")
    with pytest.raises(HILError, match="hil.offload 'nope' is not a controller-side component"):
        check_offloadable(system, ["nope"], 1_250_000, "gauss-seidel", "x.toml")


def test_offload_keys_checked_in_the_hil_table():
    spec = HILSpec.from_scenario(load_scenario(SCN))
    assert spec.offload == ("interaction",)
    assert_allclose([spec.offload_timeout, spec.sensor_timeout], [0.1, 0.05])
    with pytest.raises(ScenarioError, match="hil.offload = 'person' is on the plant side"):
        HILSpec.from_scenario(load_scenario(SCN, {"hil.offload": ["person"]}))
    with pytest.raises(ScenarioError, match="hil.offload = 'htda' is not a component of the scenario"):
        HILSpec.from_scenario(load_scenario(SCN, {"hil.offload": ["htda"]}))
    with pytest.raises(ScenarioError, match=r"hil.offload_timeout = -1: expected a time > 0 s"):
        HILSpec.from_scenario(load_scenario(SCN, {"hil.offload_timeout": -1}))


def test_worker_errors_are_reported_with_the_component():
    worker = OffloadWorker(SCN, {"components.interaction.parameters.mu_min": 900.0}, None, ["interaction"], timeout_s=5.0)
    try:
        scn = load_scenario(SCN)
        system, _ = build_system(scn)
        stand_in = offloaded_stand_in(system.components["interaction"], worker)
        with pytest.raises(HILError, match="hil.offload worker: component interaction: init .*mu bounds"):
            stand_in.initialize(0)
    finally:
        worker.close()
    assert not worker.process.is_alive()


def test_non_finite_output_of_the_worker_is_refused_with_its_name():
    worker = OffloadWorker(SCN, None, None, ["interaction"], timeout_s=5.0)
    try:
        system, _ = build_system(load_scenario(SCN))
        stand_in = offloaded_stand_in(system.components["interaction"], worker)
        stand_in.initialize(0)
        stand_in.u[2] = float("nan")  # ref_x: des_x = ref_x + deformation
        stand_in.do_step(0, stand_in.period_ns)
        with pytest.raises(HILError, match=r"hil.offload: component interaction: output des_x = nan at t=0.0125 s"):
            stand_in.collect()
        stand_in.terminate()
    finally:
        worker.close()
