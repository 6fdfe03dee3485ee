"""Runs of scenarios/yang2024-step-length.toml (HTDA paper Exp. 2), +10 cm step only.

The full 7.6 s are needed (the change is fully in over stride 3, 5.655-7.540 s), so only
the +0.10 m repetition is run here (about 2.5 s per variant).
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.scenario.config import load_scenario
from cosim.scenario.criteria import compute_metrics
from cosim.scenario.runner import run_scenario

STEP = Path(__file__).resolve().parents[2] / "scenarios" / "yang2024-step-length.toml"


@pytest.fixture(scope="module")
def runs():
    out = {}
    for v in ("am", "tda", "htda"):
        scn = load_scenario(STEP, overrides={"components.person.parameters.step_length_change": 0.10}, variant=v)
        res = run_scenario(scn)
        assert res.ok, res.info.error
        out[v] = (res.data, compute_metrics(scn.metrics, res.data, scn.label))
    return out


def test_scen_htda_step_variants_match_the_obstacle_scenario():
    step = tomllib.loads(STEP.read_text())
    obstacle = tomllib.loads((STEP.parent / "yang2024-obstacle.toml").read_text())
    assert step["variants"] == obstacle["variants"]  # same layers, same calibration
    assert step["components"]["assist"] == obstacle["components"]["assist"]
    assert step["repeat"] == {"components.person.parameters.step_length_change": [0.10, -0.10]}


def test_scen_htda_step_runs_are_finite_and_the_intention_changes(runs):
    for name, (data, m) in runs.items():
        bad = [k for k, v in data.items() if not np.all(np.isfinite(np.asarray(v, dtype=float)))]
        assert bad == [], f"{name}: non-finite samples in {bad}"
        assert_allclose(m["intended_step_change"], 0.10, atol=0.005)


def test_scen_htda_step_metric_ordering(runs):
    e = {v: runs[v][1] for v in runs}
    assert e["htda"]["EPUD"] < e["tda"]["EPUD"] < e["am"]["EPUD"]
    assert e["htda"]["DSJ"] < e["tda"]["DSJ"] < e["am"]["DSJ"]


def test_scen_htda_step_change_is_only_partly_reached(runs):
    # Known gap (see the report): with the robot's force field the achieved step change is
    # a few cm of the intended 10 cm with every layer; HTDA changes it most.
    ch = {v: runs[v][1]["step_change"] for v in runs}
    assert 0.0 < ch["htda"] < 0.05, ch
    assert ch["htda"] > ch["tda"], ch
