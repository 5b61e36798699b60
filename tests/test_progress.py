"""Progress bars: a step during which numba compiled does not count toward the rate."""

from __future__ import annotations

import io
import time

import tqdm

from planarm import _progress as pg


def test_a_step_that_compiled_restarts_the_clock_and_the_rest_do_not():
    bar = pg.Bar(tqdm.tqdm(total=10, file=io.StringIO(), smoothing=0.3))
    t0 = bar.bar.start_t
    time.sleep(0.05)
    pg._compiles["count"] += 1            # numba compiled during this step
    bar.update(1)
    assert bar.bar.n == 1 and bar.bar.start_t >= t0 + 0.05
    start = bar.bar.start_t
    time.sleep(0.01)
    bar.update(2)                          # no compilation: an ordinary step
    assert bar.bar.n == 3 and bar.bar.start_t == start
    bar.close()


def test_no_bar_takes_the_calls():
    b = pg.progress_bar(5, "x", enabled=False)
    b.update(2)
    b.set_postfix_str("y")
    b.close()


def test_numba_compilations_are_counted():
    import numba

    pg._listen()
    before = pg._compiles["count"]

    @numba.njit
    def f(x):
        return x + 1

    f(1)
    assert pg._compiles["count"] > before


def test_a_bar_starts_no_thread():
    """tqdm's monitor thread would keep planarm reproduce from forking its helpers."""
    import threading

    from planarm._progress import progress_bar

    assert tqdm.tqdm.monitor is None        # (stopped after each test: conftest)
    before = threading.enumerate()
    bar = progress_bar(10, "x", enabled=True)
    bar.update(1)
    try:
        assert threading.enumerate() == before
    finally:
        bar.close()


def test_a_bar_draws_a_slow_step_after_fast_ones():
    """Without tqdm's monitor thread nothing lowers the bar's automatic ``miniters``
    after a burst of updates (tqdm raises it to about the burst's rate): the slow steps
    after a burst (figures reported done together, then a section each) must still be
    drawn."""
    out = io.StringIO()
    bar = pg.progress_bar(100, "x", enabled=True, file=out)
    for _ in range(30):
        bar.update(1)
        time.sleep(0.004)
    time.sleep(0.2)
    bar.update(1)
    drawn = []
    for _ in range(3):
        time.sleep(0.15)       # longer than mininterval (0.1 s)
        before = out.getvalue().count("\r")
        bar.update(1)
        drawn.append(out.getvalue().count("\r") > before)
    assert drawn == [True] * 3 and "34/100" in out.getvalue()
    bar.close()
