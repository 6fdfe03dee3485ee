"""Pin each sentence of the master's timing semantics (cosim.master.master docstring).

Counters output the number of steps they have completed (their value at the
start of a step k is k); tracers record, at every step, the time and the
input value they were given. 800 Hz = 1 250 000 ns, 80 Hz = 12 500 000 ns.
"""

from __future__ import annotations

import pytest

from cosim.component import Component
from cosim.errors import SystemError_
from cosim.master import Master, System
from cosim.ports import inp, out

FAST = 1_250_000
SLOW = 12_500_000


class Counter(Component):
    """y = number of completed steps (value at time t is t / period)."""

    PORTS = (out("y", "1", 0.0, "completed steps"),)

    def _initialize(self, start_ns):
        self.y[0] = 0.0

    def _do_step(self, t_ns, dt_ns):
        self.y[0] += 1.0


class Tracer(Component):
    """Logs (t, u) at each step; y = u (direct feedthrough when asked)."""

    PORTS = (inp("u", "1", -1.0, "traced input"), out("y", "1", 0.0, "copy of the input"))

    def __init__(self, name=None, period_ns=None, feedthrough=False):
        if feedthrough:
            self.FEEDTHROUGH = {"y": ("u",)}
        super().__init__(name, period_ns)
        self.seen: list[tuple[int, float]] = []

    def _initialize(self, start_ns):
        self.y[0] = self.u[0]

    def _do_step(self, t_ns, dt_ns):
        self.seen.append((t_ns, self.u[0]))
        self.y[0] = self.u[0]


def _system(order, periods, method="gauss-seidel", feedthrough=()):
    s = System("trace")
    comps = {}
    for name in order:
        cls = Counter if name.startswith("c") else Tracer
        kw = {"feedthrough": name in feedthrough} if cls is Tracer else {}
        comps[name] = s.add(cls(name=name, period_ns=periods[name], **kw))
    return s, comps


@pytest.mark.parametrize("order", [("cslow", "tfast"), ("tfast", "cslow")])
@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_slow_output_is_held_for_the_fast_component(order, method):
    """Sentence 4, between periods: slow output at t_k held over [t_k, t_k + P_slow)."""
    s, c = _system(order, {"cslow": SLOW, "tfast": FAST}, method)
    s.connect("cslow.y", "tfast.u")
    Master(s, method=method).run(50_000_000)
    seen = c["tfast"].seen
    assert len(seen) == 40
    assert seen == [(t, float(t // SLOW)) for t in range(0, 50_000_000, FAST)]


@pytest.mark.parametrize("order", [("cfast", "tslow"), ("tslow", "cfast")])
@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
def test_fast_output_is_sampled_at_the_slow_step_start(order, method):
    """Sentence 4, between periods: the slow component sees the fast output at its step start."""
    s, c = _system(order, {"cfast": FAST, "tslow": SLOW}, method)
    s.connect("cfast.y", "tslow.u")
    Master(s, method=method).run(50_000_000)
    assert c["tslow"].seen == [(t, float(t // FAST)) for t in range(0, 50_000_000, SLOW)]


def test_gauss_seidel_same_period_earlier_source_offers_its_new_output():
    """Sentence 4, Gauss-Seidel: a same-period source earlier in the order has already stepped."""
    s, c = _system(("csrc", "tdst"), {"csrc": FAST, "tdst": FAST})
    s.connect("csrc.y", "tdst.u")
    Master(s).run(10 * FAST)
    assert c["tdst"].seen == [(k * FAST, float(k + 1)) for k in range(10)]


def test_gauss_seidel_same_period_later_source_offers_its_output_at_t():
    s, c = _system(("tdst", "csrc"), {"csrc": FAST, "tdst": FAST})
    s.connect("csrc.y", "tdst.u")
    Master(s).run(10 * FAST)
    assert c["tdst"].seen == [(k * FAST, float(k)) for k in range(10)]


@pytest.mark.parametrize("order", [("csrc", "tdst"), ("tdst", "csrc")])
def test_jacobi_every_input_sees_outputs_at_t(order):
    s, c = _system(order, {"csrc": FAST, "tdst": FAST}, "jacobi")
    s.connect("csrc.y", "tdst.u")
    Master(s, method="jacobi").run(10 * FAST)
    assert c["tdst"].seen == [(k * FAST, float(k)) for k in range(10)]


def test_feedthrough_orders_the_chain_regardless_of_declaration():
    """Sentence 3: topological order of the feedthrough graph, not declaration order."""
    s, c = _system(("tb", "ta", "csrc"), {"csrc": FAST, "ta": FAST, "tb": FAST}, feedthrough=("ta", "tb"))
    s.connect("csrc.y", "ta.u")
    s.connect("ta.y", "tb.u")
    m = Master(s)
    m.run(5 * FAST)
    assert m.info.order == ["csrc", "ta", "tb"]
    # with feedthrough each later stage sees the value its source produced this tick
    assert c["ta"].seen == [(k * FAST, float(k + 1)) for k in range(5)]
    assert c["tb"].seen == [(k * FAST, float(k + 1)) for k in range(5)]


def test_ties_keep_declaration_order():
    s, _ = _system(("tz", "ca", "tm"), {"ca": FAST, "tz": FAST, "tm": FAST})
    s.set_input("tz.u", 0.0)
    s.set_input("tm.u", 0.0)
    m = Master(s)
    m.run(FAST)
    assert m.info.order == ["tz", "ca", "tm"]


def test_recorded_rows_hold_the_value_at_the_last_step_boundary():
    """Sentence 6: a row at t holds the output at the last boundary <= t; last row at the stop time."""
    s, _ = _system(("cslow", "cfast"), {"cslow": SLOW, "cfast": FAST})
    m = Master(s, record=["cslow.y", "cfast.y"], record_interval_ns=FAST)
    m.run(2 * SLOW)
    assert [r[0] for r in m.rows] == list(range(0, 2 * SLOW + 1, FAST))
    assert [r[1] for r in m.rows] == [[float(t // SLOW), float(t // FAST)] for t in range(0, 2 * SLOW + 1, FAST)]


def test_stimulus_is_evaluated_at_the_step_start():
    s, c = _system(("tx",), {"tx": SLOW})
    s.stimulate("tx.u", lambda t: t * 1000.0)
    Master(s).run(3 * SLOW)
    assert c["tx"].seen == [(0, 0.0), (SLOW, 12.5), (2 * SLOW, 25.0)]


def test_base_tick_is_the_gcd_of_the_periods():
    s, _ = _system(("ca", "cb"), {"ca": 3_000_000, "cb": 2_000_000})
    m = Master(s)
    m.run(12_000_000)
    assert m.info.base_tick_ns == 1_000_000
    assert m.info.steps == 4 + 6


def test_period_that_does_not_fit_the_stop_time_is_an_error():
    s, _ = _system(("ca", "cb"), {"ca": FAST, "cb": SLOW})
    with pytest.raises(SystemError_, match=r"component cb: period 12500000 ns does not fit the stop time 20000000 ns"):
        Master(s).run(20_000_000)


def test_recorded_inputs_hold_the_value_of_the_running_step():
    """Sentence 6: an input in a row at t is what its component was given for the step running at t."""
    s, c = _system(("cfast", "tslow"), {"cfast": FAST, "tslow": SLOW})
    s.connect("cfast.y", "tslow.u")
    m = Master(s, record=["tslow.u"], record_interval_ns=FAST)
    m.run(2 * SLOW)
    expected = [float((t // SLOW) * SLOW // FAST) for t in range(0, 2 * SLOW, FAST)]
    assert [r[1][0] for r in m.rows[:-1]] == expected
