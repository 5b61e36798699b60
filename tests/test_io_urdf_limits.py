"""URDF joint limits: a PlanarArm carries none yet, so from_urdf drops them and says so
once, naming each joint and the limits dropped."""

from __future__ import annotations

import re
import warnings
import xml.etree.ElementTree as ET

import pytest

from planarm import ConfigError, PlanarArm
from planarm.io import from_urdf, to_urdf


def _with_limits(limits):
    arm = PlanarArm.seed()
    tree = ET.fromstring(to_urdf(arm))
    joints = {j.get("name"): j for j in tree.findall("joint")}
    for name, attrs in limits.items():
        j = joints[name]
        j.set("type", "revolute")
        ET.SubElement(j, "limit", **attrs)
    return arm, ET.tostring(tree, encoding="unicode")


def _joint_names():
    tree = ET.fromstring(to_urdf(PlanarArm.seed()))
    return [j.get("name") for j in tree.findall("joint")]


def test_dropped_limits_are_named_in_one_warning():
    j1, j2, j3 = _joint_names()[:3]
    arm, text = _with_limits({j1: dict(lower="-3.1", upper="3.1", effort="10", velocity="2"),
                              j3: dict(effort="5", velocity="1.5")})
    with pytest.warns(UserWarning) as record:
        back = from_urdf(text)
    assert back == arm                       # the arm itself is read unchanged
    assert len(record) == 1                  # once per import, not once per joint
    msg = str(record[0].message)
    assert msg == (f"from_urdf: joint limits are not kept (a PlanarArm carries none): "
                   f"joint '{j1}' lower=-3.1 upper=3.1 effort=10 velocity=2; "
                   f"joint '{j3}' effort=5 velocity=1.5")
    assert j2 not in msg


def test_the_warning_names_the_file(tmp_path):
    j1 = _joint_names()[0]
    _, text = _with_limits({j1: dict(lower="-1", upper="1")})
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.warns(UserWarning, match=re.escape(f"from_urdf: {path}: joint limits are "
                                                   f"not kept")):
        from_urdf(path)


def test_no_warning_without_limits():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert from_urdf(to_urdf(PlanarArm.seed())) == PlanarArm.seed()
        j1 = _joint_names()[0]
        _, text = _with_limits({j1: {}})    # an empty <limit/> drops nothing
        from_urdf(text)


def test_no_warning_when_the_import_fails():
    j1 = _joint_names()[0]
    _, text = _with_limits({j1: dict(lower="-1", upper="1")})
    text = text.replace('<mass value="', '<mass value="-', 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ConfigError, match="mass must be > 0 kg"):
            from_urdf(text)
