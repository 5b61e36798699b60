"""Tests of planarm.metrics against signals whose metrics are known by hand.

RMS of arrays with exact mean squares, the settling time of an exponential
(``tau ln(1 / band)``), the overshoot of a second-order step response
(``exp(-zeta pi / sqrt(1 - zeta^2))``), the effort of a linear torque (the exact
integral plus the trapezoidal rule's exact error term for a quadratic), the total
variation of a square wave, and the inclusive output grid of a simulated run.
"""

from __future__ import annotations

import numpy as np
import pytest

import planarm
from planarm import metrics as mt


# -- rms ----------------------------------------------------------------------


def test_rms_of_known_arrays():
    e = np.array([[3.0, 1.0], [4.0, -1.0], [0.0, 1.0], [-5.0, -1.0]])
    # column 1: (9 + 16 + 0 + 25) / 4 = 12.5; column 2: 1
    np.testing.assert_allclose(mt.rms(e), [np.sqrt(12.5), 1.0], rtol=1e-15)
    np.testing.assert_array_equal(mt.rms(np.zeros((7, 3))), 0.0)


@pytest.mark.parametrize("N", [5, 16, 101])
def test_rms_of_a_sampled_sine_over_whole_periods(N):
    # at N equally spaced points over whole periods of harmonic k (N > 2k), mean(sin^2) = 1/2
    t = np.arange(N) / N
    e = np.column_stack([np.sin(2 * np.pi * t), 3.0 * np.cos(4 * np.pi * t)])
    np.testing.assert_allclose(mt.rms(e), [np.sqrt(0.5), 3.0 * np.sqrt(0.5)], rtol=1e-13)


# -- settling time ----------------------------------------------------------------


@pytest.mark.parametrize("tau,band", [(0.5, 0.02), (0.13, 0.05), (1.0, 0.001)])
def test_settling_time_of_an_exponential(tau, band):
    dt = 1e-3
    t = np.arange(0.0, 12.0 * tau + dt / 2, dt)
    q0, qf = np.array([0.2, 1.0]), np.array([1.2, -2.0])
    q = qf + (q0 - qf) * np.exp(-t / tau)[:, None]
    ts = mt.settling_time(t, q, qf, q0, band=band)
    exact = tau * np.log(1.0 / band)  # |q - qf| = |step| exp(-t / tau) <= band |step|
    assert np.all(ts >= exact - 1e-12) and np.all(ts <= exact + dt + 1e-12)


def test_settling_time_special_cases():
    t = np.linspace(0.0, 1.0, 11)
    q = np.column_stack([np.ones(11), np.linspace(0.0, 1.0, 11), np.full(11, 0.5)])
    qf, q0 = np.array([1.0, 1.0, 0.5]), np.array([0.0, 0.0, 0.5])
    ts = mt.settling_time(t, q, qf, q0)
    assert ts[0] == t[0]          # inside the band from the start
    assert ts[1] == 1.0           # reaches the target only at the last sample: within the
    #                               band from t = 1.0 on (|q - qf| = 0.1 before)
    assert ts[2] == 0.0           # zero step
    # never settles: still outside the band at the end
    assert np.isnan(mt.settling_time(t, q[:, 1:2] * 0.5, qf[1:2], q0[1:2])[0])


# -- overshoot ------------------------------------------------------------------------


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.7])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_overshoot_of_a_second_order_step(zeta, sign):
    wn = 4.0
    wd = wn * np.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 10.0, 200001)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2)
                                      * np.sin(wd * t))
    q0, qf = np.array([0.5]), np.array([0.5 + sign * 2.0])
    q = (q0 + sign * 2.0 * y)[:, None]
    want = 100.0 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    np.testing.assert_allclose(mt.overshoot(q, qf, q0), [want], rtol=1e-6)


def test_overshoot_special_cases():
    t = np.linspace(0.0, 5.0, 501)
    mono = (1 - np.exp(-t))[:, None]
    np.testing.assert_array_equal(mt.overshoot(mono, np.array([1.0]), np.array([0.0])), [0.0])
    # a zero step has no overshoot, whatever the motion
    wiggle = np.sin(t)[:, None]
    np.testing.assert_array_equal(mt.overshoot(wiggle, np.array([0.0]), np.array([0.0])), [0.0])
    # undershoot (moving away first) is not overshoot
    away = (-0.3 * np.sin(t) * np.exp(-t) + (1 - np.exp(-t)))[:, None]
    assert mt.overshoot(away, np.array([1.0]), np.array([0.0]))[0] == 0.0


# -- effort and chattering --------------------------------------------------------------


@pytest.mark.parametrize("N", [3, 11, 1001])
def test_effort_of_a_linear_torque(N):
    T = 2.0
    t = np.linspace(0.0, T, N)
    a, b = np.array([1.0, -2.0, 0.5]), np.array([3.0, 1.0, -4.0])
    tau = a + b * t[:, None]
    # f = sum_i (a_i + b_i t)^2: exact integral, and the trapezoidal rule's error for a
    # quadratic is exactly T h^2 f'' / 12 with f'' = 2 sum b_i^2
    exact = np.sum(a**2 * T + a * b * T**2 + b**2 * T**3 / 3)
    h = T / (N - 1)
    want = exact + T * h**2 * 2 * np.sum(b**2) / 12
    assert mt.effort(t, tau) == pytest.approx(want, rel=1e-13)
    if N == 1001:
        assert mt.effort(t, tau) == pytest.approx(exact, rel=1e-5)


def test_chattering_of_a_square_wave():
    N, A = 201, 2.5
    t = np.linspace(0.0, 4.0, N)
    sq = A * (-1.0) ** np.arange(N)                    # switches at every sample
    slow = A * np.sign(np.sin(2 * np.pi * 0.5 * t + 1e-9))   # period 2 s: 4 switches
    tau = np.column_stack([sq, slow, np.full(N, 7.0)])
    # total variation: (N - 1) jumps of 2A, plus the slow wave's jumps of 2A; constant: 0
    n_slow = np.count_nonzero(np.diff(slow))
    assert n_slow == 4
    want = ((N - 1) * 2 * A + n_slow * 2 * A) / 4.0
    assert mt.chattering(t, tau) == pytest.approx(want, rel=1e-14)
    assert mt.chattering(t, np.full((N, 2), 3.0)) == 0.0
    assert mt.chattering(np.zeros(1), np.ones((1, 3))) == 0.0  # T = 0


# -- compute() and the grid of a run ------------------------------------------------------


def test_compute_assembles_every_metric():
    t = np.linspace(0.0, 1.0, 5)
    q = np.column_stack([t, -2 * t])
    q_ref = np.column_stack([np.ones(5), np.zeros(5)])
    tau = np.column_stack([np.ones(5), -3.0 * np.ones(5)])
    xy = np.column_stack([t, np.zeros(5)])
    xy_ref = np.column_stack([np.zeros(5), 2 * t])   # |error| = sqrt(5) t
    m = mt.compute(t, q, q_ref, tau, xy, xy_ref)
    e = q - q_ref
    np.testing.assert_allclose(m.rms_joint, np.sqrt(np.mean(e**2, axis=0)), rtol=1e-15)
    assert m.rms_task == pytest.approx(np.sqrt(5 * np.mean(t**2)), rel=1e-14)
    assert m.max_joint == [1.0, 2.0] and m.final_joint == [0.0, 2.0]
    assert m.max_task == pytest.approx(np.sqrt(5)) and m.final_task == pytest.approx(np.sqrt(5))
    assert m.effort == pytest.approx(10.0) and m.peak_torque == [1.0, 3.0]
    assert m.chattering == 0.0
    assert m.settling_time is None and m.overshoot is None
    d = m.to_dict()
    assert set(d) == {"rms_joint", "rms_task", "max_joint", "max_task", "final_joint",
                      "final_task", "settling_time", "overshoot", "effort", "peak_torque",
                      "chattering", "chattering_hf"}
    m2 = mt.compute(t, q, q_ref, tau, xy, xy_ref, setpoint=True)
    assert len(m2.settling_time) == 2 and len(m2.overshoot) == 2


def test_run_metrics_use_the_whole_grid_with_both_ends():
    res = planarm.experiments.get("setpoint").run("pd")
    assert res.t[0] == 0.0 and res.t[-1] == 5.0 and res.t.shape == (501,)
    e = res.q - res.q_ref
    m = res.metrics()
    full = np.sqrt(np.mean(e**2, axis=0))
    np.testing.assert_allclose(m.rms_joint, full, rtol=1e-14)
    # the ends matter here (the error is largest at t = 0): neither end can be dropped
    assert not np.allclose(m.rms_joint, np.sqrt(np.mean(e[1:] ** 2, axis=0)), rtol=1e-6)
    assert not np.allclose(m.rms_joint, np.sqrt(np.mean(e[:-1] ** 2, axis=0)), rtol=1e-9)
    exy = res.x[:, :2] - res.x_ref[:, :2]
    assert m.rms_task == pytest.approx(np.sqrt(np.mean(np.sum(exy**2, axis=1))), rel=1e-14)
    np.testing.assert_allclose(m.max_joint, np.max(np.abs(e), axis=0), rtol=1e-15)
    np.testing.assert_allclose(m.final_joint, np.abs(e[-1]), rtol=1e-15)
    tau2 = np.sum(res.tau**2, axis=1)
    assert m.effort == pytest.approx(np.sum(0.5 * (tau2[1:] + tau2[:-1]) * 0.01), rel=1e-12)
    np.testing.assert_allclose(m.peak_torque, np.max(np.abs(res.tau), axis=0), rtol=1e-15)
    # set-point runs carry settling time and overshoot relative to the step from q(0)
    np.testing.assert_allclose(m.overshoot, mt.overshoot(res.q, res.q_ref[-1], res.q[0]))
