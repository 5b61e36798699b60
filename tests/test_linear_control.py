"""The LQR and TVLQR laws in the compiled loop: their gains against python-control
and SciPy, the design rule against the PD design it reproduces, the torque the loop
applied against the formula, set-point stability, batches, sweeps, the CLI and
every error path."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

import planarm
from planarm import controllers as ctl
from planarm import linear
from planarm.errors import ConfigError
from planarm.controllers.linear import HDR, TAB

SEED = planarm.PlanarArm.seed()
SETPOINT = planarm.experiments.get("setpoint")
CIRCLE = planarm.experiments.get("circle")
Q_SP = np.asarray(SETPOINT.reference.q_d)


def table(G, n):
    """K (N, n, 2n) from a gains array of the LQR laws."""
    N = int(G[HDR, 1])
    return np.swapaxes(G[TAB:TAB + 2 * n * N, :n].reshape(N, 2 * n, n), 1, 2)


def at_setpoint(arm, q):
    return planarm.linearize(arm, q, np.zeros(arm.n), planarm.gravity_vector(arm, q))


# -- gains ------------------------------------------------------------------------------------
def test_lqr_gains_are_control_lqr_of_the_linearisation():
    control = pytest.importorskip("control")
    c = ctl.make("lqr", SEED)
    G = c.pack_for(SEED, SETPOINT.reference, 5.0, None)
    K = table(G, 3)
    assert K.shape == (1, 3, 6)
    Q, R = c.weights(3)
    np.testing.assert_array_equal(np.diag(Q), np.concatenate([c.wq, c.wqd]))
    Kc, _, E = control.lqr(planarm.to_control(SEED, Q_SP), Q, R)
    np.testing.assert_allclose(K[0], Kc, rtol=1e-8, atol=1e-9 * np.max(np.abs(Kc)))
    assert np.all(np.real(E) < 0)
    np.testing.assert_array_equal(G[:HDR], c.pack(3))   # the spec's rows come first


def test_lqr_design_rule_reproduces_the_pd_design_on_a_double_integrator():
    """A link without gravity has the constant inertia M_11,max: its LQR with the
    default weights is kp = wn^2 M, kd = 2 zeta wn M (the PD design of the other laws)."""
    arm = planarm.PlanarArm([0.7], [3.0], gravity=0.0)
    for zeta, wn in ((1.0, 5.0), (0.8, 3.0)):
        c = ctl.make("lqr", arm, zeta=zeta, wn=wn)
        K = c.design(arm, [0.3]).K
        M = planarm.mass_matrix(arm, [0.3])[0, 0]
        np.testing.assert_allclose(K, [[wn ** 2 * M, 2 * zeta * wn * M]], rtol=1e-10)
        d = planarm.design.max_inertia_gains(arm, zeta=zeta, wn=wn)
        np.testing.assert_allclose(K[0], [d.kp[0], d.kd[0]], rtol=1e-10)


def test_tvlqr_on_a_set_point_is_the_lqr_at_every_sample():
    """A set point linearises to a time-invariant plant, and P(T) is the LQR's P:
    the finite-horizon solution is then P(t) = P for every t."""
    lqr, tv = ctl.make("lqr", SEED), ctl.make("tvlqr", SEED)
    K = table(lqr.pack_for(SEED, SETPOINT.reference, 1.0, None), 3)[0]
    Kt = table(tv.pack_for(SEED, SETPOINT.reference, 1.0, 2e-3), 3)
    assert Kt.shape == (501, 3, 6)
    np.testing.assert_allclose(Kt, np.broadcast_to(K, Kt.shape), rtol=1e-9,
                               atol=1e-9 * np.max(np.abs(K)))


def test_tvlqr_table_is_the_design_along_the_reference():
    c = ctl.make("tvlqr", SEED)
    G = c.pack_for(SEED, CIRCLE.reference, 0.5, 1e-3)
    d = linear.tvlqr(SEED, CIRCLE.reference, 0.5, *c.weights(3), dt=1e-3)
    assert G[HDR, 0] == 1e-3 and G[HDR, 1] == 501
    np.testing.assert_array_equal(table(G, 3), d.K)
    assert c.pack_for(SEED, CIRCLE.reference, 0.5, 1e-3) is not G   # a fresh array
    np.testing.assert_array_equal(c.pack_for(SEED, CIRCLE.reference, 0.5, 1e-3), G)  # cached


# -- the law in the loop -------------------------------------------------------------------------
def test_the_loop_applies_the_lqr_formula():
    c = ctl.make("lqr", SEED)
    res = SETPOINT.run(c)
    K = c.design(SEED, Q_SP).K
    x = np.hstack([res.q - Q_SP, res.qd])
    tau = planarm.gravity_vector(SEED, Q_SP) - x @ K.T
    np.testing.assert_allclose(res.tau, tau, rtol=1e-10, atol=1e-9 * np.max(np.abs(tau)))


def test_the_loop_applies_the_tvlqr_formula_between_samples():
    """rk45 evaluates the law between the samples: K(t) is interpolated linearly."""
    c = ctl.make("tvlqr", SEED)
    res = planarm.simulate(SEED, c, CIRCLE.reference, 2.0, dt_out=0.0125,
                           q0=np.asarray(CIRCLE.reference.initial_state(SEED)) + 0.02)
    d = c.design(SEED, CIRCLE.reference, 2.0)
    qr, qdr, qddr = CIRCLE.reference.evaluate(SEED, res.t)
    Kt = np.stack([np.stack([np.interp(res.t, d.t, d.K[:, i, j]) for j in range(6)], -1)
                   for i in range(3)], 1)
    x = np.hstack([res.q - qr, res.qd - qdr])
    tau = planarm.inverse_dynamics(SEED, qr, qdr, qddr) - np.einsum("kij,kj->ki", Kt, x)
    np.testing.assert_allclose(res.tau, tau, rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_lqr_regulates_the_reports_set_point(method):
    """The linearised loop is stable, and the arm, started at the report's q0, ends at
    the set point (no steady-state error: G(q_r) is fed forward), unlike PD."""
    c = ctl.make("lqr", SEED)
    poles = c.design(SEED, Q_SP).poles
    assert np.all(poles.real < 0)
    kw = {"control_dt": 1e-3} if method == "rk4" else {}
    res = SETPOINT.run(c, method=method, **kw)
    assert np.max(np.abs(res.q[-1] - Q_SP)) < 1e-4
    assert np.max(np.abs(res.qd[-1])) < 1e-3
    pd = SETPOINT.run("pd", method=method, **kw)
    assert np.max(np.abs(pd.q[-1] - Q_SP)) > 1e-2     # PD's gravity offset


def test_tvlqr_tracks_the_circle_better_than_pd():
    res = CIRCLE.run("tvlqr", method="rk4", control_dt=1e-3)
    pd = CIRCLE.run("pd", method="rk4", control_dt=1e-3)
    assert res.metrics().rms_task < 0.1 * pd.metrics().rms_task


def test_lqr_in_a_batch_over_initial_states_equals_single_runs():
    c = ctl.make("lqr", SEED)
    q0 = Q_SP + np.array([[0.3, 0.0, 0.0], [0.0, -0.5, 0.2], [-1.0, 0.4, 0.6]])
    br = planarm.simulate_batch(SEED, [c] * 3, SETPOINT.reference, 2.0, q0=q0,
                                trajectories=True)
    for b in range(3):
        one = planarm.simulate(SEED, c, SETPOINT.reference, 2.0, q0=q0[b], method="rk4",
                               control_dt=1e-3)
        np.testing.assert_allclose(br.metrics["rms_task"][b], one.metrics().rms_task,
                                   rtol=1e-10)


def test_tvlqr_in_a_batch_with_model_errors():
    from planarm.uncertainty import Variation

    c = ctl.make("tvlqr", SEED)
    br = planarm.simulate_batch(SEED, c, CIRCLE.reference, 1.0,
                                variations=[Variation(), Variation(payload=1.0)])
    one = planarm.simulate(SEED, c, CIRCLE.reference, 1.0, method="rk4", control_dt=1e-3,
                           variation=Variation(payload=1.0))
    np.testing.assert_allclose(br.metrics["rms_task"][1], one.metrics().rms_task, rtol=1e-10)
    assert br.metrics["rms_task"][1] > br.metrics["rms_task"][0]


def test_a_sweep_runs_the_lqr_laws(tmp_path):
    from planarm.sweep import load_sweep, read_results, run_sweep

    path = tmp_path / "s.toml"
    path.write_text('[sweep]\nname = "lq"\nexperiment = "setpoint"\nmetrics = ["rms_joint"]\n'
                    '[experiment]\nt_final = 1.0\n'
                    '[controllers.lqr]\n[controllers.tvlqr]\n'
                    '[parameters.wr]\nvalues = [0.5, 2.0]\n')
    db = str(tmp_path / "s.sqlite")
    run = run_sweep(load_sweep(str(path)), db)
    assert run.computed == 4
    df = read_results(db)
    for law in ("lqr", "tvlqr"):
        for wr in (0.5, 2.0):
            row = df[(df["controller"] == law) & (df["wr"] == wr)]
            one = SETPOINT.replace(t_final=1.0).run(ctl.make(law, SEED, wr=wr), method="rk4",
                                                    control_dt=1e-3)
            np.testing.assert_allclose(row["rms_joint_1"].iloc[0],
                                       one.metrics().rms_joint[0], rtol=1e-9)


# -- the CLI --------------------------------------------------------------------------------------
def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "planarm.cli", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_runs_lqr_and_tvlqr_and_lists_them():
    p = run_cli("run", "setpoint", "--controller", "lqr", "--set", "wr=0.5")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("setpoint / lqr:")
    p = run_cli("run", "circle", "--controller", "tvlqr", "--method", "rk4",
                "--set", "t_final=1.0")
    assert p.returncode == 0, p.stderr
    p = run_cli("run", "--list")
    for name, cls in (("lqr", "LQR"), ("tvlqr", "TVLQR")):
        assert f"  {name:<10} {cls:<24} {ctl.CONTROLLERS[name].spec.formula}" in p.stdout


@pytest.mark.parametrize("args,fragment", [
    (("run", "circle", "--controller", "lqr"),
     "controller 'lqr': expected a set-point reference (planarm.reference.Setpoint), got "
     "Circle; 'tvlqr' follows trajectories"),
    (("run", "setpoint", "--controller", "lqr", "--set", "wr=0"),
     "lqr: wr: expected values > 0, got 0.0 at value"),
    (("run", "setpoint", "--controller", "tvlqr", "--set", "wq=-1"),
     "tvlqr: wq: expected values >= 0.0, got -1.0 at value"),
])
def test_cli_errors_are_one_line(args, fragment):
    p = run_cli(*args)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planarm: error: "), p.stderr
    assert fragment in lines[0]


# -- errors ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw,msg", [
    ({"wq": 1.0, "wqd": 1.0, "wr": 0.0}, "lqr: wr: expected values > 0, got 0.0 at value"),
    ({"wq": 1.0, "wqd": 1.0, "wr": [1.0, -1.0, 1.0]},
     "lqr: wr: expected values > 0, got -1.0 at joint 2"),
    ({"wq": -1.0, "wqd": 1.0}, "lqr: wq: expected values >= 0.0, got -1.0 at value"),
    ({"wq": 1.0, "wqd": np.nan}, "lqr: wqd: expected finite values, got nan at joint"),
    ({"wq": [[1.0]], "wqd": 1.0}, "lqr: wq: expected one number per joint, got shape (1, 1)"),
])
def test_bad_weights(kw, msg):
    if "nan" in msg:
        kw = {"wq": 1.0, "wqd": [1.0, np.nan, 1.0]}
        msg = "lqr: wqd: expected finite values, got nan at joint 2"
    with pytest.raises(ConfigError, match=re.escape(msg)):
        ctl.LQR(**kw)


def test_wrong_number_of_weights_at_simulate_time():
    c = ctl.LQR(wq=[1.0, 2.0], wqd=1.0)
    with pytest.raises(ConfigError, match=re.escape("lqr: wq: expected 3 values (one per "
                                                    "joint), got 2")):
        SETPOINT.run(c)


def test_lqr_refuses_a_trajectory():
    with pytest.raises(ConfigError, match=re.escape(
            "controller 'lqr': expected a set-point reference (planarm.reference.Setpoint), "
            "got Circle; 'tvlqr' follows trajectories")):
        CIRCLE.run("lqr")


def test_an_unweighted_free_joint_is_not_detectable():
    """Without gravity nothing holds a joint: with no weight on its angle the Riccati
    equation has no stabilising solution, and the run says so before it starts."""
    arm = SEED.replace(gravity=0.0)
    c = ctl.LQR(wq=[1.0, 0.0, 1.0], wqd=1.0)
    with pytest.raises(ConfigError, match=re.escape(
            "controller 'lqr' at q_r = [0.785398, 0.523599, -0.523599]: (A, Q) is not "
            "detectable: the mode at 0 1/s (Re >= 0) has no weight in Q")):
        planarm.simulate(arm, c, SETPOINT.reference, 1.0)
    with pytest.raises(ConfigError, match=re.escape(
            "tvlqr: at the reference's end (t = 1 s): (A, Q) is not detectable")):
        planarm.simulate(arm, ctl.TVLQR(wq=[1.0, 0.0, 1.0], wqd=1.0), SETPOINT.reference, 1.0)


def test_an_underdamped_design_is_the_least_damped_lqr():
    """zeta < 1/sqrt(2) cannot be had from an LQR of a double integrator: the rule
    gives wqd = 0, whose damping ratio is 1/sqrt(2)."""
    arm = planarm.PlanarArm([0.7], [3.0], gravity=0.0)
    c = ctl.make("lqr", arm, zeta=0.5, wn=4.0)
    assert c.wqd == 0.0
    M = planarm.mass_matrix(arm, [0.0])[0, 0]
    K = c.design(arm, [0.0]).K
    np.testing.assert_allclose(K, [[16.0 * M, 2 * 2 ** -0.5 * 4.0 * M]], rtol=1e-10)
    assert ctl.make("lqr", SEED, zeta=0.5, wqd=1.0).wqd == 1.0


def test_torque_needs_the_whole_reference():
    for name, cls in (("lqr", "LQR"), ("tvlqr", "TVLQR")):
        with pytest.raises(ConfigError, match=re.escape(
                f"{name}: its gains are designed on the model and the reference when a "
                f"simulation starts; evaluate it in planarm.simulate (or design them with "
                f"{cls}.design)")):
            ctl.make(name, SEED).torque(SEED, 0.0, *([np.zeros(3)] * 5))
