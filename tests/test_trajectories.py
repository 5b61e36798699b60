"""Tests of planarm.trajectories (quintic, trapezoidal, task_line, FigureEight), the
figure8 and stretch experiments, and their ``planarm run`` commands.

Every trajectory is checked through ``Reference.evaluate`` (the compiled kernel the
simulator runs) against closed forms written out here: the boundary conditions of a
quintic, the normalised quintic ``10 s^3 - 15 s^4 + 6 s^5``, the limits of a
trapezoidal profile, and for task-space paths the forward kinematics and Jacobian
of the joint reference against the path and its derivatives.
"""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import planarm
from planarm import ConfigError, PlanarArm, UnreachableError
from planarm import controllers as ctl
from planarm import experiments
from planarm import trajectories as tr
from planarm.kinematics import fk, jacobian, jacobian_dot, manipulability
from planarm.trajectories import FigureEight, quintic, task_line, trapezoidal

SEED = PlanarArm.seed()
ARM2 = PlanarArm([1.0, 0.7], [1.0, 1.0])

_SCRIPT = Path(sys.executable).with_name("planarm")
BASE = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "planarm.cli"]
_sim_module = importlib.import_module("planarm.simulate")


def smooth_step(tau):
    """The rest-to-rest quintic on [0, 1] and its first two derivatives (in tau)."""
    tau = np.clip(tau, 0.0, 1.0)
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3)


def wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


# -- quintic ----------------------------------------------------------------------------------

Q0 = np.array([0.1, -0.4, 0.3])
Q1 = np.array([0.6, 0.2, -0.5])
BC = dict(qd0=[0.3, -0.2, 0.0], qd1=[-0.1, 0.4, 0.25], qdd0=[1.0, 0.0, -2.0],
          qdd1=[0.5, -0.5, 1.5])


def test_quintic_meets_its_boundary_conditions():
    t0, T = 1.5, 2.0
    ref = quintic(Q0, Q1, T, t0=t0, **BC)
    q, qd, qdd = ref.evaluate(SEED, [t0, t0 + T])
    np.testing.assert_allclose(q[0], Q0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[1], Q1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd[0], BC["qd0"], rtol=0, atol=1e-12, err_msg="qd at t0")
    np.testing.assert_allclose(qd[1], BC["qd1"], rtol=0, atol=1e-12, err_msg="qd at t0 + T")
    np.testing.assert_allclose(qdd[0], BC["qdd0"], rtol=0, atol=1e-12, err_msg="qdd at t0")
    np.testing.assert_allclose(qdd[1], BC["qdd1"], rtol=0, atol=1e-12,
                               err_msg="qdd at t0 + T")


def test_quintic_boundary_conditions_just_inside_the_interval():
    """The polynomial itself meets the conditions: 1 ns inside the ends (values up
    to the first-order change over 1 ns)."""
    t0, T = 1.5, 2.0
    ref = quintic(Q0, Q1, T, t0=t0, **BC)
    h = 1e-9
    q, qd, qdd = ref.evaluate(SEED, [t0 + h, t0 + T - h])
    np.testing.assert_allclose(q[0], Q0, atol=1e-8)
    np.testing.assert_allclose(q[1], Q1, atol=1e-8)
    np.testing.assert_allclose(qd[0], BC["qd0"], atol=1e-8)
    np.testing.assert_allclose(qd[1], BC["qd1"], atol=1e-8)
    np.testing.assert_allclose(qdd[0], BC["qdd0"], atol=1e-7)
    np.testing.assert_allclose(qdd[1], BC["qdd1"], atol=1e-7)


def test_quintic_rest_to_rest_is_the_smooth_step():
    T = 2.5
    ref = quintic(Q0, Q1, T)
    t = np.linspace(0.0, T, 101)
    q, qd, qdd = ref.evaluate(SEED, t)
    s, sd, sdd = smooth_step(t / T)
    d = Q1 - Q0
    np.testing.assert_allclose(q, Q0 + np.outer(s, d), atol=1e-12)
    np.testing.assert_allclose(qd, np.outer(sd / T, d), atol=1e-12)
    np.testing.assert_allclose(qdd, np.outer(sdd / T**2, d), atol=1e-11)
    # held outside [0, T]
    q, qd, qdd = ref.evaluate(SEED, [-1.0, T + 1.0])
    np.testing.assert_allclose(q, [Q0, Q1], atol=1e-12)
    assert np.all(qd == 0) and np.all(qdd == 0)


def test_quintic_velocity_limit_names_the_joint():
    T = 1.0
    d = Q1 - Q0
    peak = 15.0 / 8.0 * np.abs(d) / T      # the smooth step's peak rate
    quintic(Q0, Q1, T, vmax=peak)          # exactly at the limits: accepted
    vmax = peak.copy()
    vmax[1] *= 0.999
    with pytest.raises(ConfigError, match=re.escape(
            f"quintic: joint 2 needs {peak[1]:.4g} rad/s but vmax is {vmax[1]:.4g}; "
            f"lengthen T (now 1 s)")):
        quintic(Q0, Q1, T, vmax=vmax)
    with pytest.raises(ConfigError, match=r"quintic: joint 3 needs .* rad/s\^2 but amax is 1"):
        quintic(Q0, Q1, T, amax=[100.0, 100.0, 1.0])
    with pytest.raises(ConfigError, match=re.escape("quintic: vmax: expected values > 0, "
                                                    "got [1.0, 0.0, 1.0]")):
        quintic(Q0, Q1, T, vmax=[1.0, 0.0, 1.0])


def test_quintic_bad_input():
    with pytest.raises(ConfigError, match=re.escape(
            "quintic: q0 and q1 must have the same shape (n,), got (3,) and (2,)")):
        quintic(Q0, [0.0, 1.0], 1.0)
    with pytest.raises(ConfigError, match="quintic: T"):
        quintic(Q0, Q1, 0.0)
    with pytest.raises(ConfigError, match=re.escape(
            "quintic: expected 3 joints for this arm, got 2")):
        quintic([0.0, 0.0], [1.0, 1.0], 1.0).evaluate(SEED, [0.5])


# -- trapezoidal ------------------------------------------------------------------------------


def _profile(ref, arm, k=4001):
    t = np.linspace(ref.breaks[0], ref.breaks[-1], k)
    t = np.unique(np.r_[t, ref.breaks])
    return (t,) + ref.evaluate(arm, t)


def _check_trapezoid(q0, q1, vmax, amax, arm):
    ref = trapezoidal(q0, q1, vmax, amax)
    t, q, qd, qdd = _profile(ref, arm)
    vmax = np.broadcast_to(vmax, q.shape[1:])
    amax = np.broadcast_to(amax, q.shape[1:])
    T = ref.breaks[-1]
    tol = 1 + 1e-9
    assert np.all(np.abs(qd) <= vmax * tol), (np.abs(qd).max(0), vmax)
    assert np.all(np.abs(qdd) <= amax * tol), (np.abs(qdd).max(0), amax)
    # everybody arrives at T, at rest; nobody earlier
    np.testing.assert_allclose(q[-1], q1, atol=1e-12)
    # at the last break the derivative is the polynomial's own (zero up to rounding)
    assert np.all(np.abs(qd[-1]) <= 1e-12 * np.maximum(1.0, np.abs(np.subtract(q1, q0))))
    moving = np.abs(np.asarray(q1) - np.asarray(q0)) > 1e-9
    before = t < T - 1e-6
    assert np.all(np.abs(q[before][:, moving] - np.asarray(q1)[moving]) > 0)
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    # one profile s(t) scaled per joint: every joint's progress is the same fraction
    d = np.asarray(q1, float) - np.asarray(q0, float)
    frac = (q[:, moving] - np.asarray(q0)[moving]) / d[moving]
    np.testing.assert_allclose(frac, np.broadcast_to(frac[:, :1], frac.shape), atol=1e-12)
    return ref, t, q, qd, qdd


def test_trapezoidal_limits_and_synchronised_arrival():
    q0, q1 = [0.0, 0.5, -0.2], [1.0, 0.0, 0.05]
    vmax, amax = 1.0, 2.0
    ref, t, q, qd, qdd = _check_trapezoid(q0, q1, vmax, amax, SEED)
    # the slowest joint (1) cruises at its limit: ta = v/a, T = D/v + v/a
    np.testing.assert_allclose(ref.breaks, [0.0, 0.5, 1.0, 1.5], atol=1e-15)
    assert np.abs(qd[:, 0]).max() == pytest.approx(vmax, rel=1e-12)
    assert np.abs(qdd[:, 0]).max() == pytest.approx(amax, rel=1e-12)
    # the velocity is continuous and piecewise linear (trapezoid)
    cruise = (t > 0.5) & (t < 1.0)
    np.testing.assert_allclose(qd[cruise, 0], vmax, rtol=1e-12)
    np.testing.assert_allclose(qdd[cruise], 0.0, atol=1e-12)


def test_trapezoidal_triangle_profile():
    q0, q1 = [0.0, 0.0], [0.2, -0.1]
    vmax, amax = 1.0, 2.0      # D = 0.2 < v^2 / a = 0.5: no room to cruise
    ref, t, q, qd, qdd = _check_trapezoid(q0, q1, vmax, amax, ARM2)
    ta = np.sqrt(0.2 / amax)
    np.testing.assert_allclose(ref.breaks, [0.0, ta, 2 * ta], rtol=1e-14)
    assert ref.coef.shape[0] == 2
    assert np.abs(qd[:, 0]).max() == pytest.approx(np.sqrt(0.2 * amax), rel=1e-12)
    assert np.abs(qd).max() < vmax
    assert np.abs(qdd[:, 0]).max() == pytest.approx(amax, rel=1e-12)


def test_trapezoidal_per_joint_limits_are_respected():
    """Joint 1 is the slowest (low acceleration limit, a 2 s triangle); joint 2 has a
    low velocity limit but could arrive in 1.91 s on its own. Synchronised on joint
    1's profile, joint 2 must still stay within 1 rad/s."""
    _check_trapezoid([0.0, 0.0], [1.0, 1.9], [10.0, 1.0], [1.0, 100.0], ARM2)


@settings(max_examples=40, deadline=None)
@example(d=[0.0, 1.0, 0.75], vmax=[1.0, 1.0, 1.0], amax=[1.0, 2.0, 1.0])   # joint 2 > vmax
@example(d=[0.0, 2.0, 1.0], vmax=[1.0, 1.0, 1.0], amax=[1.0, 3.0, 1.0])    # joint 3 > amax
@example(d=[1.0, -0.5, 0.25], vmax=[1.0, 1.0, 1.0], amax=[2.0, 2.0, 2.0])  # equal limits
@given(d=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
       vmax=st.lists(st.floats(0.2, 5.0), min_size=3, max_size=3),
       amax=st.lists(st.floats(0.2, 10.0), min_size=3, max_size=3))
def test_trapezoidal_limits_property(d, vmax, amax):
    d = np.array(d)
    d[np.abs(d) < 1e-3] = 0.0          # a joint stays or moves measurably
    if not d.any():
        d[0] = 0.5
    _check_trapezoid(np.zeros(3), d, np.array(vmax), np.array(amax), SEED)


def test_trapezoidal_bad_limits():
    with pytest.raises(ConfigError, match=re.escape(
            "trapezoidal: amax: expected values > 0, got [1.0, -1.0]")):
        trapezoidal([0.0, 0.0], [1.0, 1.0], 1.0, [1.0, -1.0])


# -- task-space paths -------------------------------------------------------------------------


def test_task_line_is_on_the_line_with_quintic_timing():
    p0, p1, phi0, phi1, t0, T = (1.2, -0.4), (1.8, 0.5), 0.1, -0.3, 0.5, 2.0
    ref = task_line(p0, p1, T, phi0=phi0, phi1=phi1, t0=t0)
    t = np.linspace(t0, t0 + T, 81)
    q, qd, qdd = ref.evaluate(SEED, t)
    s, sd, sdd = smooth_step((t - t0) / T)
    dx = np.r_[np.subtract(p1, p0), phi1 - phi0]
    x_exp = np.r_[p0, phi0] + np.outer(s, dx)
    xd_exp = np.outer(sd / T, dx)
    xdd_exp = np.outer(sdd / T**2, dx)
    x = fk(SEED, q)
    x[:, 2] = x_exp[:, 2] + wrap(x[:, 2] - x_exp[:, 2])
    np.testing.assert_allclose(x, x_exp, atol=1e-12)
    J = jacobian(SEED, q)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, qd), xd_exp, atol=1e-12)
    xdd = np.einsum("nij,nj->ni", J, qdd) + np.einsum("nij,nj->ni",
                                                       jacobian_dot(SEED, q, qd), qd)
    np.testing.assert_allclose(xdd, xdd_exp, atol=1e-11)
    # on the segment: the cross product with the direction is zero
    rel = x[:, :2] - np.asarray(p0)
    u = np.subtract(p1, p0)
    np.testing.assert_allclose(rel[:, 0] * u[1] - rel[:, 1] * u[0], 0.0, atol=1e-12)
    # its described task path and the result's x_ref agree with the closed form
    xy, phi = ref.task(t)
    np.testing.assert_allclose(np.column_stack([xy, phi]), x_exp, atol=1e-12)


def test_task_line_elbow_up_branch():
    ref = task_line((1.2, 0.3), (1.6, -0.2), 1.0, elbow="up")
    q, _, _ = ref.evaluate(SEED, np.linspace(0.0, 1.0, 11))
    assert np.all(q[:, 1] < 0)
    np.testing.assert_allclose(fk(SEED, q)[[0, -1], :2], [[1.2, 0.3], [1.6, -0.2]], atol=1e-12)


def test_figure_eight_is_the_lissajous_curve():
    f8 = experiments.get("figure8").reference
    assert isinstance(f8, FigureEight)
    w = f8.omega
    t = np.linspace(0.0, 2 * np.pi / w, 241)
    q, qd, qdd = f8.evaluate(SEED, t)
    cx, cy = f8.center
    x_exp = np.column_stack([cx + f8.ax * np.sin(w * t), cy + f8.ay * np.sin(2 * w * t),
                             np.full(t.shape, f8.phi)])
    xd_exp = np.column_stack([f8.ax * w * np.cos(w * t), 2 * w * f8.ay * np.cos(2 * w * t),
                              np.zeros(t.shape)])
    xdd_exp = np.column_stack([-f8.ax * w**2 * np.sin(w * t),
                               -4 * w**2 * f8.ay * np.sin(2 * w * t), np.zeros(t.shape)])
    x = fk(SEED, q)
    x[:, 2] = wrap(x[:, 2])
    np.testing.assert_allclose(x, x_exp, atol=1e-12)
    J = jacobian(SEED, q)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, qd), xd_exp, atol=1e-12)
    xdd = np.einsum("nij,nj->ni", J, qdd) + np.einsum("nij,nj->ni",
                                                       jacobian_dot(SEED, q, qd), qd)
    np.testing.assert_allclose(xdd, xdd_exp, atol=1e-11)
    # it crosses itself at the centre twice per period (a figure eight)
    np.testing.assert_allclose(fk(SEED, f8.evaluate(SEED, [0.0, np.pi / w])[0])[:, :2],
                               [f8.center, f8.center], atol=1e-12)


def test_figure_eight_with_orientation_and_elbow_up():
    f8 = FigureEight(center=(1.4, 0.2), ax=0.3, ay=0.2, omega=0.7, phi=0.4, elbow="up")
    t = np.linspace(0.0, 9.0, 61)
    q, qd, _ = f8.evaluate(SEED, t)
    assert np.all(q[:, 1] < 0)
    xy, phi = f8.task(t)
    x = fk(SEED, q)
    np.testing.assert_allclose(x[:, :2], xy, atol=1e-12)
    np.testing.assert_allclose(wrap(x[:, 2] - phi), 0.0, atol=1e-12)


@pytest.mark.parametrize("make_ref, owner", [
    (lambda: task_line((2.0, 0.0), (2.9, 0.0), 1.0), "task line"),
    (lambda: FigureEight(center=(2.5, 0.0), ax=0.4, ay=0.2), "figure-eight"),
])
def test_unreachable_paths_raise_before_simulating(monkeypatch, make_ref, owner):
    def boom(*a, **k):
        raise AssertionError("the simulation started")

    monkeypatch.setattr(_sim_module.ks, "run_rk45", boom)
    monkeypatch.setattr(_sim_module.ks, "rk4_batch", boom)
    ref = make_ref()
    with pytest.raises(UnreachableError, match=rf"{owner}: the point \([0-9.]+, [-0-9.e]+\) "
                                               r"is unreachable: "):
        planarm.simulate(SEED, ctl.make("ctc", SEED), ref, 1.0, q0=[0.0, 0.3, 0.0])
    with pytest.raises(UnreachableError, match=rf"{owner}: the point"):
        planarm.simulate(SEED, ctl.make("ctc", SEED), ref, 1.0, q0=[0.0, 0.3, 0.0],
                         method="rk4")
    with pytest.raises(UnreachableError):
        ref.evaluate(SEED, [0.0])


def test_task_paths_need_three_links():
    with pytest.raises(ConfigError, match=re.escape(
            "task line: task-space paths need a 3-link arm, this one has 2")):
        task_line((1.0, 0.0), (1.2, 0.0), 1.0).evaluate(ARM2, [0.0])
    with pytest.raises(ConfigError, match=re.escape("task_line: elbow")):
        task_line((1.0, 0.0), (1.2, 0.0), 1.0, elbow="sideways")


# -- the singular path and the figure eight, simulated -----------------------------------------


@pytest.mark.parametrize("controller", ["osc", "ctc"])
def test_stretch_through_the_singularity_finishes(controller):
    exp = experiments.get("stretch")
    res = exp.run(controller)
    assert res.t[-1] == pytest.approx(exp.t_final)
    for arr in (res.q, res.qd, res.tau, res.q_ref, res.qd_ref):
        assert np.all(np.isfinite(arr))
    m = res.metrics()
    print(f"\nstretch / {controller}: rms task {m.rms_task:.3g} m, max {m.max_task:.3g} m, "
          f"final {m.final_task:.3g} m")
    assert np.isfinite(m.rms_task) and m.rms_task < 0.05
    assert m.max_task < 0.1
    # the path really goes (within DLS) to the stretched arm
    assert manipulability(SEED, res.q_ref[-1:], "pose")[0] < 0.02
    assert fk(SEED, res.q[-1])[0] > 2.7
    # damped least squares keeps the joint rates of the reference bounded
    assert np.abs(res.qd_ref).max() < 5.0


def test_osc_warns_when_damped_near_the_singularity():
    """OperationalSpace's docstring: 'planarm.simulate warns when that happens'
    (the manipulability falls below dls_threshold)."""
    exp = experiments.get("stretch")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = exp.run("osc")
    w = manipulability(SEED, res.q, "pose")
    assert w.min() < ctl.make("osc", SEED).dls_threshold     # the damping was active
    assert any(re.search(r"(?i)singular|damp|manipulab", str(c.message)) for c in caught), \
        [str(c.message) for c in caught]


def test_osc_on_the_figure_eight_tracks_it():
    res = experiments.get("figure8").run("osc")
    m = res.metrics()
    assert m.rms_task < 0.01 and m.final_task < 1e-6
    np.testing.assert_allclose(res.x_ref[:, :2], experiments.get("figure8").reference.task(
        res.t)[0], atol=1e-12)


# -- the CLI: osc on figure8 and stretch ------------------------------------------------------

CLI = {
    "figure8": ["run", "figure8", "--controller", "osc", "--json"],
    "stretch": ["run", "stretch", "--controller", "osc", "--json"],
}


@pytest.fixture(scope="module")
def cli_runs():
    def go(argv):
        return subprocess.run(BASE + argv, capture_output=True, text=True, timeout=120)

    with ThreadPoolExecutor(len(CLI)) as pool:
        futs = {k: pool.submit(go, v) for k, v in CLI.items()}
        return {k: f.result() for k, f in futs.items()}


@pytest.mark.parametrize("name", list(CLI))
def test_cli_osc_on_the_new_experiments(cli_runs, name):
    proc = cli_runs[name]
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["experiment"] == name and d["controller"] == "osc"
    exp = experiments.get(name)
    assert d["t_final"] == exp.t_final
    lib = exp.run("osc").metrics().to_dict()
    for key in ("rms_task", "final_task", "max_task", "effort", "chattering"):
        assert d[key] == pytest.approx(lib[key], rel=1e-9)
    for key in ("rms_joint", "max_joint", "peak_torque"):
        np.testing.assert_allclose(d[key], lib[key], rtol=1e-9)
    assert np.isfinite(d["rms_task"]) and d["rms_task"] < 0.01
    assert d["reference"]["reference"] == ("figure-eight" if name == "figure8" else "task line")


@pytest.mark.parametrize("make,msg", [
    (lambda: tr.FigureEight(center=(1.5,)), "FigureEight: center: expected two finite numbers"),
    (lambda: tr.FigureEight(ax=0.0), "FigureEight: ax: expected a value > 0, got 0.0"),
    (lambda: tr.FigureEight(ay=float("nan")), "FigureEight: ay: expected a finite number"),
    (lambda: tr.FigureEight(omega="fast"), "FigureEight: omega: expected a number"),
    (lambda: tr.FigureEight(elbow="left"), "FigureEight: elbow: expected"),
    (lambda: tr.PolyTrajectory([0.0, 0.0], np.zeros((1, 2, 3))),
     "polynomial: breaks: expected at least two finite, strictly increasing times"),
    (lambda: tr.PolyTrajectory([0.0, 1.0], np.zeros((2, 2, 3))),
     r"polynomial: coef: expected shape \(1, D, n\) for 1 pieces, got shape \(2, 2, 3\)"),
    (lambda: tr.PolyTrajectory([0.0, 1.0], np.full((1, 2, 3), np.inf)),
     "polynomial: coef: expected finite coefficients"),
    (lambda: tr.TaskPath([0.0, 1.0], np.zeros((1, 2, 2))),
     r"task path: coef: expected 3 components \(x, y, phi\), got 2"),
    (lambda: tr.TaskPath([0.0, 1.0], np.zeros((1, 2, 3)), elbow="sideways"),
     "task path: elbow: expected"),
])
def test_trajectories_validate_their_fields_as_circle_does(make, msg):
    with pytest.raises(ConfigError, match=msg):
        make()


def test_trajectories_live_in_the_reference_module():
    import planarm.reference as ref

    for name in tr.__all__:
        assert getattr(tr, name) is getattr(ref, name)
