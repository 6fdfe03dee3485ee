"""Broken SSPs get one-line errors naming the file, the element or line, and the problem."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest

from cosim.errors import ConnectionError_, ScenarioError
from cosim.ssp import SSPError, load_ssp
from cosim.ssp.schema import parse_and_validate


def _unpacked(ssp: Path, dest: Path, old: str = "", new: str = "", file: str = "SystemStructure.ssd") -> Path:
    """The archive unpacked into ``dest`` with one text replacement in ``file``."""
    with zipfile.ZipFile(ssp) as z:
        z.extractall(dest)
    if old:
        f = dest / file
        text = f.read_text()
        assert old in text, f"test setup: {old!r} not in {file}"
        f.write_text(text.replace(old, new, 1))
    return dest


def _one_line(exc_info) -> str:
    msg = str(exc_info.value)
    assert "\n" not in msg
    return msg


def test_ssp_error_is_a_scenario_error():
    assert issubclass(SSPError, ScenarioError) and issubclass(SSPError, ValueError)


def test_not_well_formed_ssd(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, "</ssd:Elements>", "</ssd:Elementz>")
    with pytest.raises(SSPError, match=r"SystemStructure\.ssd: line \d+: not well-formed XML") as ei:
        load_ssp(d)
    _one_line(ei)


def test_schema_invalid_connector_kind(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, 'name="F" kind="input"', 'name="F" kind="sideways"')
    with pytest.raises(SSPError, match=r"SystemStructure\.ssd: line \d+: not valid against the SSP 1\.0 SSD schema: .*kind.*sideways") as ei:
        load_ssp(d)
    _one_line(ei)


def test_schema_invalid_missing_version(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, ' version="1.0"', "")
    with pytest.raises(SSPError, match=r"line 2: .*SSD schema: .*'version' is required"):
        load_ssp(d)


def test_schema_invalid_unknown_element(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, "<ssd:Connections>", "<ssd:Wires/><ssd:Connections>")
    with pytest.raises(SSPError, match=r"SSD schema: .*Wires.*not expected"):
        load_ssp(d)


def test_schema_invalid_parameter_file_is_named(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, 'value="400.0"', 'val="400.0"', file="resources/pd.ssv")
    with pytest.raises(SSPError, match=r"resources/pd\.ssv: line \d+: not valid against the SSP 1\.0 SSV schema: .*attribute 'val' is not allowed") as ei:
        load_ssp(d)
    _one_line(ei)


def test_wrong_root_element():
    with pytest.raises(SSPError, match=r"x\.ssd: line 1: root element .*Foo is not .*SystemStructureDescription"):
        parse_and_validate(b"<Foo/>", "ssd", "x.ssd")


def test_missing_fmu_names_the_ssp_and_the_resource(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path)
    (d / "resources" / "pd_position.fmu").unlink()
    with pytest.raises(SSPError, match=r"SystemStructure\.ssd: component pd: resource resources/pd_position\.fmu is missing") as ei:
        load_ssp(d)
    _one_line(ei)


def test_missing_fmu_inside_an_archive(msd_ssp, tmp_path):
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(msd_ssp) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            if item.filename != "resources/msd_plant.fmu":
                dst.writestr(item, src.read(item))
    with pytest.raises(SSPError, match=r"broken\.ssp:SystemStructure\.ssd: component plant: resource resources/msd_plant\.fmu is missing"):
        load_ssp(broken)


def test_missing_parameter_file(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path)
    (d / "resources" / "plant.ssv").unlink()
    with pytest.raises(SSPError, match=r"component plant: resource resources/plant\.ssv is missing"):
        load_ssp(d)


def test_connection_unit_mismatch_is_the_frameworks_error(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, 'startConnector="v" endElement="pd" endConnector="v"',
                  'startConnector="v" endElement="pd" endConnector="x_ref"')
    with pytest.raises(ConnectionError_, match=r"connection plant\.v -> pd\.x_ref: unit m/s vs m") as ei:
        load_ssp(d)
    assert "SystemStructure.ssd" in _one_line(ei)


def test_connector_unit_disagreeing_with_the_fmu(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, '<ssd:Connector name="F" kind="input">\n            <ssc:Real unit="N"/>',
                  '<ssd:Connector name="F" kind="input">\n            <ssc:Real unit="N.m"/>')
    with pytest.raises(SSPError, match=r"line \d+: connector plant\.F: unit N\.m but the FMU variable's unit is N"):
        load_ssp(d)


def test_connector_naming_no_fmu_variable(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, '<ssd:Connector name="F" kind="input">', '<ssd:Connector name="force" kind="input">')
    with pytest.raises(SSPError, match=r"connector plant\.force: the FMU msd_plant\.fmu has no variable 'force'"):
        load_ssp(d)


def test_nested_system_is_rejected(msd_ssp, tmp_path):
    d = _unpacked(msd_ssp, tmp_path, "<ssd:Elements>", '<ssd:Elements><ssd:System name="inner"/>')
    with pytest.raises(SSPError, match=r"nested system 'inner' is not supported"):
        load_ssp(d)


def test_transformation_is_rejected(msd_ssp, tmp_path):
    old = '<ssd:Connection startElement="plant" startConnector="x" endElement="pd" endConnector="x"/>'
    new = ('<ssd:Connection startElement="plant" startConnector="x" endElement="pd" endConnector="x">'
           '<ssc:LinearTransformation factor="2"/></ssd:Connection>')
    d = _unpacked(msd_ssp, tmp_path, old, new)
    with pytest.raises(SSPError, match=r"connection plant\.x -> pd\.x: ssc:LinearTransformation is not supported"):
        load_ssp(d)


def test_not_an_archive(tmp_path):
    bad = tmp_path / "junk.ssp"
    bad.write_bytes(b"not a zip")
    with pytest.raises(SSPError, match=r"junk\.ssp: not a valid SSP \(zip\) archive"):
        load_ssp(bad)


def test_archive_entry_escaping_is_refused(tmp_path):
    bad = tmp_path / "evil.ssp"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("../outside.txt", "x")
    with pytest.raises(SSPError, match=r"entry '\.\./outside\.txt' points outside"):
        load_ssp(bad)


def test_file_not_found(tmp_path):
    with pytest.raises(SSPError, match=r"nothere\.ssp: file not found"):
        load_ssp(tmp_path / "nothere.ssp")


def test_folder_without_ssd(tmp_path):
    shutil.rmtree(tmp_path / "x", ignore_errors=True)
    (tmp_path / "x").mkdir()
    with pytest.raises(SSPError, match=r"has no SystemStructure\.ssd"):
        load_ssp(tmp_path / "x")
