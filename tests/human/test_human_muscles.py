"""Muscle curves, geometry and fibre dynamics (Geyer & Herr 2010; Song & Geyer 2015)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from human_models import muscles as mu
from human_models.errors import UnknownMuscleError


def test_force_length_peaks_at_optimal_length_and_drops_to_c_at_width():
    assert_allclose(mu.force_length(1.0), 1.0, rtol=0, atol=1e-15)
    assert_allclose(mu.force_length(1.0 + mu.FL_WIDTH), 0.05, rtol=1e-12)
    assert_allclose(mu.force_length(1.0 - mu.FL_WIDTH), 0.05, rtol=1e-12)
    grid = np.linspace(0.3, 1.7, 281)
    values = np.array([mu.force_length(x) for x in grid])
    assert_allclose(grid[np.argmax(values)], 1.0, atol=1e-12)
    assert np.all(values <= 1.0)
    slope = [mu.force_length_slope(x) for x in (0.8, 1.2)]
    fd = [(mu.force_length(x + 1e-6) - mu.force_length(x - 1e-6)) / 2e-6 for x in (0.8, 1.2)]
    assert_allclose(slope, fd, rtol=1e-6)


def test_force_velocity_zero_at_max_shortening_one_isometric_and_eccentric_plateau():
    assert_allclose(mu.force_velocity(-1.0), 0.0, atol=1e-15)
    assert_allclose(mu.force_velocity(0.0), 1.0, atol=1e-15)
    assert_allclose(mu.force_velocity(1e-12), 1.0, atol=1e-9)  # continuous at 0
    plateau = mu.FV_N + (mu.FV_N - 1.0) / (mu.FV_ECCENTRIC_SHAPE * mu.FV_K)
    assert_allclose(mu.force_velocity(1e9), plateau, rtol=1e-8)
    assert_allclose(plateau, 1.5132, atol=1e-4)
    ecc = np.array([mu.force_velocity(x) for x in np.linspace(0.0, 20.0, 401)])
    assert np.all(np.diff(ecc) > 0.0)  # monotone rise to the plateau
    assert_allclose(ecc[-1], plateau, atol=2e-3)  # the plateau is reached by 20 v_max
    # concentric Hill curve with curvature K = 5: f_v(-0.5) = 0.5 / 3.5
    assert_allclose(mu.force_velocity(-0.5), 0.5 / 3.5, rtol=1e-12)
    for x in (-0.7, -0.2, 0.3, 2.0):
        fd = (mu.force_velocity(x + 1e-7) - mu.force_velocity(x - 1e-7)) / 2e-7
        assert_allclose(mu.force_velocity_slope(x), fd, rtol=1e-5)


def test_passive_elements_only_beyond_slack():
    assert mu.parallel_elastic(1.0) == 0.0
    assert mu.parallel_elastic(0.7) == 0.0
    assert_allclose(mu.parallel_elastic(1.0 + mu.FL_WIDTH), 1.0, rtol=1e-12)  # F_max at l_opt (1 + w)
    assert mu.parallel_elastic(1.01) > 0.0
    assert mu.series_elastic(0.0) == 0.0
    assert mu.series_elastic(-0.01) == 0.0
    assert_allclose(mu.series_elastic(mu.TENDON_REFERENCE_STRAIN), 1.0, rtol=1e-12)  # F_max at eps_ref
    assert mu.buffer_elastic(1.0 - mu.FL_WIDTH) == 0.0
    assert mu.buffer_elastic(0.3) > 0.0


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(-0.5, 1.8))
def test_closed_form_velocity_solves_the_force_equilibrium(active, force):
    x = mu.normalized_fibre_velocity(active, force)
    residual = active * mu.force_velocity(x) + mu.FIBRE_DAMPING * x - force
    assert_allclose(residual, 0.0, atol=1e-10)


def test_unknown_muscle_lists_known_ones():
    with pytest.raises(UnknownMuscleError, match="unknown muscle 'SOL'.*HFL, GLU, HAM, RF, VAS, BFSH, GAS"):
        mu.muscle_parameters("SOL")
    with pytest.raises(UnknownMuscleError):
        mu.scaled_muscles(1.75, 70.0, {"TA": 0.5})


def test_parameter_table_matches_song_geyer_2015():
    expected = {  # F_max [N], l_opt [m], l_slack [m]
        "HFL": (2000, 0.11, 0.10), "GLU": (1500, 0.11, 0.13), "HAM": (3000, 0.10, 0.31), "RF": (1200, 0.08, 0.35),
        "VAS": (6000, 0.08, 0.23), "BFSH": (350, 0.12, 0.10), "GAS": (1500, 0.05, 0.40),
    }
    got = {n: (m.max_force, m.optimal_length, m.slack_length) for n, m in mu.SONG_GEYER_2015.items()}
    assert got == expected


def test_cosine_moment_arms_span_r_max_to_r_min():
    vas = mu.muscle_parameters("VAS").attachments[0]
    assert_allclose(vas.moment_arm(math.radians(165)), 0.06, rtol=1e-12)
    assert_allclose(vas.moment_arm(math.radians(45)), 0.04, rtol=1e-12)
    gas_knee = mu.muscle_parameters("GAS").attachments[0]
    assert_allclose(gas_knee.moment_arm(math.radians(45)), 0.02, rtol=1e-12)


@pytest.mark.parametrize("name", mu.MUSCLE_NAMES)
def test_length_change_is_consistent_with_the_moment_arm(name):
    """dl/dphi = d rho r(phi) (virtual work with Geyer's rho), and l = l_opt + l_slack at phi_ref."""
    m = mu.muscle_parameters(name)
    for a in m.attachments:
        assert_allclose(a.length_change(a.phi_ref), 0.0, atol=1e-15)
        for phi in np.radians([60.0, 120.0, 170.0]):
            fd = (a.length_change(phi + 1e-6) - a.length_change(phi - 1e-6)) / 2e-6
            assert_allclose(fd, a.direction * a.rho * a.moment_arm(phi), rtol=1e-6)


def test_gas_ankle_fixed_at_neutral_gives_a_constant_offset():
    gas = mu.muscle_parameters("GAS")
    assert_allclose(gas.length_offset(), -0.00713, atol=2e-5)
    l1, _, _ = mu.mtu_geometry(gas, 0.0, 0.3)
    l_ref = gas.optimal_length + gas.slack_length + gas.length_offset() + gas.attachments[0].length_change(math.pi - 0.3)
    assert_allclose(l1, l_ref, rtol=1e-14)


def test_signs_follow_conventions():
    """Flexors give positive torque (docs/conventions.md)."""
    arms = {n: mu.mtu_geometry(mu.muscle_parameters(n), 0.3, 0.5)[1:] for n in mu.MUSCLE_NAMES}
    assert arms["HFL"][0] > 0 and arms["GLU"][0] < 0 and arms["HAM"][0] < 0 and arms["RF"][0] > 0
    assert arms["HAM"][1] > 0 and arms["RF"][1] < 0 and arms["VAS"][1] < 0 and arms["BFSH"][1] > 0
    assert arms["GAS"][1] > 0


def _fibre_run(activation, l_mtu_of_t, dt, duration, name="VAS"):
    m = mu.muscle_parameters(name)
    l_ce = mu.isometric_fibre_length(m, l_mtu_of_t(0.0), activation)
    forces = []
    for k in range(int(round(duration / dt))):
        l_ce, _, f = mu.advance_fibre(
            l_ce, l_mtu_of_t((k + 1) * dt), activation, dt, m.max_force, m.optimal_length, m.slack_length, m.max_velocity
        )
        forces.append(f)
    return np.array(forces), l_ce


def test_fibre_settles_to_the_isometric_equilibrium():
    m = mu.muscle_parameters("VAS")
    l_mtu = m.optimal_length + m.slack_length
    forces, l_ce = _fibre_run(0.8, lambda t: l_mtu, 0.00125, 0.5)
    assert_allclose(l_ce, mu.isometric_fibre_length(m, l_mtu, 0.8), rtol=1e-6)
    # at l_mtu = l_opt + l_slack the fibre sits slightly short of l_opt: force just under 0.8 F_max
    assert_allclose(forces[-1] / m.max_force, 0.8, rtol=0.03)


def test_one_substep_at_800_hz_matches_a_fine_step():
    """Stability and accuracy of the linearly implicit step: 1.25 ms vs 1.25/16 ms under a fast stretch."""
    m = mu.muscle_parameters("VAS")
    base = m.optimal_length + m.slack_length

    def stretch(t):
        return base + 0.02 * math.sin(2 * math.pi * 2.0 * t)  # 2 Hz, +-2 cm

    coarse, _ = _fibre_run(0.5, stretch, 0.00125, 1.0)
    fine, _ = _fibre_run(0.5, stretch, 0.00125 / 16, 1.0)
    fine = fine[15::16]
    assert np.all(np.isfinite(coarse))
    assert_allclose(coarse, fine, atol=0.03 * m.max_force)


def test_relaxed_muscle_is_stable_at_a_large_step():
    m = mu.muscle_parameters("GAS")
    forces, _ = _fibre_run(0.01, lambda t: m.optimal_length * 1.5 + m.slack_length, 0.01, 1.0, "GAS")
    assert np.all(np.isfinite(forces))
    assert_allclose(forces[-1], forces[-2], rtol=1e-6)


# Maximum isometric joint torque versus angle.
# Published ranges for healthy adults, normalised by body mass, chosen broad
# (population means and spreads of Anderson, Madigan & Nussbaum 2007, J Biomech
# 40:3105, and Harbo, Brincks & Andersen 2012, Eur J Appl Physiol 112:267,
# recalled): hip flexion 1.0-3.5, hip extension 1.5-5.0, knee flexion
# 0.8-3.0, knee extension 1.5-5.5 N.m/kg; knee extension peaks at 50-80 deg of
# knee flexion, knee flexion is strongest near extension (0-40 deg), hip
# extension peaks with the hip flexed (40-90 deg), hip flexion with the hip
# extended (-20..+30 deg). Knee torques seated (hip 80 deg), hip torques with
# the knee at 60 deg (flexion) or straight (extension), as on a dynamometer.
TORQUE_CASES = [
    # joint, direction, fixed other joint [deg], range [deg], per-kg range, peak-angle range [deg]
    ("hip", +1, 60.0, range(-20, 101, 5), (1.0, 3.5), (-20, 30)),
    ("hip", -1, 0.0, range(-20, 101, 5), (1.5, 5.0), (40, 90)),
    ("knee", +1, 80.0, range(0, 121, 5), (0.8, 3.0), (0, 40)),
    ("knee", -1, 80.0, range(0, 121, 5), (1.5, 5.5), (50, 80)),
]


@pytest.mark.parametrize("joint,direction,other,angles,per_kg,peak_at", TORQUE_CASES)
def test_maximum_isometric_torque_in_published_range(joint, direction, other, angles, per_kg, peak_at):
    body_mass = 80.0
    muscles = mu.scaled_muscles(1.80, body_mass)
    torques = []
    for deg in angles:
        q = math.radians(deg)
        qh, qk = (q, math.radians(other)) if joint == "hip" else (math.radians(other), q)
        torques.append(direction * mu.maximum_isometric_torque(muscles, joint, direction, qh, qk))
    torques = np.array(torques)
    peak = torques.max() / body_mass
    peak_angle = list(angles)[int(np.argmax(torques))]
    assert per_kg[0] <= peak <= per_kg[1], f"{joint} {direction:+d}: {peak:.2f} N.m/kg"
    assert peak_at[0] <= peak_angle <= peak_at[1], f"{joint} {direction:+d}: peak at {peak_angle} deg"


def test_bad_joint_name_is_rejected():
    with pytest.raises(ValueError, match="joint = 'ankle'"):
        mu.maximum_isometric_torque(mu.scaled_muscles(1.8, 80.0), "ankle", 1, 0.0, 0.0)
