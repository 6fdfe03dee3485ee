"""Cross-check of the fibre force against OpenSim's muscle model (skipped without opensim).

OpenSim has no Geyer muscle; the nearest is Millard2012EquilibriumMuscle,
whose default curves are quintic Bezier fits of the same physiology. We give
it the same F_max, l_opt, l_slack and v_max and compare the fibre force
F_max (a f_l f_v + f_pe) along the fibre on a grid of lengths 0.7..1.2 l_opt,
velocities -0.5..0.25 v_max and activations 0.1..1. Stated tolerance: 0.15 F_max
(curve-shape differences of the two models: Geyer's parallel element is
stiffer than Millard's and its eccentric rise steeper); at the optimal length
and zero velocity both give a F_max to 1 %. Not yet run: opensim is not
installed on the development machine.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from human_models import muscles as mu

osim = pytest.importorskip("opensim")


@pytest.mark.parametrize("name", ["VAS", "HAM", "GLU"])
def test_fibre_force_matches_millard2012(name):
    p = mu.muscle_parameters(name)
    m = osim.Millard2012EquilibriumMuscle(name, p.max_force, p.optimal_length, p.slack_length, 0.0)
    m.setMaxContractionVelocity(p.max_velocity)
    fl = m.getActiveForceLengthCurve()
    fv = m.getForceVelocityCurve()
    fpe = m.getFiberForceLengthCurve()
    ours, theirs = [], []
    for length in np.linspace(0.7, 1.2, 6):
        for velocity in np.linspace(-0.5, 0.25, 4):
            for a in (0.1, 0.5, 1.0):
                ours.append(a * mu.force_length(length) * mu.force_velocity(velocity) + mu.parallel_elastic(length))
                theirs.append(a * fl.calcValue(length) * fv.calcValue(velocity) + fpe.calcValue(length))
    assert_allclose(np.array(ours) * p.max_force, np.array(theirs) * p.max_force, atol=0.15 * p.max_force)
    assert_allclose(fl.calcValue(1.0) * fv.calcValue(0.0), mu.force_length(1.0) * mu.force_velocity(0.0), rtol=0.01)
