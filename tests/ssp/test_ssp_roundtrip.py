"""Scenario -> .ssp -> imported system: the same rows, bit for bit, and a standard-shaped archive."""

from __future__ import annotations

import csv
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree
from numpy.testing import assert_allclose

from cosim.cli import build_parser
from cosim.master import Master
from cosim.scenario.config import load_scenario
from cosim.scenario.runner import build_system, run_scenario
from cosim.ssp import ANNOTATION_TYPE, load_ssp, read_ssp
from cosim.ssp.schema import NS, validate_tree

MSD_PD = Path(__file__).resolve().parents[2] / "scenarios" / "msd-pd.toml"


def _run(system, stop_ns, **kw):
    m = Master(system, **kw)
    m.run(stop_ns)
    return m.rows, m.record_names


def test_ssp_round_trip_is_bit_identical_to_the_fmu_scenario(msd_ssp):
    scn = load_scenario(MSD_PD)
    original, _ = build_system(scn, fmu=True)
    rows_a, names_a = _run(original, scn.stop_ns, method=scn.method, record=list(scn.record.signals))
    imported = read_ssp(msd_ssp)
    assert imported.stop_ns == scn.stop_ns
    assert imported.method == scn.method
    rows_b, names_b = _run(imported.system, imported.stop_ns, method=imported.method, record=imported.record)
    assert names_b == names_a
    assert len(rows_b) == len(rows_a) == 4001
    assert rows_b == rows_a  # exact: same FMUs, parameters written with repr, same periods and stimuli
    # and the run is the scenario's physics: it settles at kp x_ref / (kp + k)
    assert_allclose(rows_b[-1][1][0], 400.0 * 0.1 / (400.0 + 50.0), atol=1e-6)


def test_round_trip_matches_run_scenario_with_fmu_flag(msd_ssp):
    res = run_scenario(MSD_PD, fmu=True)
    system, stop_ns = load_ssp(msd_ssp)
    rows, names = _run(system, stop_ns, record=["plant.x", "plant.v", "pd.F", "pd.x_ref"])
    got = np.array([r[1] for r in rows])
    want = np.column_stack([res.data[n] for n in names])
    np.testing.assert_array_equal(got, want)


def test_exported_archive_follows_ssp_1_0(msd_ssp):
    with zipfile.ZipFile(msd_ssp) as z:
        names = set(z.namelist())
        assert {"SystemStructure.ssd", "resources/msd_plant.fmu", "resources/pd_position.fmu",
                "resources/plant.ssv", "resources/pd.ssv"} <= names
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        ssv = etree.fromstring(z.read("resources/pd.ssv"))
    validate_tree(ssd, "ssd", "msd-pd.ssp")
    validate_tree(ssv, "ssv", "msd-pd.ssp:resources/pd.ssv")
    ns = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"]}
    assert ssd.get("version") == "1.0"
    comps = ssd.findall("ssd:System/ssd:Elements/ssd:Component", ns)
    assert [c.get("source") for c in comps] == ["resources/msd_plant.fmu", "resources/pd_position.fmu"]
    assert {c.get("type") for c in comps} == {"application/x-fmu-sharedlibrary"}
    force = ssd.find("ssd:System/ssd:Elements/ssd:Component[@name='plant']/ssd:Connectors/ssd:Connector[@name='F']", ns)
    assert force.get("kind") == "input" and force.find("ssc:Real", ns).get("unit") == "N"
    n_unit = ssd.find("ssd:Units/ssc:Unit[@name='N']/ssc:BaseUnit", ns)
    assert (n_unit.get("kg"), n_unit.get("m"), n_unit.get("s")) == ("1", "1", "-2")
    exp = ssd.find("ssd:DefaultExperiment", ns)
    assert_allclose(float(exp.get("stopTime")), 5.0, rtol=0)
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.findall("ssd:System/ssd:Connections/ssd:Connection", ns)]
    assert conns == [("plant", "x", "pd", "x"), ("plant", "v", "pd", "v"), ("pd", "F", "plant", "F")]
    ann = ssd.find(f"ssd:System/ssd:Annotations/ssc:Annotation[@type='{ANNOTATION_TYPE}']", ns)
    periods = {p.get("element"): int(p.get("ns")) for p in ann.iter("{*}Period")}
    assert periods == {"plant": 1_250_000, "pd": 12_500_000}
    kp = ssv.find("ssv:Parameters/ssv:Parameter[@name='kp']/ssv:Real", ns)
    assert_allclose(float(kp.get("value")), 400.0, rtol=0)
    assert kp.get("unit") == "N/m"


def test_cli_ssp_export_and_run(tmp_path, capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    if "ssp" not in sub.choices:  # until the lead lists cosim.ssp.cli in _extra_commands
        from cosim.ssp.cli import add_parser

        add_parser(sub)
    out = tmp_path / "m.ssp"
    args = parser.parse_args(["ssp", "export", str(MSD_PD), "-o", str(out)])
    assert args.func(args) == 0
    assert zipfile.is_zipfile(out)
    args = parser.parse_args(["ssp", "run", str(out), "--out", str(tmp_path / "res")])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "completed" in text
    with open(tmp_path / "res" / "results.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time [s]", "plant.x [m]", "plant.v [m/s]", "pd.F [N]", "pd.x_ref [m]"]
    assert len(rows) == 4002
    assert_allclose(float(rows[-1][1]), 400.0 * 0.1 / 450.0, atol=1e-6)


def test_fixed_inputs_round_trip_as_parameter_values(tmp_path):
    """A scenario's [inputs] become values bound to input connectors, and come back as fixed inputs."""
    import tomllib

    from cosim.scenario.config import parse_scenario
    from cosim.ssp import export_ssp

    raw = tomllib.loads(MSD_PD.read_text())
    del raw["stimuli"]
    raw["inputs"] = {"pd.x_ref": 0.05}
    scn = parse_scenario(raw, path=MSD_PD)
    ssp = export_ssp(scn, tmp_path / "fixed.ssp")
    with zipfile.ZipFile(ssp) as z:
        ssv = etree.fromstring(z.read("resources/pd.ssv"))
    x_ref = ssv.find("{*}Parameters/{*}Parameter[@name='x_ref']/{*}Real")
    assert_allclose(float(x_ref.get("value")), 0.05, rtol=0)
    imported = read_ssp(ssp)
    assert imported.system.input_values == {("pd", "x_ref"): 0.05}
    assert imported.system.stimuli == {}
    original, _ = build_system(scn, fmu=True)
    rows_a, _ = _run(original, scn.stop_ns, record=list(scn.record.signals))
    rows_b, _ = _run(imported.system, imported.stop_ns, record=imported.record)
    assert rows_b == rows_a
    assert_allclose(rows_b[-1][1][0], 400.0 * 0.05 / 450.0, atol=1e-6)


def test_export_validates_what_it_writes(tmp_path, monkeypatch):
    import cosim.ssp.exporter as exporter
    from cosim.ssp import SSPError, export_ssp

    real = exporter.build_documents

    def broken(scn, system):
        ssd, sets, resources = real(scn, system)
        ssd.getroot().find("{*}DefaultExperiment").set("stopTime", "soon")
        return ssd, sets, resources

    monkeypatch.setattr(exporter, "build_documents", broken)
    out = tmp_path / "never.ssp"
    with pytest.raises(SSPError, match=r"never\.ssp \(export of .*msd-pd\.toml\):SystemStructure\.ssd: .*stopTime.*soon"):
        export_ssp(MSD_PD, out)
    assert not out.exists()
