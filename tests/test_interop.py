"""URDF and MJCF export and URDF import (planarm.io)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import planarm
from planarm import ConfigError, PlanarArm
from planarm.io import MJCF_MIN_INERTIA, from_urdf, to_mjcf, to_urdf


def random_arm(n: int, seed: int) -> PlanarArm:
    rng = np.random.default_rng([n, seed, 7])
    lengths = rng.uniform(0.05, 3.0, n)
    masses = rng.uniform(0.01, 10.0, n)
    com = rng.uniform(0.0, 1.0, n) * lengths
    inertia = rng.uniform(0.0, 2.0, n) * masses * lengths**2 / 12.0
    return PlanarArm(lengths, masses, com=com, inertia=inertia,
                     gravity=float(rng.uniform(0.0, 30.0)), name=f"arm {n}.{seed}")


ROUND_TRIP = [(n, seed) for n in range(1, 8) for seed in range(3)]


@pytest.mark.parametrize("n, seed", ROUND_TRIP)
def test_urdf_round_trip_is_exact(n, seed):
    arm = random_arm(n, seed)
    back = from_urdf(to_urdf(arm), gravity=arm.gravity)
    assert back == arm
    np.testing.assert_array_equal(back.params, arm.params)  # bit for bit
    assert back.name == arm.name and back.gravity == arm.gravity


def test_round_trip_of_edge_values_and_a_name_that_needs_escaping():
    arm = PlanarArm([1e-3, 123456.789, 0.1 + 0.2], [1e-6, 5e3, 1 / 3], com=[0.0, 123456.789, 0.15],
                    inertia=[0.0, 1e-300, 2.0 / 3.0], name='a <"quoted"> & \'odd\' arm')
    text = to_urdf(arm)
    ET.fromstring(text)  # well-formed
    back = from_urdf(text)
    assert back == arm and back.name == arm.name
    assert ET.fromstring(to_mjcf(arm)).get("model") == arm.name


def test_from_urdf_reads_a_file_path_text_and_bytes(tmp_path):
    arm = random_arm(4, 0)
    text = to_urdf(arm)
    path = tmp_path / "arm.urdf"
    path.write_text(text, encoding="utf-8")
    g = arm.gravity
    assert from_urdf(path, gravity=g) == arm  # pathlib.Path
    assert from_urdf(str(path), gravity=g) == arm  # str path
    assert from_urdf(text, gravity=g) == arm  # text
    assert from_urdf("\n  " + text, gravity=g) == arm  # text with leading blank lines
    assert from_urdf(text.encode(), gravity=g) == arm  # bytes
    assert from_urdf(text).gravity == 9.81  # URDF has no gravity: the default


def test_from_urdf_default_gravity_and_seed():
    assert from_urdf(to_urdf(PlanarArm.seed())) == PlanarArm.seed()


def test_to_urdf_and_to_mjcf_refuse_a_non_arm():
    for fn in (to_urdf, to_mjcf):
        with pytest.raises(ConfigError, match="arm: expected a planarm.PlanarArm, got dict"):
            fn({"links": []})


# -- what from_urdf accepts beyond its own export -----------------------------------------
def _tree(arm=None):
    return ET.fromstring(to_urdf(arm or PlanarArm.seed()))


def _joint(tree, name):
    return next(j for j in tree.findall("joint") if j.get("name") == name)


def _link(tree, name):
    return next(el for el in tree.findall("link") if el.get("name") == name)


def _text(tree) -> str:
    return ET.tostring(tree, encoding="unicode")


def test_revolute_joints_with_limits_and_other_tags_are_read():
    arm = PlanarArm.seed()
    tree = _tree(arm)
    for j in tree.findall("joint")[:3]:
        j.set("type", "revolute")
        ET.SubElement(j, "limit", lower="-3.1", upper="3.1", effort="10", velocity="2")
        ET.SubElement(j, "dynamics", damping="0.0", friction="0")
    ET.SubElement(tree, "gazebo")
    ET.SubElement(_link(tree, "base_link"), "inertial")  # the base's inertia is ignored
    assert from_urdf(_text(tree)) == arm.replace(q_min=-3.1, q_max=3.1, qd_max=2.0,
                                                 tau_max=10.0)   # the limits are kept


def test_only_the_link_frame_izz_of_the_inertia_is_used():
    arm = PlanarArm.seed()
    tree = _tree(arm)
    inertia = _link(tree, "link2").find("inertial/inertia")
    inertia.set("ixx", "7.0")
    inertia.set("ixy", "0.3")
    inertia.set("iyz", "-0.2")
    assert from_urdf(_text(tree)) == arm
    # an inertial frame rolled by 90 deg: the link's z axis is the inertial frame's -y
    inertial = _link(tree, "link3").find("inertial")
    inertial.find("origin").set("rpy", f"{np.pi / 2!r} 0 0")
    inertial.find("inertia").attrib.update(ixx="1.0", iyy=repr(float(arm.inertia[2])),
                                           izz="5.0", ixy="0", ixz="0", iyz="0")
    back = from_urdf(_text(tree))
    np.testing.assert_allclose(back.inertia, arm.inertia, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(back.com, arm.com)


# -- refusals ------------------------------------------------------------------------------
def refuse(text_or_path, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        from_urdf(text_or_path)


def test_refuses_a_wrong_axis():
    tree = _tree()
    _joint(tree, "joint2").find("axis").set("xyz", "1 0 0")
    refuse(_text(tree), "joint 'joint2': axis must be (0, 0, 1), got (1, 0, 0)")
    _joint(tree, "joint2").find("axis").set("xyz", "0 0 -1")
    refuse(_text(tree), "joint 'joint2': axis must be (0, 0, 1), got (0, 0, -1)")


def test_a_missing_axis_is_the_urdf_default_x():
    tree = _tree()
    j = _joint(tree, "joint3")
    j.remove(j.find("axis"))
    refuse(_text(tree), "joint 'joint3': axis must be (0, 0, 1), got (1, 0, 0)")


def test_refuses_a_prismatic_joint():
    tree = _tree()
    _joint(tree, "joint2").set("type", "prismatic")
    refuse(_text(tree), "joint 'joint2': type must be 'revolute' or 'continuous', "
                        "got 'prismatic'")


def test_refuses_a_fixed_joint_inside_the_chain():
    tree = _tree()
    _joint(tree, "joint2").set("type", "fixed")
    refuse(_text(tree), "joint 'joint2': type must be 'revolute' or 'continuous', got 'fixed' "
                        "(a fixed joint is allowed only last")


def test_refuses_a_branching_tree():
    tree = _tree()
    ET.SubElement(tree, "link", name="camera")
    extra = ET.SubElement(tree, "joint", name="camera_joint", type="fixed")
    ET.SubElement(extra, "parent", link="link1")
    ET.SubElement(extra, "child", link="camera")
    refuse(_text(tree), "link 'link1': the parent of 2 joints ('joint2', 'camera_joint'); "
                        "planarm reads an unbranched chain")


def test_refuses_an_offset_in_y():
    tree = _tree()
    _joint(tree, "joint2").find("origin").set("xyz", "1.0 0.2 0.0")
    refuse(_text(tree), "joint 'joint2': origin xyz must be (length of link 'link1', 0, 0), a "
                        "translation along the link's x axis, got (1, 0.2, 0)")


def test_refuses_an_offset_in_z_of_the_tip():
    tree = _tree()
    _joint(tree, "tip_joint").find("origin").set("xyz", "0.8 0 0.1")
    refuse(_text(tree), "joint 'tip_joint': origin xyz must be (length of link 'link3', 0, 0)")


def test_refuses_a_rotated_joint_frame():
    tree = _tree()
    _joint(tree, "joint3").find("origin").set("rpy", "0 0 0.5")
    refuse(_text(tree), "joint 'joint3': origin rpy must be (0, 0, 0), got (0, 0, 0.5)")


def test_refuses_a_first_joint_away_from_the_base():
    tree = _tree()
    _joint(tree, "joint1").find("origin").set("xyz", "0 0 0.3")
    refuse(_text(tree), "joint 'joint1': origin xyz must be (0, 0, 0), the first joint at the "
                        "base, got (0, 0, 0.3)")


def test_refuses_a_non_positive_length():
    tree = _tree()
    _joint(tree, "joint3").find("origin").set("xyz", "-1.0 0 0")
    refuse(_text(tree), "joint 'joint3': origin x is the length of link 'link2' and must be "
                        "> 0 m, got -1")


def test_refuses_a_missing_inertial():
    tree = _tree()
    link = _link(tree, "link2")
    link.remove(link.find("inertial"))
    refuse(_text(tree), "link 'link2': missing <inertial> (planarm needs each link's mass, "
                        "centre of mass and inertia)")


def test_refuses_a_missing_mass_or_inertia_element():
    tree = _tree()
    inertial = _link(tree, "link1").find("inertial")
    inertial.remove(inertial.find("inertia"))
    refuse(_text(tree), "link 'link1': <inertial> has no <inertia>")
    inertial.remove(inertial.find("mass"))
    refuse(_text(tree), "link 'link1': <inertial> has no <mass>")


def test_refuses_a_centre_of_mass_off_the_link_axis_or_beyond_it():
    tree = _tree()
    origin = _link(tree, "link3").find("inertial/origin")
    origin.set("xyz", "0.4 0.01 0")
    refuse(_text(tree), "link 'link3': the centre of mass must lie on the link's x axis, "
                        "inertial origin xyz (com, 0, 0), got (0.4, 0.01, 0)")
    origin.set("xyz", "0.9 0 0")
    refuse(_text(tree), "link 'link3': the centre of mass must lie in [0, 0.8] m (the link's "
                        "length) along x, got 0.9")


def test_refuses_a_bad_mass_or_inertia_value():
    tree = _tree()
    _link(tree, "link2").find("inertial/mass").set("value", "0")
    refuse(_text(tree), "link 'link2': mass must be > 0 kg, got 0")
    _link(tree, "link2").find("inertial/mass").set("value", "heavy")
    refuse(_text(tree), "link 'link2': mass value: expected a number, got 'heavy'")
    tree = _tree()
    _link(tree, "link1").find("inertial/inertia").set("izz", "-0.5")
    refuse(_text(tree), "link 'link1': izz must be >= 0 kg m^2, got -0.5")


def test_refuses_joint_damping():
    tree = _tree()
    ET.SubElement(_joint(tree, "joint1"), "dynamics", damping="0.1")
    refuse(_text(tree), "joint 'joint1': dynamics damping must be 0 (planarm models no joint "
                        "friction), got 0.1")


def test_refuses_a_missing_or_massive_tip():
    tree = _tree()
    tree.remove(_joint(tree, "tip_joint"))
    tree.remove(_link(tree, "tip"))
    refuse(_text(tree), "link 'link3': the last link needs a fixed joint to a massless "
                        "end-effector link at xyz (length, 0, 0)")
    tree = _tree()
    tip = _link(tree, "tip")
    inertial = ET.SubElement(tip, "inertial")
    ET.SubElement(inertial, "mass", value="0.5")
    refuse(_text(tree), "link 'tip': the end-effector link after the fixed joint 'tip_joint' "
                        "must be massless, got mass 0.5")


def test_refuses_a_loop_and_undefined_links():
    tree = _tree()
    loop = ET.SubElement(tree, "joint", name="back", type="continuous")
    ET.SubElement(loop, "parent", link="link3")
    ET.SubElement(loop, "child", link="base_link")
    refuse(_text(tree), "expected one root link (the base), got none, the joints form a loop")
    tree = _tree()
    _joint(tree, "joint2").find("child").set("link", "ghost")
    refuse(_text(tree), "joint 'joint2': child link 'ghost' is not defined")
    tree = _tree()
    ET.SubElement(tree, "link", name="floating")
    refuse(_text(tree), "expected one root link (the base), got 'base_link', 'floating'")


def test_refuses_a_link_that_is_the_child_of_two_joints():
    tree = _tree()
    extra = ET.SubElement(tree, "joint", name="again", type="continuous")
    ET.SubElement(extra, "parent", link="base_link")
    ET.SubElement(extra, "child", link="link2")
    refuse(_text(tree), "link 'link2': the child of two joints ('joint2', 'again')")


def test_refuses_a_robot_without_joints_invalid_xml_and_another_root():
    refuse('<robot name="r"><link name="base"/></robot>',
           "robot 'r': no joints; expected a chain of revolute joints")
    refuse("<robot><link name='a'>", "invalid URDF: not well-formed XML")
    refuse("<mujoco/>", "invalid URDF: expected a <robot> root element, got <mujoco>")


def test_refuses_a_bad_file_path_with_the_path(tmp_path):
    missing = tmp_path / "nope.urdf"
    refuse(missing, f"{missing}: no such URDF file")
    refuse(str(missing), f"{missing}: no such URDF file")
    refuse(tmp_path, f"{tmp_path}: expected a URDF file, got a directory")
    plain = tmp_path / "plain.urdf"
    plain.write_text("", encoding="utf-8")
    refuse(plain / "a.urdf", f"{plain / 'a.urdf'}: cannot read the URDF file: ")  # ENOTDIR
    with pytest.raises(ConfigError, match="expected URDF text or a path to a URDF file, got int"):
        from_urdf(42)


def test_errors_from_a_file_name_the_file(tmp_path):
    tree = _tree()
    _joint(tree, "joint2").set("type", "prismatic")
    path = tmp_path / "bad.urdf"
    path.write_text(_text(tree), encoding="utf-8")
    refuse(path, f"{path}: joint 'joint2': type must be 'revolute' or 'continuous'")


def test_malformed_numbers_are_named():
    tree = _tree()
    _joint(tree, "joint2").find("origin").set("xyz", "1.0 0")
    refuse(_text(tree), "joint 'joint2': origin xyz: expected 3 numbers, got '1.0 0'")


# -- the files other tools read --------------------------------------------------------------
def test_pinocchio_reads_the_urdf_with_a_tip_frame():
    arm = random_arm(5, 1)
    model = pin.buildModelFromXML(to_urdf(arm))
    assert model.nv == arm.n and model.existFrame("tip")
    np.testing.assert_array_equal([model.inertias[k].mass for k in range(1, 6)], arm.masses)
    # Pinocchio recomputes the lever when it appends a body to a joint: 1 ulp, not exact
    np.testing.assert_allclose([model.inertias[k].lever for k in range(1, 6)],
                               np.column_stack([arm.com, np.zeros(5), np.zeros(5)]),
                               rtol=2e-15, atol=0)
    np.testing.assert_allclose([model.inertias[k].inertia[2, 2] for k in range(1, 6)],
                               arm.inertia, rtol=2e-15, atol=0)
    np.testing.assert_allclose([model.jointPlacements[k].translation[0] for k in range(2, 6)],
                               arm.lengths[:-1], rtol=0, atol=0)


def test_mjcf_structure():
    arm = random_arm(3, 2)
    text = to_mjcf(arm)
    root = ET.fromstring(text)
    assert root.find("option").get("gravity") == f"0.0 {-arm.gravity!r} 0.0"
    joints = root.findall(".//joint")
    assert [j.get("type") for j in joints] == ["hinge"] * 3
    assert all(j.get("axis") == "0.0 0.0 1.0" for j in joints)
    assert not any(j.get(a) for j in joints for a in ("damping", "armature", "range"))
    sites = root.findall(".//site")
    assert [s.get("name") for s in sites] == ["tip"]
    model = mujoco.MjModel.from_xml_string(text)
    np.testing.assert_array_equal(model.body_ipos[1:, 0], arm.com)
    np.testing.assert_array_equal(model.body_pos[2:, 0], arm.lengths[:-1])
    np.testing.assert_array_equal(model.site_pos[0], [arm.lengths[-1], 0.0, 0.0])


def test_mjcf_of_a_point_mass_arm_loads_and_changes_m_by_at_most_the_floor():
    """MuJoCo refuses zero inertia; izz = 0 is written as MJCF_MIN_INERTIA."""
    arm = PlanarArm([1.0, 0.7], [1.0, 0.5], com=[1.0, 0.7], inertia=[0.0, 0.0])
    model = mujoco.MjModel.from_xml_string(to_mjcf(arm))
    np.testing.assert_array_equal(model.body_inertia[1:, 2], [MJCF_MIN_INERTIA] * 2)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-3, 3, (20, 2)):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        M = np.zeros((2, 2))
        mujoco.mj_fullM(model, data, M)
        np.testing.assert_allclose(M, planarm.mass_matrix(arm, q), rtol=0,
                                   atol=2.5 * MJCF_MIN_INERTIA)
    # while the URDF keeps the exact zero
    assert from_urdf(to_urdf(arm)) == arm


def test_an_infinite_inertial_rpy_is_a_config_error():
    # was math's "ValueError: math domain error"
    import planarm.io as pio

    inertial = '      <origin xyz="0.5 0.0 0.0" rpy="0.0 0.0 0.0"/>'
    u = pio.to_urdf(planarm.PlanarArm.seed())
    assert inertial in u
    u = u.replace(inertial, inertial.replace('rpy="0.0', 'rpy="inf'), 1)
    with pytest.raises(ConfigError, match="rpy: expected 3 finite numbers, got 'inf "):
        pio.from_urdf(u)
