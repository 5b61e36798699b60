"""Tests of :mod:`planarm.learning`: iterative learning control on the compiled loop.

The feedforward law is checked against independent runs (PD, PD + gravity, and a
constant torque applied as the plant's disturbance), the learning update against
its formula recomputed from a trial's result, and the issue's goal on the circle
(plant 20 % heavier, 1 kg payload) as stated: monotone decrease over 10 trials to
below 5 % of the first trial's RMS, and below the adaptive law's.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, filtfilt

import planarm
from planarm.errors import ConfigError
from planarm.learning import (LearnedFeedforward, NormOptimal, ResidualPolicy,
                              closed_loop_model, evaluate_policy, ilc, plot_trials, train_cem)
from planarm.uncertainty import Variation

ARM = planarm.PlanarArm.seed()
CIRCLE = planarm.experiments.get("circle")
SHORT = CIRCLE.replace(t_final=2.0)
HEAVY = Variation(mass_scale=1.2, payload=1.0)


@pytest.fixture(scope="module")
def goal():
    pd = planarm.controllers.make("pd", ARM)
    out = ilc(ARM, pd, CIRCLE, 10, variation=HEAVY)
    ada = CIRCLE.run("adaptive", ARM, variation=HEAVY, method="rk4", control_dt=1e-3)
    return out, ada.metrics().rms_task


def _sim(ctrl, **kw):
    return planarm.simulate(ARM, ctrl, SHORT.reference, 2.0, qd0=SHORT.qd0, method="rk4",
                            control_dt=1e-3, dt_out=1e-3, **kw)


def test_zero_feedforward_is_pd_and_pd_gravity():
    pd = planarm.controllers.make("pd", ARM)
    for ref_law, grav in ((pd, False), (planarm.controllers.make("pdg", ARM), True)):
        a = _sim(ref_law)
        b = _sim(LearnedFeedforward(pd.kp, pd.kd, feedforward=np.zeros((2001, 3)),
                                    gravity=grav))
        np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-12)


def test_constant_feedforward_equals_a_constant_plant_torque():
    # u_ff = c with zero gains is open loop plus c; the plant's constant disturbance
    # adds c on the plant's side of the same loop
    c = np.array([20.0, 8.0, 2.0])
    a = _sim(planarm.controllers.OpenLoop(), variation=Variation(dist_constant=c))
    b = _sim(LearnedFeedforward(0.0, 0.0, feedforward=np.tile(c, (2001, 1))))
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.tau, c + 0.0 * b.tau, rtol=0, atol=0)


def test_table_is_sampled_per_tick():
    # a feedforward that differs at every tick: the torque at tick k is sample k
    u = np.zeros((2001, 3))
    u[:, 2] = np.sin(np.arange(2001) * 0.37)
    b = _sim(LearnedFeedforward(0.0, 0.0, feedforward=u))
    np.testing.assert_allclose(b.tau[:, 2], u[:, 2], rtol=0, atol=1e-12)


@pytest.mark.parametrize("update", ["pd", "model", "inverse"])
def test_update_follows_its_formula(update):
    pd = planarm.controllers.make("pd", ARM)
    out = ilc(ARM, pd, SHORT, 1, update=update, learning_gain=0.5, lead=2, q_cutoff=15.0)
    r = out.results[0]
    e, ed = r.q_ref - r.q, r.qd_ref - r.qd
    du = pd.kp * e + pd.kd * ed
    if update == "model":
        M = planarm.mass_matrix(ARM, r.q_ref)
        du = du + np.einsum("kij,kj->ki", M, np.gradient(ed, 1e-3, axis=0))
    if update == "inverse":   # ID by the Euler-Lagrange pieces M, C, G, not by RNEA
        qddr = SHORT.reference.evaluate(ARM, r.t)[2]
        qdd = np.gradient(r.qd, 1e-3, axis=0)

        def ID(q, qd, qdd):
            return (np.einsum("kij,kj->ki", planarm.mass_matrix(ARM, q), qdd)
                    + np.einsum("kij,kj->ki", planarm.coriolis_matrix(ARM, q, qd), qd)
                    + planarm.gravity_vector(ARM, q))

        du = du + ID(r.q_ref, r.qd_ref, qddr) - ID(r.q, r.qd, qdd)
    du = np.vstack([du[2:], du[-1:], du[-1:]])
    b, a = butter(2, 15.0 / 500.0)
    np.testing.assert_allclose(out.feedforward, filtfilt(b, a, 0.5 * du, axis=0),
                               rtol=1e-12, atol=1e-12)
    assert out.settings["update"] == update


def _lifted(A, B):
    """The lifted model dq = P du of x_{k+1} = A_k x_k + B_k du_k, x_0 = 0, built by
    products of the matrices (rows: dq_1..dq_{N-1}, columns: du_0..du_{N-2})."""
    N, m, n = B.shape
    P = np.zeros(((N - 1) * n, (N - 1) * n))
    for j in range(N - 1):
        X = B[j]
        for i in range(j + 1, N):
            P[(i - 1) * n:i * n, j * n:(j + 1) * n] = X[:n]
            if i < N - 1:
                X = A[i] @ X
    return P


@pytest.mark.parametrize("law, grav", [("pd", False), ("pdg", True)])
def test_closed_loop_model_predicts_the_digital_loop(law, grav):
    # along the circle, followed by its inverse-dynamics feedforward from its own start,
    # the response of planarm.simulate's loop to a small change of the feedforward is
    # the linear model's, to first order
    ctrl = planarm.controllers.make(law, ARM)
    t = np.arange(501) * 1e-3
    q, qd, qdd = CIRCLE.reference.evaluate(ARM, t)
    u = planarm.inverse_dynamics(ARM, q, qd, qdd)
    if grav:
        u = u - planarm.gravity_vector(ARM, q)
    kp, kd = np.broadcast_to(ctrl.kp, (3,)), np.broadcast_to(ctrl.kd, (3,))
    lq = NormOptimal(*closed_loop_model(ARM, q, qd, qdd, kp, kd, gravity=grav), 1e-6)
    du = 0.5 * np.cumsum(np.random.default_rng(0).standard_normal((501, 3)), axis=0)

    def run(ff):
        return planarm.simulate(ARM, LearnedFeedforward(ctrl.kp, ctrl.kd, feedforward=ff,
                                                        gravity=grav), CIRCLE.reference,
                                0.5, qd0=qd[0], method="rk4", control_dt=1e-3, dt_out=1e-3).q

    base = run(u)
    assert np.abs(base - q).max() < 1e-4       # the linearisation's trajectory
    eps = 1e-3
    dq = (run(u + eps * du) - base) / eps
    pred = lq.response(du)
    assert np.abs(pred).max() > 0.1
    np.testing.assert_allclose(dq, pred, rtol=0, atol=2e-5 * np.abs(pred).max())
    if grav:   # the gravity feedback's own stiffness is in the model: without it, not
        A, B = closed_loop_model(ARM, q, qd, qdd, kp, kd, gravity=False)
        assert np.abs(NormOptimal(A, B, 1e-6).response(du) - dq).max() > 1e-3


def test_norm_optimal_is_the_lifted_least_squares():
    # the Riccati solution equals (P^T P + r I)^-1 P^T y of the lifted model
    t = np.arange(121) * 1e-3
    q, qd, qdd = CIRCLE.reference.evaluate(ARM, t)
    pd = planarm.controllers.make("pd", ARM)
    A, B = closed_loop_model(ARM, q, qd, qdd, pd.kp, pd.kd)
    y = np.random.default_rng(1).standard_normal((121, 3)) * 1e-2
    P = _lifted(A, B)
    for r in (1e-6, 1e-3):
        du = NormOptimal(A, B, r).solve(y)
        ls = np.linalg.solve(P.T @ P + r * np.eye(P.shape[1]), P.T @ y[1:].ravel())
        np.testing.assert_allclose(du[:-1].ravel(), ls, rtol=1e-7, atol=1e-9 * np.abs(ls).max())
        assert np.all(du[-1] == 0.0)
        np.testing.assert_allclose(NormOptimal(A, B, r).response(du)[1:].ravel(), P @ ls,
                                   rtol=1e-7, atol=1e-12)


def test_norm_optimal_bad_model():
    A, B = np.zeros((5, 6, 6)), np.zeros((5, 6, 3))
    with pytest.raises(ConfigError, match=r"B: expected shape \(N, 2n, n\) with N >= 2, got "
                                          r"shape \(5, 6, 2\)"):
        NormOptimal(A, np.zeros((5, 6, 2)), 1e-6)
    with pytest.raises(ConfigError, match=r"A: expected shape \(5, 6, 6\) \(B's N and 2n\), "
                                          r"got shape \(4, 6, 6\)"):
        NormOptimal(A[:4], B, 1e-6)
    with pytest.raises(ConfigError, match="input_weight: expected a value > 0, got -1.0"):
        NormOptimal(A, B, -1.0)


def test_norm_optimal_update_follows_its_formula():
    # two trials of the default update, recomputed from the trials' results with the
    # lifted least squares LS(y) = (P^T P + r I)^-1 P^T y: after trial j,
    # du_j = d_j + C_j + c_j, c_j = LS(e_j - P (d_j + C_j)), C_{j+1} = C_j + gamma c_j,
    # u_{j+1} = u_j + gamma du_j, with d_j the inverse-model step (shifted a tick);
    # no Q-filter
    pd = planarm.controllers.make("pd", ARM)
    g, w = 0.7, 1e-4
    out = ilc(ARM, pd, SHORT, 2, t_final=0.12, learning_gain=g, input_weight=w,
              variation=HEAVY)
    qddr = SHORT.reference.evaluate(ARM, out.results[0].t)[2]
    r0 = out.results[0]
    P = _lifted(*closed_loop_model(ARM, r0.q_ref, r0.qd_ref, qddr, pd.kp, pd.kd))

    def LS(y):
        c = np.linalg.solve(P.T @ P + w * np.eye(P.shape[1]), P.T @ y[1:].ravel())
        return np.vstack([c.reshape(-1, 3), np.zeros((1, 3))])

    def Pu(du):
        return np.vstack([np.zeros((1, 3)), (P @ du[:-1].ravel()).reshape(-1, 3)])

    u, C = np.zeros((121, 3)), np.zeros((121, 3))
    for r in out.results:
        e = r.q_ref - r.q
        d = (pd.kp * e + pd.kd * (r.qd_ref - r.qd)
             + planarm.inverse_dynamics(ARM, r.q_ref, r.qd_ref, qddr)
             - planarm.inverse_dynamics(ARM, r.q, r.qd, np.gradient(r.qd, 1e-3, axis=0)))
        d = np.vstack([d[1:], d[-1:]]) + C
        c = LS(e - Pu(d))
        u, C = u + g * (d + c), C + g * c
    np.testing.assert_allclose(out.feedforward, u, rtol=1e-7, atol=1e-9 * np.abs(u).max())
    assert np.abs(C).max() > 0.1    # the corrections carried to trial 3 are not nothing
    assert out.settings["update"] == "norm-optimal"
    assert out.settings["q_filter"] == "no Q-filter" and out.settings["input_weight"] == w


def test_goal_monotone_below_five_percent(goal):
    out, _ = goal
    r = out.rms_task
    assert len(out.results) == 10 and r.shape == (10,)
    assert np.all(np.diff(r) < 0), r
    assert r[-1] < 0.05 * r[0], r


def test_goal_below_adaptive(goal):
    # the adaptive law measured here, on the same plant and digital loop
    out, ada = goal
    assert out.settings["update"] == "norm-optimal"
    assert out.rms_task[-1] < ada, (out.rms_task, ada)


def test_plot_trials(goal):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    out, ada = goal
    fig = plot_trials(out, compare={"adaptive": ada})
    assert isinstance(fig, Figure)
    line = fig.axes[0].lines[0]
    np.testing.assert_array_equal(line.get_ydata(), out.rms_task)


@pytest.mark.parametrize("kw, msg", [
    (dict(trials=0), "trials: expected an integer >= 1, got 0"),
    (dict(update="p"), "update: expected one of 'norm-optimal', 'pd', 'model', 'inverse', "
                       "got 'p'"),
    (dict(input_weight=0.0), "input_weight: expected a value > 0, got 0.0"),
    (dict(learning_gain=-1.0), "learning_gain: expected a value > 0, got -1.0"),
    (dict(q_cutoff=500.0), "q_cutoff: expected a cut-off below the Nyquist frequency 500 Hz"),
    (dict(lead=-1), "lead: expected an integer >= 0, got -1"),
    (dict(control_dt=0.003), "control_dt: expected t_final (2 s) to be a whole number"),
])
def test_bad_settings(kw, msg):
    pd = planarm.controllers.make("pd", ARM)
    kw = dict(trials=1) | kw
    trials = kw.pop("trials")
    with pytest.raises(ConfigError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        ilc(ARM, pd, SHORT, trials, **kw)


def test_bad_controller_and_reference():
    with pytest.raises(ConfigError, match="controller: expected the feedback law PD or "
                                          "PDGravity .*got ComputedTorque"):
        ilc(ARM, planarm.controllers.make("ctc", ARM), SHORT, 1)
    with pytest.raises(ConfigError, match="t_final: required when reference is a Reference"):
        ilc(ARM, planarm.controllers.make("pd", ARM), SHORT.reference, 1)
    with pytest.raises(ConfigError, match="reference: expected a planarm.reference.Reference "
                                          "or an Experiment, got str"):
        ilc(ARM, planarm.controllers.make("pd", ARM), "circle", 1)
    with pytest.raises(ConfigError, match="feedforward: expected 3 columns"):
        _sim(LearnedFeedforward(1.0, 1.0, feedforward=np.zeros((10, 2))))


EXE = Path(sys.executable).with_name("planarm")


def test_cli_ilc_json_equals_library():
    import json

    p = subprocess.run([str(EXE), "run", "circle", "--controller", "pd", "--ilc", "2",
                        "--set", "t_final=2", "--json"], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    out = ilc(ARM, planarm.controllers.make("pd", ARM), SHORT, 2)
    np.testing.assert_allclose(data["ilc"]["rms_task"], out.rms_task, rtol=1e-12)
    assert data["ilc"]["rms_task"][1] < data["ilc"]["rms_task"][0]


@pytest.mark.parametrize("args, msg", [
    (["--controller", "ctc", "--ilc", "2"], "planarm: error: controller: expected the feedback "
                                             "law PD or PDGravity"),
    (["--controller", "pd", "--ilc", "0"], "planarm: error: --ilc: expected a number of trials "
                                            ">= 1, got 0"),
    (["--controller", "pd", "--ilc", "2", "--method", "rk4"], "planarm: error: --ilc: runs "
                                                               "digital control"),
])
def test_cli_ilc_errors(args, msg):
    p = subprocess.run([str(EXE), "run", "circle", *args, "--set", "t_final=1"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [p.stderr.strip()]
    assert p.stderr.startswith(msg), p.stderr


def test_docs_python_blocks_run():
    """docs/learning-control.md: its Python blocks, in order, as one script."""
    import re

    import matplotlib
    matplotlib.use("Agg")
    pytest.importorskip("gymnasium")
    text = (Path(__file__).resolve().parents[1] / "docs" / "learning-control.md").read_text()
    fence = re.compile(r"(?:^|\n)(<!--\s*not-run:[^\n]*-->\n)?```python\n(.*?)```", re.S)
    found = fence.findall(text)
    assert len(found) == 3 and [bool(m) for m, _ in found] == [False, False, True]
    blocks = [code for marker, code in found if not marker]   # the training is not run
    ns: dict = {}
    exec(compile("\n".join(blocks), "learning-control.md", "exec"), ns)
    np.testing.assert_allclose(ns["out"].rms_task[[0, -1]], [1.210, 0.003567], rtol=2e-3)


# -- a policy learned on Track-v0 ----------------------------------------------------------
PAYLOAD = Variation(payload=1.0)


def test_zero_residual_is_computed_torque():
    # W = 0: the policy's numpy computed torque in the environment equals the compiled
    # "ctc" law in planarm.simulate's digital-control loop, tick for tick
    pytest.importorskip("gymnasium")
    pol = ResidualPolicy(ARM, steps=2000)
    ev = evaluate_policy(pol, variation=HEAVY)
    ref = SHORT.run("ctc", ARM, variation=HEAVY, method="rk4", control_dt=1e-3, dt_out=1e-3)
    d = np.linalg.norm(ref.x[:, :2] - ref.x_ref[:, :2], axis=1)
    np.testing.assert_allclose(ev["t"], ref.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ev["distance"], d, rtol=0, atol=1e-9)
    assert ev["rms_task"] == pytest.approx(ref.metrics().rms_task, rel=1e-9)


def test_residual_features_represent_a_gravity_error():
    # the payload's gravity error is linear in cos/sin of the absolute angles: a least
    # squares fit on the features leaves nothing (what makes W able to learn it)
    pol = ResidualPolicy(ARM, steps=10)
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (200, 3))
    dG = planarm.gravity_vector(PAYLOAD.plant(ARM), q) - planarm.gravity_vector(ARM, q)
    obs = np.zeros((200, 17))
    obs[:, :3], obs[:, 3:6] = np.cos(q), np.sin(q)
    F = pol.features(obs)
    W, *_ = np.linalg.lstsq(F, dG, rcond=None)
    np.testing.assert_allclose(F @ W, dG, rtol=0, atol=1e-10)
    theta = np.zeros((200, 24))
    theta[:, :18] = (W.T / pol.scale).ravel()
    tau = pol(obs, 0, theta) - pol(obs, 0, np.zeros((200, 24)))
    np.testing.assert_allclose(tau, dG, rtol=0, atol=1e-10)
    # k_e, k_ed: a stiffness and a damping per joint, on the observed errors
    obs[:, 9:12], obs[:, 12:15] = 0.1, -0.2
    theta = np.zeros((200, 24))
    theta[:, 18:21], theta[:, 21:] = [1.0, 2.0, 3.0], 0.5
    tau = pol(obs, 0, theta) - pol(obs, 0, np.zeros((200, 24)))
    np.testing.assert_allclose(tau, np.tile(pol.scale * (0.1 * np.array([1.0, 2.0, 3.0])
                                                         - 0.1), (200, 1)), atol=1e-12)


@pytest.fixture(scope="module")
def small_cem():
    pytest.importorskip("gymnasium")
    pol = ResidualPolicy(ARM, steps=300)
    kw = dict(iterations=4, population=8, steps=300, variation=PAYLOAD)
    return pol, kw, train_cem(pol, seed=1, **kw)


def test_train_cem_improves_the_return(small_cem):
    pol, kw, out = small_cem
    assert out.returns.shape == (5,) and out.elite_returns.shape == (4,)
    assert out.returns[-1] > out.returns[0], out.returns
    # the returns are the episodes' summed rewards: recomputed for the learned mean
    ev = evaluate_policy(pol, out.theta, steps=300, variation=PAYLOAD)
    assert out.returns[-1] == pytest.approx(-ev["distance"][1:].sum(), rel=1e-12)
    assert ev["rms_task"] < evaluate_policy(pol, steps=300, variation=PAYLOAD)["rms_task"]


def test_train_cem_is_reproducible_from_the_seed(small_cem):
    pol, kw, out = small_cem
    again = train_cem(pol, seed=1, **kw)
    np.testing.assert_array_equal(again.theta, out.theta)
    np.testing.assert_array_equal(again.returns, out.returns)
    other = train_cem(pol, seed=2, **kw)
    assert not np.array_equal(other.theta, out.theta)


def test_cem_plot_and_dict(small_cem):
    import matplotlib
    matplotlib.use("Agg")

    _, _, out = small_cem
    fig = out.plot()
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), out.returns)
    d = out.to_dict()
    assert d["returns"] == out.returns.tolist() and d["settings"]["method"] == "cross-entropy"


def test_train_cem_bad_settings():
    pytest.importorskip("gymnasium")
    pol = ResidualPolicy(ARM, steps=50)
    cases = [
        (dict(policy="ctc"), "policy: expected a planarm.learning.ResidualPolicy, got str"),
        (dict(elite=1.5), r"elite: expected a fraction of the population in \(0, 1\], got 1.5"),
        (dict(population=1), "population: expected an integer >= 2, got 1"),
        (dict(steps=51), "steps: expected at most the policy's 50 tabulated ticks, got 51"),
        (dict(theta0=np.zeros(5)), r"theta0: expected 24 finite parameters, got shape \(5,\)"),
        (dict(sigma=0.0), "sigma: expected a value > 0, got 0.0"),
        (dict(variation={"payload": 1}), "variation: expected a planarm.uncertainty.Variation"),
    ]
    for kw, msg in cases:
        kw = dict(policy=pol, steps=50, iterations=1, population=4) | kw
        with pytest.raises(ConfigError, match=msg):
            train_cem(kw.pop("policy"), **kw)
    with pytest.raises(ConfigError, match=r"obs: expected Track observations of shape "
                                          r"\(B, 17\), got shape \(2, 13\)"):
        pol(np.zeros((2, 13)), 0, np.zeros((2, 24)))
    with pytest.raises(ConfigError, match=r"theta: expected parameters of shape \(2, 24\) "
                                          r"\(one row per observation\), got shape \(24,\)"):
        pol(np.zeros((2, 17)), 0, np.zeros(24))
    with pytest.raises(ConfigError, match="reference: expected a planarm.reference.Reference"):
        ResidualPolicy(ARM, reference="circle")


def test_ppo_example_compiles_without_stable_baselines3():
    # examples/train_ppo.py is not run in CI (stable-baselines3 and PyTorch are the
    # optional extra 'rl'); it must at least compile, and import without them
    import importlib.util
    import py_compile

    path = Path(__file__).resolve().parents[1] / "examples" / "train_ppo.py"
    py_compile.compile(str(path), doraise=True)
    spec = importlib.util.spec_from_file_location("train_ppo", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert callable(mod.make_vec_env) and callable(mod.main)


def test_evaluate_policy_noise_follows_the_seed():
    # observation noise reaches the policy (through Track-v0's seeded resets): the
    # same seed gives the same run, another seed another; t = 0 is the true start
    pytest.importorskip("gymnasium")
    pol = ResidualPolicy(ARM, steps=200)
    noisy = Variation(payload=1.0, noise_q=1e-3, noise_qd=1e-2)
    a, b = (evaluate_policy(pol, steps=200, variation=noisy, seed=s) for s in (3, 3))
    c = evaluate_policy(pol, steps=200, variation=noisy, seed=4)
    np.testing.assert_array_equal(a["distance"], b["distance"])
    assert not np.array_equal(a["distance"], c["distance"])
    assert a["distance"][0] == 0.0 == c["distance"][0]
