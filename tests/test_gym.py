"""Tests of :mod:`planarm.gym`: Gymnasium's checker, the plant against
``planarm.simulate``, the vector environment against single environments step for
step, seeding, torque limits, noise and the error messages."""

from __future__ import annotations

import re

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import planarm  # noqa: E402
import planarm.gym as pg  # noqa: E402
from planarm.errors import ConfigError  # noqa: E402
from planarm.uncertainty import Variation  # noqa: E402

NOISY = Variation(mass_scale=1.2, payload=0.5, viscous=0.3, dist_amplitude=2.0,
                  noise_q=1e-3, noise_qd=1e-2, seed=3)


@pytest.mark.parametrize("name", ["planarm/Reach-v0", "planarm/Track-v0"])
def test_check_env(name):
    env = gym.make(name)
    check_env(env.unwrapped, skip_render_check=True)
    check_env(gym.make(name, variation=NOISY, torque_limit=[50, 30, 10]).unwrapped,
              skip_render_check=True)


ARM2 = planarm.PlanarArm([1.0, 0.7], [1.5, 1.0])
ARM4 = planarm.PlanarArm([0.8, 0.7, 0.5, 0.3], [2.0, 1.5, 1.0, 0.5])


def _open_loop_against_simulate(arm, steps, seed, **kw):
    """The states (steps, 2n) of a ReachEnv under zero torque from its reset, and
    simulate's open loop from the same start with the same settings (its Result)."""
    n = arm.n
    env = pg.ReachEnv(arm, **kw)
    env.reset(seed=seed)
    q0 = env._b.X[0, :n].copy()
    xs = []
    for _ in range(steps):
        env.step(np.zeros(n))
        xs.append(env._b.X[0].copy())
    ref = planarm.simulate(arm, planarm.controllers.OpenLoop(), planarm.reference.Hold(q0),
                           steps * 1e-3, q0=q0, method="rk4", control_dt=1e-3, dt_out=1e-3,
                           **kw)
    return np.array(xs), ref


@pytest.mark.parametrize("arm", [planarm.PlanarArm.seed(), ARM2, ARM4],
                         ids=["3 links", "2 links", "4 links"])
@pytest.mark.parametrize("variation", [None, Variation(dist_amplitude=3.0, viscous=0.2)])
@pytest.mark.parametrize("substeps", [1, 2])
def test_plant_equals_simulate(arm, variation, substeps):
    # zero torque from a random start at rest: the digital-control loop's open loop; for
    # three links the environments take that loop's own step: bit for bit
    n = arm.n
    qs, ref = _open_loop_against_simulate(arm, 300, 5, variation=variation, substeps=substeps)
    if n == 3:
        np.testing.assert_array_equal(qs[:, :n], ref.q[1:])
        np.testing.assert_array_equal(qs[:, n:], ref.qd[1:])
    else:
        np.testing.assert_allclose(qs[:, :n], ref.q[1:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(qs[:, n:], ref.qd[1:], rtol=0, atol=1e-8)


@pytest.mark.parametrize("cls, vcls", [(pg.ReachEnv, pg.VectorReach),
                                       (pg.TrackEnv, pg.VectorTrack)])
@pytest.mark.parametrize("variation", [None, NOISY])
def test_vector_equals_single_envs(cls, vcls, variation):
    N, steps = 5, 40
    kw = dict(variation=variation, max_steps=7, torque_limit=40.0)   # autoresets happen
    venv = vcls(N, **kw)
    envs = [cls(**kw) for _ in range(N)]
    vo, _ = venv.reset(seed=11)
    so = np.array([e.reset(seed=11 + i)[0] for i, e in enumerate(envs)])
    np.testing.assert_allclose(vo, so, rtol=0, atol=1e-12)
    rng = np.random.default_rng(0)
    done = np.zeros(N, bool)
    resets = 0
    for _ in range(steps):
        a = rng.uniform(-60, 60, (N, 3))
        vo, vr, vt, vtr, _ = venv.step(a)
        for i, e in enumerate(envs):
            if done[i]:   # NEXT_STEP autoreset, as SyncVectorEnv does it
                o, _ = e.reset()
                r, t, tr = 0.0, False, False
                resets += 1
            else:
                o, r, t, tr, _ = e.step(a[i])
            np.testing.assert_allclose(vo[i], o, rtol=0, atol=1e-12)
            assert vr[i] == pytest.approx(r, abs=1e-12)
            assert (vt[i], vtr[i]) == (t, tr)
            done[i] = t or tr
    assert resets > 0


def test_make_vec_and_sync_vector_env_agree():
    v = gym.make_vec("planarm/Reach-v0", num_envs=3, vectorization_mode="vector_entry_point")
    s = gym.vector.SyncVectorEnv([lambda: gym.make("planarm/Reach-v0",
                                                   disable_env_checker=True)] * 3)
    np.testing.assert_allclose(v.reset(seed=2)[0], s.reset(seed=2)[0], rtol=0, atol=1e-12)
    a = np.full((3, 3), 5.0)
    for _ in range(10):
        np.testing.assert_allclose(v.step(a)[0], s.step(a)[0], rtol=0, atol=1e-12)


def test_seed_reproducible():
    def run(seed):
        env = gym.make("planarm/Track-v0", variation=NOISY)
        out = [env.reset(seed=seed)[0]]
        out += [env.step(np.full(3, 4.0))[0] for _ in range(20)]
        return np.array(out)

    np.testing.assert_array_equal(run(4), run(4))
    assert not np.allclose(run(4), run(5))
    r1, r2 = gym.make("planarm/Reach-v0"), gym.make("planarm/Reach-v0")
    assert not np.allclose(r1.reset(seed=1)[0], r2.reset(seed=2)[0])


def test_torque_limit_clips():
    a, b = pg.ReachEnv(torque_limit=10.0), pg.ReachEnv(torque_limit=10.0)
    a.reset(seed=0), b.reset(seed=0)
    oa = a.step(np.array([1e3, -1e3, 10.0]))[0]
    ob = b.step(np.array([10.0, -10.0, 10.0]))[0]
    np.testing.assert_array_equal(oa, ob)
    assert a.action_space.high.tolist() == [10.0] * 3
    assert np.all(np.isinf(pg.ReachEnv(torque_limit=None).action_space.high))


def test_reward_is_distance_and_effort():
    env = pg.ReachEnv(ctrl_cost=1e-3)
    obs, info = env.reset(seed=9)
    tau = np.array([3.0, -2.0, 1.0])
    obs, r, *_ , inf = env.step(tau)
    q = env._b.X[0, :3]
    p = planarm.fk(planarm.PlanarArm.seed(), q)[:2]
    d = np.linalg.norm(p - info["target"])
    assert inf["distance"] == pytest.approx(d, abs=1e-12)
    assert r == pytest.approx(-d - 1e-3 * tau @ tau, abs=1e-12)
    np.testing.assert_allclose(obs[9:11], p - info["target"], atol=1e-12)


def test_wrong_actions_and_settings():
    env = pg.ReachEnv()
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action: expected joint torques of shape \(3,\) "
                                          r"\[N m\], got shape \(2,\)"):
        env.step(np.zeros(2))
    with pytest.raises(ConfigError, match="action: expected finite torques"):
        env.step(np.array([np.nan, 0, 0]))
    for bad, got in (("abc", "'abc'"), (["a", "b", "c"], "'a' at index [0]"),
                     ([1j, 0, 0], "1j (a complex number) at index [0]")):   # were ValueErrors
        with pytest.raises(ConfigError, match=re.escape(f"action: expected joint torques of "
                                                        f"shape (3,) [N m], got {got}")):
            env.step(bad)
    with pytest.raises(ConfigError, match=r"^reference: expected a planarm\.reference\."
                                          r"Reference, got int$"):   # was an AttributeError
        pg.TrackEnv(reference=3)
    venv = pg.VectorReach(4)
    venv.reset(seed=0)
    with pytest.raises(ConfigError, match=r"shape \(4, 3\) \[N m\], got shape \(3,\)"):
        venv.step(np.zeros(3))
    with pytest.raises(ConfigError, match="seed: expected one int or 4"):
        venv.reset(seed=[1, 2])
    with pytest.raises(ConfigError, match="torque_limit: expected values > 0"):
        pg.ReachEnv(torque_limit=-1.0)
    with pytest.raises(ConfigError, match="variation: expected a planarm.uncertainty.Variation"):
        pg.ReachEnv(variation={"payload": 1})
    with pytest.raises(ConfigError, match="num_envs: expected an integer >= 1, got 0"):
        pg.VectorReach(0)
    # an episode of more steps than int64 counts (was: an empty reference table, read
    # out of bounds by the compiled step) or than a table of 1 GiB holds (a MemoryError)
    with pytest.raises(ConfigError, match=r"^max_steps: expected an integer from 1 to 2\*\*53, "
                                          r"got 9223372036854775808$"):
        pg.TrackEnv(max_steps=2 ** 63)
    with pytest.raises(ConfigError, match=r"^max_steps: expected an integer from 1 to 2\*\*53"):
        pg.VectorReach(2, max_steps=2 ** 64)
    with pytest.raises(ConfigError, match=r"^max_steps: Track tabulates its reference at every "
                                          r"step, and 10,000,000,000 steps need 596 GiB; "
                                          r"expected at most 16,777,215 steps \(1 GiB\)$"):
        pg.VectorTrack(2, max_steps=10 ** 10)


def test_bench_gym_quick_runs_and_prints_ratios():
    import re
    import subprocess
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_gym.py"
    p = subprocess.run([sys.executable, str(bench), "--quick"], capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert re.search(r"^planarm VectorReach\(256\), one call/step: +[\d,]+ env steps/s$", out,
                     re.M), out
    assert re.search(r"goal >= 1,000,000 env steps/s for 256 environments: (met|NOT met)$",
                     out, re.M), out
    assert (re.search(r"^ratio vector \(planarm / Reacher-v5\): +[\d.]+x", out, re.M)
            or "Reacher-v5 anchor skipped" in out), out


@pytest.mark.parametrize("variation", [None, NOISY])
def test_reset_mask_resets_only_those_envs(variation):
    # Gymnasium's partial reset: the masked environments reset (their rngs going on),
    # the others keep their state; afterwards every row still equals its single env
    N = 4
    venv = pg.VectorReach(N, variation=variation)
    envs = [pg.ReachEnv(variation=variation) for _ in range(N)]
    venv.reset(seed=3)
    for i, e in enumerate(envs):
        e.reset(seed=3 + i)
    a = np.random.default_rng(1).uniform(-30, 30, (6, N, 3))
    for k in range(3):
        vo = venv.step(a[k])[0]
        so = np.array([e.step(a[k, i])[0] for i, e in enumerate(envs)])
    mask = np.array([True, False, True, False])
    vo2, info = venv.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(vo2[~mask], vo[~mask])
    for i in np.flatnonzero(mask):
        so[i] = envs[i].reset()[0]
    np.testing.assert_allclose(vo2, so, rtol=0, atol=1e-12)
    for k in range(3, 6):
        vo = venv.step(a[k])[0]
        so = np.array([e.step(a[k, i])[0] for i, e in enumerate(envs)])
        np.testing.assert_allclose(vo, so, rtol=0, atol=1e-12)


def test_reset_mask_errors():
    venv = pg.VectorReach(3)
    with pytest.raises(ConfigError, match=r"options\['reset_mask'\]: expected a bool array of "
                                          r"shape \(3,\), got int64 of shape \(3,\)"):
        venv.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ConfigError, match="options: expected only the key 'reset_mask', got "
                                          "'mask'"):
        venv.reset(options={"mask": np.ones(3, bool)})


def _ppo_example():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "train_ppo.py"
    spec = importlib.util.spec_from_file_location("train_ppo", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)   # stable-baselines3 is imported only by its functions
    return mod


def test_ppo_example_same_step_reset_equals_single_envs():
    # examples/train_ppo.py's adapter to stable-baselines3's VecEnv semantics: an
    # ended episode's next first observation in the same step, its last observation
    # in infos[i]["terminal_observation"]; actions in [-1, 1] scaled to the limits
    mod = _ppo_example()
    N, lim = 3, 40.0
    ad = mod.SameStepReset(pg.VectorReach(N, torque_limit=lim, max_steps=5))
    envs = [pg.ReachEnv(torque_limit=lim, max_steps=5) for _ in range(N)]
    o = ad.reset(seed=7)
    np.testing.assert_allclose(o, [e.reset(seed=7 + i)[0] for i, e in enumerate(envs)],
                               rtol=0, atol=1e-12)
    rng = np.random.default_rng(2)
    ends = 0
    for _ in range(12):
        a = rng.uniform(-1.5, 1.5, (N, 3))
        o, r, done, infos = ad.step(a)
        for i, e in enumerate(envs):
            so, sr, st, str_, _ = e.step(np.clip(a[i], -1, 1) * lim)
            assert r[i] == pytest.approx(sr, abs=1e-12) and done[i] == (st or str_)
            if done[i]:
                ends += 1
                np.testing.assert_allclose(infos[i]["terminal_observation"], so, atol=1e-12)
                assert infos[i]["TimeLimit.truncated"] == (str_ and not st)
                so = e.reset()[0]
            np.testing.assert_allclose(o[i], so, rtol=0, atol=1e-12)
    assert ends >= N
    with pytest.raises(ValueError, match="SameStepReset: expected finite torque limits"):
        mod.SameStepReset(pg.VectorReach(2, torque_limit=None))


@pytest.mark.parametrize("task", ["reach", "track"])
def test_fused_reward_and_observation_equal_the_separate_kernels(task):
    # kg.tick's one-pass rewards and observations (joint angles' cosines and sines
    # by angle differences) against kg.rewards + kg.observe_many, on random states
    from planarm._kernels import gym as kg

    env = pg.VectorReach(64) if task == "reach" else pg.VectorTrack(64, max_steps=50)
    env.reset(seed=1)
    T, b = env._t, env._b
    rng = np.random.default_rng(4)
    X = np.hstack([rng.uniform(-7, 7, (64, 3)), rng.uniform(-5, 5, (64, 3))])
    A = rng.uniform(-80, 80, (64, 3))
    k = rng.integers(0, 60, 64)
    ok = rng.uniform(size=64) > 0.1
    outs = []
    for fused in (True, False):
        r, d, o = np.zeros(64), np.zeros(64), np.zeros((64, T.obs_dim))
        term, trunc = np.zeros(64, bool), np.zeros(64, bool)
        if fused:
            kg._reward_observe(T.code, T.L, X, A, b.target, k, T.qr, T.qdr, T.pr, T.max_steps,
                               1e-3, ok, r, term, trunc, d, o)
        else:
            kg.rewards(T.code, T.L, X, A, b.target, k, T.pr, T.max_steps, 1e-3, ok, r, term,
                       trunc, d)
            kg.observe_many(T.code, T.L, X, np.zeros((64, 3)), np.zeros((64, 3)), b.target, k,
                            T.qr, T.qdr, T.pr, np.arange(64), o)
            o[~ok] = 0.0
        outs.append((r, d, o, term, trunc))
    for a, c in zip(*outs):
        np.testing.assert_allclose(a, c, rtol=0, atol=1e-12)


LIMITED = planarm.PlanarArm.seed().replace(q_min=[-0.5, -0.6, -0.7], q_max=[0.5, 0.6, 0.7],
                                           tau_max=[50.0, 30.0, np.inf])


@pytest.mark.parametrize("joint_stops", [True, False])
def test_joint_stops_equal_simulate(joint_stops):
    # zero torque from a random start within the limits: gravity swings the arm into its
    # stops, which the environment's plant models as simulate's do (or, with
    # joint_stops=False, ignores as simulate does)
    qs, ref = _open_loop_against_simulate(LIMITED, 500, 2, joint_stops=joint_stops)
    np.testing.assert_array_equal(qs[:, :3], ref.q[1:])   # the same step: bit for bit
    np.testing.assert_array_equal(qs[:, 3:], ref.qd[1:])
    if joint_stops:   # it did reach a stop, and stayed near it
        assert ref.limit_events and np.all(qs[:, 0] > -0.5 - 0.05)
    else:
        assert qs[-1, 0] < -0.5 - 0.3   # through the limit, as without stops
    # the general step (four links) with stops, to rounding
    arm4 = ARM4.replace(q_min=[-0.5] * 4, q_max=[0.5] * 4)
    qs, ref = _open_loop_against_simulate(arm4, 300, 2, joint_stops=joint_stops)
    np.testing.assert_allclose(qs[:, :4], ref.q[1:], rtol=0, atol=1e-9)


def test_torque_limit_defaults_to_the_arms():
    assert pg.ReachEnv(LIMITED).action_space.high.tolist() == [50.0, 30.0, 100.0]
    assert pg.ReachEnv().action_space.high.tolist() == [100.0] * 3   # no tau_max: 100
    assert pg.VectorTrack(2, LIMITED.without_limits().replace(tau_max=[20, 20, 20])
                          ).single_action_space.high.tolist() == [20.0] * 3
    # given, it is the limit (as simulate's torque_limit); None is simulate's default,
    # the arm's tau_max alone (unbounded where it has none)
    assert pg.ReachEnv(LIMITED, torque_limit=80.0).action_space.high.tolist() == [80.0] * 3
    assert pg.ReachEnv(LIMITED, torque_limit=None).action_space.high.tolist() == [50, 30, np.inf]
    with pytest.raises(ConfigError, match=r"torque_limit: expected 'arm' .* got 'tau_max'"):
        pg.ReachEnv(torque_limit="tau_max")


def test_reach_starts_and_targets_within_the_limits():
    env, free = pg.ReachEnv(LIMITED), pg.ReachEnv(LIMITED.without_limits())
    lo, hi = LIMITED.q_min, LIMITED.q_max
    starts, targets = [], []
    for seed in range(200):
        obs, info = env.reset(seed=seed)
        starts.append(env._b.X[0, :3].copy())
        targets.append(info["target"])
        # without limits: the same draws as before limits were honoured
        free.reset(seed=seed)
        assert np.all(np.abs(free._b.X[0, :3]) <= np.pi)
    starts, targets = np.array(starts), np.array(targets)
    assert np.all((starts >= lo) & (starts <= hi))
    assert np.all(starts.min(axis=0) < lo + 0.1) and np.all(starts.max(axis=0) > hi - 0.1)
    # each target is the tip of some configuration within the limits: ik (which honours
    # them, elbow "auto") finds one for some orientation
    def within(p):
        for phi in np.linspace(-np.pi, np.pi, 1441):
            try:
                planarm.ik(LIMITED, p[0], p[1], phi, elbow="auto")
                return True
            except planarm.errors.UnreachableError:
                pass
        return False
    assert all(within(p) for p in targets[:20])
    assert not within([0.0, -2.5])   # (a point of the free workspace outside them)
    # a joint whose limits lie beyond pi draws within them
    far = planarm.PlanarArm.seed().replace(q_min=[4.0, -np.inf, -np.inf],
                                           q_max=[5.0, np.inf, np.inf])
    e = pg.ReachEnv(far)
    for seed in range(20):
        e.reset(seed=seed)
        assert 4.0 <= e._b.X[0, 0] <= 5.0 and abs(e._b.X[0, 1]) <= np.pi


def test_track_refuses_a_reference_that_starts_beyond_the_limits():
    with pytest.raises(ConfigError, match=r"reference: the track starts with joint \d at .* "
                                          r"beyond its limits .* joint_stops=False"):
        pg.TrackEnv(LIMITED)
    pg.TrackEnv(LIMITED, joint_stops=False)   # without stops the start is no problem


def test_a_stop_too_stiff_for_the_step_warns_with_advice_the_environments_take():
    # the warning advised method='rk45' (no such argument here) and pointed into gym.py
    import warnings

    from planarm.environment import ContactStiffnessWarning

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        pg.ReachEnv(LIMITED, control_dt=5e-3)
    stiff = [x for x in w if issubclass(x.category, ContactStiffnessWarning)]
    assert len(stiff) == 1 and stiff[0].filename == __file__, [x.filename for x in stiff]
    text = str(stiff[0].message)
    assert "substeps = " in text and "rk45" not in text and "joint_stops=" in text
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactStiffnessWarning)
        pg.ReachEnv(LIMITED, control_dt=5e-3, substeps=4)        # stable: no warning
        pg.ReachEnv(LIMITED, control_dt=5e-3, joint_stops=False)  # no stops: none


def test_a_first_environment_on_an_empty_cache_says_it_compiles_once(tmp_path):
    # about 9 s of compiling went silent; a warm cache says nothing
    import os
    import subprocess
    import sys

    code = ("import numpy as np, planarm.gym as pg\n"
            "e = pg.VectorReach(2); e.reset(seed=0); e.step(np.zeros((2, 3)))\n"
            "e = pg.ReachEnv(); e.reset(seed=0); e.step(np.zeros(3))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env, timeout=600) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr
    # one line for all the first environment compiles (about 9 s; its set point's
    # reference too, when that has compiled by the time the line is printed)
    lines = runs[0].stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("planarm: compiling "), runs[0].stderr
    assert lines[0].endswith("the Gymnasium environments' plant, rewards and observations "
                             "(first use only; cached for later runs) ..."), lines
    assert runs[1].stderr == ""
