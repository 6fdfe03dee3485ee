"""An SSP written by hand, the way another tool would, using only the SSP 1.0 standard.

No rehab-cosim annotation: the periods come from the FMUs' DefaultExperiment
step sizes (1 ms for the C integrator, 1.25 ms for the gain); parameter values come from a referenced .ssv file,
an inline ParameterSet on a component, and a system-level binding with
``element.connector`` names and a ``prefix``. The FMUs are a C FMU (not
built by our exporter) and one of our exported FMUs.
"""

from __future__ import annotations

import shutil
import zipfile

import pytest
from numpy.testing import assert_allclose

from cosim.master import Master
from cosim.ssp import SSPError, read_ssp

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="integrate-and-amplify"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    generationTool="a text editor">
  <ssd:System name="root">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding prefix="root.">
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="initial">
            <ssv:Parameters>
              <ssv:Parameter name="root.integ.y0"><ssv:Real value="1.0"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="integ" source="resources/c_integrator.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="1"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="k" kind="parameter"><ssc:Real unit="1/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ElementGeometry x1="0" y1="0" x2="10" y2="10"/>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/integ.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="amp" type="application/x-fmu-sharedlibrary" source="resources/gain.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="1"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="1"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="initial">
                <ssv:Parameters>
                  <ssv:Parameter name="k"><ssv:Real value="3.0"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="integ" startConnector="y" endElement="amp" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="1/s"><ssc:BaseUnit s="-1"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>
</ssd:SystemStructureDescription>
"""

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="initial" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="k"><ssv:Real value="0.5" unit="1/s"/></ssv:Parameter>
    <ssv:Parameter name="u"><ssv:Real value="2.0"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


@pytest.fixture
def hand_written(tmp_path, foreign):
    from cosim.scenario.runner import exported_fmu
    from fmus.examples import Gain

    d = tmp_path / "handmade"
    (d / "resources").mkdir(parents=True)
    shutil.copy(foreign("c_integrator"), d / "resources" / "c_integrator.fmu")
    shutil.copy(exported_fmu(Gain), d / "resources" / "gain.fmu")
    (d / "SystemStructure.ssd").write_text(SSD)
    (d / "resources" / "integ.ssv").write_text(SSV)
    return d


def _check_run(imported):
    assert not imported.annotated
    system = imported.system
    assert {n: c.period_ns for n, c in system.components.items()} == {"integ": 1_000_000, "amp": 1_250_000}
    assert system.components["integ"].p["k"] == 0.5
    assert system.components["integ"].p["y0"] == 1.0
    assert system.components["amp"].p["k"] == 3.0
    assert system.input_values[("integ", "u")] == 2.0  # a value bound to an input: a fixed input
    assert imported.stop_ns == 1_000_000_000
    m = Master(system, method=imported.method, record=["integ.y", "amp.y"])
    m.run(imported.stop_ns)
    t = [r[0] * 1e-9 for r in m.rows]
    y = [r[1][0] for r in m.rows]
    amp = [r[1][1] for r in m.rows]
    # y' = k u with y(0) = y0: y = 1 + 0.5 * 2 t (exact for a constant input)
    assert_allclose(y, [1.0 + t_ for t_ in t], rtol=1e-12, atol=1e-12)
    # the gain (1.25 ms) samples y (1 ms) and holds its output: 3 y lags by at most one
    # integrator period and two gain periods, 3 * dy/dt * 3.5 ms = 1.05e-2; it never leads
    lag_bound = 3.0 * 1.0 * (1.0e-3 + 2 * 1.25e-3)
    ideal = [3.0 * (1.0 + t_) for t_ in t]
    assert_allclose(amp, ideal, rtol=0, atol=lag_bound)
    assert max(a - b for a, b in zip(amp, ideal)) <= 1e-12
    assert_allclose(amp[0], 3.0, rtol=1e-12)


def test_hand_written_ssd_folder_loads_and_runs(hand_written):
    imported = read_ssp(hand_written / "SystemStructure.ssd")
    _check_run(imported)


def test_hand_written_ssp_archive_loads_and_runs(hand_written, tmp_path):
    ssp = tmp_path / "handmade.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        for f in sorted(hand_written.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(hand_written).as_posix())
    _check_run(read_ssp(ssp))


def test_unconnected_input_keeps_its_start_value(hand_written):
    (hand_written / "resources" / "integ.ssv").write_text(SSV.replace('<ssv:Parameter name="u"><ssv:Real value="2.0"/></ssv:Parameter>', ""))
    imported = read_ssp(hand_written)
    assert imported.defaulted_inputs == ["integ.u"]
    assert imported.system.input_values[("integ", "u")] == 0.0


def test_system_parameter_naming_no_element(hand_written):
    ssd = hand_written / "SystemStructure.ssd"
    ssd.write_text(SSD.replace("root.integ.y0", "root.nobody.y0"))
    with pytest.raises(SSPError, match=r"system parameter 'root\.nobody\.y0' does not name element\.connector"):
        read_ssp(hand_written)


def test_parameter_value_for_an_output(hand_written):
    (hand_written / "resources" / "integ.ssv").write_text(SSV.replace('name="u"', 'name="y"'))
    with pytest.raises(SSPError, match=r"integ\.ssv: line \d+: parameter integ\.y: is an output"):
        read_ssp(hand_written)


def test_fmu_without_period_needs_a_default_step(hand_written, tmp_path):
    """Without our annotation and without a DefaultExperiment step size there is no period to use."""
    src = hand_written / "resources" / "c_integrator.fmu"
    patched = tmp_path / "patched.fmu"
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(patched, "w") as zo:
        for item in zi.infolist():
            data = zi.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b' stepSize="0.001"', b"")
            zo.writestr(item, data)
    shutil.move(patched, src)
    with pytest.raises(SSPError, match=r"component integ \(the SSP gives no period for it\): .*no DefaultExperiment stepSize"):
        read_ssp(hand_written)
