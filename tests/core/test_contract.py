"""The component contract, run against every runtime of the same component.

Runtimes: the native Python component, our exported FMU of it, and three
foreign FMUs written without our exporter that implement the same integrator
y' = k u: one in C (FMI 2.0, compiled here with gcc), one with pythonfmu
(FMI 2.0, no units, no dependency information) and one with pythonfmu3
(FMI 3.0).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.errors import LifecycleError, StepError
from cosim.fmi import FMUComponent
from cosim.master import Master, System
from fmus.examples import Gain, Integrator

RUNTIMES = ["native", "exported", "foreign-c", "foreign-fmi2", "foreign-fmi3"]


@pytest.fixture(params=RUNTIMES)
def make_integrator(request, exported, foreign):
    kind = request.param

    def make(name="integ"):
        if kind == "native":
            return Integrator(name=name, period_ns=1_000_000)
        if kind == "exported":
            return FMUComponent(exported("integrator"), name=name, period_ns=1_000_000)
        if kind == "foreign-c":
            return FMUComponent(foreign("c_integrator"), name=name)
        if kind == "foreign-fmi2":
            return FMUComponent(foreign("foreign_integrator2"), name=name)
        return FMUComponent(foreign("foreign_integrator3"), name=name)

    make.kind = kind
    return make


def test_ports_and_causality(make_integrator):
    c = make_integrator()
    causality = {p.name: p.causality.value for p in c.ports.values()}
    assert {k: causality[k] for k in ("u", "y", "k", "y0")} == {
        "u": "input", "y": "output", "k": "parameter", "y0": "parameter"
    }
    assert c.period_ns == 1_000_000


def test_initial_output_is_y0(make_integrator):
    c = make_integrator()
    c.set("y0", 0.25)
    c.initialize(0)
    assert_allclose(c.get("y"), 0.25, rtol=0, atol=0)
    c.terminate()


def test_stepping_is_exact_for_held_input(make_integrator):
    c = make_integrator()
    c.set("k", 2.0)
    c.set("y0", 1.0)
    c.initialize(0)
    us = np.sin(np.arange(200) * 0.1)
    expected = 1.0
    for i, u in enumerate(us):
        c.set_input("u", float(u))
        c.do_step(i * 1_000_000, 1_000_000)
        expected += 2.0 * u * 1e-3
    assert_allclose(c.get("y"), expected, rtol=1e-12)
    assert c.time_ns == 200 * 1_000_000
    c.terminate()


def test_lifecycle_order_is_enforced(make_integrator):
    c = make_integrator()
    with pytest.raises(LifecycleError, match="do_step called in state instantiated"):
        c.do_step(0, 1_000_000)
    c.initialize(0)
    with pytest.raises(LifecycleError, match="parameter k can only be set before initialize"):
        c.set("k", 3.0)
    with pytest.raises(LifecycleError, match="initialize called in state stepping"):
        c.initialize(0)
    with pytest.raises(LifecycleError, match="do_step at t=5 ns but the component is at 0 ns"):
        c.do_step(5, 1_000_000)
    c.terminate()
    c.terminate()  # safe twice
    with pytest.raises(LifecycleError, match="after terminate|state terminated"):
        c.do_step(0, 1_000_000)


def test_closed_loop_decay(make_integrator):
    """y' = -y through a Gain(-1) feedback: y = exp(-t) up to the O(h) coupling error."""
    s = System("decay")
    integ = s.add(make_integrator())
    integ.set("y0", 1.0)
    g = s.add(Gain(name="fb", period_ns=1_000_000))
    g.set("k", -1.0)
    s.connect("integ.y", "fb.u")
    s.connect("fb.y", "integ.u")
    if make_integrator.kind in ("foreign-fmi2", "foreign-fmi3"):
        # foreign FMUs declare no dependencies: the spec says y depends on u,
        # so Gain -> integrator -> Gain is an algebraic loop for the master.
        with pytest.raises(Exception, match="algebraic loop"):
            Master(s).run(1_000_000_000)
        return
    m = Master(s, record=["integ.y"])
    m.run(1_000_000_000)
    t = np.array([r[0] for r in m.rows]) / 1e9
    y = np.array([r[1][0] for r in m.rows])
    assert_allclose(y, (1 - 1e-3) ** np.round(t / 1e-3), rtol=1e-9)  # explicit-Euler exact solution
    assert_allclose(y[-1], np.exp(-1.0), rtol=2e-3)


def test_native_and_exported_are_bit_identical(exported):
    """The same scenario, native and with the plant as exported FMU: identical rows."""
    from fmus.examples import MassSpringDamper, PDPositionController

    def run(fmu: bool):
        s = System("msd")
        plant = FMUComponent(exported("msd_plant"), name="plant") if fmu else MassSpringDamper(name="plant")
        pd = FMUComponent(exported("pd_position"), name="pd") if fmu else PDPositionController(name="pd")
        s.add(plant)
        s.add(pd)
        plant.set("x0", 0.05)
        s.connect("plant.x", "pd.x")
        s.connect("plant.v", "pd.v")
        s.connect("pd.F", "plant.F")
        s.stimulate("pd.x_ref", lambda t: 0.1 if t >= 0.3 else 0.0)
        m = Master(s)
        m.run(2_000_000_000)
        return m.rows

    native, fmu = run(False), run(True)
    assert len(native) == len(fmu) == 1601
    assert native == fmu  # bit-identical, not approximately equal


def test_nan_output_stops_the_run(foreign):
    s = System("nan")
    c = s.add(FMUComponent(foreign("foreign_integrator2"), name="integ"))
    c.set("nan_at", 0.01)
    s.set_input("integ.u", 1.0)
    m = Master(s)
    with pytest.raises(StepError, match=r"component integ: output y = nan at t=0.011 s"):
        m.run(100_000_000)
    assert len(m.rows) == 11


def test_fixed_step_components_refuse_another_step():
    """FIXED_STEP components (discrete filters, delay lines) run at their own period only."""
    from fmus.interaction import TDAJoint

    c = TDAJoint(name="t")
    c.initialize(0)
    with pytest.raises(StepError, match="component t: step 1250000 ns differs from its period 12500000 ns"):
        c.do_step(0, 1_250_000)
    c.do_step(0, 12_500_000)
    c.terminate()
