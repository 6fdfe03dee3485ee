"""Component contract v2: the frozen spec, ports by name and groups (port maps), binding, the FAILED state."""

from __future__ import annotations

import copy
import dataclasses
import pickle
import sys
from pathlib import Path

import pytest

import cosim.component
from cosim.component import Component, ComponentSpec, Lifecycle
from cosim.errors import ComponentError, LifecycleError, PortError, StepError
from cosim.master import Master, System
from cosim.ports import inp, inp_group, out, out_group, par, par_group
from fmus.examples import Gain, Integrator, JointPD

COMPONENT_PY = Path(cosim.component.__file__).resolve()


class Leg(Component):
    """Two joints and a scalar: groups and scalars side by side.

    Ports
    -----
    q_hip, q_knee : input [rad]
    F : input [N]
    tau_hip, tau_knee : output [N.m]
    gain_hip, gain_knee : parameter [1]
    """

    PORTS = (
        *inp_group("q", ("hip", "knee"), "rad", (0.1, 0.2), "measured angle"),
        inp("F", "N", 0.0, "force"),
        *out_group("tau", ("hip", "knee"), "N.m", 0.0, "torque"),
        *par_group("gain", ("hip", "knee"), "1", 1.0, "joint gain"),
    )
    FEEDTHROUGH = {"tau_hip": ("F",), "tau": ("q",)}

    def _do_step(self, t_ns, dt_ns):
        u, U = self.u, self.U
        self.y[self.Y.tau] = (u[U.q_hip] * self.p["gain_hip"], u[U.q_knee] * self.p["gain_knee"])


# ------------------------------------------------------------------ groups
def test_group_helpers_expand_to_scalar_ports():
    names = [(p.name, p.causality.value, p.group, p.start) for p in Leg.describe().ports]
    assert names[:3] == [("q_hip", "input", "q", 0.1), ("q_knee", "input", "q", 0.2), ("F", "input", "", 0.0)]
    assert Leg.describe().groups == {"q": ("q_hip", "q_knee"), "tau": ("tau_hip", "tau_knee"),
                                     "gain": ("gain_hip", "gain_knee")}
    assert Leg.describe().ports[0].description == "measured angle (hip)"
    with pytest.raises(ComponentError, match="port group q: 3 start values for 2 members"):
        inp_group("q", ("hip", "knee"), "rad", (0.0, 0.0, 0.0))


def test_feedthrough_names_groups_and_expands_to_every_pair():
    ft = Leg.describe().feedthrough
    assert dict(ft) == {"tau_hip": ("F", "q_hip", "q_knee"), "tau_knee": ("q_hip", "q_knee")}
    assert dict(JointPD.describe().feedthrough) == dict.fromkeys(
        ("tau_hip", "tau_knee"), ("q_ref_hip", "q_ref_knee", "q_hip", "q_knee", "qd_hip", "qd_knee")
    )
    # a scalar declaration comes through unchanged
    assert dict(Gain(name="g").feedthrough) == {"y": ("u",)}


def test_feedthrough_with_an_unknown_name_fails_where_the_class_is_defined():
    with pytest.raises(PortError, match=r"component class .*Bad: FEEDTHROUGH of tau names unknown input 'qq'"):

        class Bad(Component):
            PORTS = (*inp_group("q", ("a", "b"), "rad"), *out_group("tau", ("a", "b"), "N.m"))
            FEEDTHROUGH = {"tau": ("qq",)}


@pytest.mark.parametrize("name", ["count", "index", "sort", "append"])
def test_a_port_named_like_a_list_method_is_fine(name):
    class Named(Component):
        PORTS = (inp(name, "1", 2.0),)

    c = Named(name="n")
    assert c.u[getattr(c.U, name)] == 2.0


def test_group_names_are_checked():
    with pytest.raises(PortError, match="group 'q' has the name of a port"):

        class G2(Component):
            PORTS = (inp("q", "rad"), *inp_group("q", ("a",), "rad"))

    with pytest.raises(PortError, match="group q mixes inputs and outputs"):

        class G3(Component):
            PORTS = (*inp_group("q", ("a",), "rad"), *out_group("q", ("b",), "rad"))

    # parameters live in a dict: a list attribute's name is fine there
    class G4(Component):
        PORTS = (par("count", "1", 3.0, "how many"),)

    assert G4(name="g").p == {"count": 3.0}


# -------------------------------------------------------------------- spec
def test_spec_is_frozen_and_shared_by_instances():
    a, b = Leg(name="a"), Leg(name="b")
    assert a.spec is b.spec is Leg.describe()
    assert isinstance(a.spec, ComponentSpec)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.spec.period_ns = 1  # type: ignore[misc]
    with pytest.raises(TypeError):
        a.spec.feedthrough["tau_hip"] = ()  # type: ignore[index]
    with pytest.raises(TypeError):
        a.ports["x"] = a.ports["F"]  # type: ignore[index]
    assert type(a.u) is type(b.u) is list and a.U is b.U is a.spec.U
    assert a.u is not b.u and a.p is not b.p
    # a subclass has its own spec
    class Leg2(Leg):
        PORTS = Leg.PORTS + (out("extra", "1"),)

    assert Leg2.describe() is not Leg.describe()
    assert [p.name for p in Leg2(name="c").output_ports] == ["tau_hip", "tau_knee", "extra"]


def test_an_instance_that_declares_its_own_ports_gets_its_own_spec():
    class PerInstance(Component):
        def __init__(self, name, ports):
            self.PORTS = ports
            super().__init__(name)

    a = PerInstance("a", (inp("x", "m"),))
    b = PerInstance("b", (*inp_group("q", ("l", "r"), "rad"),))
    assert a.spec is not b.spec and a.spec is not PerInstance.describe()
    assert b.u[b.U.q] == [0.0, 0.0]
    with pytest.raises(PortError, match="component c: duplicate port names"):
        PerInstance("c", (inp("x", "m"), out("x", "m")))


# -------------------------------------------------------------- port maps
def test_port_maps_place_scalars_and_groups():
    c = Leg(name="leg")
    u, y, U, Y = c.u, c.y, c.U, c.Y
    assert (U.q_hip, U.q_knee, U.F, U.q) == (0, 1, 2, slice(0, 2))
    assert (Y.tau_hip, Y.tau_knee, Y.tau) == (0, 1, slice(0, 2))
    assert u[U.q_hip] == 0.1 and u[U.F] == 0.0 and u[U.q] == [0.1, 0.2]
    u[U.q] = (1.0, 2.0)
    u[U.F] = 3.0
    assert u == [1.0, 2.0, 3.0]
    y[Y.tau_knee] = 5.0
    assert y == [0.0, 5.0] and y[Y.tau] == [0.0, 5.0]
    with pytest.raises(AttributeError):
        U.tau_ankle  # a typo is an error  # noqa: B018
    with pytest.raises(AttributeError, match="frozen"):
        U.q_hip = 3
    assert "q_hip=0" in repr(U)


def test_a_one_member_group_is_a_one_element_slice():
    class One(Component):
        PORTS = (*inp_group("q", ("hip",), "rad", 0.5),)

    o = One(name="o")
    assert o.u[o.U.q] == [0.5]


def test_a_group_scattered_among_other_ports_is_refused():
    with pytest.raises(PortError, match="the inputs of group q \\(q_hip, q_knee\\) are not declared together"):
        class Scattered(Component):
            PORTS = (inp("q_hip", "rad", group="q"), inp("F", "N"), inp("q_knee", "rad", group="q"))


def test_values_are_plain_lists_that_copy_and_pickle():
    c = Leg(name="leg")
    for clone in (copy.copy(c.u), copy.deepcopy(c.u), pickle.loads(pickle.dumps(c.u))):
        assert type(clone) is list and clone == [0.1, 0.2, 0.0]


def test_converted_example_gives_the_numbers_of_the_positional_code():
    c = JointPD(name="pd")
    c.set_many({"q_ref_hip": 0.5, "q_knee": 0.2, "qd_hip": 1.0, "tau_max": 1e9})
    c.initialize(0)
    kp, kd = 50.0, 2.0
    assert c.y == [kp * (0.5 - 0.0) - kd * 1.0, kp * (0.0 - 0.2) - kd * 0.0]
    c.terminate()


# -------------------------------------------------------------------- bind
class FixedStep(Gain):
    FIXED_STEP = True


def test_bind_checks_lifecycle_and_period():
    c = FixedStep(name="f", period_ns=1000)
    with pytest.raises(LifecycleError, match="component f: bind called in state instantiated"):
        c.bind(1000)
    c.initialize(0)
    with pytest.raises(StepError, match="component f: step 500 ns differs from its period 1000 ns"):
        c.bind(500)
    with pytest.raises(StepError, match="component f: step size 0 ns must be positive"):
        c.bind(0)
    step = c.bind(1000)
    c.u[c.U.u] = 2.0
    step(0)
    step(1000)
    assert c.time_ns == 2000 and c.y[c.Y.y] == 2.0
    c.terminate()
    with pytest.raises(LifecycleError, match="component f: do_step called in state terminated"):
        step(2000)
    with pytest.raises(LifecycleError, match="component f: bind called in state terminated"):
        c.bind(1000)


def test_a_non_fixed_component_binds_at_any_period():
    c = Integrator(name="i", period_ns=1000)
    c.set("k", 1.0)
    c.initialize(0)
    step = c.bind(250_000_000)
    c.u[c.U.u] = 1.0
    step(0)
    assert c.y[c.Y.y] == 0.25 and c.time_ns == 250_000_000


# ------------------------------------------------------------------ FAILED
class Flaky(Component):
    """Raises in the hook named by ``fail_in`` at the step that ends at ``fail_at`` [ns]."""

    PORTS = (inp("u", "1"), out("y", "1"))
    CAN_SAVE_STATE = True

    def __init__(self, name, fail_in="do_step", fail_at=3000, period_ns=1000):
        super().__init__(name, period_ns)
        self.fail_in, self.fail_at = fail_in, fail_at
        self.terminated = 0

    def _initialize(self, start_ns):
        if self.fail_in == "initialize":
            raise RuntimeError("no core")

    def _do_step(self, t_ns, dt_ns):
        if self.fail_in == "do_step" and t_ns + dt_ns == self.fail_at:
            raise ValueError(f"boom at {t_ns}")
        self.y[self.Y.y] += 1.0

    def _get_state(self):
        if self.fail_in == "get_state":
            raise OSError("disk")
        return None

    def _set_state(self, s):
        if self.fail_in == "set_state":
            raise OSError("bad state")

    def _terminate(self):
        self.terminated += 1


def _refused_everything(c, first):
    calls = {
        "do_step": lambda: c.do_step(c.time_ns, 1000),
        "bind": lambda: c.bind(1000),
        "set_input": lambda: c.set_input("u", 1.0),
        "set": lambda: c.set("u", 1.0),
        "get": lambda: c.get("y"),
        "save_state": c.save_state,
        "restore_state": lambda: c.restore_state((0, [0.0], [0.0], None)),
        "initialize": lambda: c.initialize(0),
    }
    for call, fn in calls.items():
        with pytest.raises(LifecycleError, match=rf"component {c.name}: {call} refused: the component failed: {first}"):
            fn()


def test_a_step_that_raises_leaves_the_component_failed():
    c = Flaky("flaky")
    c.initialize(0)
    c.do_step(0, 1000)
    c.do_step(1000, 1000)
    with pytest.raises(ValueError, match="boom at 2000"):  # the hook's own error propagates
        c.do_step(2000, 1000)
    assert c.lifecycle is Lifecycle.FAILED
    first = r"do_step at t=2e-06 s raised ValueError: boom at 2000"
    assert c.failure == "do_step at t=2e-06 s raised ValueError: boom at 2000"
    _refused_everything(c, first)
    assert c.failure.endswith("boom at 2000")  # the first error stays
    c.terminate()
    c.terminate()
    assert c.terminated == 1 and c.lifecycle is Lifecycle.TERMINATED


@pytest.mark.parametrize(
    ("hook", "call", "first"),
    [
        ("initialize", lambda c: c.initialize(0), "initialize at t=0 s raised RuntimeError: no core"),
        ("get_state", lambda c: c.save_state(), "get_state at t=0 s raised OSError: disk"),
        ("set_state", lambda c: c.restore_state((0, [0.0], [0.0], None)), "set_state at t=0 s raised OSError: bad state"),
    ],
)
def test_every_hook_that_raises_fails_the_component(hook, call, first):
    c = Flaky("f", fail_in=hook)
    if hook != "initialize":
        c.initialize(0)
    with pytest.raises(Exception):
        call(c)
    assert c.lifecycle is Lifecycle.FAILED and c.failure == first
    _refused_everything(c, first)
    c.terminate()


def test_the_bound_step_fails_the_component_and_then_refuses():
    c = Flaky("flaky")
    c.initialize(0)
    step = c.bind(1000)
    step(0)
    step(1000)
    with pytest.raises(ValueError, match="boom"):
        step(2000)
    assert c.lifecycle is Lifecycle.FAILED and c.time_ns == 2000
    with pytest.raises(LifecycleError, match="component flaky: do_step refused: the component failed: do_step at"):
        step(2000)
    c.terminate()


# ------------------------------------------------------------------ master
class Spy(Component):
    """Records who called its hook: the base class's public path, never the master."""

    PORTS = (inp("u", "1"), out("y", "1"))

    def __init__(self, name, period_ns):
        super().__init__(name, period_ns)
        self.callers: set[tuple[str, str]] = set()

    def _do_step(self, t_ns, dt_ns):
        code = sys._getframe(1).f_code
        self.callers.add((str(Path(code.co_filename).resolve()), code.co_name))
        self.y[self.Y.y] = self.u[self.U.u] + 1.0


def test_the_master_steps_components_through_their_public_step():
    s = System("spy")
    a = s.add(Spy("a", 1_000_000))
    b = s.add(Spy("b", 2_000_000))
    s.connect("a.y", "b.u")
    s.set_input("a.u", 0.0)
    info = Master(s).run(10_000_000)
    assert info.status == "completed"
    assert a.callers == b.callers == {(str(COMPONENT_PY), "step")}
    assert b.y[b.Y.y] == 2.0
    assert a.lifecycle is b.lifecycle is Lifecycle.TERMINATED
    source = Path(sys.modules["cosim.master.master"].__file__).read_text()
    assert "_do_step" not in source and ".time_ns =" not in source


def test_the_master_keeps_its_error_messages_and_the_component_is_failed():
    s = System("fail")
    c = s.add(Flaky("flaky", fail_at=3_000_000, period_ns=1_000_000))
    s.set_input("flaky.u", 0.0)
    m = Master(s)
    with pytest.raises(StepError, match=r"component flaky: step at t=0.002 s failed: ValueError: boom at 2000000"):
        m.run(10_000_000)
    assert m.info.status == "failed" and m.info.failed_component == "flaky" and m.info.reached_ns == 2_000_000
    assert c.failure == "do_step at t=0.002 s raised ValueError: boom at 2000000"
    assert c.lifecycle is Lifecycle.TERMINATED and c.terminated == 1


def test_the_master_binds_a_fixed_step_component_at_its_period():
    s = System("fixed")
    s.add(FixedStep(name="f", period_ns=1_000_000))
    s.set_input("f.u", 1.0)
    info = Master(s).run(5_000_000)
    assert info.status == "completed" and info.steps == 5


def test_a_grouped_component_runs_under_the_master_with_scalar_names():
    s = System("pd")
    s.add(JointPD(name="pd"))
    for n in ("q_ref_hip", "q_ref_knee", "q_hip", "q_knee", "qd_hip", "qd_knee"):
        s.set_input(f"pd.{n}", 0.1 if n == "q_ref_hip" else 0.0)
    m = Master(s)
    m.run(12_500_000)
    assert m.record_names == ["pd.tau_hip", "pd.tau_knee"]
    assert m.rows[-1][1] == [50.0 * 0.1, 0.0]
