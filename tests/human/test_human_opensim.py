"""Cross-check of the Geyer fibre force against OpenSim (skipped without ``opensim``).

Which OpenSim model corresponds
-------------------------------
OpenSim has no Geyer & Herr (2010) muscle. Of its Hill-type muscles:

* ``DeGrooteFregly2016Muscle`` has fixed analytic curves (three Gaussians, a
  sinh-based force-velocity with an eccentric limit near 1.8); only a width
  scale, a passive strain and v_max can be set, so N = 1.5 and Geyer's cubic
  exponential cannot be represented;
* ``Thelen2003Muscle`` takes Af and Flen, and at full activation and optimal
  length its concentric branch with Af = 1/K is Geyer's hyperbola exactly, but
  its velocity scale is (0.25 + 0.75 a) v_max, so a f_l f_v does not factor
  and the force differs at every sub-maximal activation; it has no curve objects;
* ``Millard2012EquilibriumMuscle`` takes configurable curve objects
  (ActiveForceLengthCurve, ForceVelocityCurve, FiberForceLengthCurve) and
  F = F_max (a f_l f_v + f_pe + beta v), which is Geyer's fibre force with
  beta = 0. It is the closest model and the one used here.

Settings, each derived from the Geyer curves (Geyer & Herr 2010, Appendix;
w = 0.56, c = ln 0.05, N = 1.5, K = 5) and the construction of Millard's
curves (OpenSim SmoothSegmentedFunctionFactory), not fitted to the test grid:

Force-velocity (knots at x = -1, -0.9, 0, 0.9, 1 with the slopes given):

* max_eccentric_velocity_force_multiplier = f_v(1) = N = 1.5 (Geyer's value
  at x = 1 is exactly N);
* concentric_slope_at_vmax = f_v'(-1) = 1/(1 + K); concentric_slope_near_vmax
  = f_v'(-0.9); eccentric_slope_at_vmax = f_v'(1) = (N - 1)/(1 + 7.56 K);
  eccentric_slope_near_vmax = f_v'(0.9). Millard puts the knots at -0.9 and 0.9
  at y = y_end -+ 0.05 (slope_end + slope_near), which equals Geyer's f_v there
  to 1e-4 (checked below);
* isometric_slope = f_v'(0-) = 1 + K = 6 (Hill's a/F0 = 1/K). Geyer's curve
  has a kink at x = 0 (eccentric slope (N - 1)(1 + 7.56 K) = 19.4), Millard's
  is C1, so one side must give: we keep the concentric one;
* concentric and eccentric curviness: Millard's Bezier shape has no Geyer
  counterpart; each is a 1-D least-squares fit of the f_v curve alone on
  x = -+(0.025 + 0.05 k), a grid disjoint from the test grid (multiples of
  0.15): 0.627 concentric, 0.980 eccentric.

Active force-length (Millard's curve: flat at the minimum value, steep and
shallow ascending limbs, plateau at 1, one descending limb; corners of fixed
curviness; it interpolates knots at the midpoints of its limbs):

* min_norm_active_fiber_length = 1 - w, where Geyer's f_l falls to its
  minimum value exp(c) = 0.05; minimum_value = exp(c) (OpenSim's damped
  equilibrium model resets it to 0; neither matters on 0.6..1.4);
* transition_norm_fiber_length and shallow_ascending_slope: the two values
  that put Millard's two ascending mid-knots, ((x0 + 0.0259 + x1)/2, y1/2) and
  ((x1 + 1 - 0.0259)/2, (1 + y1)/2) with y1 = 1 - s (1 - 0.0259 - x1), on
  Geyer's curve (a 2x2 root-find on the analytic f_l): 0.837 and 0.208;
* max_norm_active_fiber_length: Millard's descending limb passes through 0.5
  at the midpoint of (1, x3); putting that knot on Geyer's half-force length
  l_h = 1 + w (ln 0.5 / c)^(1/3) = 1.344 gives x3 = 2 l_h - 1 = 1.688.

Passive (parallel elastic) force-length, Geyer f_pe = ((l - 1)/w)^2:

* strain_at_zero_force = 0 (slack at l_opt); strain_at_one_norm_force = w
  (f_pe(1 + w) = 1); stiffness_at_one_norm_force = f_pe'(1 + w) = 2/w;
* stiffness_at_low_force: Millard's low-force knot is at 1 + 0.1/k_iso with
  value k_low 0.05/k_iso; a parabola's tangent meets zero at half the strain,
  so k_low = Geyer's slope there, 2 (0.1/k_iso)/w^2, puts the knot exactly on
  Geyer's curve with Geyer's slope;
* curviness: 1-D least-squares fit of f_pe alone on l = 1.025 + 0.05 k,
  disjoint from the test grid: 0.518.

The comparison
--------------
A real OpenSim Model is built per muscle (a slider joint whose path length is
the MTU length, rigid tendon, activation dynamics off, fibre damping 0) with
the muscle's F_max, l_opt, l_slack and v_max, and OpenSim computes the fibre
force from the coordinate value and speed. OpenSim's normalised fibre velocity
is v / (v_max l_opt), lengthening positive, as is Geyer's x
(``muscles.force_velocity``, checked below). Grid: lengths 0.6..1.4 l_opt
(step 0.05), velocities -0.9..0.9 v_max (step 0.15), activations 0.05, 0.25,
0.5, 0.75, 1.

Measured deviations (OpenSim 4.6; identical for every muscle in units of its
own F_max, because both models are normalised by F_max, l_opt and v_max):

* fibre force F_max (a f_l f_v + f_pe): max 0.163 F_max for each of HFL, GLU,
  HAM, RF, VAS (327, 245, 490, 196, 980 N), at l = 1.4, x = 0.3, a = 1; RMS
  over the grid 0.036 F_max. Tolerances: max FIBRE_FORCE_TOL = 0.18 F_max,
  RMS FIBRE_FORCE_RMS_TOL = 0.05 F_max. The deviation is Millard's descending
  limb: one straight-ish limb through (l_h, 0.5) cannot follow Geyer's
  cubic-exponential fall (f_l 0.447 vs 0.336 at 1.4), times f_v ~ 1.47;
* each curve alone on the test grid: f_l 0.111 (tolerance 0.12; ascending
  limb alone 0.078), f_v 0.012 (tolerance 0.02), f_pe 0.010 (tolerance 0.02).
  Off the grid f_v differs by up to 0.10 in the kink region |x| < 0.05 (the
  isometric slope compromise above).

What the tolerances catch (tests below): a velocity sign flip (measured
deviation 1.49 F_max) and a missing parallel elastic element (0.67 F_max),
each well beyond the fibre-force tolerance; a wrong N (Millard's default 1.4)
is 0.10 on f_v, five times its tolerance (on the fibre force alone it would
hide inside 0.18, hence the per-curve check). Exact agreement (1e-9) at the
defining points: f_l(1) f_v(0) = 1, f_v(-1) = 0, f_v(1) = N, f_pe(1) = 0,
f_pe(1 + w) = 1
(the passive ones from OpenSim's passive fibre force: its activation model
floors the activation at 0.01, so a = 0 cannot isolate f_pe; the grid's
activations are all above that floor).
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import fsolve, minimize_scalar

from human_models import muscles as mu

osim = pytest.importorskip("opensim")

MUSCLES = ("VAS", "HAM", "GLU", "RF", "HFL")
LENGTHS = np.round(np.linspace(0.6, 1.4, 17), 12)  # [l_opt]
VELOCITIES = np.round(np.linspace(-0.9, 0.9, 13), 12)  # [v_max l_opt], lengthening positive
ACTIVATIONS = (0.05, 0.25, 0.5, 0.75, 1.0)

FIBRE_FORCE_TOL = 0.18  # [F_max], maximum over the grid
FIBRE_FORCE_RMS_TOL = 0.05  # [F_max], root mean square over the grid
ACTIVE_FL_TOL = 0.12  # [1]
FV_TOL = 0.02  # [1]
PASSIVE_TOL = 0.02  # [1]

W, C, N, K = mu.FL_WIDTH, mu.FL_C, mu.FV_N, mu.FV_K
SHOULDER_OFFSET = 0.0259  # Millard's half-sarcomere plateau offset (SmoothSegmentedFunctionFactory)

osim.Logger.setLevelString("Warn")


# ----------------------------------------------------------- settings
def active_force_length_settings():
    """Millard ActiveForceLengthCurve settings from Geyer's f_l (see module docstring)."""
    fl = mu.force_length
    x0 = 1.0 - W  # Geyer's f_l = exp(c) = 0.05 here
    l_half = 1.0 + W * (math.log(0.5) / C) ** (1.0 / 3.0)  # f_l = 0.5 on the descending limb
    xs = 1.0 - SHOULDER_OFFSET

    def knots_on_geyer(p):  # Millard's two ascending mid-knots lie on Geyer's curve
        x1, slope = p
        y1 = 1.0 - slope * (xs - x1)
        return [fl(0.5 * (x0 + SHOULDER_OFFSET + x1)) - 0.5 * y1, fl(0.5 * (x1 + xs)) - 0.5 * (1.0 + y1)]

    (transition, shallow), _, ier, msg = fsolve(knots_on_geyer, [0.84, 0.2], full_output=True, xtol=1e-12)
    if ier != 1:
        raise RuntimeError(f"active force-length knots did not converge: {msg}")
    return {"min": x0, "transition": transition, "max": 2.0 * l_half - 1.0, "shallow_slope": shallow,
            "minimum_value": math.exp(C)}


def force_velocity_curve(concentric_curviness, eccentric_curviness, max_multiplier=N):
    slope = mu.force_velocity_slope
    f = osim.ForceVelocityCurve()
    f.set_concentric_slope_at_vmax(slope(-1.0))
    f.set_concentric_slope_near_vmax(slope(-0.9))
    f.set_isometric_slope(1.0 + K)  # = f_v'(0-)
    f.set_eccentric_slope_at_vmax(slope(1.0))
    f.set_eccentric_slope_near_vmax(slope(0.9))
    f.set_max_eccentric_velocity_force_multiplier(max_multiplier)
    f.setConcentricCurviness(concentric_curviness)
    f.setEccentricCurviness(eccentric_curviness)
    return f


def passive_curve(curviness):
    k_iso = 2.0 / W  # f_pe'(1 + w)
    dx = min(0.1 / k_iso, 0.1 * W)  # Millard's low-force knot offset
    k_low = 2.0 * dx / W**2  # f_pe' at 1 + dx
    return osim.FiberForceLengthCurve(0.0, W, k_low, k_iso, curviness)


def _fit(residual):
    return minimize_scalar(residual, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-4}).x


def build_curves():
    """The three configured Millard curves and the fitted curviness (concentric, eccentric, passive)."""
    fit_x = 0.025 + 0.05 * np.arange(19)  # disjoint from VELOCITIES (multiples of 0.15)
    cc = _fit(lambda c: sum((force_velocity_curve(c, 0.5).calcValue(-x) - mu.force_velocity(-x)) ** 2 for x in fit_x))
    ec = _fit(lambda c: sum((force_velocity_curve(0.5, c).calcValue(x) - mu.force_velocity(x)) ** 2 for x in fit_x))
    fit_l = 1.025 + 0.05 * np.arange(11)  # disjoint from LENGTHS
    pc = _fit(lambda c: sum((passive_curve(c).calcValue(l) - mu.parallel_elastic(l)) ** 2 for l in fit_l))
    s = active_force_length_settings()
    afl = osim.ActiveForceLengthCurve()
    afl.setActiveFiberLengths(s["min"], s["transition"], s["max"], s["shallow_slope"])
    afl.setMinValue(s["minimum_value"])
    return {"afl": afl, "fv": force_velocity_curve(cc, ec), "fpe": passive_curve(pc), "curviness": (cc, ec, pc)}


@pytest.fixture(scope="module")
def curves():
    return build_curves()


class OpenSimMuscle:
    """A Millard2012 muscle on a slider (path length = MTU length), rigid tendon, no damping."""

    def __init__(self, params, curves):
        self.p = params
        self.model = osim.Model()
        body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
        self.model.addBody(body)
        joint = osim.SliderJoint("j", self.model.getGround(), body)
        self.model.addJoint(joint)
        m = osim.Millard2012EquilibriumMuscle(
            params.name, params.max_force, params.optimal_length, params.slack_length, 0.0
        )
        m.setMaxContractionVelocity(params.max_velocity)
        m.set_ignore_tendon_compliance(True)
        m.set_ignore_activation_dynamics(True)
        m.setFiberDamping(0.0)
        m.setActiveForceLengthCurve(curves["afl"])
        m.setForceVelocityCurve(curves["fv"])
        m.setFiberForceLengthCurve(curves["fpe"])
        m.addNewPathPoint("origin", self.model.getGround(), osim.Vec3(0))
        m.addNewPathPoint("insertion", body, osim.Vec3(0))
        self.model.addForce(m)
        self.state = self.model.initSystem()
        self.coord = joint.getCoordinate()
        self.muscle = osim.Millard2012EquilibriumMuscle.safeDownCast(self.model.getForceSet().get(params.name))

    def fibre_force(self, l_norm, x, a):
        """OpenSim fibre force [N] at l_ce/l_opt, x = v/(v_max l_opt) and activation [1]."""
        p, s = self.p, self.state
        self.coord.setValue(s, l_norm * p.optimal_length + p.slack_length)
        self.coord.setSpeedValue(s, x * p.max_velocity * p.optimal_length)
        self.muscle.setActivation(s, a)
        self.model.realizeDynamics(s)
        return self.muscle.getFiberForce(s)

    def passive_fibre_force(self, l_norm):
        """OpenSim passive (parallel elastic) fibre force [N] at l_ce/l_opt, isometric."""
        self.fibre_force(l_norm, 0.0, 0.5)
        return self.muscle.getPassiveFiberForce(self.state)

    def normalized_state(self):
        s = self.state
        return self.muscle.getNormalizedFiberLength(s), self.muscle.getNormalizedFiberVelocity(s)


def geyer_fibre_force(p, l_norm, x, a, velocity_sign=1.0, passive=True):
    """Geyer & Herr 2010 fibre force F_max (a f_l f_v + f_pe) [N]."""
    f = a * mu.force_length(l_norm) * mu.force_velocity(velocity_sign * x)
    if passive:
        f += mu.parallel_elastic(l_norm)
    return p.max_force * f


def grid_forces(om, p, **geyer_kw):
    ours, theirs = [], []
    for length in LENGTHS:
        for velocity in VELOCITIES:
            for a in ACTIVATIONS:
                ours.append(geyer_fibre_force(p, length, velocity, a, **geyer_kw))
                theirs.append(om.fibre_force(length, velocity, a))
    return np.array(ours), np.array(theirs)


@pytest.fixture(scope="module")
def opensim_muscles(curves):
    return {n: OpenSimMuscle(mu.muscle_parameters(n), curves) for n in MUSCLES}


# --------------------------------------------------------------- tests
@pytest.mark.parametrize("name", MUSCLES)
def test_fibre_force_matches_configured_millard2012(name, opensim_muscles):
    p = mu.muscle_parameters(name)
    ours, theirs = grid_forces(opensim_muscles[name], p)
    assert_allclose(ours, theirs, rtol=0.0, atol=FIBRE_FORCE_TOL * p.max_force)
    rms = np.sqrt(np.mean((ours - theirs) ** 2)) / p.max_force
    np.testing.assert_array_less(rms, FIBRE_FORCE_RMS_TOL)


def test_opensim_state_is_the_normalised_geyer_state(opensim_muscles):
    om = opensim_muscles["HAM"]
    om.fibre_force(1.2, -0.45, 0.5)
    assert_allclose(om.normalized_state(), (1.2, -0.45), atol=1e-9)  # lengthening positive in both


def test_curves_alone_on_the_grid(curves):
    afl, fv, fpe = curves["afl"], curves["fv"], curves["fpe"]
    assert_allclose([afl.calcValue(l) for l in LENGTHS], [mu.force_length(l) for l in LENGTHS], atol=ACTIVE_FL_TOL)
    assert_allclose([fv.calcValue(x) for x in VELOCITIES], [mu.force_velocity(x) for x in VELOCITIES], atol=FV_TOL)
    assert_allclose(
        [fpe.calcValue(l) for l in LENGTHS], [mu.parallel_elastic(l) for l in LENGTHS], atol=PASSIVE_TOL
    )


@pytest.mark.parametrize("name", ["VAS", "HFL"])
def test_defining_points_agree_exactly(name, opensim_muscles):
    p = mu.muscle_parameters(name)
    om = opensim_muscles[name]
    cases = [
        (1.0, 0.0, 1.0),  # f_l(1) f_v(0) = 1
        (1.0, -1.0, 1.0),  # f_v(-1) = 0
        (1.0, 1.0, 1.0),  # f_v(1) = N
    ]
    ours = [geyer_fibre_force(p, *c) / p.max_force for c in cases]
    ours += [mu.parallel_elastic(1.0), mu.parallel_elastic(1.0 + W)]
    theirs = [om.fibre_force(*c) / p.max_force for c in cases] + [
        om.passive_fibre_force(1.0) / p.max_force,  # f_pe(1) = 0 (slack at l_opt)
        om.passive_fibre_force(1.0 + W) / p.max_force,  # f_pe(1 + w) = 1
    ]
    expected = [1.0, 0.0, N, 0.0, 1.0]
    assert_allclose(ours, expected, atol=1e-12)
    assert_allclose(theirs, expected, atol=1e-9)


def test_force_velocity_knots_match_near_vmax(curves):
    fv = curves["fv"]
    knots = (-0.9, 0.9)
    assert_allclose([fv.calcValue(x) for x in knots], [mu.force_velocity(x) for x in knots], atol=1e-4)


def test_velocity_sign_convention_of_geyer_curve():
    # muscles.force_velocity: x = v/(v_max l_opt), lengthening positive; shortening weakens
    assert_allclose([mu.force_velocity(x) for x in (-1.0, 0.0, 1.0)], [0.0, 1.0, N], atol=1e-12)


def test_tolerance_catches_a_velocity_sign_flip(opensim_muscles):
    p = mu.muscle_parameters("VAS")
    ours, theirs = grid_forces(opensim_muscles["VAS"], p, velocity_sign=-1.0)
    deviation = np.max(np.abs(ours - theirs)) / p.max_force
    np.testing.assert_array_less(3.0 * FIBRE_FORCE_TOL, deviation)


def test_tolerance_catches_a_missing_parallel_element(opensim_muscles):
    p = mu.muscle_parameters("GLU")
    ours, theirs = grid_forces(opensim_muscles["GLU"], p, passive=False)
    deviation = np.max(np.abs(ours - theirs)) / p.max_force
    np.testing.assert_array_less(2.0 * FIBRE_FORCE_TOL, deviation)


def test_tolerance_catches_a_wrong_eccentric_enhancement(curves):
    cc, ec, _ = curves["curviness"]
    wrong = force_velocity_curve(cc, ec, max_multiplier=1.4)  # Millard's default N
    deviation = max(abs(wrong.calcValue(x) - mu.force_velocity(x)) for x in VELOCITIES)
    np.testing.assert_array_less(3.0 * FV_TOL, deviation)
