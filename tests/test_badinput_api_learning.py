"""Bad input to the public API of :mod:`planarm.learning`, :mod:`planarm.linear`,
:mod:`planarm.design` and :mod:`planarm.gym`: each is a ``ConfigError`` naming the
argument and showing the bad value (not a raw TypeError, ValueError, IndexError,
MemoryError or NumPy error, nor a silently accepted value), and a request too large
for memory is refused before anything is allocated or run."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest

import planarm
from planarm import design, learning, linear
from planarm.errors import ConfigError
from planarm.learning import ResidualPolicy, evaluate_policy, ilc, train_cem

ARM = planarm.PlanarArm.seed()
ARM5 = planarm.PlanarArm([1.0] * 5, [1.0] * 5)
SHORT = planarm.experiments.get("circle").replace(t_final=0.01)   # 11 control ticks
A2, B2 = [[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]]
MEMORY = "expected a request that fits in this machine's .* GiB of memory"


def _raises(msg: str):
    return pytest.raises(ConfigError, match=msg)


def _never(*args, **kwargs):
    raise AssertionError("the request was not refused before it started")


@pytest.fixture(scope="module")
def pol():
    pytest.importorskip("gymnasium")
    return ResidualPolicy(ARM, steps=20)


# -- planarm.learning ---------------------------------------------------------------------
def test_ilc_lead_beyond_the_trial():
    pd = planarm.controllers.make("pd", ARM)
    with _raises(r"lead: expected at most 10 control ticks \(a trial of 0.01 s at "
                 r"control_dt = 0.001 s has 11 samples\), got 1000000"):
        ilc(ARM, pd, SHORT, 1, lead=10**6)
    with _raises("lead: expected at most 10 control ticks .*got 11"):
        ilc(ARM, pd, SHORT, 1, lead=11)


def test_ilc_trial_too_long_refused_before_allocating():
    pd = planarm.controllers.make("pd", ARM)
    with _raises(r"t_final: 1e\+09 s at control_dt = 0.001 s would record 1e\+12 output "
                 r"samples \(.* GiB\) per trial \(each a planarm.simulate run\), more than the "
                 r"limit of 1 GiB \(1073741824 bytes\); lengthen control_dt or shorten "
                 r"t_final"):
        ilc(ARM, pd, SHORT.reference, 1, t_final=1e9)


@pytest.mark.parametrize("update", ["norm-optimal", "pd"])
def test_ilc_huge_trials_refused_before_running(monkeypatch, update):
    monkeypatch.setattr(sys.modules["planarm.simulate"], "simulate", _never)
    pd = planarm.controllers.make("pd", ARM)
    with _raises(f"trials: {MEMORY}, got trials = 1,000,000,000 of 0.01 s, whose results "
                 r"\(.* per trial, every trial kept\) would need"):
        ilc(ARM, pd, SHORT, 10**9, update=update)


@pytest.mark.parametrize("kw, msg", [
    (dict(kp=[1.0, 2.0]), r"kp: expected a number or 3 numbers \(one per joint\) "
                          r"\[N m/rad\], got shape \(2,\)"),
    (dict(kd=[[1, 2, 3]] * 2), r"kd: expected a number or 3 numbers \(one per joint\) "
                               r"\[N m s/rad\], got shape \(2, 3\)"),
    (dict(kp=[1.0, np.nan, 1.0]), r"kp: expected finite values >= 0 \[N m/rad\], got nan "
                                  r"at joint 2"),
    (dict(kd=np.inf), r"kd: expected finite values >= 0 \[N m s/rad\], got inf"),
    (dict(kp=-1.0), r"kp: expected finite values >= 0 \[N m/rad\], got -1.0"),
    (dict(kp="x"), r"kp: expected a number or 3 numbers .*got 'x'"),
    (dict(steps=10**12), f"steps: {MEMORY}, got steps = 1,000,000,000,000, whose reference "
                         r"table \(q, qd, qdd at every control tick\) would need"),
])
def test_residual_policy_bad_settings(kw, msg):
    with _raises(msg):
        ResidualPolicy(ARM, **kw)


def test_residual_policy_call_bad_arguments(pol):
    obs, theta = np.zeros((1, 17)), np.zeros((1, 24))
    with _raises(r"obs: expected Track observations of shape \(B, 17\), got 'x'"):
        pol("x", 0, theta)
    with _raises(r"obs: expected Track observations of shape \(B, 17\), got shape \(\)"):
        pol(1.0, 0, theta)
    with _raises(r"theta: expected parameters of shape \(B, 24\), got 'x'"):
        pol(obs, 0, "x")
    with _raises("k: expected a control tick >= 0, got None"):
        pol(obs, None, theta)
    with _raises("k: expected a control tick >= 0, got -1"):
        pol(obs, -1, theta)
    with _raises("k: expected a control tick >= 0, got 1.5"):
        pol(obs, 1.5, theta)


@pytest.mark.parametrize("theta, msg", [
    ("x", "expected 24 finite parameters, got 'x'"),
    ([1j] * 24, r"expected 24 finite parameters, got 1j \(a complex number\) at index \[0\]"),
    ([0.0] * 23 + [np.nan], "expected 24 finite parameters, got nan at index 23"),
])
def test_theta_bad_values(pol, theta, msg):
    with _raises(f"theta0: {msg}"):
        train_cem(pol, iterations=1, population=2, steps=5, theta0=theta)
    with _raises(f"theta: {msg}"):
        evaluate_policy(pol, theta, steps=5)


@pytest.mark.parametrize("policy", [None, "ctc"])
def test_evaluate_policy_not_a_policy(policy):
    with _raises(f"policy: expected a planarm.learning.ResidualPolicy, got "
                 f"{type(policy).__name__}"):
        evaluate_policy(policy)


def test_train_cem_huge_counts_refused_before_running(pol, monkeypatch):
    monkeypatch.setattr(learning, "_episodes", _never)
    with _raises(f"population: {MEMORY}, got population = 1,000,000,000 with steps = 5, "
                 r"whose episodes \(one environment per sample"):
        train_cem(pol, iterations=1, population=10**9, steps=5)
    with _raises(f"iterations: {MEMORY}, got iterations = 1,000,000,000,000, whose "
                 r"training curve"):
        train_cem(pol, iterations=10**12, population=2, steps=5)


# -- planarm.linear -------------------------------------------------------------------------
def test_to_control_bad_qd_and_flag():
    pytest.importorskip("control")
    q = [0.1, 0.2, 0.3]
    with _raises(r"qd: expected numbers of shape \(3,\) or \(B, 3\), got 'x'"):
        linear.to_control(ARM, q, "x")
    with _raises(r"qd: expected numbers of shape \(3,\) or \(B, 3\), got '0'"):
        linear.to_control(ARM, q, "0")
    with _raises("qd: expected a finite number, got nan"):
        linear.to_control(ARM, q, float("nan"))
    with _raises("to_control: require_equilibrium: expected True or False, got 'no'"):
        linear.to_control(ARM, q, require_equilibrium="no")


@pytest.mark.parametrize("bad, what", [
    ([["a", 1.0], [0.0, 0.0]], r"got 'a' at index \[0, 0\]"),
    ([[1j, 0.0], [0.0, 0.0]], r"got 1j \(a complex number\) at index \[0, 0\]"),
    ([[1.0, 2.0], [3.0]], r"got nested sequences of unequal lengths: \[\[1.0, 2.0\], \[3.0\]\]"),
    ([[True, False], [False, True]], r"got True \(a bool\) at index \[0, 0\]"),
])
def test_lqr_bad_elements(bad, what):
    with _raises(f"lqr: B: expected a matrix of numbers, shape \\(2, m\\), {what}"):
        linear.lqr(A2, bad, 1.0, 1.0)
    with _raises(f"lqr: Q: expected a number, 2 numbers or a \\(2, 2\\) matrix, {what}"):
        linear.lqr(A2, B2, bad, 1.0)
    with _raises(f"lqr: R: expected a number, 1 numbers or a \\(1, 1\\) matrix, {what}"):
        linear.lqr(A2, B2, 1.0, bad)


def test_lqr_empty_matrices():
    with _raises(r"lqr: B: expected at least one input \(m >= 1\), got shape \(2, 0\)"):
        linear.lqr(A2, np.zeros((2, 0)), 1.0, np.zeros((0, 0)))
    with _raises(r"lqr: A: expected at least one state \(nx >= 1\), got shape \(0, 0\)"):
        linear.lqr(np.zeros((0, 0)), np.zeros((0, 1)), 1.0, 1.0)


@pytest.mark.parametrize("size, msg", [
    (0, "Q: size: expected an integer >= 1, got 0"),
    (-1, "Q: size: expected an integer >= 1, got -1"),
    ("2", "Q: size: expected an integer >= 1, got '2'"),
    (2.0, "Q: size: expected an integer >= 1, got 2.0"),
    (10**6, f"Q: {MEMORY}, got size = 1,000,000, whose \\(1,000,000, 1,000,000\\) matrix"),
])
def test_weights_bad_size(size, msg):
    with _raises(msg):
        linear.weights("Q", 1.0, size, definite=False)


def test_weights_complex_value():
    with _raises(r"Q: expected a number, 2 numbers or a \(2, 2\) matrix, got 1j "
                 r"\(a complex number\) at index \[0\]"):
        linear.weights("Q", [1j, 1j], 2, definite=False)


@pytest.mark.parametrize("kw, got", [
    (dict(t_final=1e12), "t_final = 1e\\+12 s at dt = 0.001 s"),
    (dict(t_final=0.01, dt=1e-15), "t_final = 0.01 s at dt = 1e-15 s"),
])
def test_tvlqr_horizon_too_long_for_memory(kw, got):
    ref = planarm.experiments.CIRCLE.reference
    with _raises(f"tvlqr: t_final: {MEMORY}, got {got}, whose .* samples of the gains K "
                 f"and Riccati solutions P would need"):
        linear.tvlqr(ARM, ref, Q=1.0, R=1.0, **kw)


@pytest.mark.parametrize("qd, tau, big", [
    ([0.0] * 3, [1e308] * 3, "tau joint 1 = 1e\\+308"),
    ([1e200] * 3, [0.0] * 3, "qd joint 1 = 1e\\+200"),
])
def test_linearize_overflow_is_refused(qd, tau, big):
    with _raises(f"linearize: A: expected inputs small enough for a finite result, got nan "
                 f"at element .*\\(the largest input is {big}\\)"):
        linear.linearize(ARM, [0.1, 0.2, 0.3], qd, tau)


# -- planarm.design -------------------------------------------------------------------------
@pytest.mark.parametrize("resolution", [0, -1, 1, 2.0, 2.5, None, float("nan"), "73", True])
def test_max_inertia_bad_resolution(resolution):
    shown = "nan" if resolution != resolution else repr(resolution)
    msg = (r"resolution: expected an integer >= 2 \(grid points per joint over \[-pi, pi\]\), "
           f"got {re.escape(shown)}$")
    with _raises(msg):
        design.max_inertia(ARM, resolution=resolution)
    with _raises(msg):   # checked also where the search does not use it
        design.max_inertia(ARM5, resolution=resolution)


def test_max_inertia_grid_too_large_for_memory():
    with _raises(f"resolution: {MEMORY}, got resolution = 1,000,000 for a 3-link arm, whose "
                 r"grid of resolution\^2 = 1e\+12 configurations would need"):
        design.max_inertia(ARM, resolution=10**6)
    arm4 = planarm.PlanarArm([1.0] * 4, [1.0] * 4)
    with _raises(f"resolution: {MEMORY}, got resolution = 10,000 for a 4-link arm"):
        design.max_inertia(arm4, resolution=10**4)


@pytest.mark.parametrize("samples", [0, -1, 2.0, None, float("nan"), "9"])
def test_max_inertia_bad_samples(samples):
    shown = "nan" if samples != samples else repr(samples)
    msg = (r"samples: expected an integer >= 1 \(random configurations\), "
           f"got {re.escape(shown)}$")
    with _raises(msg):
        design.max_inertia(ARM5, samples=samples)
    with _raises(msg):
        design.max_inertia(ARM, samples=samples)


def test_max_inertia_samples_too_many_for_memory():
    with _raises(f"samples: {MEMORY}, got samples = 1,000,000,000,000 for a 5-link arm, whose "
                 f"configurations and mass matrices would need"):
        design.max_inertia(ARM5, samples=10**12)


@pytest.mark.parametrize("seed, msg", [
    ("x", "seed: expected an integer >= 0 or a numpy.random.Generator, got 'x'"),
    (1.5, "seed: expected an integer >= 0 or a numpy.random.Generator, got 1.5"),
    (None, "seed: expected an integer >= 0 or a numpy.random.Generator, got None"),
    (True, r"seed: expected an integer >= 0 or a numpy.random.Generator, got True \(a bool\)"),
    (-1, "seed: expected an integer >= 0, got -1"),
])
def test_max_inertia_bad_seed(seed, msg):
    with _raises(msg):
        design.max_inertia(ARM5, seed=seed)
    with _raises(msg):
        design.max_inertia(ARM, seed=seed)


# -- planarm.gym ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ReachEnv", "TrackEnv"])
def test_env_step_before_reset(name):
    pg = pytest.importorskip("planarm.gym")
    env = getattr(pg, name)(max_steps=10)
    with _raises(re.escape(f"{name}.step: expected reset() to be called first, got step() "
                           f"before any reset() (cannot call env.step() before calling "
                           f"env.reset())")):
        env.step(np.zeros(3))
    env.reset(seed=0)
    env.step(np.zeros(3))


@pytest.mark.parametrize("name", ["VectorReach", "VectorTrack"])
def test_vector_env_step_before_reset(name):
    pg = pytest.importorskip("planarm.gym")
    env = getattr(pg, name)(2, max_steps=10)
    with _raises(re.escape(f"{name}.step: expected reset() to be called first, got step() "
                           f"with 2 of the 2 environments never reset (environments 0, 1; "
                           f"cannot call env.step() before calling env.reset())")):
        env.step(np.zeros((2, 3)))
    env.reset(seed=0, options={"reset_mask": np.array([True, False])})
    with _raises(re.escape("with 1 of the 2 environments never reset (environment 1;")):
        env.step(np.zeros((2, 3)))
    env.reset(seed=0, options={"reset_mask": np.array([False, True])})
    env.step(np.zeros((2, 3)))


def test_gym_counts_that_would_hang_or_exhaust_memory_are_refused():
    # substeps = 10**12 hung on the first step; 10**9 environments ran for minutes
    import planarm.gym as G

    with pytest.raises(ConfigError, match=re.escape(
            "substeps: expected at most 1,000,000 RK4 steps a control period, got "
            "1,000,000,000,000")):
        G.ReachEnv(substeps=10**12)
    with pytest.raises(ConfigError, match="^num_envs: expected a request that fits in this "
                                          "machine's"):
        G.VectorReach(10**9)
