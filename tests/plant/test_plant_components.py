"""The plant components: construction, ports, state save/restore, the bilateral robot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cosim.ports import Causality
from fmus.plant import LLRR2HumanPlant, LLRR2Plant, WLLRR4HumanPlant, WLLRR4Plant
from fmus.robots import load_robot

ALL = [LLRR2Plant, LLRR2HumanPlant, WLLRR4Plant, WLLRR4HumanPlant]
UNITS = {"rad", "rad/s", "rad/s2", "N.m", "N", "m", "m/s", "s", "kg", "kg.m2", "1", "m/s2", "N/m", "N.s/m",
         "N.m/rad", "N.m.s/rad"}


@pytest.mark.parametrize("cls", ALL)
def test_plant_component_constructs_without_arguments_and_documents_ports(cls):
    c = cls()
    assert c.period_ns == 1_250_000
    for p in c.PORTS:
        assert p.unit in UNITS, p.name
        assert p.description, p.name
    doc = cls.__doc__
    assert "Ports" in doc
    for p in c.input_ports + c.output_ports:
        stem = p.name.removesuffix("_l").removesuffix("_r")
        assert stem in doc, p.name
    c.initialize(0)
    c.do_step(0, c.period_ns)
    c.check_outputs_finite()
    c.terminate()


def test_plant_component_port_names_follow_the_conventions():
    names = set(LLRR2HumanPlant().ports)
    expected = {
        "tau_hip", "tau_knee", "tau_human_hip", "tau_human_knee", "q_hip", "q_knee", "qd_hip", "qd_knee",
        "qdd_hip", "qdd_knee", "tau_applied_hip", "tau_applied_knee", "F_cuff_thigh_S_t", "F_cuff_thigh_S_n",
        "F_cuff_calf_S_t", "F_cuff_calf_S_n", "F_cuff_thigh_x", "F_cuff_thigh_y", "F_cuff_calf_x", "F_cuff_calf_y",
        "q_human_hip", "q_human_knee", "qd_human_hip", "qd_human_knee", "ankle_x", "ankle_y", "ankle_vx",
        "ankle_vy", "grf_x", "grf_y", "obstacle_fx", "obstacle_fy", "clearance",
    }
    assert expected <= names
    bilateral = WLLRR4Plant()
    assert {p.name for p in bilateral.input_ports} == {"tau_hip_l", "tau_knee_l", "tau_hip_r", "tau_knee_r"}
    assert {p.causality for p in bilateral.PORTS} == set(Causality)


def test_plant_initial_outputs_are_the_state_at_t0():
    c = LLRR2Plant()
    c.set_many({"q0_hip": 0.4, "q0_knee": 0.7, "qd0_hip": 0.5})
    c.initialize(0)
    l1, l2 = 0.390, 0.464
    assert_allclose([c.get("q_hip"), c.get("q_knee"), c.get("qd_hip")], [0.4, 0.7, 0.5], atol=1e-15)
    assert_allclose([c.get("ankle_x"), c.get("ankle_y")],
                    [l1 * math.sin(0.4) + l2 * math.sin(-0.3), -l1 * math.cos(0.4) - l2 * math.cos(-0.3)], atol=1e-12)
    assert_allclose(c.get("ankle_vx"), 0.5 * (l1 * math.cos(0.4) + l2 * math.cos(-0.3)), atol=1e-12)
    assert abs(c.get("qdd_hip")) > 1.0  # gravity accelerates it from the first instant


@pytest.mark.parametrize("cls", [LLRR2Plant, LLRR2HumanPlant])
def test_plant_save_and_restore_state_reproduces_the_run_bit_for_bit(cls):
    c = cls()
    c.set("q0_hip", 0.5)
    if cls is LLRR2HumanPlant:
        c.set_many({"ground_height": 0.90, "obstacle_1_x": 0.3, "obstacle_1_height": 0.05})
    c.initialize(0)
    t = 0
    for _ in range(100):
        c.do_step(t, c.period_ns)
        t += c.period_ns
    saved, t_saved = c.save_state(), t

    def run(t):
        ys = []
        for k in range(200):
            c.set_input("tau_hip", 5.0 * math.sin(0.05 * k))
            c.do_step(t, c.period_ns)
            t += c.period_ns
            ys.append(list(c.y))
        return ys

    first = run(t)
    c.restore_state(saved)
    assert c.time_ns == t_saved
    second = run(t_saved)
    assert first == second


def test_plant_step_size_other_than_the_period():
    def run(dt_ns, n):
        c = LLRR2Plant()
        c.set("q0_hip", 0.5)
        c.initialize(0)
        for k in range(n):
            c.do_step(k * dt_ns, dt_ns)
        return c.get("q_hip")

    assert_allclose(run(2_500_000, 40), run(1_250_000, 80), atol=1e-9)
    # a step shorter than period/substeps changes the RK4 grid: agreement to integration accuracy
    assert_allclose(run(400_000, 250), run(1_250_000, 80), atol=1e-5)


@pytest.mark.parametrize("cls", [WLLRR4Plant, WLLRR4HumanPlant])
def test_plant_bilateral_legs_are_mirror_images_under_equal_inputs(cls):
    c = cls()
    c.set_many({"q0_hip_l": 0.3, "q0_hip_r": 0.3, "q0_knee_l": 0.4, "q0_knee_r": 0.4})
    c.initialize(0)
    for side in ("_l", "_r"):
        c.set_input("tau_hip" + side, 20.0)
        c.set_input("tau_knee" + side, -1.0)
    t = 0
    for _ in range(400):
        c.do_step(t, c.period_ns)
        t += c.period_ns
    for p in c.output_ports:
        if p.name.endswith("_l"):
            assert_allclose(c.get(p.name), c.get(p.name[:-2] + "_r"), atol=1e-12, err_msg=p.name)
    assert abs(c.get("q_hip_l") - 0.3) > 0.05


def test_plant_bilateral_legs_are_independent():
    c = WLLRR4Plant()
    c.set("q0_hip_l", 0.5)
    c.initialize(0)
    t = 0
    for _ in range(200):
        c.do_step(t, c.period_ns)
        t += c.period_ns
    assert abs(c.get("q_hip_l") - 0.5) > 0.05
    assert_allclose([c.get("q_hip_r"), c.get("q_knee_r")], 0.0, atol=1e-12)


@pytest.mark.parametrize("cls", [WLLRR4Plant, LLRR2HumanPlant])
def test_plant_other_variants_stay_within_one_degree_of_limits(cls):
    robot = load_robot("wllrr4" if cls is WLLRR4Plant else "llrr2")
    for sign in (1.0, -1.0):
        c = cls()
        if cls is LLRR2HumanPlant:
            c.set("ground_height", 5.0)
        c.initialize(0)
        for p in c.input_ports:
            if not p.name.startswith("tau_human"):
                c.set_input(p.name, sign * 1e3)
        lo = {j.name: [] for j in robot.joints}
        t = 0
        for _ in range(1200):
            c.do_step(t, c.period_ns)
            t += c.period_ns
            for j in robot.joints:
                lo[j.name].append(c.get("q_" + j.name))
        for j in robot.joints:
            q = np.array(lo[j.name])
            assert q.min() >= j.lower - math.radians(1.0), j.name
            assert q.max() <= j.upper + math.radians(1.0), j.name


def test_plant_bad_configuration_is_a_parameter_error():
    from cosim.errors import ParameterError
    from fmus.plant import ContactParameters, LegPlant, LegPlantConfig

    robot = load_robot("llrr2")
    with pytest.raises(ParameterError, match="substeps = 0 must be an integer >= 1"):
        LegPlantConfig(robot=robot, substeps=0)
    with pytest.raises(ParameterError, match="q0 needs 2 values"):
        LegPlantConfig(robot=robot, q0=(0.1,))
    with pytest.raises(ParameterError, match="slip_velocity = 0.0 m/s must be positive"):
        ContactParameters(slip_velocity=0.0)
    with pytest.raises(ParameterError, match="ground contact needs the human leg"):
        LegPlant(LegPlantConfig(robot=robot, contact=ContactParameters()))
    c = LLRR2Plant()
    with pytest.raises(ParameterError, match="substeps = 0"):
        c.set("substeps", 0)


def test_plant_terminate_releases_the_multibody_system():
    c = LLRR2HumanPlant()
    c.initialize(0)
    c.do_step(0, c.period_ns)
    q = c.get("q_hip")
    c.terminate()
    assert c.plant is None
    assert c.get("q_hip") == q
