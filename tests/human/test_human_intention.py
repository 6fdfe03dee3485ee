"""Reference gait, its modifications and the inverse kinematics."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from human_models.errors import IntentionError, UnreachableAnkleError
from human_models.gait import TOE_OFF_PHASE, reference_angles, reference_gait
from human_models.intention import (
    OBSTACLE,
    STEP_LENGTH,
    Intention,
    IntentionParameters,
    ankle_position,
    inverse_kinematics,
)

L1, L2 = 0.42875, 0.4305  # a 1.75 m subject (Winter)

# Check values of ../shared/data/reference-gait.md (Schwartz et al. 2008), degrees at 0, 10, ..., 100 %
HIP_CHECK = [35.8, 32.8, 22.5, 11.4, 1.6, -5.3, -0.9, 17.9, 32.0, 36.7, 35.5]
KNEE_CHECK = [5.6, 18.6, 16.5, 10.1, 6.2, 11.6, 33.9, 58.2, 49.8, 18.7, 5.4]


def test_reference_gait_reproduces_the_check_values():
    got = np.degrees([reference_angles(i / 10) for i in range(11)])
    # the fit's own RMS is < 0.1 deg; the check values are the raw curve (worst point 0.35 deg)
    assert_allclose(got[:, 0], HIP_CHECK, atol=0.4)
    assert_allclose(got[:, 1], KNEE_CHECK, atol=0.4)


def test_reference_gait_derivatives_are_exact():
    for s in (0.05, 0.33, 0.71):
        h = 1e-5
        plus, minus, mid = reference_gait(s + h), reference_gait(s - h), reference_gait(s)
        assert_allclose([(plus[0] - minus[0]) / (2 * h), (plus[1] - minus[1]) / (2 * h)], mid[2:4], rtol=1e-6)
        assert_allclose([(plus[2] - minus[2]) / (2 * h), (plus[3] - minus[3]) / (2 * h)], mid[4:6], rtol=1e-6)


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.5, 1.2), st.floats(0.02, 2.3))
def test_inverse_kinematics_inverts_forward_kinematics(q_hip, q_knee):
    x, y = ankle_position(q_hip, q_knee, L1, L2)
    assert_allclose(inverse_kinematics(x, y, L1, L2), (q_hip, q_knee), atol=1e-9)


def test_unreachable_ankle_positions_raise():
    with pytest.raises(UnreachableAnkleError, match=r"beyond the leg's reach L1 \+ L2 = 0.8593 m"):
        inverse_kinematics(0.5, -0.8, L1, L2)
    with pytest.raises(UnreachableAnkleError, match="needs knee flexion .* beyond the 140 deg range"):
        inverse_kinematics(0.0, -0.2, L1, L2)
    # nearer the hip than |L1 - L2|: the folded leg, 180 deg of flexion
    with pytest.raises(UnreachableAnkleError, match="needs knee flexion 180.0 deg"):
        inverse_kinematics(0.0, -0.5 * abs(L1 - L2), L1, L2)


def _stride(intention, t0, period, n=400):
    ts = t0 + period * np.arange(n) / n
    q = np.array([intention.angles(t) for t in ts])
    xy = np.array([ankle_position(a, b, L1, L2) for a, b in q])
    return ts, q, xy


def test_cadence_scales_the_time_axis_only():
    slow = Intention(IntentionParameters(L1, L2, stride_period=2.0, transition_time=0.0))
    fast = Intention(IntentionParameters(L1, L2, stride_period=1.0, transition_time=0.0))
    for s in (0.1, 0.4, 0.8):
        assert_allclose(slow.angles(2.0 * s), fast.angles(1.0 * s), atol=1e-12)
        assert_allclose(slow.evaluate(2.0 * s)[2:4], np.array(fast.evaluate(1.0 * s)[2:4]) / 2, rtol=1e-12)


def test_obstacle_raises_the_foot_by_height_plus_clearance_in_swing_only():
    period = 2.0
    base = Intention(IntentionParameters(L1, L2, stride_period=period, transition_time=0.0))
    high = Intention(IntentionParameters(L1, L2, stride_period=period, transition_time=0.0, kind=OBSTACLE,
                                         obstacle_height=0.15, clearance=0.02, obstacle_x=0.10))
    _, qb, xyb = _stride(base, 4.0, period)
    _, qh, xyh = _stride(high, 4.0, period)
    rise = xyh[:, 1] - xyb[:, 1]
    assert_allclose(rise.max(), 0.17, atol=1e-3)
    stance = np.arange(400) / 400 < TOE_OFF_PHASE
    assert_allclose(rise[stance], 0.0, atol=1e-12)
    assert_allclose(xyh[:, 0], xyb[:, 0], atol=1e-9)  # the path is raised, not moved
    peak = np.argmax(rise)
    assert_allclose(xyb[peak, 0], 0.10, atol=0.01)  # highest over the obstacle
    assert qh[:, 1].max() > qb[:, 1].max() + math.radians(20)  # by more knee flexion


def test_obstacle_window_applies_to_whole_strides():
    period = 2.0
    p = IntentionParameters(L1, L2, stride_period=period, transition_time=0.0, kind=OBSTACLE,
                            modification_start=3.0, modification_stop=6.0)
    high = Intention(p)
    base = Intention(IntentionParameters(L1, L2, stride_period=period, transition_time=0.0))
    t_swing = [1.6 + k * period for k in range(5)]  # mid-swing of strides 0..4
    raised = [high.angles(t)[1] - base.angles(t)[1] > 0.1 for t in t_swing]
    assert raised == [False, True, True, False, False]  # toe-offs at 1.2, 3.2, 5.2, 7.2, 9.2 s


@pytest.mark.parametrize("change", [0.10, -0.10])
def test_step_length_change_is_exact_and_keeps_the_leg_length(change):
    period = 2.0
    base = Intention(IntentionParameters(L1, L2, stride_period=period, transition_time=0.0))
    longer = Intention(IntentionParameters(L1, L2, stride_period=period, transition_time=0.0, kind=STEP_LENGTH,
                                           step_length_change=change, modification_start=0.0))
    _, _, xyb = _stride(base, 10.0, period)
    _, _, xyl = _stride(longer, 10.0, period)  # after the one-stride ramp
    excursion = lambda xy: xy[:, 0].max() - xy[:, 0].min()  # noqa: E731
    assert_allclose(excursion(xyl) - excursion(xyb), change, atol=2e-3)
    assert_allclose(np.hypot(*xyl.T), np.hypot(*xyb.T), atol=1e-9)


def test_start_and_stop_stand_still_and_blend_smoothly():
    p = IntentionParameters(L1, L2, stride_period=1.5, walk_start=2.0, walk_stop=8.0, transition_time=1.0)
    it = Intention(p)
    assert_allclose(it.evaluate(1.0), (0.0,) * 6, atol=1e-15)
    assert_allclose(it.evaluate(12.0), (0.0,) * 6, atol=1e-15)
    ts = np.arange(0.0, 12.0, 0.00125)
    q = np.array([it.angles(t) for t in ts])
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.01  # no jumps (at most ~8 rad/s at 800 Hz)
    mid = it.evaluate(5.0)
    s = ((5.0 - 2.0) / 1.5) % 1.0
    assert_allclose(mid[:2], reference_angles(s), atol=1e-12)


def test_finite_difference_velocities_of_modified_kinds():
    it = Intention(IntentionParameters(L1, L2, kind=OBSTACLE, transition_time=0.0))
    t = 1.885 * 0.75
    h = 1e-6
    v = it.evaluate(t)
    fd = (np.array(it.angles(t + h)) - np.array(it.angles(t - h))) / (2 * h)
    assert_allclose(v[2:4], fd, rtol=1e-4)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"kind": 7}, "unknown intention kind; known kinds: 0 = normal gait"),
        ({"obstacle_height": 0.8}, "obstacle_height = 0.8"),
        ({"step_length_change": 0.5}, "step_length_change = 0.5"),
        ({"stride_period": 0.1}, "stride_period"),
        ({"walk_start": 5.0, "walk_stop": 1.0}, "walk_stop"),
    ],
)
def test_bad_intention_parameters(kwargs, match):
    with pytest.raises(IntentionError, match=match):
        IntentionParameters(L1, L2, **kwargs)


def test_obstacle_off_the_swing_path_and_too_high_are_rejected():
    with pytest.raises(IntentionError, match="obstacle_x = 2.0 m is not on the swing path"):
        Intention(IntentionParameters(L1, L2, kind=OBSTACLE, obstacle_x=2.0))
    with pytest.raises(UnreachableAnkleError, match="step over an obstacle' at gait phase"):
        Intention(IntentionParameters(L1, L2, kind=OBSTACLE, obstacle_height=0.5, clearance=0.2))


def test_obstacle_kind_in_stance_is_the_analytic_reference():
    period = 2.0
    base = Intention(IntentionParameters(L1, L2, stride_period=period, transition_time=0.0))
    high = Intention(IntentionParameters(L1, L2, stride_period=period, transition_time=0.0, kind=OBSTACLE))
    for t in (4.1, 4.6, 5.0):  # phases 0.05, 0.3, 0.5: stance
        assert high.evaluate(t) == base.evaluate(t)


def test_hard_walk_start_has_the_gait_velocity_not_a_spike():
    """transition_time = 0: at walk_start the velocity is the gait's own (one-sided), not a jump over the switch."""
    from human_models.gait import reference_gait
    from human_models.intention import Intention, IntentionParameters

    p = IntentionParameters(transition_time=0.0, walk_start=0.0)
    it = Intention(p)
    qh, qk, dh, dk, _, _ = it.evaluate(0.0)
    _, _, gh, gk, _, _ = reference_gait(0.0)
    np.testing.assert_allclose([dh, dk], [gh / p.stride_period, gk / p.stride_period], rtol=1e-12)


def _kink_times(intention, t0, t1):
    """Times in [t0, t1] where a piecewise part of the intention joins (C2 there, the third derivative jumps)."""
    p = intention.p
    period = p.stride_period
    kinks = [p.walk_start, p.walk_start + p.transition_time, p.walk_stop, p.walk_stop + p.transition_time]
    kinks += [p.modification_start, p.modification_start + period, p.modification_stop, p.modification_stop + period]
    if p.kind == OBSTACLE:
        for k in range(int(t0 / period) - 1, int(t1 / period) + 2):
            base = p.walk_start + (k - p.phase_offset) * period
            kinks += [base, base + TOE_OFF_PHASE * period, base + intention._peak_phase * period]
    return np.array(kinks)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kind": OBSTACLE},
        {"kind": OBSTACLE, "obstacle_height": 0.25, "obstacle_x": 0.0, "phase_offset": 0.5},
        {"kind": OBSTACLE, "walk_start": 0.5, "walk_stop": 5.0},  # the start/stop blend over raised swings
        {"kind": STEP_LENGTH, "step_length_change": 0.10, "modification_start": 1.0, "modification_stop": 4.5},
        {"kind": STEP_LENGTH, "step_length_change": -0.10, "modification_start": 1.0, "modification_stop": 4.5},
    ],
)
def test_analytic_derivatives_of_modified_strides_equal_fine_central_differences(kwargs):
    """evaluate()'s exact velocities and accelerations against fine central differences of angles().

    Tolerances: velocity vs (q(t+h) - q(t-h))/2h with h = 1e-5 s: 1e-6 rad/s (truncation h^2/6 q''' < 1e-7,
    rounding 1e-16/h); acceleration vs the second difference of angles() Richardson-extrapolated from
    h = 2e-4 and 1e-4 s (the plain one's h^2/12 q'''' reaches 1e-3 rad/s2 just after toe-off and near heel
    strike): 1e-5 rad/s2 + 1e-6 relative; and vs the central difference of evaluate()'s velocity
    (h = 1e-5 s): 1e-5 rad/s2 + 1e-7 relative. Points within 4e-4 s of a C2 joint (toe-off, bump peak,
    heel strike, ramp ends), where a stencil straddles a jump of a higher derivative, are left out. The
    angles are the same numbers as angles() (bit-identical).
    """
    p = IntentionParameters(L1, L2, stride_period=1.6, **kwargs)
    it = Intention(p)
    rng = np.random.default_rng(4)
    ts = np.sort(rng.uniform(0.0, 6.0, 1500))
    kinks = _kink_times(it, 0.0, 6.0)
    ts = ts[np.min(np.abs(ts[:, None] - kinks[None, :]), axis=1) > 4e-4]
    ev = np.array([it.evaluate(t) for t in ts])
    q = np.array([it.angles(t) for t in ts])
    np.testing.assert_array_equal(ev[:, :2], q)
    h1, h2 = 1e-5, 1e-4
    ang = lambda dt: np.array([it.angles(t + dt) for t in ts])  # noqa: E731
    fd_v = (ang(h1) - ang(-h1)) / (2 * h1)
    second = lambda h: (ang(h) - 2 * q + ang(-h)) / (h * h)  # noqa: E731
    fd_a = (4.0 * second(h2) - second(2 * h2)) / 3.0  # Richardson: the h^2 term cancels
    vel = lambda dt: np.array([it.evaluate(t + dt)[2:4] for t in ts])  # noqa: E731
    fd_av = (vel(h1) - vel(-h1)) / (2 * h1)
    phases = ((ts - p.walk_start) / p.stride_period + p.phase_offset) % 1.0
    modified = np.abs(ev[:, :2] - np.array([reference_angles(s) for s in phases]))
    assert np.count_nonzero(modified.max(axis=1) > 0.01) > 100  # many points lie on modified strides
    assert_allclose(ev[:, 2:4], fd_v, rtol=0, atol=1e-6)
    assert_allclose(ev[:, 4:6], fd_a, rtol=1e-6, atol=1e-5)
    assert_allclose(ev[:, 4:6], fd_av, rtol=1e-7, atol=1e-5)
