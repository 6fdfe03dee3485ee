"""Reduced runs of scenarios/zhou2021-sim1.toml (Zhou 2021 Fig. 5): TDA and AM under the step of eq. 11."""

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.scenario.config import load_scenario
from cosim.scenario.runner import run_scenario

SIM1 = Path(__file__).resolve().parents[2] / "scenarios" / "zhou2021-sim1.toml"


def _run(variant: str, stop_time: float) -> dict:
    scn = load_scenario(SIM1, overrides={"scenario.stop_time": stop_time}, variant=variant)
    res = run_scenario(scn)
    assert res.ok, res.info.error
    return res.data


def _at(data: dict, name: str, t: float) -> float:
    i = int(np.argmin(np.abs(data["time"] - t)))
    return float(data[name][i])


@pytest.fixture(scope="module")
def peaks():
    out = {}
    for v in ("tda_p1", "tda_p3", "losey_p1", "losey_p2"):
        out[v] = float(np.max(_run(v, 5.5)["layer.deformation_hip"]))
    return out


def test_scen_zhou_2021_peak_levels_off_with_prediction_time(peaks):
    # Fig. 5(g): the 2021 normalisation 1 / ((p + delta) ||W||) bounds the peak (measured ratio 1.007)
    assert_allclose(peaks["tda_p3"] / peaks["tda_p1"], 1.0, atol=0.02)


def test_scen_zhou_losey_peak_grows_with_prediction_time(peaks):
    # Fig. 5(j): sqrt(N) / ||W beta|| makes the peak about proportional to p (measured 1.996)
    assert_allclose(peaks["losey_p2"] / peaks["losey_p1"], 2.0, atol=0.05)


def test_scen_zhou_tda_returns_exactly_within_p_after_release():
    d = _run("tda_p1", 7.0)
    t, dev = d["time"], d["layer.deformation_hip"]
    assert_allclose(dev[t > 6.005], 0.0, atol=1e-12)
    assert _at(d, "layer.deformation_hip", 5.5) > 1e-3  # still deformed half-way


def test_scen_zhou_tda_onset_smooth_am_onset_jumps():
    tda = _run("tda_p1", 3.0)
    am = _run("am_table2", 3.0)
    for d, lo, hi in ((tda, 0.0, 0.01), (am, 0.9, 1.01)):
        v = d["layer.qd_d_hip"]
        onset = np.max(np.abs(v[(d["time"] >= 2.0) & (d["time"] <= 2.025)])) / np.max(np.abs(v))
        assert lo <= onset <= hi, onset


def test_scen_zhou_am_matches_eq7_step_response():
    # exact zero-order hold: samples equal the continuous response of M e'' + B e' + K e = 1 from t = 2 s
    d = _run("am_table2", 4.0)
    m, b, k = 0.2, 30.0, 100.0
    s1, s2 = np.roots([m, b, k])
    t = d["time"]
    sel = (t >= 2.0) & (t <= 4.0)
    tau = t[sel] - 2.0
    expected = (1.0 - (s2 * np.exp(s1 * tau) - s1 * np.exp(s2 * tau)) / (s2 - s1)) / k
    assert_allclose(d["layer.deformation_hip"][sel], expected.real, atol=1e-12)


def test_scen_zhou_am_large_inertia_rings():
    d = _run("am_heavy", 10.0)
    t, dev = d["time"], d["layer.deformation_hip"]
    contact = dev[(t >= 2.0) & (t <= 5.0)]
    assert contact.max() / contact[-1] - 1.0 > 0.03          # overshoot (zeta = 0.67: 5.8 %)
    assert -dev[t > 5.0].min() / dev.max() > 0.03            # swings past the reference after release
