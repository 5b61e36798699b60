"""Tests of planarm.reference.

Independent checks: the circle's joint motion against its own task-space
definition through forward kinematics, the Jacobian and its derivative (and a
central finite difference of q_r as a sanity check only); the joint spline
against SciPy's ``CubicSpline`` evaluated here; every validation with its message.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import planarm
from planarm import ConfigError, PlanarArm, UnreachableError
from planarm import reference as ref

PI = np.pi
SEED = PlanarArm.seed()
OTHER = PlanarArm([1.2, 0.9, 0.5], [2.5, 1.0, 0.7])

CIRCLES = [
    (SEED, ref.Circle()),                                    # the report's
    (SEED, ref.Circle(center=(1.2, 0.6), radius=0.3, omega=-1.3, phi=0.4, phase=1.0)),
    (SEED, ref.Circle(center=(1.5, 0.0), radius=0.5, omega=0.5, elbow="up")),
    (OTHER, ref.Circle(center=(0.9, -0.8), radius=0.4, omega=2.0, phi=-0.7, phase=-2.0)),
]
IDS = ["report", "offset", "elbow-up", "other-arm"]
T = np.linspace(0.0, 13.0, 53)


def task_path(c, t):
    """x, xd, xdd of the circle, written from its definition."""
    a = c.omega * t + c.phase
    r, w = c.radius, c.omega
    x = np.column_stack([c.center[0] + r * np.cos(a), c.center[1] + r * np.sin(a),
                         np.full_like(t, c.phi)])
    xd = np.column_stack([-r * w * np.sin(a), r * w * np.cos(a), np.zeros_like(t)])
    xdd = np.column_stack([-r * w * w * np.cos(a), -r * w * w * np.sin(a), np.zeros_like(t)])
    return x, xd, xdd


def wrap(a):
    return (a + PI) % (2 * PI) - PI


@pytest.mark.parametrize("arm,c", CIRCLES, ids=IDS)
def test_circle_position_is_the_circle(arm, c):
    q, _, _ = c.evaluate(arm, T)
    x, _, _ = task_path(c, T)
    pose = planarm.fk(arm, q)
    np.testing.assert_allclose(pose[:, :2], x[:, :2], atol=1e-12)
    np.testing.assert_allclose(wrap(pose[:, 2] - x[:, 2]), 0.0, atol=1e-12)
    xy, phi = c.task(T)
    np.testing.assert_allclose(xy, x[:, :2], atol=1e-15)
    np.testing.assert_array_equal(phi, c.phi)


@pytest.mark.parametrize("arm,c", CIRCLES, ids=IDS)
def test_circle_velocity_maps_to_the_path_velocity(arm, c):
    q, qd, _ = c.evaluate(arm, T)
    _, xd, _ = task_path(c, T)
    J = planarm.jacobian(arm, q)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", J, qd), xd, atol=1e-12)


@pytest.mark.parametrize("arm,c", CIRCLES, ids=IDS)
def test_circle_velocity_is_the_derivative_of_position(arm, c):
    h = 1e-5
    qp, _, _ = c.evaluate(arm, T + h)
    qm, _, _ = c.evaluate(arm, T - h)
    _, qd, _ = c.evaluate(arm, T)
    np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=1e-7)
    _, qdp, _ = c.evaluate(arm, T + h)
    _, qdm, _ = c.evaluate(arm, T - h)
    _, _, qdd = c.evaluate(arm, T)
    np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd, atol=1e-6)


@pytest.mark.parametrize("arm,c", CIRCLES, ids=IDS)
def test_circle_acceleration_is_consistent(arm, c):
    q, qd, qdd = c.evaluate(arm, T)
    _, _, xdd = task_path(c, T)
    J = planarm.jacobian(arm, q)
    Jd = planarm.jacobian_dot(arm, q, qd)
    got = np.einsum("kij,kj->ki", J, qdd) + np.einsum("kij,kj->ki", Jd, qd)
    np.testing.assert_allclose(got, xdd, atol=1e-11)


@pytest.mark.parametrize("elbow,sign", [("down", 1.0), ("up", -1.0)])
def test_circle_elbow_branch(elbow, sign):
    c = ref.Circle(elbow=elbow)
    q, _, _ = c.evaluate(SEED, T)
    assert np.all(sign * q[:, 1] > 0)
    # the branch is the one planarm.ik gives at every point
    xy, _ = c.task(T)
    for k in range(0, T.size, 7):
        want = planarm.ik(SEED, xy[k, 0], xy[k, 1], 0.0, elbow=elbow)
        np.testing.assert_allclose(wrap(q[k] - want), 0.0, atol=1e-12)


def test_circle_initial_state_is_the_start_of_the_circle():
    c = ref.Circle(phase=0.7)
    q0 = c.initial_state(SEED)
    assert q0.shape == (3,)
    np.testing.assert_allclose(planarm.fk(SEED, q0)[:2],
                               [1.5 + 0.5 * np.cos(0.7), 0.5 * np.sin(0.7)], atol=1e-12)


def test_circle_is_solved_for_the_arm_given():
    c = ref.Circle()
    q_seed, _, _ = c.evaluate(SEED, T)
    model = SEED.replace(lengths=[1.05, 0.95, 0.8], com=None, inertia=None)
    q_model, _, _ = c.evaluate(model, T)
    assert np.max(np.abs(q_seed - q_model)) > 1e-3
    np.testing.assert_allclose(planarm.fk(model, q_model)[:, :2], task_path(c, T)[0][:, :2],
                               atol=1e-12)


@pytest.mark.parametrize("arm,kw", [
    (SEED, dict(center=(2.5, 0.0), radius=0.5)),            # outside the reach at t = 0
    (SEED, dict(center=(1.5, 0.0), radius=1.5, phase=1.0)),
    (OTHER, dict(center=(0.7, 0.0), radius=0.3)),            # crosses the inner hole
])
def test_unreachable_circle_names_the_point(arm, kw):
    c = ref.Circle(**kw)
    with pytest.raises(UnreachableError, match=r"Circle: the point \((\S+), (\S+)\) is "
                                               r"unreachable: target unreachable") as info:
        c.evaluate(arm, [0.0])
    x, y = (float(v) for v in re.search(r"point \((\S+), (\S+)\)", str(info.value)).groups())
    # the point named lies on the circle and is indeed unreachable for this orientation
    assert abs(np.hypot(x - c.center[0], y - c.center[1]) - c.radius) < 1e-3
    a1, a2, a3 = arm.lengths
    rw = np.hypot(x - a3 * np.cos(c.phi), y - a3 * np.sin(c.phi))
    assert rw > a1 + a2 - 1e-3 or rw < abs(a1 - a2) + 1e-3
    # and simulate refuses it before running
    with pytest.raises(UnreachableError, match="Circle: the point"):
        planarm.simulate(arm, planarm.controllers.OpenLoop(), c, 1.0)


def test_circle_validation():
    with pytest.raises(ConfigError, match=re.escape("Circle: center: expected two finite "
                                                    "numbers (x, y), got (1.0, 2.0, 3.0)")):
        ref.Circle(center=(1.0, 2.0, 3.0))
    with pytest.raises(ConfigError, match=re.escape("Circle: radius: expected a value > 0, "
                                                    "got 0.0")):
        ref.Circle(radius=0.0)
    with pytest.raises(ConfigError, match=re.escape("Circle: omega: expected a finite number")):
        ref.Circle(omega=np.nan)
    with pytest.raises(ConfigError, match=re.escape("Circle: elbow: expected one of 'down', "
                                                    "'up', got 'left'")):
        ref.Circle(elbow="left")
    with pytest.raises(ConfigError, match=re.escape("Circle: the analytic reference needs a "
                                                    "3-link arm, this one has 2")):
        ref.Circle().evaluate(PlanarArm([1.0, 1.0], [1.0, 1.0]), [0.0])


@pytest.mark.parametrize("make,start", [
    (lambda: ref.Setpoint("abc"), "Setpoint: q_d: expected"),
    (lambda: ref.Hold(["x", 1, 2]), "Hold: q0: expected"),
    (lambda: ref.Circle(center="ab"), "Circle: center: expected two finite numbers"),
    (lambda: ref.Circle(radius="big"), "Circle: radius: expected a number, got 'big'"),
    (lambda: ref.JointTrajectory([0.0, 1.0], "ab"), "JointTrajectory: "),
], ids=["setpoint", "hold", "circle-center", "circle-radius", "joint-trajectory"])
def test_non_numeric_values_are_config_errors(make, start):
    """A wrong type is a ConfigError naming the field, not a bare ValueError from numpy."""
    with pytest.raises(ConfigError, match="^" + re.escape(start)):
        make()


def test_circle_describe():
    d = ref.Circle(center=(1, 0.5), phase=0.25).describe()
    assert d == {"reference": "circle", "center": [1.0, 0.5], "radius": 0.5, "omega": 0.5,
                 "phi": 0.0, "elbow": "down", "phase": 0.25}


# -- set points ----------------------------------------------------------------------


@pytest.mark.parametrize("cls,field", [(ref.Setpoint, "q_d"), (ref.Hold, "q0")])
def test_constant_references(cls, field):
    q_d = [0.3, -1.2, 2.0]
    r = cls(q_d)
    q, qd, qdd = r.evaluate(SEED, [-1.0, 0.0, 2.5, 100.0])
    np.testing.assert_array_equal(q, np.tile(q_d, (4, 1)))
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    np.testing.assert_array_equal(r.initial_state(SEED), q_d)
    assert r.describe() == {"reference": cls.__name__.lower(), field: q_d}
    name = cls.__name__
    with pytest.raises(ConfigError, match=re.escape(f"{name}: {field}: expected 3 joint values "
                                                    f"for this 3-link arm, got 2")):
        cls([0.1, 0.2]).evaluate(SEED, [0.0])
    with pytest.raises(ConfigError, match=re.escape(f"{name}: {field}: expected finite joint "
                                                    f"angles")):
        cls([0.1, np.nan, 0.0])


def test_evaluate_rejects_a_non_arm():
    with pytest.raises(ConfigError, match="arm: expected a planarm.PlanarArm, got list"):
        ref.Setpoint([0.0]).evaluate([1.0], [0.0])


# -- joint trajectories ----------------------------------------------------------------

TS = np.array([0.0, 0.4, 1.0, 1.3, 2.2, 3.0])
QS = np.column_stack([np.sin(TS), np.cos(2 * TS) - 1, 0.3 * TS**2])


@pytest.mark.parametrize("bc", ["clamped", "natural", "not-a-knot"])
def test_joint_trajectory_is_scipys_cubic_spline(bc):
    jt = ref.JointTrajectory(TS, QS, bc=bc)
    cs = CubicSpline(TS, QS, axis=0, bc_type=bc)
    t = np.linspace(TS[0], TS[-1], 301)[1:-1]
    q, qd, qdd = jt.evaluate(SEED, t)
    np.testing.assert_allclose(q, cs(t), atol=1e-12)
    np.testing.assert_allclose(qd, cs(t, 1), atol=1e-11)
    np.testing.assert_allclose(qdd, cs(t, 2), atol=1e-10)


@pytest.mark.parametrize("bc", ["clamped", "natural", "not-a-knot"])
def test_joint_trajectory_reproduces_its_samples_and_is_c2(bc):
    jt = ref.JointTrajectory(TS, QS, bc=bc)
    q, _, _ = jt.evaluate(SEED, TS)
    np.testing.assert_allclose(q, QS, atol=1e-12)
    # continuity of q, qd, qdd across the interior knots
    d = 1e-9
    a = jt.evaluate(SEED, TS[1:-1] - d)
    b = jt.evaluate(SEED, TS[1:-1] + d)
    for k, tol in enumerate((1e-8, 1e-7, 1e-6)):
        np.testing.assert_allclose(a[k], b[k], atol=tol)


def test_clamped_spline_starts_and_ends_at_rest():
    jt = ref.JointTrajectory(TS, QS)  # default bc "clamped"
    _, qd, _ = jt.evaluate(SEED, [TS[0] + 1e-12, TS[-1] - 1e-12])
    np.testing.assert_allclose(qd, 0.0, atol=1e-9)


@pytest.mark.parametrize("bc", ["clamped", "not-a-knot"])
def test_joint_trajectory_holds_before_and_after(bc):
    jt = ref.JointTrajectory(TS, QS, bc=bc)
    before = jt.evaluate(SEED, [-5.0, -1e-9, TS[0]])
    after = jt.evaluate(SEED, [TS[-1], TS[-1] + 1e-9, 50.0])
    np.testing.assert_allclose(before[0], np.tile(QS[0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(after[0], np.tile(QS[-1], (3, 1)), atol=1e-12)
    # strictly outside the samples it holds still; at the end samples themselves the
    # spline's own derivatives apply (as for every piecewise-polynomial reference)
    for arr in (before[1][:2], before[2][:2], after[1][1:], after[2][1:]):
        np.testing.assert_array_equal(arr, 0.0)
    cs = CubicSpline(TS, QS, axis=0, bc_type=bc)
    np.testing.assert_allclose(before[1][2], cs(TS[0], 1), atol=1e-9)
    np.testing.assert_allclose(after[2][0], cs(TS[-1], 2), atol=1e-9)
    np.testing.assert_allclose(jt.initial_state(SEED), QS[0], atol=1e-12)


def test_joint_trajectory_of_one_joint_accepts_a_1d_q():
    arm1 = PlanarArm([1.0], [1.0])
    jt = ref.JointTrajectory([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    assert jt.q.shape == (3, 1)
    np.testing.assert_allclose(jt.evaluate(arm1, [1.0])[0], [[1.0]], atol=1e-12)


def test_joint_trajectory_inputs_are_copied_and_frozen():
    """Like PlanarArm and Setpoint, the frozen reference owns copies of its samples: the
    caller's arrays stay writable and later changes to them do not reach the reference."""
    t, q = TS.copy(), QS.copy()
    jt = ref.JointTrajectory(t, q)
    assert q.flags.writeable, "the caller's q array was made read-only"
    t[0] = -1.0
    assert jt.t[0] == 0.0, "the reference shares the caller's t array"
    with pytest.raises(ValueError):
        jt.q[0, 0] = 1.0
    with pytest.raises(ValueError):
        jt.t[0] = 1.0


@pytest.mark.parametrize("t,q,msg", [
    ([0.0, 1.0, 1.0, 2.0], np.zeros((4, 3)),
     "JointTrajectory: t: expected strictly increasing times, got t[1] = 1.0 >= t[2] = 1.0"),
    ([0.0, 2.0, 1.0], np.zeros((3, 3)),
     "JointTrajectory: t: expected strictly increasing times, got t[1] = 2.0 >= t[2] = 1.0"),
    ([0.0], np.zeros((1, 3)), "JointTrajectory: t: expected at least 2 samples, got 1"),
    ([0.0, 1.0, 2.0], np.zeros((4, 3)),
     "JointTrajectory: q: expected shape (3, n) to match t, got (4, 3)"),
    ([0.0, 1.0], np.zeros((2, 3, 1)),
     "JointTrajectory: q: expected shape (2, n) to match t, got (2, 3, 1)"),
    ([0.0, np.nan], np.zeros((2, 3)), "JointTrajectory: expected finite t and q"),
])
def test_joint_trajectory_validation(t, q, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        ref.JointTrajectory(t, q)


def test_joint_trajectory_bad_bc_and_joint_count():
    with pytest.raises(ConfigError, match=re.escape("JointTrajectory: bc: expected one of "
                                                    "'not-a-knot', 'clamped', 'natural', "
                                                    "got 'periodic'")):
        ref.JointTrajectory(TS, QS, bc="periodic")
    with pytest.raises(ConfigError, match=re.escape("JointTrajectory: q: expected 2 joint values "
                                                    "for this 2-link arm, got 3")):
        ref.JointTrajectory(TS, QS).evaluate(PlanarArm([1.0, 1.0], [1.0, 1.0]), [0.0])
    with pytest.raises(ConfigError, match=re.escape("JointTrajectory: q: expected 3 joint")):
        planarm.simulate(SEED, planarm.controllers.OpenLoop(),
                         ref.JointTrajectory(TS, QS[:, :2]), 1.0)


def test_task_reference():
    c = ref.Circle()
    np.testing.assert_allclose(ref.task_reference(c, SEED, T)[:, :2], task_path(c, T)[0][:, :2])
    jt = ref.JointTrajectory(TS, QS)
    np.testing.assert_allclose(ref.task_reference(jt, SEED, T),
                               planarm.fk(SEED, jt.evaluate(SEED, T)[0]))


# -- values beyond float64 are errors, not NaN ------------------------------------------------
@pytest.mark.parametrize("make, t, msg", [
    (lambda: ref.PolyTrajectory([0.0, 1.0], np.full((1, 3, 3), 1e308)), [1.0],
     "PolyTrajectory: its angle of joint 1 is inf at t = 1 s: not a finite number; expected "
     "fields whose values stay within float64"),
    (lambda: ref.Circle(omega=1e300), [0.5],
     "Circle: its acceleration of joint 1 is nan at t = 0.5 s: not a finite number"),
    (lambda: ref.FigureEight(omega=1e10), [0.0, 1e300],
     "FigureEight: its angle of joint 1 is nan at t = 1e+300 s: not a finite number"),
    (lambda: ref.JointTrajectory([0.0, 1e-300, 2e-300], [[0, 0, 0], [1, 1, 1], [0, 0, 0]]), [0.0],
     "JointTrajectory: t: samples 1e-300 s apart make a spline whose coefficients pass "
     "float64; expected samples further apart"),
])
def test_a_reference_whose_values_pass_float64_is_a_config_error(make, t, msg):
    # was: NaN or inf returned (and a simulation blaming q0 or the law's torque)
    arm = PlanarArm.seed()
    r = make()
    with pytest.raises(ConfigError, match="^" + re.escape(msg)):
        r.evaluate(arm, t)
    if t == [0.0]:   # defined nowhere: the start too, which simulate takes as q0
        with pytest.raises(ConfigError, match="^" + re.escape(msg)):
            planarm.simulate(arm, planarm.controllers.make("pd", arm), r, 0.1)
