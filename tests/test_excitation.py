"""planarm.excitation: the Fourier series of Swevers et al., its limits, its condition
number, its tabulated reference (played by planarm.simulate), its CSV, and bad options."""

from __future__ import annotations

import sys
from pathlib import Path

import re

import numpy as np
import pytest

import planarm
from planarm.errors import ConfigError
from planarm.excitation import Excitation
from planarm.identification import base_parameters, full_regressor

sys.path.insert(0, str(Path(__file__).resolve().parent))   # tests/_lab.py (importlib mode)
import _lab  # noqa: E402

SEED = planarm.PlanarArm.seed()


@pytest.fixture(scope="session")
def ex():
    return _lab.seed_excitation()


def test_the_series_is_swevers_formula(ex):
    t = np.linspace(0.0, 23.0, 401)
    wf = 2 * np.pi / ex.period
    q = np.array([[ex.q0[i] + sum(ex.a[i, l] / (wf * (l + 1)) * np.sin(wf * (l + 1) * tk)
                                  - ex.b[i, l] / (wf * (l + 1)) * np.cos(wf * (l + 1) * tk)
                                  for l in range(ex.harmonics)) for i in range(3)] for tk in t])
    qe, qde, qdde = ex.exact(t)
    assert np.allclose(qe, q, rtol=0, atol=1e-12)
    # the derivatives are those of the series (central differences of exact values)
    h = 1e-5
    assert np.allclose(qde, (ex.exact(t + h)[0] - ex.exact(t - h)[0]) / (2 * h), atol=1e-7)
    assert np.allclose(qdde, (ex.exact(t + h)[1] - ex.exact(t - h)[1]) / (2 * h), atol=1e-6)


def test_it_starts_and_ends_each_period_at_rest(ex):
    q, qd, qdd = ex.exact([0.0, ex.period, 2 * ex.period])
    assert np.allclose(qd, 0.0, atol=1e-12) and np.allclose(qdd, 0.0, atol=1e-12)
    assert np.allclose(q, q[0], atol=1e-12)
    assert np.allclose(ex.start, q[0])


def test_the_limits_hold_between_the_design_points(ex):
    t, q, qd, qdd = ex.table(0.0005)
    assert np.all(np.abs(q) <= np.pi)
    assert np.all(np.abs(qd) <= np.array(3.0) * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= 15.0 * (1 + 1e-6))
    tau = planarm.inverse_dynamics(SEED, q, qd, qdd)
    assert np.all(np.abs(tau) <= np.array(_lab.LIMITS["tau_max"]) * (1 + 1e-6))
    # some limit is active: the design uses the room it has
    assert np.abs(qd).max() > 0.98 * 3.0


def test_the_condition_number_is_that_of_the_stacked_regressor_and_is_low(ex):
    bp = base_parameters(SEED)
    t = np.linspace(0.0, ex.period, 60, endpoint=False)
    q, qd, qdd = ex.exact(t)
    Phi = full_regressor(SEED, q, qd, qdd)[:, :, list(bp.base)]
    fc = [i for i, c in enumerate(bp.base) if bp.columns[c][0] == "fc"]
    for i, k in zip(fc, range(3)):
        Phi[:, k, i] = np.tanh(qd[:, k] / 0.05)
    assert np.linalg.cond(Phi.reshape(-1, len(bp.base))) == pytest.approx(ex.cond, rel=1e-9)
    # random coefficients within the same limits are far worse conditioned
    rng = np.random.default_rng(0)
    worst = []
    for _ in range(5):
        a, b = rng.standard_normal((2, 3, 5))
        trial = Excitation(np.zeros(3), a, b, ex.period)
        _, qd_t, qdd_t = trial.exact(t)
        s = min(3.0 / np.abs(qd_t).max(), 15.0 / np.abs(qdd_t).max())
        trial = Excitation(np.zeros(3), s * a, s * b, ex.period)
        q, qd, qdd = trial.exact(t)
        P = full_regressor(SEED, q, qd, qdd)[:, :, list(bp.base)]
        for i, k in zip(fc, range(3)):
            P[:, k, i] = np.tanh(qd[:, k] / 0.05)
        worst.append(np.linalg.cond(P.reshape(-1, len(bp.base))))
    assert ex.cond < 0.5 * min(worst)


def test_the_tabulated_reference_is_the_series(ex):
    t = np.random.default_rng(1).uniform(0.0, ex.duration, 500)
    q, qd, qdd = ex.evaluate(SEED, t)
    qe, qde, qdde = ex.exact(t)
    assert np.abs(q - qe).max() < 1e-9
    assert np.abs(qd - qde).max() < 1e-7
    assert np.abs(qdd - qdde).max() < 1e-5
    # after the last period: held at rest where it ended
    q, qd, qdd = ex.evaluate(SEED, [ex.duration + 1.0])
    assert np.allclose(q[0], ex.start, atol=1e-9) and np.allclose(qd, 0) and np.allclose(qdd, 0)
    assert ex.describe() == {"reference": "excitation", "period": 10.0, "harmonics": 5,
                             "cycles": 2, "cond": ex.cond}


def test_simulate_plays_it(ex):
    """Computed torque on the exact model, continuous (rk45): the arm follows the series
    to the integration tolerance (the reference's q, qd, qdd are consistent)."""
    ctc = planarm.controllers.make("ctc", SEED, wn=20.0)
    res = planarm.simulate(SEED, ctc, ex, 4.0, dt_out=0.01)
    qe = ex.exact(res.t)[0]
    assert np.abs(res.q - qe).max() < 1e-6


def test_to_csv_writes_the_table(ex, tmp_path):
    path = tmp_path / "traj.csv"
    ex.to_csv(path, dt=0.01)
    lines = path.read_text().splitlines()
    assert lines[0] == "t,q1,q2,q3,qd1,qd2,qd3,qdd1,qdd2,qdd3"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (2001, 10)
    q, qd, qdd = ex.exact(data[:, 0])
    assert np.allclose(data[:, 1:4], q, atol=1e-10)
    assert np.allclose(data[:, 4:7], qd, atol=1e-10)
    assert np.allclose(data[:, 7:], qdd, atol=1e-9)
    assert data[-1, 0] == pytest.approx(20.0)


def test_a_small_design_respects_tight_limits():
    arm = planarm.PlanarArm([1.0, 0.6], [2.0, 1.0])
    ex = planarm.excitation(arm, period=4.0, harmonics=3, cycles=1, q_limits=[[-0.5, 0.5],
                            [0.2, 1.2]], qd_max=[1.0, 0.8], qdd_max=4.0, tau_max=[30.0, 8.0],
                            grid=40, maxiter=40, seed=3)
    t, q, qd, qdd = ex.table(0.001)
    assert np.all(q[:, 0] >= -0.5 - 1e-9) and np.all(q[:, 0] <= 0.5 + 1e-9)
    assert np.all(q[:, 1] >= 0.2 - 1e-9) and np.all(q[:, 1] <= 1.2 + 1e-9)
    assert np.all(np.abs(qd) <= np.array([1.0, 0.8]) * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= 4.0 * (1 + 1e-6))
    tau = planarm.inverse_dynamics(arm, q, qd, qdd)
    assert np.all(np.abs(tau) <= np.array([30.0, 8.0]) * (1 + 1e-6))
    assert repr(ex).startswith("Excitation(2 joints, 3 harmonics, period 4 s x 1, cond ")


def test_the_arms_own_limits_bound_the_default_design():
    # the defaults were (-pi, pi), 2 rad/s and no torque limit whatever the arm's limits
    arm = planarm.PlanarArm([1.0, 0.6], [2.0, 1.0], q_min=[-0.4, 0.1], q_max=[0.6, 1.3],
                            qd_max=[0.9, 3.0], tau_max=[40.0, 9.0])
    ex = planarm.excitation(arm, period=4.0, harmonics=3, cycles=1, qdd_max=4.0, grid=40,
                            maxiter=40, seed=3)
    t, q, qd, qdd = ex.table(0.001)
    assert np.all(q >= arm.q_min - 1e-9) and np.all(q <= arm.q_max + 1e-9)
    assert np.all(np.abs(qd) <= np.array([0.9, 2.0]) * (1 + 1e-6))   # min(2, arm's)
    assert np.max(np.abs(qd[:, 0])) > 0.5   # the limit is used, not a trivial motion
    tau = planarm.inverse_dynamics(arm, q, qd, qdd)
    assert np.all(np.abs(tau) <= arm.tau_max * (1 + 1e-6))


@pytest.mark.parametrize("kw, fragment", [
    (dict(q_limits=[-1.0, 1.0]), "q_limits: joint 1's [-1, 1] rad goes beyond the arm's "
                                 "position limits [-0.4, 0.6] rad (the trajectory would run "
                                 "into its stops)"),
    (dict(qd_max=[0.5, 3.5]), "qd_max: joint 2's 3.5 rad/s is above the arm's own limit 3 "
                              "rad/s"),
    (dict(tau_max=50.0), "tau_max: joint 1's 50 N m is above the arm's own limit 40 N m"),
])
def test_limits_beyond_the_arms_own_are_refused(kw, fragment):
    arm = planarm.PlanarArm([1.0, 0.6], [2.0, 1.0], q_min=[-0.4, 0.1], q_max=[0.6, 1.3],
                            qd_max=[0.9, 3.0], tau_max=[40.0, 9.0])
    with pytest.raises(ConfigError) as exc:
        planarm.excitation(arm, **kw)
    assert fragment in str(exc.value)


@pytest.mark.parametrize("kw, fragment", [
    (dict(harmonics=1), "harmonics: expected an integer >= 2, got 1"),
    (dict(period=0.0), "period: expected a value > 0, got 0.0"),
    (dict(cycles=0), "cycles: expected an integer >= 1, got 0"),
    (dict(q_limits=[[0.5, -0.5]] * 3), "q_limits: expected finite limits with lower < upper"),
    (dict(q_limits=[[0.0, 1.0]] * 2), "q_limits: expected (lower, upper) [rad] per joint, "
                                      "shape (3, 2) or (2,), got shape (2, 2)"),
    (dict(qd_max=-1.0), "qd_max: expected finite values > 0, got [-1.0, -1.0, -1.0]"),
    (dict(qdd_max=[1.0, 2.0]), "qdd_max: expected a number or 3 numbers (one per joint), got "
                               "shape (2,)"),
    (dict(tau_max=10.0), "tau_max: joint 1's limit 10 N m is below the gravity torque "
                         "55.43 N m at the middle of q_limits"),
    (dict(grid=10), "grid: expected an integer >= 20 (4 points per period of the highest "
                    "harmonic, for 5 harmonics), got 10"),
    (dict(friction="stiction"), "friction: expected one of"),
])
def test_bad_options_are_config_errors(kw, fragment):
    with pytest.raises(ConfigError) as exc:
        planarm.excitation(SEED, **kw)
    assert fragment in str(exc.value)


@pytest.mark.parametrize("args, fragment", [
    (([0.0], [[1.0, 2.0]], [[1.0]], 1.0), "Excitation: b: expected shape (1, 2) (that of a)"),
    (([0.0, 1.0], [[1.0, 2.0]], [[1.0, 2.0]], 1.0), "Excitation: a: expected shape (2, H)"),
    (([0.0], [[1.0]], [[1.0]], -1.0), "Excitation: period: expected a value > 0"),
    (([np.nan], [[1.0]], [[1.0]], 1.0), "Excitation: q0: expected finite values"),
])
def test_bad_excitations(args, fragment):
    with pytest.raises(ConfigError) as exc:
        Excitation(*args)
    assert fragment in str(exc.value)


def test_an_excitation_for_another_arm_is_refused(ex):
    with pytest.raises(ConfigError, match="Excitation: expected a 3-link arm, got 2 links"):
        ex.evaluate(planarm.PlanarArm([1.0, 1.0], [1.0, 1.0]), [0.0])
    with pytest.raises(ConfigError, match="dt: expected a step that gives 1 to 50,000,000 "
                                          "samples over 20 s, got 100 s"):
        ex.table(100.0)


def test_more_than_15_harmonics_take_a_grid_of_4_points_per_period_of_the_highest():
    # the default grid of 60 refused harmonics=16, and the command line cannot set grid
    ex = planarm.excitation(planarm.PlanarArm([1.0], [1.0]), period=2.0, harmonics=16,
                            cycles=1, maxiter=1)
    assert ex.harmonics == 16


@pytest.mark.parametrize("kw, fragment", [
    (dict(maxiter=2**31), "maxiter: expected an integer from 1 to 2147483647 (SLSQP's "
                          "counter), got 2147483648"),   # wrapped to 0 iterations
    (dict(grid=10**9), "grid: expected a request that fits in this machine's"),
])
def test_counts_beyond_what_the_design_can_take_are_refused(kw, fragment):
    with pytest.raises(ConfigError) as exc:
        planarm.excitation(planarm.PlanarArm([1.0], [1.0]), period=2.0, harmonics=2,
                           cycles=1, **kw)
    assert fragment in str(exc.value)


def test_a_sample_period_that_does_not_divide_the_duration_is_refused(tmp_path):
    # dt = 0.3 s wrote a last row at t = 2.1 s of a 2 s trajectory
    ex = planarm.excitation(planarm.PlanarArm([1.0], [1.0]), period=2.0, harmonics=2,
                            cycles=1, grid=20, maxiter=5)
    for dt in (0.3, 3.0):
        with pytest.raises(ConfigError, match=re.escape(
                f"dt: expected a step that divides the duration 2 s (a whole number of "
                f"samples), got {dt:g} s")):
            ex.to_csv(tmp_path / "x.csv", dt=dt)
    assert list(tmp_path.iterdir()) == []
    t, *_ = ex.table(0.25)
    assert t[-1] == 2.0


def test_exact_names_a_time_that_is_not_finite():
    # said "got shape (1,)" for nan
    ex = planarm.excitation(planarm.PlanarArm([1.0], [1.0]), period=2.0, harmonics=2,
                            cycles=1, grid=20, maxiter=5)
    with pytest.raises(ConfigError, match=re.escape("Excitation.exact: t: expected finite "
                                                    "times [s], got nan at index 1")):
        ex.exact([0.0, float("nan")])


def test_an_arm_whose_range_lies_beyond_pi_needs_its_own_q_limits():
    arm = planarm.PlanarArm([1.0], [1.0], q_min=[3.5], q_max=[5.0])
    with pytest.raises(ConfigError, match=re.escape(
            "q_limits: joint 1's position limits [3.5, 5] rad leave nothing of the default "
            "(-pi, pi); expected q_limits within them")):
        planarm.excitation(arm, period=2.0, harmonics=2, cycles=1, grid=20, maxiter=5)
