"""Progress bars: a tqdm bar (a widget in Jupyter, text on stderr in a terminal), or a
stand-in that draws nothing.

Used by the sweep engines, gain tuning and ``planarm reproduce``; the caller
decides whether a bar is wanted (usually: stderr is a terminal). A step during
which numba compiled (a first use) does not count toward the bar's rate, so its
estimate of the time left is that of the compiled work.
"""

from __future__ import annotations

import sys
import time
from typing import Any


class NoBar:
    """Takes a tqdm bar's calls and draws nothing."""

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass


_compiles: dict[str, Any] = {"count": 0, "listening": False}


def _listen() -> None:
    """Count numba's compilations (its ``numba:compile`` events), once per process."""
    if _compiles["listening"]:
        return
    try:
        from numba.core import event

        class _Count(event.Listener):
            def on_start(self, ev: Any) -> None:
                _compiles["count"] += 1

            def on_end(self, ev: Any) -> None:
                pass

        event.register("numba:compile", _Count())
    except (ImportError, AttributeError):   # pragma: no cover - numba internals moved
        pass
    _compiles["listening"] = True


class Bar:
    """A tqdm bar whose rate leaves out the steps that compiled something: after
    such a step its clock and smoothed rate start again from that step."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar
        self._seen = _compiles["count"]

    def update(self, n: int = 1) -> None:
        compiled = _compiles["count"] != self._seen
        self._seen = _compiles["count"]
        bar = self.bar
        if compiled:
            try:
                from tqdm.std import EMA

                bar.start_t = time.time() - 0.0
                bar._ema_dn, bar._ema_dt = EMA(bar.smoothing), EMA(bar.smoothing)
                bar.last_print_t = bar.start_t
                bar.last_print_n = bar.n + n
                bar.n += n
                bar.refresh()
                return
            except (ImportError, AttributeError):   # pragma: no cover - tqdm changed
                pass
        bar.update(n)

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        self.bar.set_postfix_str(s, refresh=refresh)

    def close(self) -> None:
        self.bar.close()


def progress_bar(total: int | None, desc: str, *, enabled: bool = True,
                 **options: Any) -> Bar | NoBar:
    """A bar counting to ``total`` when ``enabled`` (:class:`Bar`), else a
    :class:`NoBar`. ``options`` go to :class:`tqdm.tqdm` (``unit``, ``leave``,
    ``smoothing``, ...).

    ``tqdm.auto`` chooses the bar: an ipywidgets bar in a Jupyter kernel (text when
    ipywidgets is missing), text on stderr elsewhere (``file`` in ``options`` changes
    it). The bar starts no monitor thread (tqdm's ``monitor_interval``): a process with
    no thread but its own can fork its helpers (:func:`planarm._fork.available`). The
    monitor lowered tqdm's automatic ``miniters`` after a burst of quick updates; here
    ``miniters`` is 1 unless given (a redraw at most every ``mininterval``, 0.1 s).
    """
    if not enabled:
        return NoBar()
    from tqdm.auto import tqdm

    class _Quiet(tqdm):  # type: ignore[misc]
        monitor_interval = 0

    _listen()
    options.setdefault("file", sys.stderr)
    options.setdefault("miniters", 1)
    return Bar(_Quiet(total=total, desc=desc, **options))
