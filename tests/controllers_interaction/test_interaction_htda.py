"""HTDA (Yang 2024): VIF, VDA, PDA, online gain optimisation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from controllers.errors import ControllerParameterError
from controllers.htda import (
    GainModelTerms,
    HierarchicalTrajectoryDeformation,
    HTDAParameters,
    PlanarLegModel,
    assist_torque,
    box_qp_2d,
    htda_shape,
    momentum_mass,
    tangential_normal_split,
    virtual_interaction_force,
)
from controllers.tda import constraint_matrix, finite_difference_matrix

N, DELTA, FREQ = 60, 0.0125, 80.0


def _kkt(n, hess, lin, a_eq, b_eq):
    """Minimise 1/2 x^T hess x - lin^T x s.t. a_eq x = b_eq, by the KKT system."""
    m = a_eq.shape[0]
    k = np.block([[hess, a_eq.T], [a_eq, np.zeros((m, m))]])
    return np.linalg.solve(k, np.concatenate([lin, b_eq]))[:n]


@pytest.mark.parametrize("alpha", [1e-7, 1e-3])
def test_interaction_vda_equals_direct_solve_of_problem_6(alpha):
    mu_m, f_t = 3.0, 12.0
    h = htda_shape(N, DELTA, FREQ)
    vda = mu_m * h * f_t  # dY = mu_m H_m f_t, H_m = H (module notes)
    k_m = momentum_mass(N, FREQ, mu_m)
    r = finite_difference_matrix(N).T @ finite_difference_matrix(N)
    b = constraint_matrix(N)
    # K_m 1^T dY = F_t^T (delta 1), divided by K_m to keep the KKT system well scaled
    a_eq = np.vstack([b, np.ones((1, N))])
    b_eq = np.concatenate([np.zeros(4), [N * DELTA * f_t / k_m]])
    direct = _kkt(N, r / alpha, f_t * np.ones(N), a_eq, b_eq)
    assert_allclose(vda, direct, rtol=1e-6, atol=1e-9 * np.abs(direct).max())
    # constraints: endpoints and momentum
    assert_array_equal(vda[[0, 1, -2, -1]], 0.0)
    assert_allclose(k_m * vda.sum(), N * DELTA * f_t, rtol=1e-12)


def test_interaction_pda_equals_direct_solve_of_problem_10():
    mu, f_n = 4.0, -7.0
    h = htda_shape(N, DELTA, FREQ)
    pda = mu * h * f_n  # Yang 2024, eq. 11
    # eq. 10's solution is alpha W 1 f_n; eq. 11 corresponds to alpha = mu delta / (f (N+1) ||W 1||)
    z = finite_difference_matrix(N)
    r = z.T @ z
    direct_unit = _kkt(N, r, np.ones(N), constraint_matrix(N), np.zeros(4))  # W 1
    alpha = mu * DELTA / (FREQ * (N + 1) * np.linalg.norm(direct_unit))
    direct = _kkt(N, r / alpha, f_n * np.ones(N), constraint_matrix(N), np.zeros(4))
    assert_allclose(pda, direct, rtol=1e-6, atol=1e-9 * np.abs(direct).max())
    assert_array_equal(pda[[0, 1, -2, -1]], 0.0)


def test_interaction_tangential_normal_split():
    f = np.array([3.0, 4.0])
    v = np.array([2.0, 0.0])
    ft, fn = tangential_normal_split(f, v)
    assert_allclose(ft, [3.0, 0.0])
    assert_allclose(fn, [0.0, 4.0])
    v = np.array([1.0, 1.0])
    ft, fn = tangential_normal_split(f, v)
    assert_allclose(ft + fn, f)
    assert_allclose(fn @ v, 0.0, atol=1e-12)
    assert_allclose(ft[0] * v[1] - ft[1] * v[0], 0.0, atol=1e-12)
    ft, fn = tangential_normal_split(f, np.zeros(2))
    assert_allclose(ft, 0.0)
    assert_allclose(fn, f)


def test_interaction_virtual_force_and_assist():
    model = PlanarLegModel()
    q, qd, qdd = np.array([0.4, 0.9]), np.array([1.2, -0.5]), np.array([3.0, 2.0])
    j = model.jacobian(q)
    f_ext = np.array([10.0, -4.0])
    assert_allclose(virtual_interaction_force(f_ext, j, np.zeros(2)), f_ext, rtol=1e-12)
    tau_a = assist_torque(0.2, model.mass_matrix(q), model.coriolis_matrix(q, qd), model.gravity_torque(q), qd, qdd)
    fv = virtual_interaction_force(f_ext, j, tau_a)
    assert_allclose(j.T @ fv, j.T @ f_ext - tau_a, rtol=1e-10)
    with pytest.raises(ControllerParameterError, match="K_a"):
        assist_torque(1.5, np.eye(2), np.eye(2), np.zeros(2), qd, qdd)


def test_interaction_planar_model_identities():
    model = PlanarLegModel()
    q, qd = np.array([0.3, 0.8]), np.array([1.5, -2.0])
    eps = 1e-6
    m = model.mass_matrix(q)
    assert_allclose(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    mdot = (model.mass_matrix(q + eps * qd) - model.mass_matrix(q - eps * qd)) / (2 * eps)
    skew = mdot - 2 * model.coriolis_matrix(q, qd)
    assert_allclose(skew + skew.T, 0.0, atol=1e-7)
    jd = (model.jacobian(q + eps * qd) - model.jacobian(q - eps * qd)) / (2 * eps)
    assert_allclose(model.jacobian_derivative(q, qd), jd, atol=1e-7)
    gj = np.stack([(model.gravity_torque(q + eps * e) - model.gravity_torque(q - eps * e)) / (2 * eps) for e in np.eye(2)], axis=1)
    assert_allclose(model.gravity_jacobian(q), gj, atol=1e-6)
    assert_allclose(model.inverse_kinematics(model.ankle_position(q)), q, atol=1e-12)


def _terms(q=(0.3, 0.7), qd=(1.0, -1.5)):
    model = PlanarLegModel()
    q, qd = np.array(q), np.array(qd)
    return GainModelTerms.from_model(model, q, qd, np.array([2.0, -1.0]), model.jacobian(q) @ qd)


def test_interaction_gain_quadratic_equals_term_by_term_cost():
    core = HierarchicalTrajectoryDeformation(HTDAParameters())
    terms = _terms()
    ft, fn = np.array([8.0, 3.0]), np.array([-1.0, 15.0])
    p, q, r = core.gain_problem(ft, fn, terms)
    for g in ([1.0, 1.0], [2.5, 4.0], [5.0, 0.3]):
        g = np.array(g)
        assert_allclose(g @ p @ g - 2 * q @ g + r, core.gain_cost(g, ft, fn, terms), rtol=1e-10)


@pytest.mark.parametrize("forces", [((8.0, 3.0), (-1.0, 15.0)), ((30.0, 0.0), (0.0, 2.0)), ((0.5, 0.5), (60.0, -40.0))])
@pytest.mark.parametrize("bounds", [((1.0, 5.0), (1.0, 5.0)), ((0.0, 2.0), (3.0, 8.0))])
def test_interaction_optimised_gains_within_bounds_and_optimal_vs_grid(forces, bounds):
    core = HierarchicalTrajectoryDeformation(HTDAParameters(mu_bounds=bounds[0], mu_m_bounds=bounds[1]))
    terms = _terms()
    ft, fn = np.array(forces[0]), np.array(forces[1])
    state = core.initial_state()
    g = core.optimise_gains(state, ft, fn, terms).copy()
    assert bounds[0][0] <= g[0] <= bounds[0][1] and bounds[1][0] <= g[1] <= bounds[1][1]
    grid = np.array([[core.gain_cost((a, b), ft, fn, terms) for b in np.linspace(*bounds[1], 81)]
                     for a in np.linspace(*bounds[0], 81)])
    best = core.gain_cost(g, ft, fn, terms)
    assert best <= grid.min() + 1e-12 * abs(grid.min())


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    singular=st.booleans(),
)
def test_interaction_box_qp_is_exact(seed, singular):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(1 if singular else 3, 2))
    p = a.T @ a
    q = rng.normal(size=2) * 3
    lb = rng.uniform(-2, 0, size=2)
    ub = lb + rng.uniform(0, 3, size=2)
    x = box_qp_2d(p, q, lb, ub, rng.uniform(lb, ub))
    assert np.all(x >= lb) and np.all(x <= ub)
    f = lambda y: y @ p @ y - 2 * q @ y  # noqa: E731
    g0, g1 = np.meshgrid(np.linspace(lb[0], ub[0], 201), np.linspace(lb[1], ub[1], 201))
    grid = p[0, 0] * g0**2 + 2 * p[0, 1] * g0 * g1 + p[1, 1] * g1**2 - 2 * (q[0] * g0 + q[1] * g1)
    assert f(x) <= grid.min() + 1e-9 * (1 + abs(grid.min()))


def test_interaction_htda_pda_returns_vda_stays():
    core = HierarchicalTrajectoryDeformation(HTDAParameters(optimise_gains=False, mu=3.0, mu_m=2.0))
    state = core.initial_state()
    out_p, out_v = [], []
    for k in range(300):
        on = 20 <= k < 100
        ft = np.array([10.0, 0.0]) if on else np.zeros(2)
        fn = np.array([0.0, 25.0]) if on else np.zeros(2)
        p, v = core.update(state, ft, fn)
        out_p.append(p.copy())
        out_v.append(v.copy())
    out_p, out_v = np.array(out_p), np.array(out_v)
    # after the window (N-3 samples), velocity deviation is exactly zero and the PDA part is gone
    assert_array_equal(out_v[100 + N :], 0.0)
    assert_array_equal(state.position_window, 0.0)
    # the VDA leaves a permanent offset: the integral of the velocity deviation
    assert out_p[-1, 0] > 0.0
    assert_allclose(out_p[-1], state.offset)
    assert_allclose(state.offset[0], 2.0 * 10.0 * core.shape.sum() * 80 * DELTA, rtol=1e-9)
    assert_allclose(out_p[-1, 1], 0.0, atol=1e-15)
    assert np.abs(out_p[90, 1]) > 1e-4


def test_interaction_htda_permanent_deformation_fades_with_its_time_constant():
    # permanent_time_constant T_p > 0 (not in the paper): after the window the offset decays as
    # exp(-t / T_p) and the reported velocity deviation is its rate -offset / T_p
    tp = 0.5
    core = HierarchicalTrajectoryDeformation(HTDAParameters(optimise_gains=False, mu=3.0, mu_m=2.0,
                                                            permanent_time_constant=tp))
    keep = HierarchicalTrajectoryDeformation(HTDAParameters(optimise_gains=False, mu=3.0, mu_m=2.0))
    s_fade, s_keep = core.initial_state(), keep.initial_state()
    out = []
    for k in range(300):
        ft = np.array([10.0, 0.0]) if 20 <= k < 100 else np.zeros(2)
        p, v = core.update(s_fade, ft, np.zeros(2))
        keep.update(s_keep, ft, np.zeros(2))
        out.append((p.copy(), v.copy()))
    k0 = 100 + N  # the window has emptied
    p0 = out[k0][0][0]
    for k in (k0 + 20, k0 + 80):
        assert_allclose(out[k][0][0], p0 * math.exp(-(k - k0) * DELTA / tp), rtol=1e-9)
        assert_allclose(out[k][1][0], -out[k][0][0] / tp, rtol=1e-9)
    assert_allclose(s_keep.offset[0], 2.0 * 10.0 * keep.shape.sum() * 80 * DELTA, rtol=1e-9)  # T_p = 0: kept


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"permanent_time_constant": -1.0}, "permanent_time_constant"),
        ({"mu_bounds": (5.0, 1.0)}, "lb = 5.0 > upper bound ub = 1.0"),
        ({"mu_m_bounds": (-1.0, 1.0)}, ">= 0"),
        ({"mu": -1.0}, "mu"),
        ({"n_waypoints": 4}, "N >= 5"),
        ({"update_period": 0.0125, "sample_period": 0.005}, "whole multiple"),
        ({"weight_torque": (-1.0, 1.0)}, "weight_torque"),
        ({"stiffness_normal": -3.0}, "stiffness_normal"),
    ],
)
def test_interaction_htda_bad_parameters(kwargs, match):
    with pytest.raises(ControllerParameterError, match=match):
        HTDAParameters(**kwargs)


class _ProtocolAdapter:
    """PlanarLegModel seen through the controllers.twolink.RobotModel method names."""

    def __init__(self, m):
        self.m = m

    def mass_matrix(self, q):
        return self.m.mass_matrix(q)

    def coriolis(self, q, qd):
        return self.m.coriolis_matrix(q, qd)

    def gravity(self, q):
        return self.m.gravity_torque(q)

    def ankle_jacobian(self, q):
        return self.m.jacobian(q)

    def ankle_jacobian_dot(self, q, qd):
        return self.m.jacobian_derivative(q, qd)


def test_interaction_gain_terms_from_any_robot_model():
    m = PlanarLegModel()
    q, qd = np.array([0.3, 0.7]), np.array([1.0, -1.5])
    acc, vel = np.array([2.0, -1.0]), m.jacobian(q) @ qd
    a = GainModelTerms.from_model(m, q, qd, acc, vel)
    b = GainModelTerms.from_robot_model(_ProtocolAdapter(m), q, qd, acc, vel)
    for x, y in [(a.a_acc, b.a_acc), (a.a_vel, b.a_vel), (a.jacobian_inverse, b.jacobian_inverse)]:
        assert_allclose(x, y, rtol=1e-12)
    assert_allclose(a.a_pos, b.a_pos, rtol=1e-6)
    assert_allclose(a.nominal_torque_norm, b.nominal_torque_norm, rtol=1e-12)


def test_interaction_planar_model_matches_independent_twolink_model():
    from controllers.twolink import TwoLinkModel, TwoLinkParameters

    mine = PlanarLegModel()
    other = TwoLinkModel(TwoLinkParameters(I1=mine.thigh_inertia, I2=mine.shank_inertia, inertia_about="com"))
    for q, qd in [((0.3, 0.7), (1.0, -1.5)), ((-0.2, 1.2), (-2.0, 0.5))]:
        q, qd = np.array(q), np.array(qd)
        assert_allclose(mine.mass_matrix(q), other.mass_matrix(q), rtol=1e-12)
        assert_allclose(mine.coriolis_matrix(q, qd) @ qd, other.coriolis(q, qd) @ qd, rtol=1e-10, atol=1e-12)
        assert_allclose(mine.gravity_torque(q), other.gravity(q), rtol=1e-12, atol=1e-12)
        assert_allclose(mine.jacobian(q), other.ankle_jacobian(q), rtol=1e-12, atol=1e-15)
        assert_allclose(mine.jacobian_derivative(q, qd), other.ankle_jacobian_dot(q, qd), rtol=1e-12, atol=1e-14)
        assert_allclose(mine.ankle_position(q), other.ankle_position(q), rtol=1e-12)


def test_interaction_htda_update_from_force_keeps_the_reference_velocity_in_the_state():
    core = HierarchicalTrajectoryDeformation(HTDAParameters())
    model = PlanarLegModel()
    state = core.initial_state((0.3, -0.1))
    assert_array_equal(state.previous_reference_velocity, [0.3, -0.1])
    by_hand = state.copy()
    force, ref_p, ref_v = np.array([12.0, -4.0]), np.array([0.1, -0.75]), np.array([0.5, 0.2])
    dev, rate = core.update_from_force(state, force, ref_p, ref_v, model)
    # the same by hand: split (eqs 3-4), model terms at the reference with the acceleration
    # from the previous reference velocity, then the update
    f_t, f_n = tangential_normal_split(force, ref_v)
    q = model.inverse_kinematics(ref_p)
    acc = (ref_v - np.array([0.3, -0.1])) / core.params.update_period
    terms = GainModelTerms.from_model(model, q, np.linalg.solve(model.jacobian(q), ref_v), acc, ref_v)
    dev0, rate0 = core.update(by_hand, f_t, f_n, terms)
    assert_array_equal(dev, dev0)
    assert_array_equal(rate, rate0)
    assert_array_equal(state.gains, by_hand.gains)
    assert_array_equal(state.previous_reference_velocity, ref_v)
    copied = state.copy()
    copied.previous_reference_velocity[0] = 9.0
    assert_array_equal(state.previous_reference_velocity, ref_v)
