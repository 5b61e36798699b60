"""URDF joint limits: from_urdf keeps <limit lower upper effort velocity> as the arm's
q_min, q_max, tau_max and qd_max; to_urdf writes them; only the position limits of a
continuous joint (which URDF ignores) are dropped, with one warning naming them."""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from planarm import ConfigError, PlanarArm
from planarm.io import arm_from_dict, arm_to_toml, from_urdf, to_mjcf, to_urdf

INF = math.inf


def _with_limits(limits, kind="revolute"):
    arm = PlanarArm.seed()
    tree = ET.fromstring(to_urdf(arm))
    joints = {j.get("name"): j for j in tree.findall("joint")}
    for name, attrs in limits.items():
        j = joints[name]
        j.set("type", kind)
        ET.SubElement(j, "limit", **attrs)
    return arm, ET.tostring(tree, encoding="unicode")


def _joint_names():
    tree = ET.fromstring(to_urdf(PlanarArm.seed()))
    return [j.get("name") for j in tree.findall("joint")]


def test_limits_are_kept_without_a_warning():
    j1, j2, j3 = _joint_names()[:3]
    arm, text = _with_limits({j1: dict(lower="-3.1", upper="3.1", effort="10", velocity="2"),
                              j3: dict(effort="5", velocity="1.5")})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = from_urdf(text)
    assert back == arm.replace(q_min=[-3.1, -INF, -INF], q_max=[3.1, INF, INF],
                               tau_max=[10.0, INF, 5.0], qd_max=[2.0, INF, 1.5])
    assert back != arm                        # the limits are part of the arm


def test_zero_effort_and_velocity_mean_none():
    j1 = _joint_names()[0]
    _, text = _with_limits({j1: dict(lower="-1", upper="1", effort="0", velocity="0")})
    back = from_urdf(text)
    assert back.q_min[0] == -1.0 and back.q_max[0] == 1.0
    assert not back.has_torque_limits and not back.has_velocity_limits


def test_position_limits_of_a_continuous_joint_are_dropped_with_one_warning():
    j1, j2, j3 = _joint_names()[:3]
    _, text = _with_limits({j1: dict(lower="-3.1", upper="3.1", effort="10", velocity="2"),
                            j3: dict(lower="-1", effort="5", velocity="1.5")}, kind="continuous")
    with pytest.warns(UserWarning) as record:
        back = from_urdf(text)
    assert len(record) == 1
    assert str(record[0].message) == (
        f"from_urdf: position limits of continuous joints are not kept (URDF ignores them; "
        f"make the joint revolute to keep them): joint '{j1}' lower=-3.1 upper=3.1; "
        f"joint '{j3}' lower=-1")
    assert not back.has_position_limits                 # dropped ...
    assert back.tau_max.tolist() == [10.0, INF, 5.0]    # ... but effort and velocity kept
    assert back.qd_max.tolist() == [2.0, INF, 1.5]


def test_the_warning_names_the_file(tmp_path):
    j1 = _joint_names()[0]
    _, text = _with_limits({j1: dict(lower="-1", upper="1")}, kind="continuous")
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.warns(UserWarning, match=re.escape(f"from_urdf: {path}: position limits of "
                                                   f"continuous joints are not kept")):
        from_urdf(path)


def test_no_warning_without_limits():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert from_urdf(to_urdf(PlanarArm.seed())) == PlanarArm.seed()
        j1 = _joint_names()[0]
        _, text = _with_limits({j1: {}})    # an empty <limit/>: no limit
        assert from_urdf(text) == PlanarArm.seed()


def test_no_warning_when_the_import_fails():
    j1 = _joint_names()[0]
    _, text = _with_limits({j1: dict(lower="-1", upper="1")}, kind="continuous")
    text = text.replace('<mass value="', '<mass value="-', 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ConfigError, match="mass must be > 0 kg"):
            from_urdf(text)


@pytest.mark.parametrize("attrs, msg", [
    (dict(lower="1", upper="-1"), "joint '{j}': q_min must be < q_max, got q_min 1.0 and "
                                  "q_max -1.0 rad"),
    (dict(effort="-2", velocity="1"), "joint '{j}': limit effort must be >= 0 (0 for none), "
                                      "got -2"),
    (dict(velocity="fast"), "joint '{j}': limit velocity: expected a number, got 'fast'"),
    (dict(lower="nan", upper="1"), "joint '{j}': q_min must be a number [rad], got nan"),
])
def test_bad_limits_are_config_errors_naming_the_joint(attrs, msg):
    j1 = _joint_names()[0]
    _, text = _with_limits({j1: attrs})
    with pytest.raises(ConfigError, match="^" + re.escape(msg.format(j=j1)) + "$"):
        from_urdf(text)


def test_two_limit_elements_are_refused():
    j1 = _joint_names()[0]
    arm = PlanarArm.seed()
    tree = ET.fromstring(to_urdf(arm))
    j = tree.findall("joint")[0]
    j.set("type", "revolute")
    ET.SubElement(j, "limit", lower="-1", upper="1")
    ET.SubElement(j, "limit", lower="-2", upper="2")
    with pytest.raises(ConfigError, match=f"^joint '{j1}': expected at most one <limit>, got 2$"):
        from_urdf(ET.tostring(tree, encoding="unicode"))


LIMITED = PlanarArm.seed().replace(q_min=[-3.0, -INF, -2.0], q_max=[3.0, 2.5, 2.0],
                                   qd_max=[INF, 2.0, 3.0], tau_max=[50.0, 40.0, INF])


def test_export_writes_the_limits():
    tree = ET.fromstring(to_urdf(LIMITED))
    joints = tree.findall("joint")[:3]
    assert [j.get("type") for j in joints] == ["revolute"] * 3
    lim = [j.find("limit").attrib for j in joints]
    assert lim[0] == dict(lower="-3.0", upper="3.0", effort="50.0", velocity="0.0")
    assert lim[1] == dict(lower="-inf", upper="2.5", effort="40.0", velocity="2.0")
    assert lim[2] == dict(lower="-2.0", upper="2.0", effort="0.0", velocity="3.0")
    speed_only = PlanarArm.seed().replace(qd_max=[1.0, INF, INF])
    joints = ET.fromstring(to_urdf(speed_only)).findall("joint")[:3]
    assert [j.get("type") for j in joints] == ["continuous"] * 3
    assert joints[0].find("limit").attrib == dict(effort="0.0", velocity="1.0")
    assert joints[1].find("limit") is None


@pytest.mark.parametrize("arm", [LIMITED, PlanarArm.seed(),
                                 PlanarArm.seed().replace(tau_max=7.5),
                                 PlanarArm([1.0, 0.5], [2.0, 1.0], q_min=[-0.1, -1e-3],
                                           q_max=[0.2, 1e-3], qd_max=[0.3, 0.4])])
def test_round_trip_toml_arm_urdf(arm):
    import tomllib

    via_toml = arm_from_dict(tomllib.loads(arm_to_toml(arm)))
    assert via_toml == arm
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        via_urdf = from_urdf(to_urdf(via_toml), gravity=arm.gravity)
    assert via_urdf == arm
    assert arm_from_dict(tomllib.loads(arm_to_toml(via_urdf))) == arm
    for f in ("q_min", "q_max", "qd_max", "tau_max"):
        assert np.array_equal(getattr(via_urdf, f), getattr(arm, f))


def test_pinocchio_reads_the_exported_limits():
    pin = pytest.importorskip("pinocchio")
    arm = PlanarArm.seed().replace(q_min=[-3.0, -2.0, -1.0], q_max=[3.0, 2.5, 1.5],
                                   qd_max=[1.0, 2.0, 3.0], tau_max=[50.0, 40.0, 30.0])
    model = pin.buildModelFromXML(to_urdf(arm))
    np.testing.assert_array_equal(model.lowerPositionLimit, arm.q_min)
    np.testing.assert_array_equal(model.upperPositionLimit, arm.q_max)
    np.testing.assert_array_equal(model.velocityLimit, arm.qd_max)
    np.testing.assert_array_equal(model.effortLimit, arm.tau_max)


# -- the robot's name, and a robot with nothing in it ---------------------------------
@pytest.mark.parametrize("name, char, index, kind", [
    ("arm\x07", "'\\x07'", 3, "a control character (U+0007)"),
    ("a\x00b", "'\\x00'", 1, "a control character (U+0000)"),
    ("\x1barm", "'\\x1b'", 0, "a control character (U+001B)"),
    ("a\x0bb\x0c", "'\\x0b'", 1, "a control character (U+000B)"),
    ("arm \ud800", "'\\ud800'", 4, "a lone surrogate (U+D800)"),
    ("arm\ufffe", "'\\ufffe'", 3, "a noncharacter (U+FFFE)"),
])
def test_to_urdf_refuses_a_name_xml_cannot_carry(name, char, index, kind):
    # was written as is, and from_urdf then refused its own output ("not well-formed
    # (invalid token)"); XML 1.0 has no escape for these (&#7; is not well-formed either)
    arm = PlanarArm.seed().replace(name=name)
    msg = (f"to_urdf: name: expected a name that XML 1.0 can carry, got {name!r}, whose "
           f"{char} at index {index} is {kind} that XML 1.0 does not allow, not even escaped; "
           f"rename the arm (arm.replace(name=...))")
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        to_urdf(arm)
    with pytest.raises(ConfigError, match="^invalid URDF: not well-formed XML"):   # why
        from_urdf(f"<robot name='{name}'/>")


@pytest.mark.parametrize("name", ["a\nb", "a\tb", "a\rb", "a\r\nb", "  spaced  ", "",
                                  "é ✓ 機械", 'a <"quoted"> & \'odd\'', "a\x7f\x85b",
                                  "😀", "\ufffd"])
def test_names_xml_can_carry_round_trip_unchanged(name):
    arm = PlanarArm.seed().replace(name=name)
    text = to_urdf(arm)
    back = from_urdf(text, gravity=arm.gravity)
    assert back.name == name and back == arm
    assert ET.fromstring(text).get("name") == name


def test_from_urdf_of_a_lone_surrogate_is_a_config_error():
    # was a UnicodeEncodeError out of ElementTree
    with pytest.raises(ConfigError, match=r"^invalid URDF: not well-formed XML: surrogates "
                                          r"not allowed \('\\ud800' at index 14\)$"):
        from_urdf('<robot name="a\ud800"/>')


@pytest.mark.parametrize("text, robot", [
    ("<robot/>", "robot (unnamed)"),
    ("<robot></robot>", "robot (unnamed)"),
    ('<robot name="r"/>', "robot 'r'"),
    ('  <?xml version="1.0"?>\n<robot name="r">\n  <!-- nothing -->\n</robot>\n', "robot 'r'"),
])
def test_from_urdf_of_an_empty_robot_says_it_has_no_links(text, robot):
    # was "expected one root link (the base), got none, the joints form a loop"
    msg = (f"{robot}: no links and no joints; expected a serial chain of revolute joints "
           f"ending in a fixed tip joint, got none")
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        from_urdf(text)


def test_from_urdf_of_an_empty_robot_file_names_the_file(tmp_path):
    path = tmp_path / "empty.urdf"
    path.write_text("<robot/>\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="^" + re.escape(f"{path}: robot (unnamed): no links "
                                                          "and no joints; expected")):
        from_urdf(path)


def test_other_structural_messages_are_unchanged():
    with pytest.raises(ConfigError, match=r"^robot 'r': no joints; expected a chain of "
                                          r"revolute joints ending in a fixed tip joint$"):
        from_urdf('<robot name="r"><link name="base"/></robot>')
    with pytest.raises(ConfigError, match=r"^robot \(unnamed\): no joints; expected a chain"):
        from_urdf('<robot><link name="base"/></robot>')
    with pytest.raises(ConfigError, match=r"^expected one root link \(the base\), got 'a', "
                                          r"'b'$"):
        from_urdf('<robot><link name="a"/><link name="b"/></robot>')
    loop = ('<robot><link name="a"/><link name="b"/>'
            '<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
            '<joint name="j2" type="continuous"><parent link="b"/><child link="a"/></joint>'
            '</robot>')
    with pytest.raises(ConfigError, match=r"^expected one root link \(the base\), got none, "
                                          r"the joints form a loop$"):
        from_urdf(loop)


@pytest.mark.parametrize("name, index, kind", [("a\x00b", 1, "a control character (U+0000)"),
                                               ("x\ud800", 1, "a lone surrogate (U+D800)")])
def test_to_mjcf_refuses_a_name_mujoco_cannot_read(name, index, kind):
    # were MuJoCo's raw ValueError (XML parse error) and a TypeError
    arm = PlanarArm.seed().replace(name=name)
    with pytest.raises(ConfigError, match=re.escape(
            f"to_mjcf: name: expected a name that MuJoCo can carry, got {name!r}, whose "
            f"{name[index]!r} at index {index} is {kind} that MuJoCo does not allow")):
        to_mjcf(arm)


def test_to_mjcf_keeps_names_mujoco_reads():
    mujoco = pytest.importorskip("mujoco")
    for name in ("arm\x07", "a\nb", "a&b<", "x\ufffe", "bras à trois"):
        mujoco.MjModel.from_xml_string(to_mjcf(PlanarArm.seed().replace(name=name)))
