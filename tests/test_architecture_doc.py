"""docs/architecture.md's worked component runs as written: natively, in the master and as an exported FMU."""

from __future__ import annotations

import importlib
import math
import re
import sys
from pathlib import Path

import pytest

from cosim.component import Lifecycle
from cosim.errors import LifecycleError, ParameterError

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"


def _blocks() -> list[str]:
    text = DOC.read_text()
    section = text.split("## How to write a component", 1)[1]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


@pytest.fixture()
def example(tmp_path, monkeypatch):
    """The example's module, written to a package outside the repository and imported from there."""
    pkg = tmp_path / "doc_example"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "lowpass.py").write_text(_blocks()[0])
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("doc_example.lowpass")
    yield mod
    for name in [m for m in sys.modules if m == "doc_example" or m.startswith("doc_example.")]:
        del sys.modules[name]


def test_the_doc_has_the_component_and_the_run():
    blocks = _blocks()
    assert len(blocks) == 2
    assert "class JointLowPass(Component)" in blocks[0] and "Master(system" in blocks[1]


def test_the_example_documents_its_ports_and_uses_no_position(example):
    cls = example.JointLowPass
    c = cls(name="f")
    assert "Ports" in cls.__doc__
    for p in c.ports.values():
        assert p.unit and p.description and p.name in cls.__doc__
    assert [p.name for p in c.input_ports] == ["q_hip", "q_knee"]
    assert cls.describe().groups["q_filtered"] == ("q_filtered_hip", "q_filtered_knee")
    spec = importlib.util.spec_from_file_location("port_literals", ROOT / "tests" / "core" / "port_literals.py")
    finder = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(finder)
    assert finder.literal_subscripts(Path(example.__file__)) == []


def test_the_example_filters_as_its_formula_says(example):
    c = example.JointLowPass(name="f")
    c.set("cutoff", 4.0)
    c.initialize(0)
    c.set_input("q_hip", 1.0)
    a = 1.0 - math.exp(-2.0 * math.pi * 4.0 * 1.25e-3)
    for k in range(1, 6):
        c.do_step((k - 1) * 1_250_000, 1_250_000)
        assert c.y[0] == pytest.approx(1.0 - (1.0 - a) ** k, rel=1e-12)
        assert c.y[1] == 0.0
    saved = c.save_state()
    c.do_step(5 * 1_250_000, 1_250_000)
    after = list(c.y)
    c.restore_state(saved)
    c.do_step(5 * 1_250_000, 1_250_000)
    assert c.y == after
    c.terminate()


def test_the_example_refuses_a_bad_cutoff_and_stays_failed(example):
    c = example.JointLowPass(name="f")
    c.set("cutoff", 0.0)
    with pytest.raises(ParameterError, match="component f: cutoff = 0.0 Hz must be positive"):
        c.initialize(0)
    assert c.lifecycle is Lifecycle.FAILED
    with pytest.raises(LifecycleError, match="component f: .*cutoff = 0.0 Hz must be positive"):
        c.do_step(0, 1_250_000)
    c.terminate()


def test_the_run_block_runs_in_the_master(example, capsys):
    namespace = {"JointLowPass": example.JointLowPass}
    exec(compile(_blocks()[1], str(DOC), "exec"), namespace)  # noqa: S102
    master = namespace["master"]
    assert namespace["info"].status == "completed"
    t_last, (y_last,) = master.rows[-1]
    assert t_last == 80 * 1_250_000
    a = 1.0 - math.exp(-2.0 * math.pi * 5.0 * 1.25e-3)
    # the step is seen from the step starting at t = 10 ms (tick 8): 72 samples by t = 100 ms
    assert y_last == pytest.approx(1.0 - (1.0 - a) ** 72, rel=1e-12)
    assert "completed" in capsys.readouterr().out


def test_the_example_exports_as_an_fmu_with_the_same_numbers(example, tmp_path):
    from cosim.fmi import FMUComponent
    from cosim.fmi.export import export_component, validate_fmu

    path = export_component(example.JointLowPass, tmp_path / "fmus")
    assert validate_fmu(path) == []
    native, fmu = example.JointLowPass(name="c"), FMUComponent(path, name="c")
    for comp in (native, fmu):
        comp.set("cutoff", 3.0)
        comp.initialize(0)
    rows = {id(native): [], id(fmu): []}
    for k in range(20):
        for comp in (native, fmu):
            comp.set_input("q_hip", math.sin(0.3 * k))
            comp.set_input("q_knee", 0.5)
            comp.do_step(k * 1_250_000, 1_250_000)
            rows[id(comp)].append([comp.get("q_filtered_hip"), comp.get("q_filtered_knee")])
    for comp in (native, fmu):
        comp.terminate()
    assert rows[id(native)] == rows[id(fmu)]
