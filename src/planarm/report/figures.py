"""The report's figures, regenerated from our simulations (matplotlib, no pyplot)."""

from __future__ import annotations

import contextlib
import os
import pickle
import re
import subprocess
import sys
import threading
import weakref
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from types import TracebackType
from typing import IO, TYPE_CHECKING, Any, Callable, Iterator

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatterSciNotation

from .. import plotting
from .._files import atomic_write_text, replacing
from ..kinematics import joint_positions
from ..model import PlanarArm
from ..plotting import _sub
from .printed import NAMES

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..result import Result
    from .study import Study

#: a drawing function of the report: a new figure each call
Draw = Callable[[], Figure]

__all__ = ["FigureSpec", "figure_specs", "save_figure", "figure_data", "FigureWriter",
           "start_workers", "STYLE", "DPI", "MIN_FONT_PT", "FORMATS"]

#: one style for every figure of the report
STYLE: dict[Any, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 9,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "lines.linewidth": 1.4,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "svg.hashsalt": "planarm",  # reproducible SVG ids
}


@dataclass(frozen=True)
class FigureSpec:
    """A figure of the report: an id (file stem), a caption and how to draw it."""

    id: str
    caption: str
    draw: Callable[[], Figure]
    section: str
    report_figure: str = ""


#: PNG resolution [dots per inch]: a 6 in wide figure is 1200 px
DPI = 200
#: the smallest text of a figure [pt] at its print size (its ``figsize``, in inches)
MIN_FONT_PT = 9.0
#: the files written for each figure, in this order
FORMATS = ("png", "svg", "pdf", "csv")


def _min_font(fig: Figure) -> None:
    """Raise every text of ``fig`` smaller than :data:`MIN_FONT_PT` to it (legends and
    annotations drawn with ``fontsize=7``, for one)."""
    from matplotlib.text import Text

    for text in fig.findobj(Text):
        if float(text.get_fontsize()) < MIN_FONT_PT:
            text.set_fontsize(MIN_FONT_PT)


def _label(ax: Axes, k: int) -> str:
    title = ax.get_title() or ax.get_title("left") or ax.figure.get_suptitle()
    return title or f"panel {k + 1}"


def _csv_start(fields: list[str]) -> str:
    """``fields`` as the start of a CSV row (quoted as :mod:`csv` quotes them), each
    followed by its comma."""
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(fields)
    return buf.getvalue()[:-1] + ","


def figure_data(fig: Figure) -> str:
    """The data drawn in ``fig`` as CSV text, one row per point.

    Columns: ``panel`` (the axes' title), ``series`` (the line's or bar's legend
    label), ``x_label``, ``y_label`` (the axes' labels, with units), ``x``, ``y``
    (10 significant digits; a bar's ``x`` is its category). Every line with at least
    one point and every bar is written; a line drawn twice with the same data (a
    zoomed second panel, for one) is written once. Filled areas and contours are not.
    """
    import csv
    import io

    from matplotlib.container import BarContainer

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["panel", "series", "x_label", "y_label", "x", "y"])
    seen = set()
    for k, ax in enumerate(fig.axes):
        panel, xl, yl = _label(ax, k), ax.get_xlabel(), ax.get_ylabel()
        for j, line in enumerate(ax.get_lines()):
            x = np.asarray(line.get_xdata(), dtype=float).ravel()
            y = np.asarray(line.get_ydata(), dtype=float).ravel()
            if x.size == 0 or x.size != y.size:
                continue
            name = str(line.get_label())
            if name.startswith("_"):
                name = f"line {j + 1}"
            key = (name, xl, yl, x.tobytes(), y.tobytes())
            if key in seen:
                continue
            seen.add(key)
            pre = _csv_start([panel, name, xl, yl])   # the same on every row
            buf.writelines([f"{pre}{a:.10g},{b:.10g}\n" for a, b in zip(x.tolist(), y.tolist())])
        ticks = [t.get_text() for t in ax.get_xticklabels()]
        for c in ax.containers:
            if not isinstance(c, BarContainer):
                continue
            label = c.get_label()
            name = "bars" if not label or label.startswith("_") else label
            for i, bar in enumerate(c.patches):
                xc = bar.get_x() + bar.get_width() / 2
                cat = ticks[i] if i < len(ticks) and ticks[i] else f"{xc:.10g}"
                w.writerow([panel, name, xl, yl, cat, f"{bar.get_height():.10g}"])
    return buf.getvalue()


def save_figure(fig: Figure, out_dir: str, stem: str) -> tuple[str, ...]:
    """Write ``stem.png`` (:data:`DPI` dpi), ``stem.svg``, ``stem.pdf`` and ``stem.csv``
    (the data drawn, :func:`figure_data`) into ``out_dir``; returns their file names.

    Text smaller than :data:`MIN_FONT_PT` is raised to it first. The figure is laid
    out once, and drawn once per file: its layout engine (constrained layout for the
    report's figures) runs here, at the PNG's resolution, as ``savefig`` would run it
    for the PNG, and is then removed for the three saves and put back afterwards
    (removed, not replaced by matplotlib's placeholder ``"none"``: with an engine,
    ``savefig`` draws a figure twice, once to lay it out). The layout and the PNG use
    one Agg canvas, so the text extents measured for the layout serve the PNG; the
    figure's canvas and engine are put back afterwards. The SVG and PDF are drawn
    with what the PNG's drawing placed kept in place (:func:`_placed`: the ticks and
    their labels, the titles' and axis labels' positions), so they are the PNG's
    figure, not placed again at 72 dpi. While it saves, the fonts' line metrics are
    looked up once per font (:func:`_font_metrics_cached`). The PNG is compressed at
    zlib level 3 (Pillow's default, 6, spends more time for files about 13 % smaller).
    Each file is written under a temporary name and renamed into place, so a failure
    leaves no half-written figure behind. The SVG and PDF carry no date, so the same
    figure gives the same bytes.
    """
    names = tuple(f"{stem}.{ext}" for ext in FORMATS)
    png, svg, pdf, data = (os.path.join(out_dir, n) for n in names)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    engine = fig.get_layout_engine()
    canvas = fig.canvas
    with matplotlib.rc_context(STYLE), _font_metrics_cached():
        _min_font(fig)
        # one Agg canvas for the layout and the PNG: its renderer (kept for one size
        # and dpi) and the text extents cached for it serve both
        FigureCanvasAgg(fig)
        if engine is not None:
            dpi = fig.dpi
            fig.dpi = DPI          # the PNG's text extents, as savefig lays it out
            try:
                engine.execute(fig)
            finally:
                fig.dpi = dpi
            with matplotlib.rc_context(_NO_ENGINE):   # None: no engine, whatever the rc
                fig.set_layout_engine(None)
        try:
            with replacing(png) as tmp:
                fig.savefig(tmp, dpi=DPI, format="png", pil_kwargs=dict(_PNG_OPTIONS))
            with _placed(fig):
                with replacing(svg) as tmp:
                    fig.savefig(tmp, format="svg", metadata={"Date": None})
                with replacing(pdf) as tmp:
                    fig.savefig(tmp, format="pdf", metadata={"CreationDate": None})
        finally:
            if engine is not None:
                fig.set_layout_engine(engine)
            fig.set_canvas(canvas)
        atomic_write_text(data, figure_data(fig))
    return names


@contextlib.contextmanager
def _placed(fig: Figure) -> Iterator[None]:
    """Keep what the last drawing of ``fig`` (the PNG's, at :data:`DPI`) placed while
    the block draws it again, and put it back afterwards.

    matplotlib places these anew on every drawing, several times each (an axis'
    ticks, for one, are located and labelled for the axis, for its label's position
    and for the title's): in each rectilinear axes, each axis' ticks and their labels
    (fixed locators and formatters with the same values, labels and offset text), its
    label's position (in axes coordinates: the one the PNG's drawing computed at
    :data:`DPI`, which the layout was computed for too) and the titles' positions.
    Axes of other kinds (polar, 3D) are left to place themselves.
    """
    from matplotlib.axes import Axes
    from matplotlib.ticker import FixedFormatter, FixedLocator

    undo: list[Callable[[], None]] = []
    dpi = fig.dpi
    fig.dpi = DPI   # the PNG's pixels, in which an axis label's offset was computed
    try:
        for ax in fig.axes:
            if type(ax) is not Axes or ax.name != "rectilinear":
                continue
            for axis in (ax.xaxis, ax.yaxis):
                undo.append(_keep_ticks(axis, FixedLocator, FixedFormatter))
                if getattr(axis, "_autolabelpos", None) is True:
                    label = axis.label
                    xy = ax.transAxes.inverted().transform(
                        label.get_transform().transform(label.get_position()))
                    undo.append(_label_back(axis, label.get_transform(),
                                            label.get_position()))
                    axis.set_label_coords(float(xy[0]), float(xy[1]))
            if getattr(ax, "_autotitlepos", None) is True:   # placed on each drawing
                setattr(ax, "_autotitlepos", False)   # noqa: B010 (private: not typed)
                undo.append(_title_back(ax))
    except BaseException:
        fig.dpi = dpi
        for back in reversed(undo):
            back()
        raise
    fig.dpi = dpi
    try:
        yield
    finally:
        for back in reversed(undo):
            back()


def _keep_ticks(axis: Any, fixed_locator: Any, fixed_formatter: Any) -> Callable[[], None]:
    """Fix ``axis``' major and minor ticks at the values and labels its last drawing
    gave them; returns what puts its locators and formatters back."""
    saved = (axis.major.locator, axis.major.formatter, axis.minor.locator,
             axis.minor.formatter, axis.isDefault_majloc, axis.isDefault_majfmt,
             axis.isDefault_minloc, axis.isDefault_minfmt)
    from matplotlib.ticker import NullLocator

    for major in (True, False):
        ticker = axis.major if major else axis.minor
        if isinstance(ticker.locator, NullLocator):
            continue   # no ticks to place
        locs = list(axis.get_majorticklocs() if major else axis.get_minorticklocs())
        ticks = axis.get_major_ticks(len(locs)) if major else axis.get_minor_ticks(len(locs))
        labels = fixed_formatter([t.label1.get_text() for t in ticks])
        labels.set_offset_string(ticker.formatter.get_offset())
        if major:
            axis.set_major_locator(fixed_locator(locs))
            axis.set_major_formatter(labels)
        else:
            axis.set_minor_locator(fixed_locator(locs))
            axis.set_minor_formatter(labels)

    def back() -> None:
        axis.set_major_locator(saved[0])
        axis.set_major_formatter(saved[1])
        axis.set_minor_locator(saved[2])
        axis.set_minor_formatter(saved[3])
        (axis.isDefault_majloc, axis.isDefault_majfmt, axis.isDefault_minloc,
         axis.isDefault_minfmt) = saved[4:]
    return back


def _title_back(ax: Axes) -> Callable[[], None]:
    """What has matplotlib place ``ax``' titles on each drawing again."""
    def back() -> None:
        setattr(ax, "_autotitlepos", True)   # noqa: B010 (private: not typed)
    return back


def _label_back(axis: Any, transform: Any, xy: tuple[float, float]) -> Callable[[], None]:
    """What puts ``axis``' label back where matplotlib places it on each drawing."""
    def back() -> None:
        axis.label.set_transform(transform)
        axis.label.set_position(xy)
        axis._autolabelpos = True   # as set_label_coords found it
    return back


@contextlib.contextmanager
def _font_metrics_cached() -> Iterator[None]:
    """Within the block, matplotlib looks up each font's files and its line metrics
    once instead of for every text it lays out.

    ``Text._get_layout`` finds the font files of a text's properties and reads two of
    the font's tables (OS/2 or hhea, and head) each time a text is measured or drawn:
    about 20 000 times for the report's figures, whose texts have a handful of
    properties. Here those lookups are remembered for the block (the rcParams, on
    which the font files depend, do not change within it): the same values, read
    once. The lookups are matplotlib's own (``fontManager._find_fonts_by_props`` and
    ``matplotlib.text.get_font``), wrapped for the block and put back after it; with
    a matplotlib that has neither, the block runs without the cache. Nested and
    concurrent blocks share one cache, which the last one to leave drops.
    """
    global _cache_depth
    with _CACHE_LOCK:
        _cache_depth += 1
        if _cache_depth == 1:
            _install_font_cache()
    try:
        yield
    finally:
        with _CACHE_LOCK:
            _cache_depth -= 1
            if _cache_depth == 0:
                _remove_font_cache()


#: guards :data:`_cache_depth` and the wrapping of matplotlib's font lookups
_CACHE_LOCK = threading.Lock()
#: how many :func:`_font_metrics_cached` blocks are running
_cache_depth = 0
#: what :func:`_install_font_cache` replaced: (module, name, original), to put back
_replaced: list[tuple[Any, str, Any]] = []


class _FontTables:
    """A font's SFNT tables, each read once (what ``Text._get_layout`` reads of a font)."""

    def __init__(self, get: Callable[[], Any]):
        self._get = get
        self._tables: dict[str, Any] = {}

    def get_sfnt_table(self, name: str) -> Any:
        try:
            return self._tables[name]
        except KeyError:
            table = self._tables[name] = self._get().get_sfnt_table(name)
            return table


def _install_font_cache() -> None:
    import matplotlib.text as mtext
    from matplotlib import font_manager

    manager: Any = getattr(font_manager, "fontManager", None)
    find = getattr(manager, "_find_fonts_by_props", None)
    get_font = getattr(mtext, "get_font", None)
    if find is None or get_font is None or "_find_fonts_by_props" in vars(manager):
        return   # another matplotlib than the one this was written for: no cache
    found: dict[Any, Any] = {}

    def find_cached(prop: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            key = (prop, args, tuple(sorted(kwargs.items())))
            return found[key]
        except TypeError:   # something unhashable: not remembered
            return find(prop, *args, **kwargs)
        except KeyError:
            paths = found[key] = find(prop, *args, **kwargs)
            return paths

    fonts: dict[Any, _FontTables] = {}

    def tables(paths: Any) -> _FontTables:
        key = tuple(paths) if isinstance(paths, list) else paths
        try:
            return fonts[key]
        except KeyError:
            font = fonts[key] = _FontTables(lambda: get_font(paths))
            return font

    manager._find_fonts_by_props = find_cached   # on the instance, shadowing the method
    _replaced.append((manager, "_find_fonts_by_props", None))
    setattr(mtext, "get_font", tables)   # noqa: B010 (not in its stubs)
    _replaced.append((mtext, "get_font", get_font))


def _remove_font_cache() -> None:
    while _replaced:
        owner, name, original = _replaced.pop()
        if original is None:
            delattr(owner, name)   # the instance attribute: the method shows again
        else:
            setattr(owner, name, original)


#: Pillow's PNG options: zlib level 3 instead of its default 6 (the report's 32 PNGs:
#: 3.05 MB instead of 2.66 MB, their encoding about a quarter less CPU time)
_PNG_OPTIONS: dict[str, Any] = {"compress_level": 3}

#: the rcParams under which ``Figure.set_layout_engine(None)`` removes the engine
_NO_ENGINE: dict[Any, Any] = {"figure.autolayout": False, "figure.constrained_layout.use": False}


def _load_figure(data: bytes) -> Figure:
    """``pickle.loads`` for a figure, with matplotlib's transform graph keyed anew.

    matplotlib (3.11 included) pickles each transform's parents keyed by their
    ``id()`` in the process that pickled them, and unpickling keeps those keys; a
    transform made later at such an address then overwrites, and on its death
    deletes, the entry of an unpickled parent, which stops being invalidated and
    draws at a stale place. That happened to about one figure in 40 written from a
    pickle in the process that had made and freed the original (a title or an axis
    label moved by 10 to 230 pt in the SVG and PDF). Here each parent is keyed by its
    own ``id()``, as ``TransformNode.set_children`` keys it.
    """
    from matplotlib.transforms import TransformNode

    def setstate(self: Any, state: dict[str, Any]) -> None:
        self.__dict__ = state
        parents: dict[int, weakref.ref[Any]] = {}

        def forget(key: int) -> Callable[[weakref.ref[Any]], None]:
            def drop(_: weakref.ref[Any]) -> None:   # the parent died
                parents.pop(key, None)
            return drop

        for parent in state.get("_parents", {}).values():
            if parent is not None:
                parents[id(parent)] = weakref.ref(parent, forget(id(parent)))
        self._parents = parents

    with _LOADING:
        original = TransformNode.__dict__.get("__setstate__")
        if original is None:   # transforms pickle another way: load them as matplotlib does
            fig = pickle.loads(data)
        else:
            try:
                setattr(TransformNode, "__setstate__", setstate)   # noqa: B010
                fig = pickle.loads(data)
            finally:
                setattr(TransformNode, "__setstate__", original)   # noqa: B010
    if not isinstance(fig, Figure):
        raise TypeError(f"expected a pickled matplotlib Figure, got {type(fig).__name__}")
    return fig


#: held while :func:`_load_figure` has replaced ``TransformNode.__setstate__``
_LOADING = threading.Lock()


#: what a worker process runs: the caller's sys.path, then jobs (see _serve)
_BOOT = ("import pickle, sys; sys.path[:] = pickle.load(sys.stdin.buffer); "
         "from planarm.report.figures import _serve; _serve()")


def _serve(jobs: IO[bytes] | None = None, answers: IO[bytes] | None = None) -> None:
    """The loop of a worker process of :class:`FigureWriter`: read ``(pickled figure,
    out_dir, stem, rcParams)`` jobs from ``jobs`` (default stdin) until it closes;
    answer each on ``answers`` (default stdout) with ``None`` (written) or the error
    and its traceback as text."""
    import signal
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the caller's to handle
    import gc

    gc.freeze()   # what it started with (imports, a forked parent's objects) stays: the
    # garbage collector no longer walks it after each few figures
    if answers is None:
        answers = os.fdopen(os.dup(1), "wb")
        os.dup2(2, 1)  # anything printed goes to stderr, not into the answers
    if jobs is None:
        jobs = sys.stdin.buffer
    while True:
        try:
            data, out_dir, stem, params = pickle.load(jobs)
        except EOFError:
            return
        try:
            with matplotlib.rc_context(params):  # the caller's, as it would render
                save_figure(_load_figure(data), out_dir, stem)
            answer = None
        except Exception as exc:
            answer = (f"{type(exc).__name__}: {exc}", traceback.format_exc())
        pickle.dump(answer, answers)
        answers.flush()


class _Worker:
    """A process that writes figures sent to it over a pipe: forked from this one
    where that is safe (:func:`planarm._fork.available`: it starts with matplotlib
    imported), else a new ``python -c`` interpreter."""

    def __init__(self) -> None:
        from .. import _fork

        self.proc: subprocess.Popen[bytes] | _fork.Child
        if _fork.available():
            try:
                self.proc = _fork.Child(_serve)
            except OSError:   # no fork (memory, process limit): a new interpreter may start
                pass
            else:
                self.stdin, self.stdout = self.proc.stdin, self.proc.stdout
                return
        self.proc = subprocess.Popen([sys.executable, "-c", _BOOT], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE)
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.stdin, self.stdout = self.proc.stdin, self.proc.stdout
        with contextlib.suppress(OSError):  # if it died already, write() says so
            pickle.dump(list(sys.path), self.stdin)
            self.stdin.flush()

    def write(self, data: bytes, out_dir: str, stem: str, params: dict[Any, Any]) -> None:
        try:
            pickle.dump((data, out_dir, stem, params), self.stdin)
            self.stdin.flush()
            answer = pickle.load(self.stdout)
        except (EOFError, OSError) as exc:
            raise _WorkerDied(f"a figure-writing process stopped (exit status "
                              f"{self.proc.wait()}; its error, if any, is on stderr above)"
                              ) from exc
        if answer is not None:
            message, trace = answer
            raise _WorkerError(message, trace)

    def stop(self) -> None:
        """Close its stdin: it ends after the figure it is writing."""
        with contextlib.suppress(OSError):
            self.stdin.close()

    def join(self) -> None:
        self.proc.wait()
        self.stdout.close()


#: workers started ahead of a FigureWriter (:func:`start_workers`), for it to take
_spare: list[_Worker] = []


def start_workers(n: int) -> None:
    """Start ``n`` figure-writing processes now, for the next :class:`FigureWriter` to
    take: forked now, while the caller runs no other thread (a new interpreter later
    would spend about a second of CPU time importing matplotlib), or started as new
    interpreters whose start overlaps what the caller does before it writes figures
    (``planarm reproduce``: the study's runs). Workers a writer does not take end with
    this process."""
    while len(_spare) < n:
        _spare.append(_Worker())


class _WorkerDied(RuntimeError):
    """A worker process that stopped before answering."""


class _WorkerError(RuntimeError):
    """An error raised in a worker process; ``str`` is its message, ``trace`` its
    traceback there."""

    def __init__(self, message: str, trace: str):
        super().__init__(message)
        self.trace = trace

    def __str__(self) -> str:
        return f"{self.args[0]}\n\nin the worker process:\n{self.trace}"


class FigureWriter:
    """Writes figures (:func:`save_figure`) in worker processes while the caller goes on.

    The figures are drawn by the caller, so an error in a drawing function is raised
    where it happened; the writer pickles each figure and a worker lays it out and
    saves it (matplotlib's rendering is most of the time a report takes). A figure
    that cannot be pickled, and every figure when ``workers`` is 0, is written in this
    process at once. A figure that cannot be written raises a ``RuntimeError`` naming
    it (from :meth:`submit` when written here, else from :meth:`poll` or :meth:`wait`,
    with the worker's error and traceback as its ``__cause__``); leaving the ``with``
    block on an error drops what has not started and waits for the workers, so none
    writes after the block. :meth:`wait` writes the figures no worker has started yet
    in this process, so that the caller's core renders too once its own work is done
    (one worker and the caller keep two cores busy).

    A worker renders under the caller's ``rcParams`` (as of :meth:`submit`), so its
    files are the bytes this process would write. A worker is forked from the caller
    while that is safe (Linux, and the caller runs no other thread:
    :func:`planarm._fork.available`), so that it starts with matplotlib imported;
    otherwise it is a new interpreter (``python -c``, the caller's ``sys.path``). Neither
    re-runs the caller's ``__main__`` script as ``multiprocessing``'s spawned children
    do, so a script needs no ``if __name__ == "__main__"`` guard.

    Parameters
    ----------
    out_dir : str
        Where ``<stem>.png`` and ``<stem>.svg`` go.
    workers : int
        Worker processes; 0 writes every figure in this process.
    done : callable, optional
        Called (in this process and thread) with the stem of each figure written.
    """

    def __init__(self, out_dir: str, workers: int, done: Callable[[str], None] | None = None):
        self.out_dir = out_dir
        self._done = done or (lambda stem: None)
        self._pending: list[tuple[str, Future[None], tuple[bytes, dict[Any, Any]] | None]] = []
        self._workers: list[_Worker] = []
        self._pool: ThreadPoolExecutor | None = None
        if workers > 0:
            import queue

            self._idle: queue.Queue[_Worker] = queue.Queue()
            try:
                for _ in range(workers):  # started now (or before, by start_workers):
                    # they import while the caller draws
                    self._workers.append(_spare.pop() if _spare else _Worker())
                    self._idle.put(self._workers[-1])
            except BaseException:
                self.close()
                raise
            self._pool = ThreadPoolExecutor(workers, thread_name_prefix="planarm-figures")

    def _write(self, data: bytes, stem: str, params: dict[Any, Any]) -> None:
        worker = self._idle.get()
        try:
            worker.write(data, self.out_dir, stem, params)
        finally:
            self._idle.put(worker)

    def submit(self, fig: Figure, stem: str) -> None:
        """Write ``fig`` as ``stem.png`` and ``stem.svg``, in a worker when there is one."""
        data = None
        pool = self._pool
        if pool is not None:
            try:
                data = pickle.dumps(fig, protocol=pickle.HIGHEST_PROTOCOL)
            except Exception:  # e.g. a lambda in a formatter: written here instead
                data = None
        if data is None or pool is None:
            try:
                save_figure(fig, self.out_dir, stem)
            except Exception as exc:
                raise RuntimeError(f"figure {stem!r} could not be written: "
                                   f"{type(exc).__name__}: {exc}") from exc
            self._done(stem)
        else:
            # the figure renders under the caller's rcParams there too (what is read
            # at draw time: lazily made tick labels, for one)
            params: dict[Any, Any] = {k: v for k, v in matplotlib.rcParams.items()
                                      if k != "backend"}
            self._pending.append((stem, pool.submit(self._write, data, stem, params),
                                  (data, params)))
        self.poll()

    def _write_here(self, data: bytes, stem: str, params: dict[Any, Any]) -> Future[None]:
        """Write a figure sent to no worker yet in this process, as a worker would (from
        its pickle, under the same rcParams: the same bytes); a finished future."""
        done: Future[None] = Future()
        try:
            with matplotlib.rc_context(params):
                save_figure(_load_figure(data), self.out_dir, stem)
        except Exception as exc:
            done.set_exception(exc)
        else:
            done.set_result(None)
        return done

    def poll(self) -> None:
        """Report the figures the workers have finished (in the order submitted)."""
        while self._pending and self._pending[0][1].done():
            self._collect(*self._pending.pop(0)[:2])

    def wait(self) -> None:
        """Wait for every figure; raise the first failure. Meanwhile this process writes
        the figures no worker has started, last submitted first (a worker would
        otherwise take them while this process only waits)."""
        while self._pending:
            for k in range(len(self._pending) - 1, -1, -1):
                stem, future, job = self._pending[k]
                if job is not None and future.cancel():   # not started: written here
                    self._pending[k] = (stem, self._write_here(job[0], stem, job[1]), None)
                    break
            else:   # every figure left is being written by a worker
                self._collect(*self._pending.pop(0)[:2])
                continue
            self.poll()

    def _collect(self, stem: str, future: Future[None]) -> None:
        try:
            future.result()
        except _WorkerDied as exc:
            raise RuntimeError(f"figure {stem!r} could not be written: {exc}") from exc
        except _WorkerError as exc:
            raise RuntimeError(f"figure {stem!r} could not be written: {exc.args[0]}"
                               ) from exc
        except Exception as exc:   # written here (wait)
            raise RuntimeError(f"figure {stem!r} could not be written: "
                               f"{type(exc).__name__}: {exc}") from exc
        self._done(stem)

    def close(self, *, cancel: bool = False) -> None:
        """Stop the workers after the figures they are writing (with ``cancel``, drop
        those not started)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None
        for worker in self._workers:
            worker.stop()
        for worker in self._workers:
            worker.join()
        self._workers = []

    def __enter__(self) -> "FigureWriter":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close(cancel=exc_type is not None)


_SUP = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


class _LogFormatter(LogFormatterSciNotation):
    """matplotlib's log-axis labels (10⁻², 2×10⁻²) in Unicode instead of mathtext,
    which is parsed anew for every label drawn."""

    def __call__(self, x: float, pos: int | None = None) -> str:
        s = str(super().__call__(x, pos))
        m = re.fullmatch(r"\$\\mathdefault\{(.*)\}\$", s)
        if m is None:
            return s
        body = re.sub(r"\^\{(-?\d+)\}", lambda e: e.group(1).translate(_SUP), m.group(1))
        return body.replace(r"\times", "×")


def _log_y(ax: Axes) -> None:
    """A base-10 log scale on ``ax``'s y axis, with Unicode tick labels."""
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(_LogFormatter(10.0))
    ax.yaxis.set_minor_formatter(_LogFormatter(10.0))


def _log_x(ax: Axes) -> None:
    """A base-10 log scale on ``ax``'s x axis, with Unicode tick labels."""
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(_LogFormatter(10.0))
    ax.xaxis.set_minor_formatter(_LogFormatter(10.0))


def _new(figsize: tuple[float, float] = (6.0, 3.4)) -> Figure:
    with matplotlib.rc_context(STYLE):
        return Figure(figsize=figsize, layout="constrained")


def _one_panel(plot: Callable[[Result, Axes], object], res: Result, title: str,
               figsize: tuple[float, float] = (6.0, 3.4)) -> Draw:
    """A drawing function: one axes filled by a :mod:`planarm.plotting` function."""
    def draw() -> Figure:
        fig = _new(figsize)
        ax = fig.subplots()
        with matplotlib.rc_context(STYLE):
            plot(res, ax)
        ax.set_title(title)
        return fig
    return draw


def _joints(res: Result, title: str) -> Draw:
    return _one_panel(plotting.plot_joints, res, title)


#: the initial step of a torque plot: the first STEP_FRACTION of the run, at most STEP_MAX
STEP_FRACTION, STEP_MAX = 0.1, 0.5


def _torques(res: Result, title: str) -> Draw:
    """Two panels: the initial step at full scale (left) and the whole run scaled to
    its steady part (right, ``t`` after the step window), where a curve that leaves
    the axis is clipped and its peak written in the corner."""
    def draw() -> Figure:
        fig = _new((8.4, 3.4))
        ax1, ax2 = fig.subplots(1, 2, width_ratios=(1, 2))
        t, tau = res.t, res.tau
        t_step = min(STEP_MAX, STEP_FRACTION * (t[-1] - t[0])) + t[0]
        early = t <= t_step
        with matplotlib.rc_context(STYLE):
            for i in range(res.n):
                ax1.plot(t[early], tau[early, i], label=f"τ{_sub(i + 1)}")
            plotting.plot_torques(res, ax2)
        ax1.set_xlabel("time [s]")
        ax1.set_ylabel("torque [N m]")
        ax1.set_title(f"initial step, t ≤ {t_step - t[0]:g} s")
        ax1.legend()
        steady = tau[~early] if np.any(~early) else tau
        lo, hi = float(steady.min()), float(steady.max())
        pad = 0.08 * max(hi - lo, 1e-3 * max(1.0, abs(hi), abs(lo)))
        ax2.get_legend().remove()  # the left panel's legend names the same lines
        ax2.set_ylim(lo - pad, hi + pad)
        peak = int(np.argmax(np.abs(tau).max(axis=1)))
        j = int(np.argmax(np.abs(tau[peak])))
        head = f"whole run, scaled to t > {t_step - t[0]:g} s"
        if tau[peak, j] > hi + pad or tau[peak, j] < lo - pad:
            head += (f"\nclipped: peak τ{_sub(j + 1)} = {tau[peak, j]:.4g} N m at "
                     f"t = {t[peak]:.2f} s (left)")
        ax2.set_title(head)
        fig.suptitle(title)
        return fig
    return draw


def _path(res: Result, title: str) -> Draw:
    return _one_panel(plotting.plot_path, res, title, (4.6, 4.2))


def _pose(res: Result, title: str) -> Draw:
    def draw() -> Figure:
        fig = _new((6.0, 4.2))
        axs = fig.subplots(2, 1, sharex=True)
        axs[0].plot(res.t, res.x[:, 0], label="x")
        axs[0].plot(res.t, res.x[:, 1], label="y")
        axs[0].plot(res.t, res.x_ref[:, 0], "k--", lw=0.8, label="initial x, y")
        axs[0].plot(res.t, res.x_ref[:, 1], "k--", lw=0.8)
        axs[0].set_ylabel("position [m]")
        axs[0].legend()
        axs[1].plot(res.t, np.rad2deg(res.x[:, 2]), label="φ")
        axs[1].plot(res.t, np.rad2deg(res.x_ref[:, 2]), "k--", lw=0.8, label="initial φ")
        axs[1].set_ylabel("orientation [deg]")
        axs[1].set_xlabel("time [s]")
        axs[1].legend()
        fig.suptitle(title)
        return fig
    return draw


def _arm_figure(arm: PlanarArm, q_deg: tuple[float, ...] = (30.0, 45.0, -15.0)) -> Draw:
    def draw() -> Figure:
        fig = _new((8.4, 4.0))
        ax1, ax2 = fig.subplots(1, 2)
        q = np.deg2rad(q_deg[:arm.n] if arm.n == 3 else np.full(arm.n, 20.0))
        pts = joint_positions(arm, q)
        ax1.plot(pts[:, 0], pts[:, 1], "-o", color="C0", lw=3, ms=6)
        ax1.plot(pts[0, 0], pts[0, 1], "ks", ms=9)
        for k in range(arm.n):
            mid = (pts[k] + pts[k + 1]) / 2
            ax1.annotate(f"a{_sub(k + 1)} = {arm.lengths[k]:g} m", mid,
                         textcoords="offset points", xytext=(6, -12), fontsize=8)
        ax1.annotate("end effector", pts[-1], textcoords="offset points", xytext=(-8, 4),
                     ha="right", fontsize=9)
        ax1.set_title("the arm at q = [" + ", ".join(f"{a:g}" for a in np.rad2deg(q))
                      + "] deg")
        ax1.set_xlabel("x [m]")
        ax1.set_ylabel("y [m]")
        ax1.set_aspect("equal", adjustable="datalim")
        ax1.annotate("", xy=(0.06, 0.62), xytext=(0.06, 0.9), xycoords="axes fraction",
                     arrowprops={"arrowstyle": "->", "color": "gray"})
        ax1.text(0.09, 0.72, "g", color="gray", transform=ax1.transAxes)
        # reachable workspace: any orientation (annulus) and phi = 0 (sampled by IK)
        reach = arm.reach
        inner = max(0.0, 2 * arm.lengths.max() - reach)
        th = np.linspace(0, 2 * np.pi, 361)
        ax2.fill(reach * np.cos(th), reach * np.sin(th), color="C0", alpha=0.15,
                 label="reachable, any φ")
        if inner > 0:
            ax2.fill(inner * np.cos(th), inner * np.sin(th), color="white")
        if arm.n == 3:
            g = np.linspace(-reach, reach, 161)
            X, Y = np.meshgrid(g, g)
            # phi = 0: the wrist centre (x - a3, y) must lie in links 1-2's annulus
            a1, a2, a3 = arm.lengths
            rw = np.hypot(X - a3, Y)
            ok = (rw >= abs(a1 - a2) - 1e-12) & (rw <= a1 + a2 + 1e-12)
            ax2.contourf(X, Y, ok.astype(float), levels=[0.5, 1.5], colors=["C1"], alpha=0.35)
            ax2.plot([], [], "s", color="C1", alpha=0.5, label="reachable with φ = 0")
            circ = 1.5 + 0.5 * np.cos(th), 0.5 * np.sin(th)
            ax2.plot(*circ, "k--", lw=1, label="circle of Table 4")
        ax2.set_aspect("equal")
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("y [m]")
        ax2.set_title(f"workspace (reach {reach:g} m)")
        ax2.legend(loc="lower left", fontsize=7)
        return fig
    return draw


def _comparison_bars(study: Study, experiment: str, metric: str, ylabel: str,
                     title: str) -> Draw:
    def draw() -> Figure:
        fig = _new((6.0, 3.2))
        ax = fig.subplots()
        names = study.controllers(experiment)
        vals = []
        for c in names:
            m = study.results[experiment, c].metrics().to_dict()[metric]
            vals.append(np.mean(m) if isinstance(m, list) else m)
        labels = [NAMES.get(c, c).replace(" Compensation", "\ncompensation") for c in names]
        ax.bar(labels, vals, color=[f"C{i}" for i in range(len(names))])
        _log_y(ax)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.set_xticks(range(len(names)), labels, rotation=30, ha="right",
                      rotation_mode="anchor")
        return fig
    return draw


def figure_specs(study: Study) -> list[FigureSpec]:
    """Every figure of the report (and ours beyond it) for a study."""
    s = study
    specs = [FigureSpec("fig01_arm", "The 3-DOF planar arm (Table 2) and its reachable "
                        "workspace.", _arm_figure(s.arm), "arm", "Figure 1")]
    setpoint_figs = {"pd": ("Figure 2", "Figure 3"), "ctc": ("Figure 4", "Figure 5"),
                     "impedance": ("Figure 8", "Figure 9"), "smc": ("Figure 10", "Figure 11"),
                     "pdg": ("", ""), "pid": ("", "")}
    for c, (fj, ft) in setpoint_figs.items():
        res = s.get("setpoint", c)
        if res is None:
            continue
        nm = NAMES[c]
        specs.append(FigureSpec(f"setpoint_{c}_joints", f"Joint angles under {nm} (set point).",
                                _joints(res, f"joint angles, {nm}"), "setpoint", fj))
        specs.append(FigureSpec(f"setpoint_{c}_torques", f"Joint torques under {nm} (set point).",
                                _torques(res, f"joint torques, {nm}"), "setpoint", ft))
    for c, fig in (("open", "Figure 6"), ("gravity", "Figures 7 and 12")):
        res = s.get("hold", c)
        if res is not None:
            specs.append(FigureSpec(f"hold_{c}_joints", f"Joint angles under {NAMES[c]} "
                                    f"(holding q0 = [14, 5, -9] deg).",
                                    _joints(res, f"joint angles, {NAMES[c]}"), "hold", fig))
    res = s.get("hold", "gravity")
    if res is not None:
        specs.append(FigureSpec("hold_gravity_pose", "End-effector position and orientation "
                                "under gravity compensation.",
                                _pose(res, "end effector, gravity compensation"), "hold",
                                "Figure 13"))
    for c, fig in (("open", "Figure 14"), ("gravity", "Figure 15")):
        res = s.get("hold", c)
        if res is not None:
            specs.append(FigureSpec(f"hold_{c}_path", f"End-effector path under {NAMES[c]}.",
                                    _path(res, f"end-effector path, {NAMES[c]}"), "hold", fig))
    circle_figs = {"pd": "Figure 16", "ctc": "Figure 17", "impedance": "Figure 18",
                   "smc": "Figure 19", "pdg": "", "pid": ""}
    for c, fig in circle_figs.items():
        res = s.get("circle", c)
        if res is None:
            continue
        specs.append(FigureSpec(f"circle_{c}_path", f"End-effector circle tracking under "
                                f"{NAMES[c]}.", _path(res, f"circle tracking, {NAMES[c]}"),
                                "circle", fig))
    specs.append(FigureSpec("compare_setpoint_rms", "Mean joint RMS error on the set point, "
                            "per controller (log scale).",
                            _comparison_bars(s, "setpoint", "rms_joint", "mean RMS [rad]",
                                             "set point: joint RMS"), "comparison"))
    specs.append(FigureSpec("compare_circle_rms", "Task-space RMS error on the circle, per "
                            "controller (log scale).",
                            _comparison_bars(s, "circle", "rms_task", "RMS [m]",
                                             "circle: task-space RMS"), "comparison"))
    return specs
