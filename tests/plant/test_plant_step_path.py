"""The plant's fast step path gives the results of the plain one, bit for bit.

Issue 8 made the llrr2/wllrr4 human plants cheaper per step without changing
a result: the cuff and contact terms computed for the outputs at the end of
an advance are reused for the first substep of the next one (the contact
term re-evaluated when Exudyn's substep time differs from the plant's in
the last bit), and Exudyn computes end-of-step accelerations only after
the last substep (RK44 recomputes its first stage, so the others fed
nothing). These tests run the same inputs through a plant on the fast path
and through one forced onto the plain path (everything evaluated in every
substep, end-of-step accelerations after every substep) and require equal
outputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fmus.plant import LLRR2HumanPlant, WLLRR4HumanPlant

# ground and boxes so that the foot both walks on the ground and meets a box face
CONTACT = {"ground_height": 0.86, "obstacle_1_x": 0.05, "obstacle_1_height": 0.1, "obstacle_1_length": 0.2,
           "walking_speed": 0.5}


def _plain_path(c) -> None:
    """Force the plant onto the plain path (private switches, for this comparison only)."""
    plant = c.plant
    plant._parts = None  # no reuse of the end-of-step cuff and contact terms
    plant._toggle_end_accelerations = False  # end-of-step accelerations after every substep
    plant._t_last_substep = math.inf
    plant._explicit.computeEndOfStepAccelerations = True


def _run(cls, plain: bool, dt_ns: int, steps: int) -> np.ndarray:
    c = cls()
    c.set_many(CONTACT)
    c.initialize(0)
    names = [p.name for p in c.input_ports]
    ys = []
    t = 0
    for k in range(steps):
        for i, name in enumerate(names):
            c.set_input(name, 15.0 * math.sin(0.03 * k + i))
        if plain:
            _plain_path(c)
        c.do_step(t, dt_ns)
        t += dt_ns
        ys.append(list(c.y))
    c.terminate()
    return np.array(ys, dtype=float)


@pytest.mark.parametrize("cls", [LLRR2HumanPlant, WLLRR4HumanPlant])
@pytest.mark.parametrize("dt_ns", [1_250_000, 875_000, 2_500_000])
def test_plant_fast_path_matches_the_plain_path_bit_for_bit(cls, dt_ns):
    fast = _run(cls, False, dt_ns, 400)
    plain = _run(cls, True, dt_ns, 400)
    assert_allclose(fast, plain, rtol=0.0, atol=0.0)


def test_plant_comparison_run_has_ground_and_box_contact():
    # the comparison above means something only if the contact terms were non-zero in it
    out = [p.name for p in LLRR2HumanPlant().output_ports]
    ys = _run(LLRR2HumanPlant, False, 1_250_000, 400)
    grf = ys[:, out.index("grf_y")]
    obstacle = np.hypot(ys[:, out.index("obstacle_fx")], ys[:, out.index("obstacle_fy")])
    assert np.count_nonzero(grf) > 20, f"ground contact in {np.count_nonzero(grf)} of 400 steps"
    assert np.count_nonzero(obstacle) > 5, f"box contact in {np.count_nonzero(obstacle)} of 400 steps"


def test_plant_step_after_a_restore_matches_the_uninterrupted_step():
    # restoring a state drops the reused terms; the step after it equals the uninterrupted run
    c = LLRR2HumanPlant()
    c.set_many(CONTACT)
    c.initialize(0)
    t = 0
    for _ in range(50):
        c.do_step(t, c.period_ns)
        t += c.period_ns
    saved = c.save_state()
    c.do_step(t, c.period_ns)
    first = list(c.y)
    c.restore_state(saved)
    c.do_step(t, c.period_ns)
    assert_allclose(c.y, first, rtol=0.0, atol=0.0)
    c.terminate()
