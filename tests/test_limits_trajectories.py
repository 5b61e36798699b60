"""Trajectories and joint limits: via_points passes through its points within speed
and acceleration limits (sampled densely, against the exact derivatives), quintic and
trapezoidal check an arm's limits, and check_limits names joint, time and limit."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import planarm
from planarm import ConfigError, PlanarArm
from planarm.reference import PolyTrajectory, quintic, trapezoidal, via_points

SEED = PlanarArm.seed()
INF = math.inf
# the via points of Robotics Toolbox issue #497 (its mstraj returned no qd, qdd), 3 joints
PTS = np.array([[0.0, 0.0, 0.0], [0.5, -0.5, 0.2], [1.0, 0.5, 0.9], [1.5, 0.0, 0.0]])


def _sampled(ref, arm=SEED, N=20001):
    t = np.linspace(ref.breaks[0], ref.breaks[-1], N)
    return (t, *ref.evaluate(arm, t))


def _finite_difference_ok(t, q, qd, qdd):
    """The reference's qd and qdd are the derivatives of its q (central differences)."""
    dt = t[1] - t[0]
    np.testing.assert_allclose((q[2:] - q[:-2]) / (2 * dt), qd[1:-1], atol=1e-5)
    np.testing.assert_allclose((qd[2:] - qd[:-2]) / (2 * dt), qdd[1:-1], atol=2e-3)


@pytest.mark.parametrize("vmax, amax", [(2.0, 4.0), ([1.0, 2.0, 0.5], [4.0, 1.0, 3.0]),
                                        (2.0, None), (None, 4.0)])
def test_via_points_pass_through_the_points_within_the_limits(vmax, amax):
    ref = via_points(PTS, vmax=vmax, amax=amax)
    assert isinstance(ref, PolyTrajectory) and ref.describe()["reference"] == "via points"
    q, qd, qdd = ref.evaluate(SEED, ref.breaks)
    np.testing.assert_allclose(q, PTS, atol=1e-12)             # through every via point
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12)   # from rest to rest
    t, q, qd, qdd = _sampled(ref)
    _finite_difference_ok(t, q, qd, qdd)
    peak_v, peak_a = np.abs(qd).max(axis=0), np.abs(qdd).max(axis=0)
    ratio = []
    if vmax is not None:
        assert np.all(peak_v <= np.broadcast_to(vmax, (3,)) * (1 + 1e-9))
        ratio.append(np.max(peak_v / np.broadcast_to(vmax, (3,))))
    if amax is not None:
        assert np.all(peak_a <= np.broadcast_to(amax, (3,)) * (1 + 1e-9))
        ratio.append(np.sqrt(np.max(peak_a / np.broadcast_to(amax, (3,)))))
    assert max(ratio) == pytest.approx(1.0, rel=1e-3)          # the tightest limit is met


def test_via_points_take_the_arms_speed_limits_and_start_time():
    arm = SEED.replace(qd_max=[0.5, 1.0, 1.0])
    ref = via_points(PTS, amax=4.0, arm=arm, t0=2.0)
    assert ref.breaks[0] == 2.0
    _, _, qd, qdd = _sampled(ref, arm)
    assert np.all(np.abs(qd).max(axis=0) <= arm.qd_max * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= 4.0 * (1 + 1e-9))
    capped = via_points(PTS, vmax=5.0, amax=4.0, arm=arm)      # vmax capped by qd_max
    _, _, qd, _ = _sampled(capped, arm)
    assert np.all(np.abs(qd).max(axis=0) <= arm.qd_max * (1 + 1e-9))


def test_via_points_outside_the_position_limits_name_joint_time_limit():
    arm = SEED.replace(q_max=[2.0, 0.45, 2.0])
    with pytest.raises(ConfigError, match=r"^via points: joint 2 leaves its position limit at "
                                          r"t = [0-9.]+ s: q = 0\.5 rad, above q_max = 0\.45 "
                                          r"rad$"):
        via_points(PTS, vmax=2.0, amax=4.0, arm=arm)


def test_a_cubic_overshoot_between_via_points_is_caught():
    pts = np.array([[0.0], [1.0], [1.0 - 1e-3], [0.0]])      # turns back just after 1.0
    ref = via_points(pts, vmax=1.0, amax=2.0)
    _, q, _, _ = _sampled(ref, PlanarArm([1.0], [1.0]))
    peak = float(q.max())
    assert peak > 1.0                                          # the spline overshoots
    arm = PlanarArm([1.0], [1.0], q_max=0.5 * (1.0 + peak))
    with pytest.raises(ConfigError, match=r"^via points: joint 1 leaves its position limit"):
        via_points(pts, vmax=1.0, amax=2.0, arm=arm)


@pytest.mark.parametrize("kw, msg", [
    (dict(q=[[0.0, 0.0, 0.0]], vmax=1.0), "via_points: q: expected shape (N, n) with N >= 2 "
                                          "via points, got shape (1, 3)"),
    (dict(q=[[0.0, 0.0], [1.0, math.nan]], vmax=1.0),
     "via_points: q: expected finite angles [rad], got nan at point 1, joint 2"),
    (dict(q=[[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]], vmax=1.0),
     "via_points: q: points 1 and 2 are equal; expected consecutive via points that differ"),
    (dict(q=[[0.0, 0.0], [1.0, 1.0]]), "via_points: expected vmax or amax (or an arm with "
                                       "qd_max), got neither"),
    (dict(q=[[0.0, 0.0], [1.0, 1.0]], vmax=-1.0), "via_points: vmax: expected values > 0, "
                                                  "got -1.0"),
    (dict(q=[[0.0, 0.0], [1.0, 1.0]], vmax=1.0, arm=SEED),
     "via_points: q: expected 3 joints for this arm, got 2"),
])
def test_via_points_errors(kw, msg):
    q = kw.pop("q")
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        via_points(q, **kw)


def test_quintic_checks_the_arms_limits():
    q0, q1 = [0.0, 0.0, 0.0], [1.0, 2.0, 3.0]
    quintic(q0, q1, 1.0, arm=SEED)                             # no limits: fine
    with pytest.raises(ConfigError, match="^" + re.escape(
            "quintic: joint 2 leaves its speed limit at t = 0.5 s: qd = 3.75 rad/s, above "
            "qd_max = 3 rad/s") + "$"):
        quintic(q0, q1, 1.0, arm=SEED.replace(qd_max=3.0))
    with pytest.raises(ConfigError, match="^" + re.escape(
            "quintic: joint 3 leaves its position limit at t = 1 s: q = 3 rad, above q_max = "
            "2.5 rad") + "$"):
        quintic(q0, q1, 1.0, arm=SEED.replace(q_max=2.5))
    ok = quintic(q0, q1, 2.0, arm=SEED.replace(qd_max=3.0))   # slower: within it
    _, _, qd, _ = _sampled(ok)
    assert np.abs(qd).max() <= 3.0


def test_quintic_with_boundary_velocity_overshoots_a_limit_between_its_ends():
    # ends within the limit, but qd0 > 0 carries joint 1 below its start first
    arm = SEED.replace(q_min=[-0.05, -INF, -INF])
    with pytest.raises(ConfigError, match=r"^quintic: joint 1 leaves its position limit at "
                                          r"t = 0\.\d+ s: q = -0\.\d+ rad, below q_min = -0\.05"):
        quintic([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], 1.0, qd0=[-1.0, 0.0, 0.0], arm=arm)


def test_trapezoidal_takes_and_checks_the_arms_limits():
    arm = SEED.replace(qd_max=3.0)
    ref = trapezoidal([0.0, 0.0, 0.0], [1.0, 2.0, 3.0], None, 2.0, arm=arm)
    _, _, qd, qdd = _sampled(ref, arm)
    assert np.abs(qd).max() <= 3.0 * (1 + 1e-12) and np.abs(qdd).max() <= 2.0 * (1 + 1e-12)
    with pytest.raises(ConfigError, match="^" + re.escape(
            "trapezoidal: joint 3 leaves its position limit at t = 2.44949 s: q = 3 rad, "
            "above q_max = 2.5 rad") + "$"):
        trapezoidal([0.0, 0.0, 0.0], [1.0, 2.0, 3.0], None, 2.0, arm=arm.replace(q_max=2.5))
    with pytest.raises(ConfigError, match="^" + re.escape(
            "trapezoidal: vmax: expected a speed limit [rad/s] or an arm with qd_max, got None "
            "and an arm without speed limits") + "$"):
        trapezoidal([0.0, 0.0, 0.0], [1.0, 2.0, 3.0], None, 2.0, arm=SEED)


def test_check_limits_of_a_sampled_reference():
    circle = planarm.experiments.get("circle").reference
    t = np.linspace(0.0, 10.0, 1001)
    _, qd, _ = circle.evaluate(SEED, t)
    circle.check_limits(SEED.replace(qd_max=1.01 * np.abs(qd).max()), t)
    with pytest.raises(ConfigError, match=r"^circle: joint \d leaves its speed limit at t = "
                                          r"[0-9.]+ s: qd = -?[0-9.]+ rad/s, (above qd_max|below "
                                          r"-qd_max) = -?0\.1 rad/s$"):
        circle.check_limits(SEED.replace(qd_max=0.1), t)
    with pytest.raises(ConfigError, match=r"^circle: check_limits: expected the times t \[s\] "
                                          r"to check, got None$"):
        circle.check_limits(SEED)


def test_check_limits_with_an_acceleration_limit():
    ref = quintic([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 1.0)
    ref.check_limits(SEED, amax=5.78)                         # 10 / sqrt(3) = 5.7735 peak
    with pytest.raises(ConfigError, match=r"^quintic: joint 1 leaves its acceleration limit "
                                          r"at t = 0\.211325 s: qdd = 5\.7735 rad/s\^2, above "
                                          r"amax = 5\.7 rad/s\^2$"):
        ref.check_limits(SEED, amax=5.7)
