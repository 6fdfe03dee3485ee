"""Exported FMUs: complete modelDescription, fmpy validate, fmpy's own simulate_fmu."""

from __future__ import annotations

import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.cli import main
from cosim.fmi.export import validate_fmu


@pytest.mark.parametrize("name", ["msd_plant", "pd_position", "gain", "integrator"])
def test_exported_fmu_validates(name, exported):
    fmu = exported(name)
    assert validate_fmu(fmu) == []


def test_model_description_is_complete(exported):
    root = ET.fromstring(zipfile.ZipFile(exported("pd_position")).read("modelDescription.xml"))
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    assert units == {"s", "m", "m/s", "N", "N/m", "N.s/m"}
    variables = root.find("ModelVariables").findall("ScalarVariable")
    by_name = {v.get("name"): v for v in variables}
    assert {n: v.find("Real").get("unit") for n, v in by_name.items()} == {
        "communication_period": "s", "x_ref": "m", "x": "m", "v": "m/s", "F": "N", "kp": "N/m", "kd": "N.s/m", "F_max": "N"
    }
    assert by_name["communication_period"].find("Real").get("start") == "0.0125"
    assert by_name["kp"].find("Real").get("min") == "0.0"
    outputs = root.find("ModelStructure/Outputs").findall("Unknown")
    # F (index 5) depends directly on x_ref, x, v (indices 2, 3, 4); index 1 is communication_period
    assert [(u.get("index"), u.get("dependencies")) for u in outputs] == [("5", "2 3 4")]
    assert [u.get("index") for u in root.find("ModelStructure/InitialUnknowns")] == ["5"]
    dexp = root.find("DefaultExperiment")
    assert float(dexp.get("stepSize")) == 0.0125


def test_state_only_outputs_declare_no_dependencies(exported):
    root = ET.fromstring(zipfile.ZipFile(exported("msd_plant")).read("modelDescription.xml"))
    deps = [u.get("dependencies") for u in root.find("ModelStructure/Outputs")]
    assert deps == ["", ""]


def test_exported_fmu_runs_in_fmpy_simulate_fmu(exported):
    """fmpy's own master, not ours: the mass-spring-damper under a constant force."""
    from fmpy import simulate_fmu

    res = simulate_fmu(
        str(exported("msd_plant")), stop_time=2.0, step_size=0.00125,
        start_values={"F": 10.0, "mass": 1.0, "stiffness": 100.0, "damping": 2.0},
    )
    t = res["time"]
    # closed form: x = F/k (1 - e^{-zeta w t}(cos wd t + zeta/sqrt(1-zeta^2) sin wd t))
    w, zeta = 10.0, 0.1
    wd = w * np.sqrt(1 - zeta**2)
    x = 0.1 * (1 - np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)))
    assert_allclose(res["x"], x, atol=1e-12)


def test_cosim_export_command(tmp_path, capsys):
    assert main(["export", "gain", "-o", str(tmp_path)]) == 0
    assert (tmp_path / "gain.fmu").is_file()
    assert "no problems" in capsys.readouterr().out


def test_cosim_info_lists_ports_with_units(exported, capsys):
    assert main(["info", str(exported("pd_position"))]) == 0
    out = capsys.readouterr().out
    assert "FMI 2.0" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("kd "))
    assert line.split()[:4] == ["kd", "parameter", "Real", "N.s/m"]


def test_period_override_reaches_the_exported_fmu(exported):
    """A scenario period other than the class default is built into the FMU (communication_period)."""
    from cosim.fmi import FMUComponent
    from fmus.interaction import TDAJoint

    fmu = FMUComponent(exported("tda_joint"), name="t", period_ns=10_000_000)
    native = TDAJoint(name="t", period_ns=10_000_000)
    assert fmu.get("communication_period") == 0.01
    for c in (fmu, native):
        c.set("prediction_time", 0.5)
        c.initialize(0)
        for k in range(60):
            c.set_input("tau_int_hip", 1.0 if k < 20 else 0.0)
            c.do_step(k * 10_000_000, 10_000_000)
    assert fmu.y == native.y
    fmu.terminate()
    native.terminate()


def test_get_and_set_real_mix_ports_parameters_and_refuse_outputs(exported, tmp_path):
    """fmi2GetReal/SetReal on an exported FMU through fmpy's own API: ports, parameters and the
    period in one call read their values; writing an output is refused with an error status."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi1 import FMICallException

    path = str(exported("msd_plant"))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, str(tmp_path / "x")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="m")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["mass"], vr["F"]], [2.0, 10.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(100):
        fmu.doStep(k * 0.00125, 0.00125)
    x, F, mass, period = fmu.getReal([vr["x"], vr["F"], vr["mass"], vr["communication_period"]])
    assert_allclose([F, mass, period], [10.0, 2.0, 0.00125], rtol=0, atol=0)
    assert 0.0 < x < 0.1  # pushed by F = 10 N from rest, below the static F / k
    with pytest.raises(FMICallException):
        fmu.setReal([vr["x"]], [1.0])
    fmu.terminate()
    fmu.freeInstance()
