"""Runs of scenarios/zhou2021-sim2.toml (Zhou 2021 Table III) and its helper component."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.analysis.metrics import dsj_amplitude, epud
from cosim.errors import ParameterError
from cosim.scenario.config import load_scenario
from cosim.scenario.runner import run_scenario
from fmus.interaction import AdmittanceJoint, TDAJoint
from fmus.references import SineGaitReference
from human_models.gait import reference_gait

SIM2 = Path(__file__).resolve().parents[2] / "scenarios" / "zhou2021-sim2.toml"


def _run(variant: str, stop_time: float = 10.0) -> dict:
    res = run_scenario(load_scenario(SIM2, overrides={"scenario.stop_time": stop_time}, variant=variant))
    assert res.ok, res.info.error
    return res.data


@pytest.fixture(scope="module")
def full():
    return {v: _run(v) for v in ("am", "tda")}


def test_scen_zhou_variants_differ_in_one_line():
    raw = tomllib.loads(SIM2.read_text())
    assert raw["variants"] == {
        "am": {"components.interaction.type": "am_joint"},
        "tda": {"components.interaction.type": "tda_joint"},
    }


def test_scen_zhou_interaction_defaults_are_table2():
    # the scenario sets no interaction parameter and relies on these defaults
    am = {p.name: p.start for p in AdmittanceJoint.PORTS}
    tda = {p.name: p.start for p in TDAJoint.PORTS}
    for j in ("hip", "knee"):
        assert_allclose([am[f"inertia_{j}"], am[f"damping_{j}"], am[f"stiffness_{j}"]], [0.2, 30.0, 100.0])
        assert_allclose(tda[f"deformation_factor_{j}"], 0.0125)
    assert_allclose([tda["prediction_time"], tda["normalisation"], am["discretisation"]], [1.0, 0.0, 0.0])


def test_scen_zhou_epud_reduction_matches_table3(full):
    red = []
    for j in ("hip", "knee"):
        e_am = epud(full["am"][f"interaction.tau_int_{j}"], full["am"][f"interaction.deformation_{j}"])
        e_tda = epud(full["tda"][f"interaction.tau_int_{j}"], full["tda"][f"interaction.deformation_{j}"])
        red.append(100.0 * (1.0 - e_tda / e_am))
    assert_allclose(red, [15.85, 14.22], atol=2.0)        # the must-show
    assert_allclose(red, [15.816, 14.178], atol=0.01)     # regression on our numbers


def test_scen_zhou_dsj_reduction_of_desired_above_97_percent(full):
    for j in ("hip", "knee"):
        am = dsj_amplitude(full["am"][f"interaction.q_d_{j}"], 0.01)
        tda = dsj_amplitude(full["tda"][f"interaction.q_d_{j}"], 0.01)
        assert 100.0 * (1.0 - tda / am) > 97.0, (j, am, tda)


def test_scen_zhou_am_deformation_is_eq7_response_to_the_hip_pulse():
    d = _run("am", 1.5)
    m, b, k, tau = 0.2, 30.0, 100.0, 20.0
    s1, s2 = np.roots([m, b, k])
    t = d["time"]
    sel = t >= 0.5
    x = t[sel] - 0.5
    expected = tau / k * (1.0 - (s2 * np.exp(s1 * x) - s1 * np.exp(s2 * x)) / (s2 - s1))
    assert_allclose(d["interaction.deformation_hip"][sel], expected.real, atol=1e-12)
    assert_allclose(d["interaction.deformation_hip"][t < 0.505], 0.0, atol=0.0)


def test_scen_zhou_robot_tracks_with_the_human_torque_acting(full):
    for v in ("am", "tda"):
        d = full[v]
        sel = d["time"] >= 0.2
        for j in ("hip", "knee"):
            err = d[f"robot.q_{j}"][sel] - d[f"interaction.q_d_{j}"][sel]
            assert np.max(np.abs(err)) < 0.03, (v, j)  # [rad]
        # the human torque reaches the joints through the PD feed-forward
        assert_allclose(d["pd.tau_ff_hip"], d["interaction.tau_int_hip"], atol=0.0)


def test_scen_zhou_sine_reference_full_fit_equals_reference_gait():
    c = SineGaitReference()
    c.set("stride_period", 2.0)
    c.initialize(0)
    q0 = reference_gait(0.0)
    assert_allclose([c.get_output("q_ref_hip"), c.get_output("q_ref_knee")], q0[:2], rtol=1e-12)
    assert_allclose([c.get_output("qd_ref_hip"), c.get_output("qd_ref_knee")], [q0[2] / 2.0, q0[3] / 2.0], rtol=1e-12)


def test_scen_zhou_sine_reference_velocity_is_the_derivative():
    c = SineGaitReference()
    c.set("harmonics", 1)
    c.set("phase_offset", 0.3)
    c.initialize(0)
    period = c.period_ns
    q, qd = [], []
    for k in range(3):
        c.do_step(k * period, period)
        q.append(c.get_output("q_ref_knee"))
        qd.append(c.get_output("qd_ref_knee"))
    assert_allclose((q[2] - q[0]) / (2 * period * 1e-9), qd[1], rtol=1e-3)
    a1, b1 = math.radians(-1.91), math.radians(-18.75)
    w = 2 * math.pi / 1.885
    t = 2 * period * 1e-9 + 0.3 * 1.885
    assert_allclose(q[1], math.radians(22.87) + a1 * math.cos(w * t) + b1 * math.sin(w * t), rtol=1e-12)


def test_scen_zhou_sine_reference_rejects_bad_harmonics():
    c = SineGaitReference()
    with pytest.raises(ParameterError):
        c.set("harmonics", 7)
        c.initialize(0)
