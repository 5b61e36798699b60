"""IK with joint limits: ik's elbow branch within the limits (explicit and "auto"),
whole turns into limits beyond (-pi, pi], ik_numeric projected onto the limits, and
ik_path keeping to them; every refusal an UnreachableError naming joint, value, limit."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import planarm
from planarm import ConvergenceError, PlanarArm, UnreachableError

SEED = PlanarArm.seed()
POSE = (1.5, 1.0, 0.3)
# elbow down at POSE has q2 = +2.024 rad, elbow up q2 = -2.024 rad
Q_DOWN = planarm.ik(SEED, *POSE, elbow="down")
Q_UP = planarm.ik(SEED, *POSE, elbow="up")


def test_branches_of_the_reference_pose():
    assert Q_DOWN[1] == pytest.approx(2.02396876, abs=1e-7)
    assert Q_UP[1] == pytest.approx(-Q_DOWN[1])


def test_auto_without_limits_is_elbow_down():
    np.testing.assert_array_equal(planarm.ik(SEED, *POSE, elbow="auto"), Q_DOWN)


def test_auto_takes_the_branch_within_the_limits():
    down_out = SEED.replace(q_min=[-3.0, -2.5, -3.0], q_max=[3.0, 1.0, 3.0])
    q = planarm.ik(down_out, *POSE, elbow="auto")
    np.testing.assert_array_equal(q, Q_UP)
    np.testing.assert_allclose(planarm.fk(down_out, q), POSE, atol=1e-12)
    up_out = SEED.replace(q_min=[-3.0, -1.0, -3.0], q_max=[3.0, 2.5, 3.0])
    np.testing.assert_array_equal(planarm.ik(up_out, *POSE, elbow="auto"), Q_DOWN)


def test_an_explicit_branch_outside_the_limits_raises_naming_joint_value_limit():
    arm = SEED.replace(q_min=[-3.0, -2.5, -3.0], q_max=[3.0, 1.0, 3.0])
    with pytest.raises(UnreachableError, match="^" + re.escape(
            "ik: target (1.5, 1, 0.3) outside the joint limits: elbow down puts joint 2 at "
            "2.02397 rad, above its limit q_max = 1 rad (no whole turn brings it within "
            "[q_min, q_max]); elbow 'up' (or 'auto') is within them") + "$"):
        planarm.ik(arm, *POSE, elbow="down")
    np.testing.assert_array_equal(planarm.ik(arm, *POSE, elbow="up"), Q_UP)


def test_no_branch_within_the_limits():
    arm = SEED.replace(q_min=[-3.0, -0.5, -3.0], q_max=[3.0, 0.5, 3.0])
    with pytest.raises(UnreachableError, match="^" + re.escape(
            "ik: target (1.5, 1, 0.3) has no elbow branch within the joint limits: elbow "
            "down puts joint 2 at 2.02397 rad, above its limit q_max = 0.5 rad (no whole turn "
            "brings it within [q_min, q_max]); elbow up puts joint 2 at -2.02397 rad, below "
            "its limit q_min = -0.5 rad (no whole turn brings it within [q_min, q_max])") + "$"):
        planarm.ik(arm, *POSE, elbow="auto")
    with pytest.raises(UnreachableError, match="elbow 'up' is not within them either$"):
        planarm.ik(arm, *POSE, elbow="down")


def test_a_joint_is_moved_by_a_whole_turn_into_limits_beyond_pi():
    arm = SEED.replace(q_min=[0.0, -3.0, -3.0], q_max=[6.0, 3.0, 3.0])
    pose = (0.5, -1.5, -1.0)
    free = planarm.ik(SEED, *pose, elbow="down")
    assert free[0] < 0                                   # below q_min = 0 as wrapped
    q = planarm.ik(arm, *pose, elbow="down")
    assert q[0] == pytest.approx(free[0] + 2 * math.pi)
    np.testing.assert_array_equal(q[1:], free[1:])
    x = planarm.fk(arm, q)
    np.testing.assert_allclose(x[:2], pose[:2], atol=1e-12)
    assert planarm.wrap_angle(x[2] - pose[2]) == pytest.approx(0.0, abs=1e-12)


def test_unreachable_target_still_says_so_with_limits():
    arm = SEED.replace(q_min=-3.0, q_max=3.0)
    with pytest.raises(UnreachableError, match="outside the reachable annulus"):
        planarm.ik(arm, 5.0, 0.0, 0.0, elbow="auto")


FOUR = PlanarArm([1.0, 0.8, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0], q_min=-0.6, q_max=1.2)


@pytest.mark.parametrize("seed", range(6))
def test_ik_numeric_respects_the_limits(seed):
    rng = np.random.default_rng(seed)
    q_true = rng.uniform(-0.6, 1.2, 4)
    target = planarm.fk(FOUR, q_true)
    q = planarm.ik_numeric(FOUR, *target)
    assert np.all(q >= FOUR.q_min) and np.all(q <= FOUR.q_max)
    np.testing.assert_allclose(planarm.fk(FOUR, q), target, atol=1e-9)


def test_ik_numeric_starts_within_the_limits_from_a_q0_outside():
    target = planarm.fk(FOUR, [0.3, 0.2, 0.1, 0.0])
    q = planarm.ik_numeric(FOUR, *target, q0=[3.0, -3.0, 3.0, -3.0])
    assert np.all(q >= FOUR.q_min) and np.all(q <= FOUR.q_max)
    np.testing.assert_allclose(planarm.fk(FOUR, q), target, atol=1e-9)


def test_ik_numeric_raises_when_only_solutions_outside_the_limits_exist():
    free = PlanarArm([1.0, 0.8, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0])
    target = (1.2, 0.9, 0.5)
    planarm.ik_numeric(free, *target)                    # reachable without limits
    tight = free.replace(q_min=-0.1, q_max=0.1)
    with pytest.raises(ConvergenceError, match=r"the target may be unreachable within the "
                                               r"joint limits \(8 starting points tried\)$"):
        planarm.ik_numeric(tight, *target)


def test_ik_path_keeps_to_the_branch_within_the_limits():
    arm = SEED.replace(q_min=[-3.0, -2.5, -3.0], q_max=[3.0, 0.3, 3.0])
    s = np.linspace(0.0, 1.0, 41)
    x, y = 1.2 + 0.3 * s, 0.8 + 0.2 * s
    path = planarm.ik_path(arm, x, y, 0.3, elbow="auto")
    assert np.all(path[:, 1] < 0)                        # elbow up all along
    assert np.all(path >= arm.q_min) and np.all(path <= arm.q_max)
    np.testing.assert_allclose(planarm.fk(arm, path)[:, :2], np.c_[x, y], atol=1e-12)
    free = planarm.ik_path(SEED, x, y, 0.3)
    assert np.all(free[:, 1] > 0)                        # without limits: elbow down


def test_ik_path_raises_naming_the_sample_when_the_path_leaves_the_limits():
    arm = SEED.replace(q_min=[-3.0, -3.0, -3.0], q_max=[3.0, 3.0, -0.3])
    x, y = np.full(11, 1.5), np.full(11, 0.6)
    phi = np.linspace(-0.6, 0.9, 11)   # q3 grows on both branches past q_max = -0.3
    with pytest.raises(UnreachableError, match=r"^ik_path: sample \d+: no branch continuing "
                                               r"the path lies within the joint limits: the "
                                               r"closest puts joint 3 at [-0-9.]+ rad, above "
                                               r"its limit q_max = -0.3 rad"):
        planarm.ik_path(arm, x, y, phi, elbow="auto")
    planarm.ik_path(arm, x[:3], y[:3], phi[:3], elbow="auto")   # its first samples fit


def test_cli_ik_auto_takes_the_branch_within_the_arm_files_limits(tmp_path, capsys):
    """``planarm ik --elbow auto`` with an arm file whose joint 2 stops at 1 rad: the up
    branch, as ``ik(..., elbow="auto")``; ``--elbow down`` is refused in one line."""
    import json

    from planarm import cli
    from planarm.io import save_arm

    path = tmp_path / "limited.toml"
    save_arm(SEED.replace(q_min=[-3.0, -2.5, -3.0], q_max=[3.0, 1.0, 3.0]), path)
    assert cli.main(["ik", *map(str, POSE), "--elbow", "auto", "--arm", str(path),
                     "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["q"], Q_UP, atol=1e-12)
    assert "elbow up (auto)" in out["method"]
    assert cli.main(["ik", *map(str, POSE), "--elbow", "down", "--arm", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("planarm: error: ik: ") and "q_max" in err[0]
