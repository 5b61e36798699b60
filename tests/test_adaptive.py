"""Tests of planarm.controllers.adaptive (Slotine-Li adaptive computed torque) through
the simulator and the real ``planarm run`` command.

The reference is the Lyapunov argument of the module docstring, evaluated on the
simulated result with the public dynamics of the true plant:

    V = s^T M(q) s / 2 + (theta_hat - theta)^T Gamma^-1 (theta_hat - theta) / 2,
    V' = -s^T K_D s,

with ``s = e' + lam e``, ``e = q - q_r``, ``theta = planarm.regressor.parameters(plant)``.
The regressor identity itself is tested in tests/test_regressor.py.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

import planarm
from planarm import ConfigError, PlanarArm
from planarm import controllers as ctl
from planarm import experiments
from planarm.regressor import parameters
from planarm.uncertainty import Variation

SEED = PlanarArm.seed()
CIRCLE = experiments.get("circle")
PAYLOAD = Variation(payload=1.0)
PLANT = PAYLOAD.plant(SEED)

_SCRIPT = Path(sys.executable).with_name("planarm")
BASE = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "planarm.cli"]

#: per link and parameter (mass, m r, I + m r^2): deliberately not uniform
GAMMA = np.array([[1.0, 2.0, 0.5], [0.7, 1.5, 3.0], [2.0, 0.8, 1.2]])


def lyapunov(res, plant, lam, gamma):
    """V(t) (N,) and the dissipation s^T K_D s is the caller's; also returns s (N, n)."""
    e = res.q - res.q_ref
    s = (res.qd - res.qd_ref) + lam * e
    M = planarm.mass_matrix(plant, res.q)
    dth = res.theta - parameters(plant)
    g = np.broadcast_to(gamma, (plant.n, 3)).reshape(-1)
    V = 0.5 * np.einsum("ni,nij,nj->n", s, M, s) + 0.5 * np.sum(dth**2 / g, axis=1)
    return V, s


@pytest.fixture(scope="module")
def adaptive_payload_run():
    c = ctl.make("adaptive", SEED, gamma=GAMMA)
    return c, CIRCLE.run(c, variation=PAYLOAD)


def test_adaptive_beats_computed_torque_with_an_unknown_payload(adaptive_payload_run):
    _, ad = adaptive_payload_run
    ctc = CIRCLE.run("ctc", variation=PAYLOAD)
    ma, mc = ad.metrics(), ctc.metrics()
    print(f"\ncircle with a 1 kg payload: final task error adaptive {ma.final_task:.3g} m, "
          f"ctc {mc.final_task:.3g} m; rms {ma.rms_task:.3g} vs {mc.rms_task:.3g} m")
    assert ma.final_task < 1e-2 * mc.final_task
    assert ma.final_task < 5e-3
    # converging: the error over the last lap is far below that of the first seconds
    e = np.hypot(*(ad.x[:, :2] - ad.x_ref[:, :2]).T)
    early = e[(ad.t > 0.5) & (ad.t < 3.0)].max()
    late = e[ad.t > 15.0].max()
    assert late < 0.1 * early
    # and default-gamma adaptive does as well (the CLI's controller)
    dflt = CIRCLE.run("adaptive", variation=PAYLOAD).metrics()
    assert dflt.final_task < 1e-2 * mc.final_task


def test_lyapunov_function_is_non_increasing(adaptive_payload_run):
    c, res = adaptive_payload_run
    lam = float(c.lam)
    V, s = lyapunov(res, PLANT, lam, GAMMA)
    dV = np.diff(V)
    assert V[0] > 0.1                                  # starts away from the optimum
    assert np.all(dV <= 1e-8 * V[0]), f"V increases by up to {dV.max():.3g}"
    assert V[-1] < 0.5 * V[0]
    # the rate is the documented one: V(t) - V(0) = -int s^T K_D s
    kd = np.broadcast_to(c.kd, (SEED.n,))
    P = np.einsum("ni,i,ni->n", s, kd, s)
    late = res.t >= 1.0       # past the initial transient, which dt_out = 0.01 under-resolves
    drop = V[late] - V[late][0]
    integral = cumulative_simpson(P[late], x=res.t[late], initial=0.0)
    np.testing.assert_allclose(drop, -integral, atol=1e-6 * V[0])


def test_lyapunov_with_the_wrong_theta_is_not_monotone(adaptive_payload_run):
    """The check above is sharp: with the nominal arm's parameters in place of the
    plant's (the payload ignored) V is not a Lyapunov function of the run."""
    c, res = adaptive_payload_run
    e = res.q - res.q_ref
    s = (res.qd - res.qd_ref) + float(c.lam) * e
    M = planarm.mass_matrix(PLANT, res.q)
    dth = res.theta - parameters(SEED)
    V = 0.5 * np.einsum("ni,nij,nj->n", s, M, s) + 0.5 * np.sum(dth**2 / GAMMA.reshape(-1),
                                                                 axis=1)
    assert np.diff(V).max() > 1e-4


def test_estimates_are_in_the_regressor_order(adaptive_payload_run):
    c, res = adaptive_payload_run
    assert res.theta.shape == (res.t.shape[0], 3 * SEED.n)
    # start at the controller's model (the nominal arm), theta_k = (m, m r, I + m r^2)
    np.testing.assert_array_equal(res.theta[0], parameters(SEED))
    th = parameters(SEED).reshape(3, 3)
    np.testing.assert_allclose(th[:, 0], SEED.masses)
    np.testing.assert_allclose(th[:, 1], SEED.masses * SEED.com)
    # the column of m_1 in Y is identically zero: that estimate never moves
    np.testing.assert_array_equal(res.theta[:, 0], SEED.masses[0])
    # the others do, and the payload's link moves the most
    moved = np.abs(res.theta[-1] - res.theta[0]).reshape(3, 3)
    assert moved[2].sum() > moved[0].sum()
    assert moved[2, 0] > 0.1                           # the last link's mass estimate grows
    assert res.theta[-1, 6] > SEED.masses[2]


def test_zero_adaptation_is_fixed_model_passivity_control():
    """gamma = 0: the estimates stay put, the law is Y theta0 - Kd s; with an exact
    model V = s^T M s / 2 still decreases (theta_hat = theta)."""
    c = ctl.AdaptiveComputedTorque(lam=8.0, kd=[60.0, 20.0, 4.0], gamma=0.0)
    res = CIRCLE.replace(t_final=4.0).run(c)
    np.testing.assert_array_equal(res.theta, np.broadcast_to(parameters(SEED), res.theta.shape))
    e = res.q - res.q_ref
    s = (res.qd - res.qd_ref) + 8.0 * e
    V = 0.5 * np.einsum("ni,nij,nj->n", s, planarm.mass_matrix(SEED, res.q), s)
    assert np.all(np.diff(V) <= 1e-10 * V[0])


def test_initial_estimates_theta0():
    theta0 = parameters(PLANT) * 1.0
    c = ctl.AdaptiveComputedTorque(lam=10.0, kd=[100.0, 25.0, 2.0], gamma=0.5, theta0=theta0)
    res = CIRCLE.replace(t_final=2.0).run(c, variation=PAYLOAD)
    np.testing.assert_array_equal(res.theta[0], theta0)
    # the true parameters from the start: V is non-increasing with this theta0 as well
    V, _ = lyapunov(res, PLANT, 10.0, 0.5)
    assert np.all(np.diff(V) <= 1e-8 * V[0])


def test_adaptive_in_the_digital_loop():
    """The estimates are integrated with the state under rk4 (digital control) too."""
    res = CIRCLE.replace(t_final=5.0).run("adaptive", variation=PAYLOAD, method="rk4",
                                          control_dt=1e-3)
    assert res.theta.shape[1] == 9 and np.all(np.isfinite(res.theta))
    assert np.abs(res.theta[-1] - res.theta[0]).max() > 0.05


@pytest.mark.parametrize("kw, msg", [
    (dict(lam=0.0, kd=1.0), "adaptive: lam: expected values > 0, got 0.0 at value"),
    (dict(lam=1.0, kd=[1.0, -1.0, 1.0]), "adaptive: kd: expected values > 0, got -1.0 at joint 2"),
    (dict(lam=1.0, kd=1.0, gamma=-1.0), "adaptive: gamma: expected finite values >= 0"),
    (dict(lam=1.0, kd=1.0, gamma=[1.0, 2.0]), "adaptive: gamma: expected finite values >= 0, "
                                               "a scalar, 3 values (per parameter) or shape "
                                               "(n, 3), got [1.0, 2.0]"),
])
def test_bad_gains(kw, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        ctl.AdaptiveComputedTorque(**kw)


def test_bad_theta0_and_gamma_shape():
    c = ctl.AdaptiveComputedTorque(1.0, 1.0, theta0=np.ones(6))
    with pytest.raises(ConfigError, match=re.escape(
            "adaptive: theta0: expected 9 values (3 per link), got shape (6,)")):
        CIRCLE.replace(t_final=0.1).run(c)
    c = ctl.AdaptiveComputedTorque(1.0, 1.0, gamma=np.ones((2, 3)))
    with pytest.raises(ConfigError, match=re.escape(
            "adaptive: gamma: expected shape (3, 3), got (2, 3)")):
        CIRCLE.replace(t_final=0.1).run(c)


def test_cli_adaptive_on_the_circle():
    proc = subprocess.run(BASE + ["run", "circle", "--controller", "adaptive", "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["experiment"] == "circle" and d["controller"] == "adaptive"
    assert d["params"]["controller"] == "adaptive"
    lib = CIRCLE.run("adaptive").metrics().to_dict()
    for key in ("rms_task", "final_task", "max_task", "effort"):
        assert d[key] == pytest.approx(lib[key], rel=1e-9)
    np.testing.assert_allclose(d["rms_joint"], lib["rms_joint"], rtol=1e-9)
    assert d["rms_task"] < 0.02
