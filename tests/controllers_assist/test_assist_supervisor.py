"""Safety supervisor: property tests that no input sequence gets a command beyond a limit."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from controllers.errors import ControllerParameterError
from controllers.supervisor import (
    ESTOP,
    FORCE_STOP,
    INVALID,
    JOINT_RANGE,
    TORQUE_LIMIT,
    VELOCITY,
    WATCHDOG,
    SafetySupervisor,
    SupervisorParameters,
)

P = SupervisorParameters()
SUP = SafetySupervisor(P)
DT = 1.25e-3

wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.sampled_from([P.q_min[0], P.q_max[0], P.q_min[1], P.q_max[1], P.qd_max[0], -P.qd_max[1], 0.0]),
)
sample = st.fixed_dictionaries(
    {
        "tau": st.lists(wild, min_size=2, max_size=2),
        "q": st.lists(st.one_of(wild, st.floats(min_value=-1.0, max_value=3.0)), min_size=2, max_size=2),
        "qd": st.lists(st.one_of(wild, st.floats(min_value=-10.0, max_value=10.0)), min_size=2, max_size=2),
        "force": st.one_of(st.floats(min_value=0.0, max_value=400.0), wild),
        "estop": st.booleans(),
        "heartbeat": st.one_of(st.none(), st.integers(0, 3).map(float), st.just(float("nan"))),
        "age": st.one_of(st.floats(min_value=0.0, max_value=0.05), wild),
        "dt": st.sampled_from([DT, 0.0, 0.01]),
    }
)


def check_admissible(out, s):
    for i in range(2):
        tau = out.tau[i]
        assert math.isfinite(tau)
        assert abs(tau) <= P.tau_max[i]
        q, qd = s["q"][i], s["qd"][i]
        if not (math.isfinite(q) and math.isfinite(qd)):
            assert tau == 0.0
            continue
        if q >= P.q_max[i] or qd > P.qd_max[i]:
            assert tau <= 0.0
        if q <= P.q_min[i] or qd < -P.qd_max[i]:
            assert tau >= 0.0
        if s["estop"]:
            assert tau == 0.0  # default brake damping 0: torque off
    if s["estop"]:
        assert out.reasons & ESTOP


@settings(max_examples=150, deadline=None)
@given(st.lists(sample, min_size=1, max_size=40))
def test_no_input_sequence_gets_a_command_beyond_a_limit(seq):
    state = SUP.initial_state()
    for s in seq:
        out = SUP.update(state, s["dt"], s["tau"], s["q"], s["qd"], s["force"], s["estop"], s["heartbeat"], s["age"])
        check_admissible(out, s)
        assert 0.0 <= state.fader <= 1.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(min_value=-1e4, max_value=1e4), min_size=2, max_size=2))
def test_clamp_and_reason_for_large_commands(tau):
    state = SUP.initial_state()
    out = SUP.update(state, DT, tau, [0.5, 0.8], [0.0, 0.0])
    assert_allclose(out.tau, np.clip(tau, -np.array(P.tau_max), P.tau_max), rtol=0, atol=0)
    exceeded = any(abs(t) > m for t, m in zip(tau, P.tau_max))
    assert bool(out.reasons & TORQUE_LIMIT) == exceeded
    assert out.reasons & ~TORQUE_LIMIT == 0


def test_passes_a_safe_command_untouched():
    state = SUP.initial_state()
    out = SUP.update(state, DT, [10.0, -5.0], [0.5, 0.8], [1.0, -1.0], force=20.0, heartbeat=1.0)
    assert out.tau == [10.0, -5.0] and out.reasons == 0 and not out.active


def test_restoring_near_limit_and_removal_past_it():
    state = SUP.initial_state()
    near = P.q_max[0] - 0.5 * P.limit_margin[0]
    out = SUP.update(state, DT, [0.0, 0.0], [near, 0.8], [0.0, 0.0])
    assert_allclose(out.tau[0], -P.limit_stiffness * 0.5 * P.limit_margin[0], rtol=1e-12)
    assert out.reasons == JOINT_RANGE
    out = SUP.update(state, DT, [20.0, 0.0], [P.q_max[0] + 0.01, 0.8], [0.0, 0.0])
    assert out.tau[0] <= 0.0 and out.reasons & JOINT_RANGE
    out = SUP.update(state, DT, [0.0, -20.0], [0.5, P.q_min[1] - 0.01], [0.0, 0.0])
    assert out.tau[1] >= 0.0 and out.reasons & JOINT_RANGE


def test_velocity_limit_brakes():
    state = SUP.initial_state()
    out = SUP.update(state, DT, [30.0, 0.0], [0.5, 0.8], [P.qd_max[0] + 1.0, 0.0])
    assert_allclose(out.tau[0], -P.velocity_damping * 1.0, rtol=1e-12)
    assert out.reasons & VELOCITY


def test_force_soft_stop_ramps_down_holds_and_recovers():
    state = SUP.initial_state()
    taus, reasons = [], []
    n_ramp = round(P.ramp_time / DT)
    n_hold = round(P.hold_time / DT)
    for k in range(3 * n_hold):
        force = 200.0 if k == 10 else 10.0
        out = SUP.update(state, DT, [20.0, 10.0], [0.5, 0.8], [0.0, 0.0], force=force)
        taus.append(out.tau[0])
        reasons.append(out.reasons)
    taus = np.array(taus)
    assert_allclose(taus[:10], 20.0)
    assert np.all(np.diff(taus[10:10 + n_ramp]) < 0)  # fades out smoothly
    assert_allclose(taus[10 + n_ramp:10 + n_hold], 0.0, atol=1e-9)  # held
    assert_allclose(taus[-1], 20.0)  # recovered
    assert reasons[50] & FORCE_STOP and reasons[-1] == 0


def test_watchdog_on_frozen_heartbeat_and_old_inputs():
    state = SUP.initial_state()
    timeout_steps = math.floor(P.watchdog_timeout / DT)
    for k in range(timeout_steps + 3):
        out = SUP.update(state, DT, [20.0, 10.0], [0.5, 0.8], [0.0, 0.0], heartbeat=7.0)
        if k <= timeout_steps:
            assert out.tau[0] > 0.0 and not out.reasons & WATCHDOG, k
    assert out.tau == [0.0, 0.0] and out.reasons & WATCHDOG
    # heartbeat moves again: no longer stale, torque ramps back in
    out = SUP.update(state, DT, [20.0, 10.0], [0.5, 0.8], [0.0, 0.0], heartbeat=8.0)
    assert not out.reasons & WATCHDOG and 0.0 < out.tau[0] < 20.0
    out = SUP.update(SUP.initial_state(), DT, [20.0, 10.0], [0.5, 0.8], [0.0, 0.0], input_age=1.0)
    assert out.tau == [0.0, 0.0] and out.reasons & WATCHDOG


def test_invalid_inputs_give_zero_torque():
    out = SUP.update(SUP.initial_state(), DT, [float("nan"), 10.0], [0.5, float("inf")], [0.0, 0.0])
    assert out.tau == [0.0, 0.0] and out.reasons & INVALID


@pytest.mark.parametrize(
    "kwargs, word",
    [({"q_min": (1.0, 0.0), "q_max": (0.5, 2.0)}, "lb > ub"), ({"tau_max": (-1.0, 5.0)}, "tau_max"),
     ({"tau_max": (math.inf, 5.0)}, "tau_max"), ({"qd_max": 0.0}, "qd_max"), ({"ramp_time": 0.0}, "ramp_time"),
     ({"limit_stiffness": -1.0}, "limit_stiffness"), ({"limit_margin": (2.0, 0.0)}, "limit_margin"),
     ({"q_max": (1.0, 2.0, 3.0)}, "q_max")],
)
def test_bad_parameters(kwargs, word):
    with pytest.raises(ControllerParameterError, match=word):
        SupervisorParameters(**kwargs)


@settings(max_examples=80, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(min_value=-60.0, max_value=60.0), st.floats(min_value=-40.0, max_value=40.0),
            st.floats(min_value=P.q_min[0] + P.limit_margin[0], max_value=P.q_max[0] - P.limit_margin[0]),
            st.floats(min_value=P.q_min[1] + P.limit_margin[1], max_value=P.q_max[1] - P.limit_margin[1]),
            st.floats(min_value=-P.qd_max[0], max_value=P.qd_max[0]),
            st.floats(min_value=-P.qd_max[1], max_value=P.qd_max[1]),
            st.floats(min_value=0.0, max_value=P.force_limit),
        ),
        min_size=1, max_size=30,
    )
)
def test_safe_inputs_pass_unchanged(seq):
    state = SUP.initial_state()
    for k, (t0, t1, q0, q1, v0, v1, force) in enumerate(seq):
        out = SUP.update(state, DT, [t0, t1], [q0, q1], [v0, v1], force, False, float(k), 0.0)
        assert out.tau == [t0, t1] and out.reasons == 0
