"""URDF loading and validation: every bad input names the file and the element."""

from __future__ import annotations

import math
import re

import pytest
from numpy.testing import assert_allclose

from cosim.errors import ParameterError
from fmus.plant import LegPlant, LegPlantConfig, LLRR2HumanPlant, winter_segments
from controllers.twolink import TwoLinkModel, TwoLinkParameters
from fmus.robots import URDFError, load_robot, parse_urdf, two_link_data, urdf_path, urdf_text


def test_plant_urdf_llrr2_matches_table_i():
    r = load_robot("llrr2")
    assert [j.name for j in r.joints] == ["hip", "knee"]
    hip, knee = r.joints
    assert_allclose([hip.lower, hip.upper], [math.radians(-15), math.radians(75)])
    assert_allclose([knee.lower, knee.upper], [0.0, math.radians(135)])
    assert (hip.axis_sign, knee.axis_sign) == (1, -1)
    thigh, calf = r.links["thigh"], r.links["calf"]
    assert_allclose([thigh.mass, calf.mass], [2.582, 3.192])
    assert_allclose([r.link_length("thigh"), r.link_length("calf")], [0.390, 0.464])
    assert_allclose([-thigh.com[1], -calf.com[1]], [0.328, 0.355])
    # Table I inertia read about the proximal joint
    assert_allclose(thigh.izz + thigh.mass * thigh.com[1] ** 2, 0.307, rtol=1e-9)
    assert_allclose(calf.izz + calf.mass * calf.com[1] ** 2, 0.446, rtol=1e-9)
    assert {"thigh_brace", "calf_brace", "ankle"} <= set(r.frames)


def test_two_link_data_of_llrr2_is_table_i():
    # Zhou 2021, Table I to the URDF's precision (3 decimals; izz has 9, so the
    # inertia about the joint is good to 5e-10)
    d = two_link_data("llrr2")
    assert_allclose([d.m1, d.L1, d.lc1, d.m2, d.L2, d.lc2], [2.582, 0.390, 0.328, 3.192, 0.464, 0.355], rtol=0,
                    atol=5e-4)
    assert_allclose([d.I1, d.I2], [0.307, 0.446], rtol=0, atol=5e-10)
    assert d.inertia_about == "joint"
    # and it is exactly the analytic model's default: one fact, the controllers' copy checked against the URDF
    assert d == TwoLinkParameters()


def test_two_link_data_of_wllrr4_sides_agree_and_match_the_links():
    r = load_robot("wllrr4")
    left, right = two_link_data("wllrr4", "_l"), two_link_data("wllrr4", "_r")
    assert left == right
    thigh = r.links["thigh_l"]
    assert_allclose([left.m1, left.L1, left.lc1], [thigh.mass, r.link_length("thigh_l"), -thigh.com[1]], rtol=1e-15)
    assert_allclose(TwoLinkModel(left).params.inertia_com[0], thigh.izz, rtol=1e-12)


def test_two_link_data_errors_name_the_file_and_element(tmp_path):
    with pytest.raises(URDFError, match=r"URDF wllrr4\.urdf: no revolute joint 'hip' \(known: hip_l"):
        two_link_data("wllrr4")
    bad = tmp_path / "offaxis.urdf"
    bad.write_text(urdf_text("llrr2").replace('<origin xyz="0 -0.355 0"', '<origin xyz="0.02 -0.355 0"'))
    with pytest.raises(URDFError, match=r'URDF offaxis\.urdf: <link name="calf">: centre of mass .* off the link axis'):
        two_link_data(str(bad))


def test_plant_urdf_wllrr4_has_four_joints_in_paper_order():
    r = load_robot("wllrr4")
    assert [j.name for j in r.joints] == ["hip_l", "knee_l", "hip_r", "knee_r"]
    assert [r.parent_index(j) for j in r.joints] == [-1, 0, -1, 2]


def test_plant_urdf_unknown_robot_lists_known():
    with pytest.raises(URDFError, match="known robots: llrr2, wllrr4"):
        urdf_path("nosuchrobot")


def _mutate(old: str, new: str) -> str:
    text = urdf_text("llrr2")
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "old, new, pattern",
    [
        ("</robot>", "", r"URDF bad\.urdf: malformed XML"),
        ('<mass value="3.192"/>', '<mass value="0"/>', r'URDF bad\.urdf: <link name="calf">: mass 0.0 must be positive'),
        ('<mass value="2.582"/>', '<mass value="-1"/>', r'<link name="thigh">: mass -1.0 must be positive'),
        ('izz="0.0437282"', 'izz="-0.01"', r'URDF bad\.urdf: <link name="calf">: inertia .* positive definite'),
        ('ixx="0.029218112"', 'ixx="0"', r'<link name="thigh">: inertia .* positive definite'),
        ('lower="0" upper="2.356194490192345"', 'lower="1" upper="0.5"',
         r'URDF bad\.urdf: <joint name="knee"> <limit>: lower 1.0 > upper 0.5'),
        ('<child link="calf"/>', '<child link="shin"/>', r'<joint name="knee">: child link \'shin\' is not defined'),
        ('<parent link="thigh"/>\n    <child link="calf"/>', '<parent link="femur"/>\n    <child link="calf"/>',
         r'<joint name="knee">: parent link \'femur\' is not defined'),
        ('<axis xyz="0 0 -1"/>', '<axis xyz="1 0 0"/>', r'<joint name="knee">: axis .* \(sagittal plane\)'),
        ('effort="40"', 'effort="0"', r'<joint name="knee"> <limit>: effort 0.0 must be positive'),
        ('<mass value="3.192"/>', '<mass value="abc"/>', r'<link name="calf"> <mass>: value=\'abc\' is not 1'),
    ],
)
def test_plant_urdf_bad_input_names_file_and_element(old, new, pattern):
    with pytest.raises(URDFError, match=pattern) as info:
        parse_urdf(_mutate(old, new), source="bad.urdf")
    assert isinstance(info.value, ParameterError)
    assert "bad.urdf" in str(info.value)


def test_plant_urdf_missing_joint_names_file_and_joint():
    text = _mutate('<joint name="knee" type="revolute">', '<joint name="kne" type="revolute">')
    robot = parse_urdf(text, source="bad.urdf")
    with pytest.raises(URDFError, match=r"URDF bad\.urdf: no revolute joint 'knee' \(known: hip, kne\)"):
        LegPlant(LegPlantConfig(robot=robot))


def test_plant_urdf_missing_link_names_file_and_frame():
    text = _mutate('<link name="ankle"/>', '<link name="foot"/>').replace(
        '<child link="ankle"/>', '<child link="foot"/>'
    )
    robot = parse_urdf(text, source="bad.urdf")
    with pytest.raises(URDFError, match=r"URDF bad\.urdf: no link/frame 'ankle'"):
        LegPlant(LegPlantConfig(robot=robot))


@pytest.mark.parametrize(
    "name, value, pattern",
    [
        ("cuff_calf_position", 0.6, r'URDF llrr2\.urdf: <link name="calf">: cuff_calf_position = 0.6 m is outside'),
        ("cuff_thigh_position", -0.1, r'URDF llrr2\.urdf: <link name="thigh">: cuff_thigh_position = -0.1 m'),
        ("cuff_thigh_position", 0.0, r'<link name="thigh">: cuff_thigh_position = 0.0 m is outside the link'),
    ],
)
def test_plant_cuff_outside_link_is_an_error(name, value, pattern):
    c = LLRR2HumanPlant()
    c.set(name, value)
    with pytest.raises(URDFError, match=pattern):
        c.initialize(0)


def test_plant_cuff_outside_human_segment_is_an_error():
    robot = load_robot("llrr2")
    short = winter_segments(thigh_length=0.39, shank_length=0.20)  # calf cuff at 0.25 m from the knee
    with pytest.raises(ParameterError, match=r"cuff_calf_position puts the cuff at 0\.25 m along the human shank"):
        LegPlant(LegPlantConfig(robot=robot, human=short))


def test_plant_urdf_messages_are_one_line():
    with pytest.raises(URDFError) as info:
        parse_urdf("<robot name='x'><link name='a'/><link", source="bad.urdf")
    assert re.fullmatch(r"[^\n]+", str(info.value))


def test_robot_link_ports_defaults_are_the_urdf():
    from fmus.robots.ports import robot_link_ports

    d = two_link_data("llrr2")
    joint = {p.name: p.start for p in robot_link_ports("llrr2")}
    assert joint == {"thigh_mass": d.m1, "thigh_length": d.L1, "thigh_com": d.lc1, "thigh_inertia": d.I1,
                     "shank_mass": d.m2, "shank_length": d.L2, "shank_com": d.lc2, "shank_inertia": d.I2}
    com = {p.name: p.start for p in robot_link_ports("llrr2", inertia_about="com")}
    assert (com["thigh_inertia"], com["shank_inertia"]) == d.inertia_com
    assert [p.name for p in robot_link_ports("wllrr4", "_l", lengths_only=True)] == ["thigh_length", "shank_length"]
    assert [p.start for p in robot_link_ports("wllrr4", "_l", lengths_only=True)] == [0.4, 0.42]
    with pytest.raises(ParameterError, match="inertia_about = 'hip' must be 'joint' or 'com'"):
        robot_link_ports("llrr2", inertia_about="hip")


def test_every_component_with_robot_links_defaults_to_the_urdf():
    # one source: the link parameters of the shells are the URDF's (today's numbers, bit for bit)
    from fmus.assistance import DMPGaitGenerator, HybridController
    from fmus.interaction import HTDATask
    from fmus.probes import ConstraintTorque
    from fmus.sensing import CuffInteraction

    d = two_link_data("llrr2")
    for cls in (HybridController, HTDATask, CuffInteraction, ConstraintTorque, DMPGaitGenerator):
        start = {p.name: p.start for p in cls.PORTS}
        assert (start["thigh_length"], start["shank_length"]) == (0.390, 0.464) == (d.L1, d.L2), cls.__name__
    hybrid = {p.name: p.start for p in HybridController.PORTS}
    assert [hybrid[k] for k in ("thigh_mass", "thigh_com", "thigh_inertia", "shank_mass", "shank_com",
                                "shank_inertia")] == [2.582, 0.328, 0.307, 3.192, 0.355, 0.446]
    htda = {p.name: p.start for p in HTDATask.PORTS}
    assert (htda["thigh_inertia"], htda["shank_inertia"]) == (0.307 - 2.582 * 0.328**2, 0.446 - 3.192 * 0.355**2)
