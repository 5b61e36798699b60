"""``planarm.metrics.chattering_hf``: chattering told apart from the initial torque step.

Known signals: a step at the first tick followed by a smooth decay (no chattering),
the same with a sample-to-sample oscillation of known amplitude added (chattering of
known size, in closed form), and the report's set point, where the plain total
variation ranks computed torque first only because of its initial step.
"""

from __future__ import annotations

import numpy as np
import pytest

from planarm import experiments
from planarm import metrics as mt

DT, T = 0.01, 5.0


def _grid():
    return np.linspace(0.0, T, int(round(T / DT)) + 1)


def _step_and_decay(t, A=1800.0, tau_s=0.3):
    """0 at t = 0, then A exp(-t / tau_s): a step at the first tick, smooth after."""
    y = A * np.exp(-t / tau_s)
    y[0] = 0.0
    return y


def test_a_step_and_a_smooth_decay_are_not_chattering():
    t = _grid()
    tau = np.column_stack([_step_and_decay(t), -0.5 * _step_and_decay(t, 300.0, 0.8)])
    tv = mt.chattering(t, tau)
    hf = mt.chattering_hf(t, tau)
    # the plain total variation counts the step twice (up, then down the decay)
    assert tv == pytest.approx((2 * 1800.0 * np.exp(-DT / 0.3)
                                + 2 * 150.0 * np.exp(-DT / 0.8)) / T, rel=1e-3)
    # the high-pass part of a smooth exponential is about window^2 tau'' / 24: at
    # t = 0.1 s, 0.1^2 / 24 * 1800 / 0.3^2 * exp(-1/3) = 6 N m, decaying with 0.3 s
    # (so its variation is about 2 * 6 N m over 5 s), against the 1800 N m step
    assert hf < 2 * 0.1 ** 2 / 24 * 1800 / 0.3 ** 2 * np.exp(-1 / 3) / T * 1.5
    assert hf < 0.01 * tv
    pure = np.zeros((t.size, 2))
    pure[1:] = [1800.0, -40.0]                            # a step, constant after: zero
    assert mt.chattering(t, pure) == pytest.approx(1840.0 / T)
    assert mt.chattering_hf(t, pure) == 0.0


@pytest.mark.parametrize("c", [0.5, 3.0, 40.0])
def test_chatter_of_known_amplitude_on_top_of_a_step(c):
    t = _grid()
    N = t.size
    chatter = c * (-1.0) ** np.arange(N)
    smooth = _step_and_decay(t)
    tau = np.column_stack([smooth + chatter, np.full(N, 7.0)])
    w = 2 * int(round(mt.CHATTER_WINDOW / DT) // 2) + 1          # 11 samples
    h = w // 2
    a = max(int(round(mt.CHATTER_SKIP / DT)), h + 1)
    b = N - 1 - h
    # the centred mean of w = 2h + 1 alternating samples is (-1)^h c/w times the centre
    # sample's sign (the offsets of even parity share the centre's sign: there
    # are one more of them than of odd ones when h is even, one fewer when h is odd); the
    # residual alternates with amplitude c (1 - (-1)^h / w)
    assert h == 5
    want = (b - a) * 2 * c * (1 - (-1) ** h / w) / (t[b] - t[a])
    got = mt.chattering_hf(t, tau)
    smooth_part = mt.chattering_hf(t, np.column_stack([smooth, np.full(N, 7.0)]))
    assert got == pytest.approx(want, abs=smooth_part + 1e-9 * want)
    # without the step, the high-pass measure is the same; the plain one drops
    no_step = tau.copy()
    no_step[0, 0] = smooth[1] + chatter[0]
    assert mt.chattering_hf(t, no_step) == pytest.approx(got, rel=1e-12)
    jump = abs(tau[1, 0] - tau[0, 0]) - abs(no_step[1, 0] - no_step[0, 0])
    assert jump > 1500.0
    assert mt.chattering(t, tau) - mt.chattering(t, no_step) == pytest.approx(jump / T)


def test_the_skip_leaves_out_the_first_ticks():
    t = _grid()
    tau = np.zeros((t.size, 1))
    tau[1:4, 0] = 500.0 * (-1.0) ** np.arange(3)         # a burst in the first ticks
    assert mt.chattering_hf(t, tau) == 0.0
    assert mt.chattering_hf(t, tau, skip=0.0) > 0.0       # counted when not skipped
    late = np.zeros((t.size, 1))
    late[200:203, 0] = tau[1:4, 0]                        # the same burst at t = 2 s
    assert mt.chattering_hf(t, late) > 0.0


def test_short_or_degenerate_series_give_zero():
    assert mt.chattering_hf(np.array([0.0, 0.01]), np.ones((2, 3))) == 0.0
    assert mt.chattering_hf(np.zeros(4), np.arange(12.0).reshape(4, 3)) == 0.0
    t = np.linspace(0.0, 0.12, 13)                        # nothing left after the skip
    assert mt.chattering_hf(t, np.random.default_rng(1).normal(size=(13, 2))) == 0.0


def test_set_point_ctc_variation_is_its_initial_step():
    """The report's set point: computed torque's torque variation (the largest) is its
    first-tick step; without it, computed torque is smooth."""
    res = experiments.get("setpoint").run("ctc")
    m = res.metrics()
    step = np.sum(np.abs(res.tau[1] - res.tau[0]))
    assert step / T > 0.5 * m.chattering
    assert m.chattering_hf < 0.01 * m.chattering
    assert m.chattering_hf == mt.chattering_hf(res.t, res.tau)
