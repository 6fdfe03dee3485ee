"""Every registered component, native and as its exported FMU: the FMU validates
and the two runtimes give bit-identical outputs for the same input sequence."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.fmi import FMUComponent
from cosim.fmi.export import validate_fmu
from cosim.ports import PortType
from cosim.registry import known_components, resolve_class

NAMES = sorted(known_components())
STEPS = 12


def _inputs(comp, rng):
    """A deterministic input sequence inside each input's range (small values around the start)."""
    seq = []
    for _ in range(STEPS):
        row = []
        for p in comp.input_ports:
            if p.type is PortType.BOOLEAN:
                row.append(False)
            elif p.type is PortType.INTEGER:
                row.append(int(p.start))
            else:
                v = float(p.start) + 0.05 * rng.standard_normal()
                if p.min is not None:
                    v = max(v, p.min)
                if p.max is not None:
                    v = min(v, p.max)
                row.append(v)
        seq.append(row)
    return seq


def _run(comp, seq):
    comp.initialize(0)
    out = [list(comp.y)]
    for k, row in enumerate(seq):
        for p, v in zip(comp.input_ports, row):
            comp.set_input(p.name, v)
        comp.do_step(k * comp.period_ns, comp.period_ns)
        out.append(list(comp.y))
    comp.terminate()
    return out


@pytest.mark.parametrize("name", NAMES)
def test_native_and_exported_fmu_are_bit_identical(name, exported):
    fmu_path = exported(name)
    assert validate_fmu(fmu_path) == []
    cls = resolve_class(name)
    native = cls(name="c")
    fmu = FMUComponent(fmu_path, name="c")
    assert [(p.name, p.causality, p.unit) for p in fmu.ports.values() if p.name != "communication_period"] == [
        (p.name, p.causality, p.unit) for p in native.ports.values()
    ]
    assert fmu.get("communication_period") == native.period_ns / 1e9
    seq = _inputs(native, np.random.default_rng(7))
    a, b = _run(native, seq), _run(fmu, seq)
    # booleans/integers come back as their FMI types; compare as floats, exactly
    assert np.array_equal(np.array(a, dtype=float), np.array(b, dtype=float), equal_nan=True)


@pytest.mark.parametrize("name", ["min", "dmp_gait", "hybrid"])
def test_outputs_have_the_native_start_values_before_initialization(name, exported):
    """A component initialized before its source reads the source's start values: the same in both runtimes."""
    native = resolve_class(name)(name="c")
    fmu = FMUComponent(exported(name), name="c")
    assert [float(v) for v in fmu.y] == [float(v) for v in native.y]
