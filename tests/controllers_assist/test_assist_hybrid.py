"""Hybrid force/velocity-field controller (Yang 2024, eqs 15-19)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from controllers.dmp import ReferenceGait
from controllers.errors import ControllerParameterError
from controllers.hybrid import (
    HybridController,
    HybridParameters,
    HybridState,
    SampledPath,
    force_field,
    nearest_point,
    velocity_field,
)
from controllers.twolink import TwoLinkModel

K_N = np.array([150.0, 150.0])
K_ND = np.array([10.0, 10.0])
K_T = np.array([50.0, 50.0])


def straight_path(n=101):
    x = np.linspace(-0.5, 0.5, n)
    pts = np.column_stack([x, np.full(n, -0.8)])
    vel = np.tile([0.4, 0.0], (n, 1))
    return SampledPath(pts, vel, closed=False)


def circle_path(radius=0.2, n=400, center=(0.0, -0.7)):
    th = 2 * np.pi * np.arange(n) / n
    pts = np.column_stack([center[0] + radius * np.cos(th), center[1] + radius * np.sin(th)])
    vel = np.column_stack([-np.sin(th), np.cos(th)]) * 0.5
    return SampledPath(pts, vel, closed=True)


def gait_path(model, n=200, period=1.2):
    gait = ReferenceGait()
    s = np.arange(n) / n
    q = gait.angles(s)
    qd = gait.derivative(s, 1) / period
    pts = np.array([model.ankle_position(qi) for qi in q])
    vel = np.array([model.ankle_jacobian(qi) @ v for qi, v in zip(q, qd)])
    return SampledPath(pts, vel, closed=True), pts


def test_force_field_zero_inside_dead_band_and_quadratic_outside():
    n_hat = np.array([0.0, 1.0])
    s0, sn = 0.01, 0.05
    for s in np.linspace(0.0, s0, 11):
        assert_allclose(force_field(s, n_hat, 0.3, K_N, K_ND, s0, sn), 0.0, atol=0)
    for s in [0.02, 0.035, 0.06, 0.1]:
        expected = 150.0 * ((s - s0) / sn) ** 2
        assert_allclose(force_field(s, n_hat, 0.0, K_N, K_ND, s0, sn), [0.0, expected], rtol=1e-12)
    # damping: moving towards the path (s_dot > 0 along n_hat) reduces the push
    assert_allclose(force_field(0.035, n_hat, 0.2, K_N, K_ND, s0, sn)[1], 150.0 * 0.25 - 10.0 * 0.2, rtol=1e-12)


def test_velocity_field_shape():
    v = np.array([0.3, -0.1])
    s0, sn, k = 0.01, 0.05, 2.0
    assert_allclose(velocity_field(0.005, v, K_T, s0, sn, k), 50.0 * v, rtol=1e-12)
    for s in [0.01, 0.03, 0.08]:
        expected = 50.0 * v * math.exp(-k * ((s - s0) / sn) ** 2)
        assert_allclose(velocity_field(s, v, K_T, s0, sn, k), expected, rtol=1e-12)
    # continuous at the dead-band edge
    assert_allclose(velocity_field(s0 + 1e-12, v, K_T, s0, sn, k), velocity_field(s0, v, K_T, s0, sn, k), rtol=1e-9)


@pytest.mark.parametrize("kind", ["straight", "circle"])
def test_fields_on_paths_via_controller(kind):
    """Point the ankle at known offsets from a straight and a curved path."""
    model = TwoLinkModel()
    path = straight_path() if kind == "straight" else circle_path()
    params = HybridParameters(K_d=(0.0, 0.0), gravity_compensation=0, coriolis_compensation=0, k=1.5)
    ctrl = HybridController(params, model, path)
    q = np.array([0.3, 0.5])
    ankle = model.ankle_position(q)
    for s_true in [0.004, 0.02, 0.05]:
        if kind == "straight":
            # shift the straight path so the ankle sits s_true above it
            offset = (ankle[0] - 0.1, ankle[1] - s_true - (-0.8))
            n_exp = np.array([0.0, -1.0])
            v_exp = np.array([0.4, 0.0])
        else:
            # circle centred so that the ankle is s_true outside it, at angle 30 deg
            th = math.radians(30.0)
            radial = np.array([math.cos(th), math.sin(th)])
            centre = ankle - (0.2 + s_true) * radial
            offset = (centre[0] - 0.0, centre[1] + 0.7)
            n_exp = -radial
            v_exp = 0.5 * np.array([-math.sin(th), math.cos(th)])
        out = ctrl.update(ctrl.initial_state(), q, np.zeros(2), path_offset=offset)
        s_tol = 1e-12 if kind == "straight" else 2e-5  # chord of a 400-gon
        assert_allclose(out.s, s_true, atol=s_tol)
        fn_mag = 0.0 if s_true <= params.s0 else 150.0 * ((out.s - params.s0) / params.s_n) ** 2
        assert_allclose(out.F_n, fn_mag * n_exp, atol=1e-2 * max(fn_mag, 1.0))
        decay = 1.0 if s_true <= params.s0 else math.exp(-1.5 * ((out.s - params.s0) / params.s_n) ** 2)
        assert_allclose(out.F_t, 50.0 * v_exp * decay, atol=0.02 * 50.0 * 0.5)
        assert_allclose(out.tau, model.ankle_jacobian(q).T @ (out.F_n + out.F_t), rtol=1e-12)


def test_nearest_point_on_gait_path_matches_dense_brute_force():
    """Walk around the gait loop with noise; compare with a dense brute-force search.

    The ankle loop of the reference gait crosses itself (branches 1.7 mm apart
    near 5 % and 92 % of the cycle). Away from the crossing the result must be
    the global nearest point (or, at the hairpin at the end of swing, a local
    minimum within 1 mm of it); near it the tracker keeps to the branch it is
    on (the local window): its result is the nearest point on that branch,
    possibly farther than the global minimum, and it never jumps across the loop.
    """
    model = TwoLinkModel()
    path, pts = gait_path(model)
    n = path.n_segments
    rng = np.random.default_rng(3)
    tt = np.linspace(0, 1, 51)
    dense_all = (path.seg_start[:, None, :] + tt[None, :, None] * path.seg_dir[:, None, :]).reshape(-1, 2)
    # samples whose other branches are all > 4 cm away (4 sigma of the noise)
    dist = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    idx = np.arange(n)
    sep = np.abs(idx[:, None] - idx[None])
    dist[np.minimum(sep, n - sep) < 20] = np.inf
    unambiguous = dist.min(axis=1) > 0.04
    prev = -1
    n_global_checked = 0
    n_exact = 0
    for i in range(400):
        k = (i * 2) % path.n_points
        p = pts[k] + rng.normal(0, 0.01, 2)
        near = nearest_point(path, p[0], p[1], prev, 10, 0.05)
        brute = np.sqrt(((dense_all - p) ** 2).sum(axis=1)).min()
        assert_allclose(np.hypot(p[0] - near.x, p[1] - near.y), near.distance, rtol=1e-12)
        assert 0.0 <= near.parameter < 1.0
        if unambiguous[k]:
            # a hairpin at the end of swing has two shallow local minima (< 1 mm apart in s)
            assert brute - 1e-4 <= near.distance <= brute + 1e-3
            n_exact += near.distance <= brute + 1e-4
            n_global_checked += 1
        else:  # nearest on the branch being travelled: +-8 samples of the true location
            segs = np.arange(k - 8, k + 9) % n
            dense = (path.seg_start[segs, None, :] + tt[None, :, None] * path.seg_dir[segs, None, :]).reshape(-1, 2)
            branch = np.sqrt(((dense - p) ** 2).sum(axis=1)).min()
            # the branch itself has shallow local minima near the crossing: within 1 mm
            assert brute - 1e-4 <= near.distance <= branch + 1e-3
        if prev >= 0:
            step = (near.index - prev) % n
            assert min(step, n - step) <= 10
        prev = near.index
    assert n_global_checked > 200
    assert n_exact >= 0.97 * n_global_checked


def test_nearest_point_global_fallback_after_a_jump():
    model = TwoLinkModel()
    path, pts = gait_path(model)
    near = nearest_point(path, *pts[100], previous_index=5, window=10, fallback_distance=0.05)
    assert near.used_global
    assert near.index in (99, 100)
    assert_allclose(near.distance, 0.0, atol=1e-12)
    local = nearest_point(path, *pts[102], previous_index=100, window=10, fallback_distance=0.05)
    assert not local.used_global
    assert_allclose(local.distance, 0.0, atol=1e-12)


def test_damping_opposes_motion_and_compensation():
    model = TwoLinkModel()
    path = straight_path()
    params = HybridParameters(K_t=(0.0, 0.0), K_n=(0.0, 0.0), K_nd=(0.0, 0.0), friction_static=(1.0, 2.0),
                              friction_viscous=(0.5, 0.25), friction_velocity_band=0.0)
    ctrl = HybridController(params, model, path)
    q, qd = np.array([0.2, 0.4]), np.array([1.0, -0.5])
    out = ctrl.update(ctrl.initial_state(), q, qd)
    xdot = model.ankle_jacobian(q) @ qd
    assert float(out.F_d @ xdot) < 0
    expected = (
        model.ankle_jacobian(q).T @ (-100.0 * xdot)
        + model.gravity(q)
        + model.coriolis(q, qd) @ qd
        + np.array([1.0, -2.0])
        + np.array([0.5, -0.125])
    )
    assert_allclose(out.tau, expected, rtol=1e-12)


@pytest.mark.parametrize(
    "kwargs, word",
    [({"K_n": (-1.0, 1.0)}, "K_n"), ({"s_n": 0.0}, "s_n"), ({"s0": -0.01}, "s0"), ({"search_window": 0}, "search_window"),
     ({"K_t": (1.0, 2.0, 3.0)}, "K_t")],
)
def test_bad_parameters(kwargs, word):
    with pytest.raises(ControllerParameterError, match=word):
        HybridParameters(**kwargs)


def test_bad_path():
    with pytest.raises(ControllerParameterError, match="at least 2"):
        SampledPath([[0.0, 0.0]], [[0.0, 0.0]])
    with pytest.raises(ControllerParameterError, match="velocities"):
        SampledPath([[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0]])


def test_state_copy_is_independent_and_estimates_the_acceleration():
    ctrl = HybridController(HybridParameters(inertia_compensation=0.5), TwoLinkModel(), straight_path())
    state = ctrl.initial_state()
    assert_array_equal(state.qdd, [0.0, 0.0])
    assert HybridController(HybridParameters(), TwoLinkModel(), straight_path()).initial_state().qdd is None
    dt, alpha = 0.01, 0.5
    ctrl.estimate_acceleration(state, 1.0, -2.0, dt, alpha)  # the first sample only primes the difference
    assert_array_equal(state.qdd, [0.0, 0.0])
    saved = state.copy()
    ctrl.estimate_acceleration(state, 1.1, -2.2, dt, alpha)
    assert_allclose(state.qdd, [alpha * 0.1 / dt, alpha * -0.2 / dt], rtol=1e-12)
    assert_array_equal(saved.qdd, [0.0, 0.0])  # copy() does not share the estimate
    assert isinstance(saved, HybridState)
    assert_array_equal(saved.qd_prev, (1.0, -2.0))
