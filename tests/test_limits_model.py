"""PlanarArm's joint limits: validation (each error with its message), defaults,
repr, equality, copies, Variation.plant and the TOML arm file's per-link keys."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from planarm import ConfigError, PlanarArm
from planarm.io import arm_from_dict, arm_to_toml, load_arm, save_arm
from planarm.uncertainty import Variation

INF = math.inf


def test_no_limits_by_default():
    arm = PlanarArm.seed()
    assert arm.q_min.tolist() == [-INF] * 3 and arm.q_max.tolist() == [INF] * 3
    assert arm.qd_max.tolist() == [INF] * 3 and arm.tau_max.tolist() == [INF] * 3
    assert not (arm.has_limits or arm.has_position_limits or arm.has_velocity_limits
                or arm.has_torque_limits)
    assert "q_min" not in repr(arm)
    assert all(set(link) == {"length", "mass", "com", "inertia"}
               for link in arm.to_dict()["links"])


def test_limits_are_stored_broadcast_and_read_only():
    arm = PlanarArm.seed().replace(q_min=-2.0, q_max=[2.0, INF, 1.0], qd_max=3, tau_max=None)
    assert arm.q_min.tolist() == [-2.0] * 3
    assert arm.q_max.tolist() == [2.0, INF, 1.0]
    assert arm.qd_max.dtype == np.float64 and arm.qd_max.tolist() == [3.0] * 3
    assert arm.has_position_limits and arm.has_velocity_limits and not arm.has_torque_limits
    with pytest.raises(ValueError):
        arm.q_min[0] = 0.0
    assert arm.limits()["q_max"].tolist() == [2.0, INF, 1.0]
    assert arm.without_limits() == PlanarArm.seed()


def test_repr_shows_the_limits():
    arm = PlanarArm.seed().replace(q_min=[-3.0, -2.5, -2.0], q_max=[3.0, 2.5, 2.0],
                                   tau_max=[50.0, 40.0, INF])
    text = repr(arm)
    assert text.endswith(", gravity=9.81, q_min=[-3, -2.5, -2], q_max=[3, 2.5, 2], "
                         "tau_max=[50, 40, inf])")
    assert "qd_max" not in text


def test_equality_and_hash_include_the_limits():
    a = PlanarArm.seed().replace(q_max=2.0)
    b = PlanarArm.seed().replace(q_max=[2.0, 2.0, 2.0])
    assert a == b and hash(a) == hash(b)
    assert a != PlanarArm.seed() and a != a.replace(q_max=2.1)
    assert a.replace(lengths=[1.0, 1.0, 1.0]).q_max.tolist() == [2.0] * 3   # replace keeps them


@pytest.mark.parametrize("kw, msg", [
    (dict(q_min=[0.0, 0.0, 0.0], q_max=[1.0, 0.0, 1.0]),
     "joint 2: q_min must be < q_max, got q_min 0.0 and q_max 0.0 rad"),
    (dict(q_min=2.0, q_max=1.0), "joint 1: q_min must be < q_max, got q_min 2.0 and q_max 1.0 rad"),
    (dict(qd_max=[1.0, -1.0, 1.0]), "joint 2: qd_max must be > 0 rad/s (inf for none), got -1.0"),
    (dict(tau_max=0.0), "joint 1: tau_max must be > 0 N m (inf for none), got 0.0"),
    (dict(q_min=INF), "joint 1: q_min must be finite or -inf (no limit), got inf"),
    (dict(q_max=[1.0, -INF, 1.0]), "joint 2: q_max must be finite or inf (no limit), got -inf"),
    (dict(q_max=[1.0, 1.0, math.nan]), "joint 3: q_max must be a number [rad], got nan"),
    (dict(qd_max=math.nan), "joint 1: qd_max must be a number [rad/s], got nan"),
    (dict(tau_max=[1.0, 2.0]), "tau_max: expected a number or 3 values (one per joint), "
                               "got shape (2,)"),
    (dict(qd_max="fast"), "qd_max: expected a number or one number per joint, got 'fast'"),
    (dict(q_min=[True, -1.0, -1.0]), "q_min: expected a number or one number per joint, "
                                     "got True (a bool) at index [0]"),
])
def test_bad_limits_are_config_errors(kw, msg):
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        PlanarArm.seed().replace(**kw)


def test_variation_plant_keeps_the_limits():
    arm = PlanarArm.seed().replace(q_min=-2.0, q_max=2.0, qd_max=3.0, tau_max=40.0)
    plant = Variation(payload=0.5, mass_scale=[1.1, 1.0, 0.9]).plant(arm)
    assert plant.masses[0] == pytest.approx(2.2)
    for f in ("q_min", "q_max", "qd_max", "tau_max"):
        assert np.array_equal(getattr(plant, f), getattr(arm, f))
    assert Variation().plant(arm) is arm


def test_toml_per_link_limit_keys(tmp_path):
    text = """
name = "limited"
[[links]]
length = 1.0
mass = 2.0
q_min = -2.5
q_max = 2.5
tau_max = 40.0
[[links]]
length = 0.5
mass = 1.0
qd_max = 3.0
q_max = inf
"""
    p = tmp_path / "arm.toml"
    p.write_text(text)
    arm = load_arm(p)
    assert arm.q_min.tolist() == [-2.5, -INF] and arm.q_max.tolist() == [2.5, INF]
    assert arm.qd_max.tolist() == [INF, 3.0] and arm.tau_max.tolist() == [40.0, INF]
    save_arm(arm, tmp_path / "back.toml")
    assert load_arm(tmp_path / "back.toml") == arm
    written = (tmp_path / "back.toml").read_text()
    assert "q_min = -2.5" in written and "inf" not in written   # only finite limits


@pytest.mark.parametrize("extra, msg", [
    ("q_min = 1.0\nq_max = 0.5", "links[1].q_min: q_min must be < q_max, got q_min 1.0 and "
                                 "q_max 0.5 rad"),
    ("qd_max = -1.0", "links[1].qd_max: qd_max must be > 0 rad/s (inf for none), got -1.0"),
    ("tau_max = \"big\"", "links[1].tau_max: expected a number, got 'big'"),
    ("q_max = nan", "links[1].q_max: q_max must be a number [rad], got nan"),
    ("qmax = 1.0", "links[1]: unknown key 'qmax'; expected com, inertia, length, mass, q_max, "
                   "q_min, qd_max, tau_max"),
])
def test_toml_limit_errors_name_file_and_field(tmp_path, extra, msg):
    import tomllib

    data = tomllib.loads("[[links]]\nlength = 1.0\nmass = 1.0\n" + extra)
    with pytest.raises(ConfigError, match="^" + re.escape(f"arm.toml: {msg}") + "$"):
        arm_from_dict(data, source="arm.toml")


def test_arm_to_toml_of_an_arm_without_limits_is_unchanged():
    text = arm_to_toml(PlanarArm.seed())
    assert not any(k in text for k in ("q_min", "q_max", "qd_max", "tau_max"))


def test_an_arms_html_shows_its_limits_and_a_dash_where_a_joint_has_none():
    plain = PlanarArm.seed()._repr_html_()
    assert "q_min" not in plain and "tau_max" not in plain      # no limits: no columns
    arm = PlanarArm.seed().replace(q_min=[-3.0, -2.5, -2.0], q_max=[3.0, 2.5, 2.0],
                                   tau_max=[100.0, np.inf, 20.0])
    html = arm._repr_html_()
    heads = re.findall(r"<th>([^<]*)</th>", html.split("</tr>")[0])
    assert heads[-3:] == ["q_min [rad]", "q_max [rad]", "tau_max [N m]"]
    assert "qd_max" not in html                                  # none has a speed limit
    link2 = re.findall(r"<td>([^<]*)</td>", html.split("</tr>")[2])
    assert link2[-3:] == ["-2.5", "2.5", "—"]
