"""The exported plant FMUs validate and run bit-identically to the native plants."""

from __future__ import annotations

import math

import pytest

from cosim.fmi.export import validate_fmu
from cosim.fmi.importer import FMUComponent
from cosim.registry import resolve_class

PARAMS = {
    "llrr2": {"q0_hip": 0.4, "q0_knee": 0.3},
    "llrr2_human": {"q0_hip": 0.4, "ground_height": 0.90, "obstacle_1_x": 0.3, "obstacle_1_height": 0.05},
}


def _drive(c, steps):
    inputs = [p.name for p in c.input_ports]
    rows, t = [], 0
    for k in range(steps):
        for i, name in enumerate(inputs):
            c.set_input(name, 6.0 * math.sin(0.03 * k + i))
        c.do_step(t, c.period_ns)
        t += c.period_ns
        rows.append([c.get(p.name) for p in c.output_ports])
    return rows


@pytest.mark.parametrize("name", ["llrr2", "llrr2_human"])
def test_plant_exported_fmu_validates_and_matches_native_bit_for_bit(name, exported):
    fmu = exported(name)
    assert validate_fmu(fmu) == []
    native = resolve_class(name)()
    foreign = FMUComponent(fmu)
    assert [p.name for p in foreign.output_ports] == [p.name for p in native.output_ports]
    assert {p.name: p.unit for p in foreign.PORTS if p.name != "communication_period"} == {p.name: p.unit for p in native.PORTS}
    for c in (native, foreign):
        c.set_many(PARAMS[name])
        c.initialize(0)
    try:
        assert _drive(foreign, 300) == _drive(native, 300)
    finally:
        foreign.terminate()
        native.terminate()
