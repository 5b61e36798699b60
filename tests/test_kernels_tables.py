"""planarm._kernels.tables.interval: the time-table lookup of TVLQR's gains and ILC's
feedforward, against the lookups those laws wrote out before (plain Python), bit for
bit, at random times, control ticks computed as sums, and the table's ends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planarm._kernels.tables import interval


def _reference(t, dt, count, ilc):
    """The lookup as lqr_law (``ilc`` False) and feedforward_law (True) wrote it out."""
    last = count - 1
    s = t / dt
    if s <= 0.0:
        k0, f = 0, 0.0
    elif s >= last:
        k0, f = last, 0.0
    elif ilc:
        k0 = int(math.floor(s + 1e-9))
        f = max(0.0, s - k0)
    else:
        k0 = int(math.floor(s))
        f = s - k0
    return k0, min(k0 + 1, last), f


def _times(dt, count):
    rng = np.random.default_rng(7)
    ticks, t = [], 0.0
    for _ in range(count + 3):          # i dt as the loops reach it: a running sum
        ticks.append(t)
        t += dt
    span = dt * (count - 1)
    return [-1.0, -0.0, 0.0, span, span * 2, *ticks,
            *rng.uniform(-dt, span + dt, 400), *(np.arange(count) * dt)]


@pytest.mark.parametrize("dt, count", [(1e-3, 2001), (0.02, 51), (0.1, 1), (0.1, 2)])
def test_interval_is_the_lookups_the_laws_wrote_out(dt, count):
    for t in _times(dt, count):
        t = float(t)
        assert interval(t, dt, count, 0.0) == _reference(t, dt, count, False), t
        assert interval(t, dt, count, 1e-9) == _reference(t, dt, count, True), t


def test_a_tick_a_rounding_error_short_of_a_sample_falls_on_it():
    dt = 1e-3
    t = sum([dt] * 3)                   # 0.0030000000000000005 or a hair below
    t_short = np.nextafter(3 * dt, 0.0)
    assert interval(t_short, dt, 10, 1e-9)[0] == 3
    assert interval(t_short, dt, 10, 1e-9)[2] == 0.0
    k0, k1, f = interval(t_short, dt, 10, 0.0)
    assert (k0, k1) == (2, 3) and 0.999 < f < 1.0
    assert interval(t, dt, 10, 1e-9)[:2] == (3, 4)


def test_the_weight_is_in_zero_one_and_interpolates_linearly():
    dt, count = 0.01, 11
    x = np.linspace(0.0, 5.0, count) ** 2
    for t in np.linspace(0.0, 0.1, 37):
        k0, k1, f = interval(float(t), dt, count, 0.0)
        assert 0.0 <= f < 1.0
        assert (1 - f) * x[k0] + f * x[k1] == pytest.approx(np.interp(t, np.arange(count) * dt, x))
