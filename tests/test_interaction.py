"""Tests of contact and the task-space laws: planarm.environment (Wall, Obstacle),
planarm.controllers.task (CartesianImpedance, OperationalSpace) and the ``press``
experiment, through the simulator and the real ``planarm run`` command.

References are closed forms and independent reconstructions, not typed-in numbers:

* the static contact force of an impedance against a spring wall is the series
  spring ``Kx Kw / (Kx + Kw) delta`` (``-> Kx delta`` for a stiff wall);
* the recorded force is rebuilt from the recorded state with the documented law
  ``f_n = max(0, k delta - b v_n)``, ``f_t = -mu f_n tanh(v_t / 1 mm/s)``, positions
  and velocities from ``planarm.fk`` and ``planarm.jacobian``;
* with an exact model, the operational-space task error solves
  ``e'' + Kd e' + Kp e = 0``, whose solution is ``expm([[0, 1], [-kp, -kd]] t)``
  (scipy) applied to ``(e(0), e'(0))``.
"""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

import planarm
from planarm import ConfigError, PlanarArm
from planarm import controllers as ctl
from planarm import experiments
from planarm.environment import Obstacle, Wall
from planarm.kinematics import fk, jacobian, manipulability
from planarm.reference import Circle, Setpoint

SEED = PlanarArm.seed()
PRESS = experiments.get("press")
V_SLIP = 1e-3  # the documented friction smoothing speed [m/s]

_SCRIPT = Path(sys.executable).with_name("planarm")
BASE = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "planarm.cli"]
_sim_module = importlib.import_module("planarm.simulate")


# -- helpers ------------------------------------------------------------------------------


def ee_velocity(arm, q, qd):
    """End-effector (x, y, phi) velocities (N, 3) by the Jacobian."""
    return np.einsum("nij,nj->ni", jacobian(arm, q), qd)


def expected_force(res, env):
    """The documented contact law evaluated on the recorded states, (N, 2)."""
    p = fk(res.arm, res.q)[:, :2]
    v = ee_velocity(res.arm, res.q, res.qd)[:, :2]
    if isinstance(env, Wall):
        nrm = np.broadcast_to(np.asarray(env.normal), p.shape)
        delta = (np.asarray(env.point) - p) @ np.asarray(env.normal)
    else:
        d = p - np.asarray(env.center)
        r = np.hypot(d[:, 0], d[:, 1])
        nrm = d / r[:, None]
        delta = env.radius - r
    tng = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    vn = np.sum(v * nrm, axis=1)
    vt = np.sum(v * tng, axis=1)
    fn = np.where(delta > 0, np.maximum(0.0, env.stiffness * delta - env.damping * vn), 0.0)
    ft = -env.friction * fn * np.tanh(vt / V_SLIP)
    return fn[:, None] * nrm + ft[:, None] * tng, delta, nrm, tng, vt


def closed_form_error(e0, ed0, kp, kd, t):
    """Solution of e'' + kd e' + kp e = 0 from (e0, ed0) at times t (scipy expm)."""
    A = np.array([[0.0, 1.0], [-kp, -kd]])
    return np.array([(expm(A * ti) @ np.array([e0, ed0]))[0] for ti in t])


def wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


# -- Cartesian impedance against a wall: the static force -----------------------------------


def _commanded_depth(exp, wall):
    """How far the commanded end-effector point lies inside the wall [m]."""
    xd = fk(SEED, np.asarray(exp.reference.q_d))
    return wall.penetration(xd[0], xd[1])


def test_press_stiff_wall_force_is_kx_times_commanded_penetration():
    wall = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e7, damping=2000.0)
    kx = 2000.0
    c = ctl.CartesianImpedance(kx=kx, dx=150.0, null_damping=2.0)
    res = PRESS.replace(environment=wall).run(c)
    delta = _commanded_depth(PRESS, wall)
    assert delta == pytest.approx(0.05, abs=1e-12)      # 1.85 m commanded, wall at 1.8 m
    F = res.force[-1]
    # normal force within 1 % of the commanded spring force, pointing out of the wall
    assert F[0] < 0
    assert abs(F[0]) == pytest.approx(kx * delta, rel=0.01)
    assert abs(F[1]) < 1e-6 * abs(F[0])
    # and at equilibrium: steady over the last half second
    assert np.ptp(res.force[-50:, 0]) < 1e-4 * abs(F[0])


@pytest.mark.parametrize("kw", [2e3, 1e4, 1e5])
def test_press_soft_wall_force_is_the_series_spring(kw):
    kx = 2000.0
    wall = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=kw, damping=50.0)
    c = ctl.CartesianImpedance(kx=kx, dx=150.0, null_damping=2.0)
    res = PRESS.replace(environment=wall, t_final=4.0).run(c)
    delta = _commanded_depth(PRESS, wall)
    series = kx * kw / (kx + kw) * delta
    F = res.force[-1]
    assert -F[0] == pytest.approx(series, rel=1e-6)
    assert F[1] == pytest.approx(0.0, abs=1e-6)
    # the end effector sits where the wall spring carries that force
    x_end = fk(res.arm, res.q[-1])
    assert wall.penetration(x_end[0], x_end[1]) == pytest.approx(series / kw, rel=1e-6)


def test_anisotropic_stiffness_matrix_sets_the_pressing_force():
    """A full (symmetric PSD) Kx: at rest against a frictionless vertical wall the
    normal force is the x row of Kx e along the normal, with e = x_d - x."""
    kx = np.array([[3000.0, 0.0], [0.0, 800.0]])
    wall = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e6, damping=500.0)
    c = ctl.CartesianImpedance(kx=kx, dx=150.0, null_damping=2.0)
    res = PRESS.replace(environment=wall, t_final=4.0).run(c)
    delta = _commanded_depth(PRESS, wall)
    assert -res.force[-1, 0] == pytest.approx(3000.0 * 1e6 / (3000.0 + 1e6) * delta, rel=1e-6)


def test_computed_torque_presses_with_a_different_force():
    """The press experiment with both of its controllers. The impedance presses
    with the commanded spring force (series with the 1e6 N/m wall); computed
    torque, a joint-space law, ends with another force (it slides along the
    frictionless wall instead of pushing). Both values are printed (-s)."""
    imp = PRESS.run("cartesian")
    ctc = PRESS.run("ctc")
    wall = PRESS.environment
    delta = _commanded_depth(PRESS, wall)
    kx = 2000.0   # make("cartesian") default
    commanded = kx * wall.stiffness / (kx + wall.stiffness) * delta
    f_imp = float(np.hypot(*imp.force[-1]))
    f_ctc = float(np.hypot(*ctc.force[-1]))
    print(f"\npress: final contact force, cartesian {f_imp:.6g} N (commanded {commanded:.6g} N),"
          f" ctc {f_ctc:.6g} N")
    assert f_imp == pytest.approx(commanded, rel=1e-6)
    assert abs(f_ctc - f_imp) > 10.0
    assert np.all(np.isfinite(ctc.force))
    # both touched the wall at some point and record the documented law
    for res in (imp, ctc):
        F, *_ = expected_force(res, wall)
        assert np.max(np.abs(res.force)) > 0
        np.testing.assert_allclose(res.force, F, rtol=1e-9, atol=1e-9)


# -- the recorded force: the documented law, friction bound, direction, zero outside ----------


def _sliding_run(env):
    """Cartesian impedance on a circle that dips through ``env`` (starts outside)."""
    circle = Circle(center=(1.5, 0.0), radius=0.5, omega=0.5, phi=0.0, phase=-np.pi / 2)
    c = ctl.CartesianImpedance(kx=2000.0, dx=150.0, null_damping=2.0)
    return planarm.simulate(SEED, c, circle, 5.0, environment=env)


def test_wall_force_matches_the_law_and_friction_is_bounded():
    mu = 0.3
    wall = Wall(point=(1.9, 0.0), normal=(-1.0, 0.0), stiffness=1e4, damping=50.0,
                friction=mu)
    res = _sliding_run(wall)
    F, delta, nrm, tng, vt = expected_force(res, wall)
    np.testing.assert_allclose(res.force, F, rtol=1e-9, atol=1e-9)
    fn = np.sum(res.force * nrm, axis=1)
    ft = np.sum(res.force * tng, axis=1)
    contact = delta > 0
    assert contact.sum() > 50                     # it really slid along the wall
    assert np.all(fn >= 0.0)                      # a wall only pushes
    assert np.all(np.abs(ft) <= mu * np.abs(fn) * (1 + 1e-12) + 1e-12)
    # friction opposes sliding and reaches mu |fn| when sliding fast
    assert np.all(ft * vt <= 1e-12)
    fast = contact & (np.abs(vt) > 20 * V_SLIP) & (fn > 1.0)
    assert fast.sum() > 20
    np.testing.assert_allclose(np.abs(ft[fast]), mu * fn[fast], rtol=1e-6)


def test_force_is_zero_out_of_contact():
    wall = Wall(point=(1.9, 0.0), normal=(-1.0, 0.0), stiffness=1e4, damping=50.0,
                friction=0.2)
    res = _sliding_run(wall)
    x = fk(res.arm, res.q)
    depth = np.array([wall.penetration(a, b) for a, b in x[:, :2]])
    outside = depth <= 0
    assert outside.sum() > 100 and (~outside).sum() > 50
    assert np.all(res.force[outside] == 0.0)
    # inside, pushing (not separating faster than k delta / b), the force is not zero
    inside = depth > 1e-4
    assert np.all(np.hypot(res.force[inside, 0], res.force[inside, 1]) > 0)
    # the columns exported with the result
    cols = res.columns()
    assert {"fx", "fy"} <= set(cols)


def test_no_environment_no_force():
    # the press motion with no wall: the end effector goes through x = 1.8 m freely
    res = planarm.simulate(SEED, ctl.make("cartesian", SEED), PRESS.reference, 2.0,
                           q0=PRESS.q0)
    assert fk(SEED, res.q[-1])[0] > 1.84
    assert res.force.shape == (res.t.shape[0], 2)
    assert np.all(res.force == 0.0)


def test_obstacle_force_is_along_the_outward_radius():
    disk = Obstacle(center=(2.0, 0.0), radius=0.15, stiffness=1e4, damping=20.0, friction=0.0)
    res = _sliding_run(disk)
    F, delta, nrm, _, _ = expected_force(res, disk)
    np.testing.assert_allclose(res.force, F, rtol=1e-9, atol=1e-9)
    contact = np.hypot(res.force[:, 0], res.force[:, 1]) > 1e-9
    assert contact.sum() > 50
    f = res.force[contact]
    radial = nrm[contact]
    mag = np.hypot(f[:, 0], f[:, 1])
    # parallel to (p - c), pointing away from the centre
    cross = f[:, 0] * radial[:, 1] - f[:, 1] * radial[:, 0]
    assert np.max(np.abs(cross) / mag) < 1e-12
    np.testing.assert_allclose(np.sum(f * radial, axis=1), mag, rtol=1e-12)
    assert np.all(delta[contact] > 0)
    assert np.all(res.force[delta <= 0] == 0.0)
    # the obstacle deflects the path: the end effector never reaches the centre
    p = fk(res.arm, res.q)[:, :2]
    assert np.min(np.hypot(p[:, 0] - 2.0, p[:, 1])) > 0.1


def test_obstacle_friction_is_bounded_and_tangential():
    mu = 0.5
    disk = Obstacle(center=(2.0, 0.0), radius=0.15, stiffness=1e4, damping=20.0, friction=mu)
    res = _sliding_run(disk)
    F, delta, nrm, tng, _ = expected_force(res, disk)
    np.testing.assert_allclose(res.force, F, rtol=1e-9, atol=1e-9)
    fn = np.sum(res.force * nrm, axis=1)
    ft = np.sum(res.force * tng, axis=1)
    assert np.all(fn >= 0)
    assert np.all(np.abs(ft) <= mu * fn * (1 + 1e-12) + 1e-12)
    assert np.max(np.abs(ft)) > 1.0


# -- configuration errors ---------------------------------------------------------------------


def test_arm_starting_inside_the_wall_is_refused_before_simulating(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("the simulation started")

    monkeypatch.setattr(_sim_module.ks, "run_rk45", boom)
    wall = Wall(point=(1.6, 0.0), normal=(-1.0, 0.0), stiffness=1e4)
    with pytest.raises(ConfigError, match=re.escape(
            "environment: the arm starts inside the wall: its end effector at (1.7, 0) m "
            "is 0.1 m deep; start it outside")):
        PRESS.replace(environment=wall).run("cartesian")
    disk = Obstacle(center=(1.7, 0.05), radius=0.1)
    with pytest.raises(ConfigError, match=r"environment: the arm starts inside the obstacle: "
                                          r"its end effector at \(1\.7, [-0-9.e]+\) m is "
                                          r"0\.05 m deep"):
        PRESS.replace(environment=disk).run("cartesian")


def test_environment_must_be_an_environment():
    with pytest.raises(ConfigError, match="environment: expected a planarm.environment.Wall "
                                          "or Obstacle, got dict"):
        planarm.simulate(SEED, ctl.make("cartesian", SEED), PRESS.reference, 0.1, q0=PRESS.q0,
                         environment={"x": 1.8})


@pytest.mark.parametrize("kw, msg", [
    (dict(normal=(0.0, 0.0)), "Wall: normal: expected a non-zero 2-vector, got (0.0, 0.0)"),
    (dict(point=(1.0,)), "Wall: point: expected two finite numbers, got (1.0,)"),
    (dict(stiffness=0.0), "Wall: stiffness"),
    (dict(damping=-1.0), "Wall: damping"),
    (dict(friction=-0.1), "Wall: friction"),
])
def test_bad_wall(kw, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        Wall(**kw)


def test_wall_normal_is_normalised():
    w = Wall(point=(0.0, 0.0), normal=(0.0, -3.0))
    assert w.normal == (0.0, -1.0)
    assert w.penetration(0.0, 0.25) == pytest.approx(0.25)


@pytest.mark.parametrize("kw, msg", [
    (dict(radius=0.0), "Obstacle: radius"),
    (dict(center=(1.0, np.nan)), "Obstacle: center: expected two finite numbers"),
])
def test_bad_obstacle(kw, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        Obstacle(**kw)


@pytest.mark.parametrize("cls, name", [(ctl.CartesianImpedance, "kx"),
                                       (ctl.OperationalSpace, "kp")])
def test_stiffness_not_symmetric(cls, name):
    with pytest.raises(ConfigError, match=re.escape(
            f"{cls.name}: {name}: expected a symmetric matrix, got [[1.0, 2.0], [0.0, 1.0]]")):
        cls([[1, 2], [0, 1]], 10.0, task="position")


@pytest.mark.parametrize("cls, name", [(ctl.CartesianImpedance, "kx"),
                                       (ctl.OperationalSpace, "kp")])
def test_stiffness_negative_definite(cls, name):
    with pytest.raises(ConfigError, match=re.escape(
            f"{cls.name}: {name}: expected a positive semi-definite matrix, got eigenvalues "
            f"[-3.0, -1.0]")):
        cls([[-2.0, 1.0], [1.0, -2.0]], 10.0, task="position")
    # indefinite too
    with pytest.raises(ConfigError, match="expected a positive semi-definite matrix"):
        cls([[1.0, 0.0], [0.0, -1e-3]], 10.0, task="position")


def test_damping_matrix_is_checked_too():
    with pytest.raises(ConfigError, match=re.escape(
            "cartesian: dx: expected a symmetric matrix, got [[1.0, 0.5], [0.0, 1.0]]")):
        ctl.CartesianImpedance(100.0, [[1.0, 0.5], [0.0, 1.0]])


def test_psd_singular_stiffness_is_accepted():
    c = ctl.CartesianImpedance([[1.0, 1.0], [1.0, 1.0]], 10.0)
    np.testing.assert_array_equal(c.kx, [[1.0, 1.0], [1.0, 1.0]])


def test_stiffness_of_the_wrong_size():
    with pytest.raises(ConfigError, match=re.escape(
            "cartesian: kx: expected a 2x2 matrix for the position task, got shape (3, 3)")):
        ctl.CartesianImpedance(np.eye(3), 10.0, task="position")
    with pytest.raises(ConfigError, match=re.escape(
            "osc: kd: expected a 3x3 matrix for the pose task, got shape (2,)")):
        ctl.OperationalSpace(25.0, [1.0, 2.0], task="pose")


def test_unknown_task():
    with pytest.raises(ConfigError, match=re.escape(
            "osc: task: expected one of 'position', 'pose', got 'orientation'")):
        ctl.OperationalSpace(25.0, 10.0, task="orientation")


@pytest.mark.parametrize("cls", [ctl.CartesianImpedance, ctl.OperationalSpace])
def test_pose_task_needs_three_joints(cls):
    arm2 = PlanarArm([1.0, 0.8], [1.0, 1.0])
    c = cls(25.0, 10.0, task="pose")
    with pytest.raises(ConfigError, match=re.escape(
            f"{cls.name}: task 'pose' needs at least 3 joints, got 2")):
        planarm.simulate(arm2, c, Setpoint([0.3, 0.4]), 0.1, q0=[0.2, 0.5])


@pytest.mark.parametrize("name", ["dls_lambda", "dls_threshold", "null_damping"])
def test_osc_negative_options(name):
    with pytest.raises(ConfigError, match=re.escape(
            f"osc: {name}: expected a finite value >= 0, got -0.1")):
        ctl.OperationalSpace(25.0, 10.0, **{name: -0.1})


def test_cartesian_negative_null_damping():
    with pytest.raises(ConfigError, match=re.escape(
            "cartesian: null_damping: expected a finite value >= 0, got -1.0")):
        ctl.CartesianImpedance(100.0, 10.0, null_damping=-1.0)


# -- operational space: decoupled error dynamics with the nominal model -----------------------


KP3 = np.array([25.0, 16.0, 36.0])   # x: critically damped, y: overdamped, phi: underdamped
KD3 = np.array([10.0, 10.0, 8.0])


def _check_decoupled(res, kp, kd, coords, e_d0):
    e = res.x_ref - res.x
    e[:, 2] = wrap(e[:, 2])
    for i in coords:
        exact = closed_form_error(e[0, i], e_d0[i], kp[i], kd[i], res.t)
        np.testing.assert_allclose(e[:, i], exact, atol=1e-5, rtol=0,
                                   err_msg=f"task coordinate {i}")
    return e


def test_osc_pose_setpoint_error_follows_the_closed_form():
    # the report's set point, from a start away from the stretched arm
    exp = experiments.get("setpoint").replace(q0=(0.3, 0.9, -0.4), t_final=3.0)
    c = ctl.OperationalSpace(KP3, KD3, task="pose")
    res = exp.run(c)
    # the premise: away from singularities (the damping never switches on)
    assert manipulability(SEED, res.q, "pose").min() > 5 * c.dls_threshold
    e = res.x_ref - res.x
    assert np.abs(e[0]).max() > 0.1               # a real initial error
    e = _check_decoupled(res, KP3, KD3, (0, 1, 2), np.zeros(3))


def test_osc_pose_circle_error_follows_the_closed_form():
    circle = experiments.get("circle").reference
    q_start = circle.initial_state(SEED)
    q0 = q_start + np.array([0.08, -0.1, 0.05])
    qd0 = np.array([0.2, -0.1, 0.3])
    c = ctl.OperationalSpace(KP3, KD3, task="pose")
    res = planarm.simulate(SEED, c, circle, 4.0, q0=q0, qd0=qd0)
    assert manipulability(SEED, res.q, "pose").min() > 5 * c.dls_threshold
    qr, qdr, _ = circle.evaluate(SEED, [0.0])
    xd_des = (jacobian(SEED, qr[0]) @ qdr[0])
    e_d0 = xd_des - jacobian(SEED, q0) @ qd0
    _check_decoupled(res, KP3, KD3, (0, 1, 2), e_d0)


def test_osc_position_task_xy_errors_follow_the_closed_form():
    """task='position' on the 3-link arm: x and y obey the law whatever the null space
    does (a null-space damping torque does not disturb the task: dynamically
    consistent)."""
    circle = experiments.get("circle").reference
    q0 = circle.initial_state(SEED) + np.array([0.05, 0.08, -0.3])
    kp, kd = np.array([25.0, 16.0]), np.array([10.0, 10.0])
    for kn in (0.0, 3.0):
        c = ctl.OperationalSpace(kp, kd, task="position", null_damping=kn)
        res = planarm.simulate(SEED, c, circle, 4.0, q0=q0)
        assert manipulability(SEED, res.q, "position").min() > 5 * c.dls_threshold
        qr, qdr, _ = circle.evaluate(SEED, [0.0])
        e_d0 = jacobian(SEED, qr[0]) @ qdr[0]
        _check_decoupled(res, kp, kd, (0, 1), e_d0)
        if kn:
            # the phi is left free and the null-space damping is acting on it
            assert np.abs(wrap(res.x_ref[:, 2] - res.x[:, 2])).max() > 1e-3


def test_osc_with_a_wrong_model_is_not_exact():
    """The closed form is a property of the exact model: with a heavier plant the
    error departs from it (the test above is not vacuous)."""
    exp = experiments.get("setpoint")
    c = ctl.OperationalSpace(KP3, KD3, task="pose")
    res = exp.replace(t_final=3.0).run(c, variation=planarm.uncertainty.Variation(payload=0.5))
    e = res.x_ref - res.x
    exact = closed_form_error(e[0, 0], 0.0, KP3[0], KD3[0], res.t)
    assert np.abs(e[:, 0] - exact).max() > 1e-3


# -- the CLI: press, cartesian and osc on the circle ------------------------------------------

CLI = {
    "press_cartesian": ["run", "press", "--controller", "cartesian", "--json"],
    "circle_cartesian": ["run", "circle", "--controller", "cartesian", "--json"],
    "circle_osc": ["run", "circle", "--controller", "osc", "--json"],
}


@pytest.fixture(scope="module")
def cli_runs():
    def go(argv):
        return subprocess.run(BASE + argv, capture_output=True, text=True, timeout=120)

    with ThreadPoolExecutor(len(CLI)) as pool:
        futs = {k: pool.submit(go, v) for k, v in CLI.items()}
        return {k: f.result() for k, f in futs.items()}


def _json(proc):
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    return json.loads(proc.stdout)


def test_cli_press_cartesian(cli_runs):
    d = _json(cli_runs["press_cartesian"])
    assert d["experiment"] == "press" and d["controller"] == "cartesian"
    assert d["method"]["environment"] == PRESS.environment.describe()
    lib = PRESS.run("cartesian").metrics().to_dict()
    for key in ("rms_task", "final_task", "max_task", "effort"):
        assert d[key] == pytest.approx(lib[key], rel=1e-9)
    np.testing.assert_allclose(d["rms_joint"], lib["rms_joint"], rtol=1e-9)
    # the final task error is the wall's doing: the end effector stops at the wall
    assert d["final_task"] == pytest.approx(0.05 - 99.8004 / 1e6, rel=1e-3)


@pytest.mark.parametrize("name", ["circle_cartesian", "circle_osc"])
def test_cli_task_controllers_on_the_circle(cli_runs, name):
    d = _json(cli_runs[name])
    cname = name.split("_")[1]
    assert d["experiment"] == "circle" and d["controller"] == cname
    assert d["params"]["controller"] == cname
    lib = experiments.get("circle").run(cname).metrics().to_dict()
    for key in ("rms_task", "final_task", "max_task", "effort", "chattering"):
        assert d[key] == pytest.approx(lib[key], rel=1e-9)
    for key in ("rms_joint", "max_joint", "peak_torque"):
        np.testing.assert_allclose(d[key], lib[key], rtol=1e-9)
    assert np.isfinite(d["rms_task"]) and d["rms_task"] < 0.05
