"""The whole leg without the robot: tracking, impairments, determinism, state, presets."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from human_models.dynamics import simulate_unassisted
from human_models.errors import (
    AnthropometryError,
    ImpairmentError,
    NeuralParameterError,
    UnknownMuscleError,
    UnknownSubjectError,
)
from human_models.impairments import Impairments, muscles_from_mask, spastic_mask
from human_models.intention import IntentionParameters
from human_models.leg import LegParameters, NeuralParameters, make_leg
from human_models.subjects import SUBJECTS, subject

STAND = IntentionParameters(walk_start=1e8, walk_stop=1e8)  # never walks: holds the standing posture
RELAXED = NeuralParameters(
    hip_stiffness=0.0, knee_stiffness=0.0, hip_damping=0.0, knee_damping=0.0,
    feedforward_gain=0.0, passive_compensation=0.0, stretch_reflex_gain=0.0,
)
SETTLE = 2.0  # [s] excluded from the error: the start-up blend from standing
# Stated tracking accuracy of the healthy leg on its own segments (40 ms delayed PD,
# internal-model feedforward): RMS error below 4 deg at hip and knee over steady gait.
TRACKING_RMS_DEG = 4.0


def _rms_error_deg(result, dt):
    n0 = int(SETTLE / dt)
    err = result["q"][n0:] - result["q_int"][n0:]
    return np.degrees(np.sqrt(np.mean(err**2, axis=0)))


@pytest.fixture(scope="module")
def healthy_run():
    leg = make_leg(1.75, 70.0)
    return leg, simulate_unassisted(leg, 6.0)


def test_healthy_leg_follows_its_intended_gait(healthy_run):
    leg, r = healthy_run
    rms = _rms_error_deg(r, leg.p.dt)
    assert np.all(rms < TRACKING_RMS_DEG), rms
    # it really walks: hip and knee ranges close to the reference's 42 deg and 55 deg
    n0 = int(SETTLE / leg.p.dt)
    assert_allclose(np.degrees(np.ptp(r["q"][n0:], axis=0)), [42.5, 55.1], atol=6.0)


def test_weakness_increases_the_tracking_error(healthy_run):
    leg, r = healthy_run
    healthy = _rms_error_deg(r, leg.p.dt)
    weak_leg = make_leg(1.75, 70.0, Impairments(weakness=0.15))
    weak = _rms_error_deg(simulate_unassisted(weak_leg, 6.0), weak_leg.p.dt)
    assert np.all(weak > healthy), (weak, healthy)
    assert weak.max() > 1.5 * healthy.max()


def test_low_voluntary_drive_increases_the_knee_error(healthy_run):
    leg, r = healthy_run
    healthy = _rms_error_deg(r, leg.p.dt)
    low = make_leg(1.75, 70.0, Impairments(drive_ceiling=0.15))
    assert _rms_error_deg(simulate_unassisted(low, 6.0), low.p.dt)[1] > 1.5 * healthy[1]


def _passive_knee_stretch(impairments, velocity, q_start=0.2, q_end=1.4):
    """A Tardieu-like test: the relaxed knee is flexed at constant velocity [rad/s]; hip at 0."""
    duration = (q_end - q_start) / velocity

    def motion(t):
        if t < 0.5:
            return 0.0, q_start, 0.0, 0.0
        if t < 0.5 + duration:
            return 0.0, q_start + velocity * (t - 0.5), 0.0, velocity
        return 0.0, q_end, 0.0, 0.0

    leg = make_leg(1.75, 70.0, impairments, neural=RELAXED, intention=STAND)
    r = simulate_unassisted(leg, 0.5 + duration + 0.2, motion=motion)
    during = (r["t"] > 0.55) & (r["t"] < 0.5 + duration)
    # knee flexion is resisted by extensor (negative) torque
    return -r["tau"][during, 1]


SPASTIC = Impairments(spasticity_gain=0.1, spasticity_threshold=0.3, spastic_muscles=("RF", "VAS", "GAS"))


def test_spastic_resistance_grows_with_stretch_velocity_above_threshold_only():
    # Knee extensor lengthening velocity ~0.46 l_opt/s per rad/s of knee flexion (VAS):
    # 0.3 and 0.5 rad/s stay below the 0.3 l_opt/s threshold, 1.5..5 rad/s exceed it.
    extra = {}
    for w in (0.3, 0.5, 1.5, 3.0, 5.0):
        extra[w] = _passive_knee_stretch(SPASTIC, w) - _passive_knee_stretch(Impairments(), w)
    assert_allclose(extra[0.3], 0.0, atol=1e-9)  # below threshold: no reflex at all
    assert_allclose(extra[0.5], 0.0, atol=1e-9)
    means = [extra[w].mean() for w in (1.5, 3.0, 5.0)]
    assert means[0] > 2.0  # N.m of extra resistance
    assert means[0] < means[1] < means[2]


def test_spasticity_off_by_default_muscle_mask():
    assert spastic_mask(("HFL", "GAS")) == 0b1000001
    assert muscles_from_mask(0b1000001) == ("HFL", "GAS")
    with pytest.raises(ImpairmentError, match="mask = 128"):
        muscles_from_mask(128)


def _peak_frequency(x, dt):
    x = x - x.mean()
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x)))) ** 2
    f = np.fft.rfftfreq(len(x), dt)
    band = (f > 1.0) & (f < 20.0)
    return f[band][np.argmax(spectrum[band])]


def _knee_spectrum_peak(frequency, seed=3, amplitude=0.1, held=False):
    """Peak frequency of the knee torque with the leg held still (isometric, as on a
    dynamometer), or of the knee angle of the free leg."""
    leg = make_leg(1.75, 70.0, Impairments(tremor_amplitude=amplitude, tremor_frequency=frequency), intention=STAND, seed=seed)
    motion = (lambda t: (0.0, 0.2, 0.0, 0.0)) if held else None
    r = simulate_unassisted(leg, 6.0, q0=(0.0, 0.2), motion=motion)
    signal = r["tau"][800:, 1] if held else r["q"][800:, 1]
    return _peak_frequency(signal, leg.p.dt), r


@pytest.mark.parametrize("frequency", [4.0, 7.0, 10.0])
def test_tremor_shows_a_spectral_peak_at_its_frequency_in_the_held_leg(frequency):
    peak, _ = _knee_spectrum_peak(frequency, held=True)
    assert_allclose(peak, frequency, atol=0.5)


@pytest.mark.parametrize("frequency", [4.0, 7.0, 10.0])
def test_tremor_moves_the_free_knee_at_its_frequency(frequency):
    peak, r = _knee_spectrum_peak(frequency)
    assert_allclose(peak, frequency, atol=0.5)
    assert np.degrees(np.std(r["q"][800:, 1])) > 0.1


def test_same_seed_identical_runs_different_seed_different_runs():
    _, a = _knee_spectrum_peak(5.0, seed=11)
    _, b = _knee_spectrum_peak(5.0, seed=11)
    _, c = _knee_spectrum_peak(5.0, seed=12)
    assert_array_equal(a["q"], b["q"])
    assert_array_equal(a["tau"], b["tau"])
    assert np.max(np.abs(a["q"] - c["q"])) > 1e-3


def test_state_restore_gives_bit_identical_continuation():
    leg = make_leg(1.75, 70.0, Impairments(tremor_amplitude=0.05), seed=2)
    leg.reset(0.0, 0.1, 0.2)
    for k in range(1500):  # past one noise block
        leg.step(0.1 + 1e-3 * k, 0.2, 0.5, -0.2)
    saved = leg.get_state()
    first = []
    for k in range(400):
        leg.step(0.3, 0.4, 0.1, 0.2)
        first.append((leg.tau_hip, leg.tau_knee, *leg.activations))
    leg.set_state(saved)
    again = []
    for k in range(400):
        leg.step(0.3, 0.4, 0.1, 0.2)
        again.append((leg.tau_hip, leg.tau_knee, *leg.activations))
    assert first == again


def test_more_substeps_give_nearly_the_same_torques():
    results = []
    for substeps in (1, 8):
        leg = make_leg(1.75, 70.0, substeps=substeps)
        results.append(simulate_unassisted(leg, 3.0)["tau"])
    diff = results[0] - results[1]
    assert np.sqrt(np.mean(diff**2)) < 1.0  # N.m RMS
    assert np.max(np.abs(diff)) < 5.0


def test_subject_presets_follow_table_i():
    table = [(s.name, s.mass, s.height, s.hemiplegic_side) for s in SUBJECTS]
    assert table == [
        ("HP#1", 65.0, 1.68, None), ("HP#2", 72.0, 1.75, None), ("HP#3", 73.0, 1.70, None),
        ("HP#4", 57.0, 1.69, None), ("SS#1", 48.0, 1.70, 0), ("SS#2", 55.0, 1.65, 1),
    ]
    ss1 = subject("SS#1")
    assert ss1.impairments(0).weakness < 1.0 and ss1.impairments(1).weakness == 1.0
    assert subject(5).impairments(1).spasticity_gain > 0.0


def test_stroke_preset_tracks_worse_on_the_hemiplegic_side():
    s = subject("SS#1")
    errs = []
    for side in (0, 1):
        leg = make_leg(s.height, s.mass, s.impairments(side))
        errs.append(_rms_error_deg(simulate_unassisted(leg, 5.0), leg.p.dt).max())
    assert errs[0] > errs[1]


@pytest.mark.parametrize(
    "call,error,match",
    [
        (lambda: make_leg(3.0, 70.0), AnthropometryError, "height = 3.0 m is outside the human range"),
        (lambda: make_leg(1.7, 400.0), AnthropometryError, "mass = 400.0 kg"),
        (lambda: subject("HP#9"), UnknownSubjectError, "unknown subject 'HP#9'; known subjects: 0 = HP#1"),
        (lambda: subject(6), UnknownSubjectError, "unknown subject 6"),
        (lambda: Impairments(weakness=1.5), ImpairmentError, "weakness = 1.5 1 is outside its range 0.05..1.0"),
        (lambda: Impairments(tremor_frequency=40.0), ImpairmentError, "tremor_frequency = 40.0 Hz"),
        (lambda: Impairments(spasticity_gain=-1.0), ImpairmentError, "spasticity_gain"),
        (lambda: Impairments(spastic_muscles=("SOL",)), UnknownMuscleError, "unknown muscle 'SOL'"),
        (lambda: NeuralParameters(voluntary_delay=1.0), NeuralParameterError, "voluntary_delay = 1.0 s"),
        (lambda: LegParameters(substeps=0), NeuralParameterError, "substeps = 0"),
    ],
)
def test_bad_input_gets_a_clear_error(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_outputs_are_finite_and_activations_bounded(healthy_run):
    _, r = healthy_run
    assert np.all(np.isfinite(r["tau"]))
    assert np.all(r["activations"] >= 0.01 - 1e-12) and np.all(r["activations"] <= 1.0 + 1e-12)
    assert math.isfinite(float(np.max(np.abs(r["tau"]))))
