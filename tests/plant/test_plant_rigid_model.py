"""The controllers' Pinocchio model: protocol, identities, Jacobians, variants, perturbation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from controllers.rigid_model import PinocchioRobotModel, RigidModelError, SegmentInertia
from controllers.twolink import RobotModel, TwoLinkModel, TwoLinkParameters
from fmus.robots import urdf_text

LLRR2 = urdf_text("llrr2")
angles = st.floats(-1.5, 2.5)
rates = st.floats(-8.0, 8.0)


def test_plant_rigid_model_implements_the_protocol():
    assert isinstance(PinocchioRobotModel(LLRR2), RobotModel)


def test_plant_rigid_model_accepts_a_parsed_model_and_leaves_it_alone():
    parsed = pin.buildModelFromXML(LLRR2)
    mass_before = parsed.inertias[1].mass
    m = PinocchioRobotModel(parsed).perturbed(mass_scale=2.0)
    assert_allclose(parsed.inertias[1].mass, mass_before)
    assert_allclose(m.model.inertias[1].mass, 2.0 * mass_before)


@settings(max_examples=30, deadline=None)
@given(q1=angles, q2=angles, w1=rates, w2=rates)
def test_plant_rigid_model_agrees_with_the_analytic_two_link(q1, q2, w1, w2):
    pm = PinocchioRobotModel(LLRR2)
    tl = TwoLinkModel(TwoLinkParameters(inertia_about="joint"))  # Table I read about the joint, as the URDF
    q, qd = np.array([q1, q2]), np.array([w1, w2])
    assert_allclose(pm.mass_matrix(q), tl.mass_matrix(q), atol=1e-12)
    assert_allclose(pm.coriolis(q, qd), tl.coriolis(q, qd), atol=1e-11)
    assert_allclose(pm.gravity(q), tl.gravity(q), atol=1e-11)
    assert_allclose(pm.ankle_position(q), tl.ankle_position(q), atol=1e-12)
    assert_allclose(pm.ankle_jacobian(q), tl.ankle_jacobian(q), atol=1e-12)
    assert_allclose(pm.ankle_jacobian_dot(q, qd), tl.ankle_jacobian_dot(q, qd), atol=1e-11)


@settings(max_examples=30, deadline=None)
@given(q1=angles, q2=angles, w1=rates, w2=rates)
def test_plant_rigid_model_identities(q1, q2, w1, w2):
    m = PinocchioRobotModel(LLRR2)
    q, qd = np.array([q1, q2]), np.array([w1, w2])
    # conventions.md, ankle position in H
    l1, l2 = 0.390, 0.464
    assert_allclose(
        m.ankle_position(q), [l1 * np.sin(q1) + l2 * np.sin(q1 - q2), -l1 * np.cos(q1) - l2 * np.cos(q1 - q2)],
        atol=1e-12,
    )
    # dM/dt - 2C skew-symmetric (finite difference of M along qd)
    eps = 1e-6
    dm = (m.mass_matrix(q + eps * qd) - m.mass_matrix(q - eps * qd)) / (2 * eps)
    s = dm - 2.0 * m.coriolis(q, qd)
    assert_allclose(s + s.T, 0.0, atol=1e-6)
    # J by finite differences, dJ as the derivative of J along qd
    jac = np.column_stack(
        [(m.ankle_position(q + eps * e) - m.ankle_position(q - eps * e)) / (2 * eps) for e in np.eye(2)]
    )
    assert_allclose(m.ankle_jacobian(q), jac, atol=1e-8)
    djac = (m.ankle_jacobian(q + eps * qd) - m.ankle_jacobian(q - eps * qd)) / (2 * eps)
    assert_allclose(m.ankle_jacobian_dot(q, qd), djac, atol=1e-6)
    # RNEA = M qdd + C qd + G
    qdd = np.array([0.7, -1.3])
    assert_allclose(m.inverse_dynamics(q, qd, qdd), m.mass_matrix(q) @ qdd + m.coriolis(q, qd) @ qd + m.gravity(q),
                    atol=1e-10)


def test_plant_rigid_model_with_human_segments_adds_their_inertia():
    m = PinocchioRobotModel(LLRR2)
    seg = [SegmentInertia("thigh", 7.5, 0.169, 0.12), SegmentInertia("calf", 4.575, 0.281, 0.17)]
    mh = m.with_segments(seg)
    q = np.array([0.4, 0.9])
    # gravity torques add: the hip carries the human thigh's and shank's moment too
    g_extra = mh.gravity(q) - m.gravity(q)
    th, sh = q[0], q[0] - q[1]
    hip = 9.81 * (7.5 * 0.169 * np.sin(th) + 4.575 * (0.390 * np.sin(th) + 0.281 * np.sin(sh)))
    knee = -9.81 * 4.575 * 0.281 * np.sin(sh)
    assert_allclose(g_extra, [hip, knee], rtol=1e-12)
    # M at q2 = 0: M22 gains I + m d^2 of the shank segment
    m0 = mh.mass_matrix(np.zeros(2)) - m.mass_matrix(np.zeros(2))
    assert_allclose(m0[1, 1], 0.17 + 4.575 * 0.281**2, rtol=1e-12)


def test_plant_rigid_model_perturbation_scales_only_the_chosen_links():
    m = PinocchioRobotModel(LLRR2)
    p = m.perturbed(mass_scale=1.2, links=("calf",))
    q = np.array([0.5, 0.2])
    # the calf's gravity torque about the knee scales by the mass factor, the thigh's is unchanged
    assert_allclose(p.gravity(q)[1], 1.2 * m.gravity(q)[1], rtol=1e-12)
    assert p.ankle_position(q) == pytest.approx(m.ankle_position(q), abs=1e-15)  # geometry untouched
    r1 = m.perturbed_random(np.random.default_rng(1), relative=0.1)
    r2 = m.perturbed_random(np.random.default_rng(1), relative=0.1)
    assert_allclose(r1.mass_matrix(q), r2.mass_matrix(q))  # seeded, reproducible
    assert np.max(np.abs(r1.mass_matrix(q) - m.mass_matrix(q))) > 1e-3
    ratio = np.array([r1.model.inertias[j].mass / m.model.inertias[j].mass for j in (1, 2)])
    assert np.all((ratio >= 0.9) & (ratio <= 1.1))


@pytest.mark.parametrize(
    "call, pattern",
    [
        (lambda m: m.perturbed(mass_scale=0.0), "mass_scale = 0.0 must be positive"),
        (lambda m: m.perturbed(links=("shin",)), "no link 'shin'"),
        (lambda m: m.perturbed_random(np.random.default_rng(0), relative=1.5), "relative = 1.5"),
        (lambda m: PinocchioRobotModel(LLRR2, ankle_frames=("toe",)), "no frame 'toe'"),
        (lambda m: SegmentInertia("thigh", -1.0, 0.1, 0.1), "mass = -1.0 kg must be positive"),
    ],
)
def test_plant_rigid_model_bad_parameters(call, pattern):
    with pytest.raises(RigidModelError, match=pattern):
        call(PinocchioRobotModel(LLRR2))


def test_plant_rigid_model_bilateral_stacks_both_ankles():
    m = PinocchioRobotModel(urdf_text("wllrr4"), ankle_frames=("ankle_l", "ankle_r"))
    q = np.array([0.3, 0.5, -0.1, 0.2])
    p = m.ankle_position(q)
    assert p.shape == (4,)
    l1, l2 = 0.40, 0.42
    for k, (a, b) in enumerate(((q[0], q[1]), (q[2], q[3]))):
        assert_allclose(p[2 * k:2 * k + 2], [l1 * np.sin(a) + l2 * np.sin(a - b), -l1 * np.cos(a) - l2 * np.cos(a - b)],
                        atol=1e-12)
    jac = m.ankle_jacobian(q)
    assert_allclose(jac[:2, 2:], 0.0, atol=1e-15)  # legs are independent
    assert_allclose(m.mass_matrix(q)[:2, 2:], 0.0, atol=1e-15)
