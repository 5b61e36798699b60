"""Tests of :class:`planarm.report.figures.FigureWriter` and :func:`save_figure`: the
figures written by worker processes are the ones written in this process; failures
name the figure and leave no file behind; a script needs no ``__main__`` guard. Also
the files themselves: resolution, formats, the smallest text, the data CSV, the torque
plots' two panels and the GIFs' crop."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import matplotlib
import pytest
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from planarm.report.figures import (DPI, FORMATS, MIN_FONT_PT, FigureWriter, _LogFormatter,
                                    figure_data, save_figure)


def line_figure(title="a line"):
    fig = Figure(figsize=(3.0, 2.0), layout="constrained")
    ax = fig.subplots()
    ax.plot([0.0, 1.0, 2.0], [0.0, 1.0, 0.5], label="q₁")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [rad]")
    ax.set_title(title)
    ax.legend()
    return fig


def files(d):
    return sorted(p.name for p in d.iterdir())


def written(*stems):
    """The files :func:`save_figure` writes for these stems, sorted."""
    return sorted(f"{stem}.{ext}" for stem in stems for ext in FORMATS)


@pytest.mark.parametrize("workers", [0, 1, 2])
def test_writer_writes_every_format_and_reports_each(tmp_path, workers):
    done = []
    with FigureWriter(str(tmp_path), workers, done=done.append) as w:
        for k in range(3):
            w.submit(line_figure(f"figure {k}"), f"f{k}")
        w.wait()
    assert sorted(done) == ["f0", "f1", "f2"]
    assert files(tmp_path) == written("f0", "f1", "f2")


def assert_worker_writes_what_this_process_writes(tmp_path):
    (tmp_path / "here").mkdir()
    (tmp_path / "there").mkdir()
    save_figure(line_figure(), str(tmp_path / "here"), "f")
    with FigureWriter(str(tmp_path / "there"), 1) as w:
        w.submit(line_figure(), "f")
        w.wait()
    for name in written("f"):
        assert (tmp_path / "here" / name).read_bytes() == (tmp_path / "there" / name).read_bytes()


def test_workers_write_the_same_bytes_as_this_process(tmp_path):
    assert_worker_writes_what_this_process_writes(tmp_path)


def test_workers_render_under_the_callers_rcparams(tmp_path):
    with matplotlib.rc_context({"xtick.color": "red", "ytick.labelsize": 14,
                                "grid.linestyle": ":"}):
        assert_worker_writes_what_this_process_writes(tmp_path)


def test_save_figure_keeps_the_layout_engine_and_lays_out_once(tmp_path):
    fig = line_figure()
    engine = fig.get_layout_engine()
    calls = []
    real = engine.execute
    engine.execute = lambda f: (calls.append(1), real(f))[1]
    save_figure(fig, str(tmp_path), "f")
    assert len(calls) == 1
    assert fig.get_layout_engine() is engine


def test_layout_and_png_measure_each_text_once(tmp_path, monkeypatch):
    """The layout and the PNG share one Agg renderer, so the extents of a text measured
    for the layout serve the PNG (matplotlib caches them per renderer)."""
    from collections import Counter

    from matplotlib.backends.backend_agg import RendererAgg

    fig = line_figure()
    canvas = fig.canvas
    seen = Counter()
    real = RendererAgg.get_text_width_height_descent

    def measure(self, s, prop, ismath):
        seen[s, prop.get_size_in_points(), self.dpi] += 1
        return real(self, s, prop, ismath)

    monkeypatch.setattr(RendererAgg, "get_text_width_height_descent", measure)
    save_figure(fig, str(tmp_path), "f")
    assert {"a line", "time [s]", "q₁"} <= {s for s, _, _ in seen}
    assert {dpi for _, _, dpi in seen} == {DPI}
    assert max(seen.values()) == 1, [k for k, v in seen.items() if v > 1]
    assert fig.canvas is canvas   # the figure's own canvas is put back


def aspect_figure(layout):
    """Equal axes adjusted by their data limits (changed when drawn) and a log axis."""
    import numpy as np

    fig = Figure(figsize=(5.0, 2.5), layout=layout)
    ax1, ax2 = fig.subplots(1, 2)
    th = np.linspace(0.0, 2.0 * np.pi, 200)
    ax1.plot(3.0 * np.cos(th), 0.4 * np.sin(th), label="ellipse")
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_title("equal axes")
    ax2.plot(th, np.exp(3.0 * th), label="exp")
    ax2.set_yscale("log")
    ax2.legend()
    return fig


@pytest.mark.parametrize("layout", [None, "constrained"])
def test_png_is_the_one_savefig_writes(tmp_path, layout):
    """save_figure's PNG (laid out by save_figure, drawn on the layout's canvas) is the
    one savefig writes of the same figure, and its tick locators are left as they were."""
    import numpy as np
    from PIL import Image

    from planarm.report.figures import STYLE, _PNG_OPTIONS

    fig = aspect_figure(layout)
    locators = [(a.get_major_locator(), a.get_minor_locator())
                for ax in fig.axes for a in (ax.xaxis, ax.yaxis)]
    save_figure(fig, str(tmp_path), "f")
    assert locators == [(a.get_major_locator(), a.get_minor_locator())
                        for ax in fig.axes for a in (ax.xaxis, ax.yaxis)]
    assert all(a.isDefault_majloc for ax in fig.axes for a in (ax.xaxis, ax.yaxis))
    ref = aspect_figure(layout)
    with matplotlib.rc_context(STYLE):   # as save_figure draws
        ref.savefig(tmp_path / "ref.png", dpi=DPI, pil_kwargs=dict(_PNG_OPTIONS))
    with Image.open(tmp_path / "f.png") as a, Image.open(tmp_path / "ref.png") as b:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("workers", [0, 1])
def test_a_figure_that_fails_to_render_is_named_and_leaves_no_file(tmp_path, workers):
    bad = line_figure(r"$\notacommand$")  # mathtext fails when drawn, not before
    with pytest.raises(RuntimeError, match=r"figure 'bad' could not be written: ValueError"):
        with FigureWriter(str(tmp_path), workers) as w:
            w.submit(line_figure(), "good")
            w.submit(bad, "bad")
            w.wait()
    assert files(tmp_path) == written("good")


def test_worker_error_carries_its_traceback(tmp_path):
    with pytest.raises(RuntimeError) as exc:
        with FigureWriter(str(tmp_path), 1) as w:
            w.submit(line_figure(r"$\notacommand$"), "bad")
            w.wait()
    cause = str(exc.value.__cause__)
    assert "in the worker process" in cause and "Traceback" in cause and "save_figure" in cause


def test_a_worker_that_dies_is_an_error_naming_the_figure(tmp_path):
    with pytest.raises(RuntimeError, match=r"figure 'f' could not be written: a "
                                           r"figure-writing process stopped"):
        with FigureWriter(str(tmp_path), 1) as w:
            w._workers[0].proc.kill()
            w.submit(line_figure(), "f")
            w.wait()
    assert files(tmp_path) == []


def test_an_unpicklable_figure_is_written_here(tmp_path):
    fig = line_figure()
    fig.axes[0].xaxis.set_major_formatter(FuncFormatter(lambda x, pos: f"{x:g}"))
    done = []
    with FigureWriter(str(tmp_path), 1, done=done.append) as w:
        w.submit(fig, "f")
        w.wait()
    assert done == ["f"] and files(tmp_path) == written("f")


def test_a_script_without_main_guard_runs_once(tmp_path):
    """Workers are fresh interpreters, not multiprocessing children: the caller's script
    is not run again in them."""
    script = tmp_path / "script.py"
    script.write_text(textwrap.dedent("""\
        import sys
        from matplotlib.figure import Figure
        from planarm.report.figures import FigureWriter
        print("script body")
        fig = Figure()
        fig.subplots().plot([0, 1], [0, 1])
        with FigureWriter(sys.argv[1], 2) as w:
            w.submit(fig, "f")
            w.wait()
        """), encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    r = subprocess.run([sys.executable, str(script), str(out)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("script body") == 1
    assert files(out) == written("f")


@pytest.mark.parametrize("ylim, x, label", [
    ((1e-3, 1e6), 1.0, "10⁰"), ((1e-3, 1e6), 0.01, "10⁻²"), ((1e-3, 1e6), 1e5, "10⁵"),
    ((1e-3, 1e6), 0.02, ""), ((0.01, 0.05), 0.02, "2×10⁻²")])
def test_log_labels_are_matplotlibs_in_unicode(ylim, x, label):
    ax = Figure().subplots()
    ax.set_yscale("log")
    ax.set_ylim(*ylim)
    f = _LogFormatter(10.0)
    f.set_axis(ax.yaxis)
    f.set_locs(ax.yaxis.get_majorticklocs())
    assert f(x) == label


def test_the_files_of_a_figure(tmp_path):
    from PIL import Image

    fig = line_figure()
    names = save_figure(fig, str(tmp_path), "f")
    assert list(names) == [f"f.{ext}" for ext in ("png", "svg", "pdf", "csv")]
    with Image.open(tmp_path / "f.png") as im:
        assert im.size == (3 * DPI, 2 * DPI)  # figsize (3, 2) in
        assert im.info["dpi"] == pytest.approx((DPI, DPI), abs=0.1)
    assert DPI >= 200
    assert (tmp_path / "f.pdf").read_bytes().startswith(b"%PDF-")
    assert b"CreationDate" not in (tmp_path / "f.pdf").read_bytes()
    assert "<svg" in (tmp_path / "f.svg").read_text(encoding="utf-8")


def test_no_text_smaller_than_the_minimum_at_print_size(tmp_path):
    fig = line_figure()
    ax = fig.axes[0]
    ax.legend(fontsize=6)
    ax.annotate("small", (1.0, 1.0), fontsize=5)
    ax.tick_params(labelsize=7)
    save_figure(fig, str(tmp_path), "f")
    from matplotlib.text import Text

    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_text()]
    labels = ax.get_xticklabels() + ax.get_yticklabels()
    assert labels and all(t.get_fontsize() >= MIN_FONT_PT for t in labels)
    assert len(sizes) > 8 and min(sizes) >= MIN_FONT_PT >= 9


def test_figure_data_is_what_was_drawn():
    import csv
    import io

    import numpy as np

    fig = Figure()
    ax1, ax2 = fig.subplots(1, 2)
    t = np.linspace(0.0, 1.0, 7)
    ax1.plot(t, t ** 2, label="q₁")
    ax1.plot(t, -t)  # unlabelled
    ax1.set_title("angles")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("joint angle [rad]")
    ax2.plot(t, t ** 2, label="q₁")  # the same line again, another panel: written again
    ax2.plot(t, t ** 2, label="q₁")  # the same line twice in one panel: written once
    ax2.bar(["PD", "CTC"], [0.5, 0.25])
    ax2.set_title("zoom")
    fig.canvas.draw()
    rows = list(csv.DictReader(io.StringIO(figure_data(fig))))
    by = {}
    for r in rows:
        by.setdefault((r["panel"], r["series"]), []).append(r)
    assert set(by) == {("angles", "q₁"), ("angles", "line 2"), ("zoom", "q₁"), ("zoom", "bars")}
    got = np.array([[float(r["x"]), float(r["y"])] for r in by[("angles", "q₁")]])
    np.testing.assert_allclose(got, np.c_[t, t ** 2], rtol=1e-9)
    assert {r["x_label"] for r in by[("angles", "q₁")]} == {"time [s]"}
    assert {r["y_label"] for r in by[("angles", "q₁")]} == {"joint angle [rad]"}
    assert len(by[("zoom", "q₁")]) == t.size
    assert [(r["x"], float(r["y"])) for r in by[("zoom", "bars")]] == [("PD", 0.5),
                                                                      ("CTC", 0.25)]


@pytest.fixture(scope="module")
def ctc_setpoint():
    from planarm import experiments

    return experiments.get("setpoint").run("ctc")


def test_torque_plot_shows_the_step_and_the_steady_part(ctc_setpoint):
    import numpy as np

    from planarm.report.figures import STEP_FRACTION, STEP_MAX, _torques

    res = ctc_setpoint
    fig = _torques(res, "joint torques, CTC")()
    fig.canvas.draw()
    step, whole = fig.axes
    t_step = min(STEP_MAX, STEP_FRACTION * res.t[-1])
    peak = np.abs(res.tau).max()
    assert peak > 10 * np.abs(res.tau[res.t > t_step]).max()  # a real spike
    # left: only the step, at full scale
    x = np.concatenate([ln.get_xdata() for ln in step.get_lines()])
    assert x.max() <= t_step + 1e-12
    assert step.get_ylim()[1] >= res.tau.max()
    assert step.get_ylim()[0] <= res.tau[res.t <= t_step].min()
    # right: the whole run, scaled to the steady part, the clipped peak written out
    lo, hi = whole.get_ylim()
    steady = res.tau[res.t > t_step]
    assert lo <= steady.min() and hi >= steady.max() and hi < peak
    assert (hi - lo) < 1.3 * (steady.max() - steady.min())
    assert whole.get_lines()[0].get_xdata()[-1] == res.t[-1]
    i, j = np.unravel_index(np.argmax(np.abs(res.tau)), res.tau.shape)
    assert f"clipped: peak τ{'₁₂₃'[j]} = {res.tau[i, j]:.4g} N m" in whole.get_title()


def test_gif_is_cropped_to_the_motion(tmp_path):
    import numpy as np
    from PIL import Image

    from planarm import experiments
    from planarm.kinematics import joint_positions
    from planarm.report.animation import motion_box, write_gif

    res = experiments.get("circle").run("ctc")
    x0, y0, x1, y1 = motion_box(res)
    pts = joint_positions(res.arm, res.q).reshape(-1, 2)
    assert (pts[:, 0] > x0).all() and (pts[:, 0] < x1).all()
    assert (pts[:, 1] > y0).all() and (pts[:, 1] < y1).all()
    n = write_gif(res, str(tmp_path / "c.gif"), title="CTC")
    with Image.open(tmp_path / "c.gif") as im:
        assert im.n_frames == n > 10
        width, height = im.size
        ink = np.zeros((height, width), bool)
        for k in range(0, n, 5):
            im.seek(k)
            a = np.asarray(im.convert("L"))
            ink |= a < 200
    body = ink[40:]  # below the title strip
    cols, rows = np.flatnonzero(body.any(axis=0)), np.flatnonzero(body.any(axis=1))
    # the arm's motion fills the picture: at most 12 % white on each side
    assert cols[0] < 0.12 * width and cols[-1] > 0.88 * width
    assert rows[0] < 0.12 * body.shape[0] and rows[-1] > 0.88 * body.shape[0]
    assert ink[:30].any()  # the title


def test_wait_writes_the_figures_no_worker_started_here(tmp_path, monkeypatch):
    """While one worker writes the first figure, wait() writes the others in this
    process (the same bytes), and reports every figure once, in order."""
    import threading

    from planarm.report import figures as F

    (tmp_path / "ref").mkdir()
    (tmp_path / "out").mkdir()
    for k in range(4):
        save_figure(line_figure(f"figure {k}"), str(tmp_path / "ref"), f"f{k}")
    gate = threading.Event()
    sent = []
    real = F._Worker.write

    def slow_write(self, data, out_dir, stem, params):
        sent.append(stem)
        gate.wait(120)          # held until this process has written the rest
        return real(self, data, out_dir, stem, params)

    here = []
    real_here = F.FigureWriter._write_here

    def write_here(self, data, stem, params):
        here.append(stem)
        done = real_here(self, data, stem, params)
        if len(here) == 3:
            gate.set()
        return done

    monkeypatch.setattr(F._Worker, "write", slow_write)
    monkeypatch.setattr(F.FigureWriter, "_write_here", write_here)
    done = []
    with FigureWriter(str(tmp_path / "out"), 1, done=done.append) as w:
        for k in range(4):
            w.submit(line_figure(f"figure {k}"), f"f{k}")
        w.wait()
    assert sent == ["f0"] and here == ["f3", "f2", "f1"]
    assert done == ["f0", "f1", "f2", "f3"]
    for name in written("f0", "f1", "f2", "f3"):
        assert (tmp_path / "ref" / name).read_bytes() == (tmp_path / "out" / name).read_bytes()


def test_a_figure_written_by_wait_that_fails_is_named(tmp_path, monkeypatch):
    import threading

    from planarm.report import figures as F

    gate = threading.Event()
    real = F._Worker.write

    def slow_write(self, data, out_dir, stem, params):
        gate.wait(120)
        return real(self, data, out_dir, stem, params)

    monkeypatch.setattr(F._Worker, "write", slow_write)
    with pytest.raises(RuntimeError, match=r"figure 'bad' could not be written: ValueError"):
        with FigureWriter(str(tmp_path), 1) as w:
            w.submit(line_figure(), "good")
            w.submit(line_figure(r"$\notacommand$"), "bad")   # taken by wait(), fails here
            threading.Timer(0.5, gate.set).start()
            w.wait()
    gate.set()
    assert files(tmp_path) == written("good")


def test_workers_started_ahead_are_the_ones_a_writer_takes(tmp_path, monkeypatch):
    from planarm.report import figures as F

    monkeypatch.setattr(F, "_spare", [])
    F.start_workers(1)
    F.start_workers(1)                       # already one: none more
    assert len(F._spare) == 1
    ahead = F._spare[0]
    done = []
    with FigureWriter(str(tmp_path), 1, done=done.append) as w:
        assert w._workers == [ahead] and F._spare == []
        w.submit(line_figure(), "f")
        w.wait()
    assert done == ["f"] and files(tmp_path) == written("f")
    assert ahead.proc.poll() is not None     # closed with the writer


def _transform_nodes(root):
    """Every matplotlib TransformNode reachable from ``root`` (not through modules,
    which lead to everything the process holds, nor through weak proxies, whose
    object may be gone: ``isinstance`` of a dead one raises ``ReferenceError``)."""
    import gc
    import types
    import weakref

    from matplotlib.transforms import TransformNode

    skip = (type, str, bytes, int, float, types.ModuleType, *weakref.ProxyTypes)
    seen, todo, nodes = set(), [root], []
    while todo:
        obj = todo.pop()
        if id(obj) in seen or issubclass(type(obj), skip):
            continue
        seen.add(id(obj))
        if isinstance(obj, TransformNode):
            nodes.append(obj)
        todo.extend(gc.get_referents(obj))
    return nodes


def test_an_unpickled_figure_keys_each_transform_parent_by_its_own_id():
    """matplotlib's own unpickling keeps the parents' ids from the pickling process, so
    a transform made later at such an address detaches a parent (a stale title or
    label position in about one figure in 40 written from a pickle); the figures a
    writer loads key each parent by its own id."""
    import pickle

    from planarm.report.figures import _load_figure

    fig = line_figure()
    data = pickle.dumps(fig)

    def stale(loaded):
        return [(k, id(ref())) for node in _transform_nodes(loaded)
                for k, ref in node._parents.items()
                if ref() is not None and k != id(ref())]

    assert stale(pickle.loads(data))     # the original is alive: every key is stale
    loaded = _load_figure(data)
    assert _transform_nodes(loaded) and not stale(loaded)
    assert type(loaded).__setstate__ is type(fig).__setstate__
    from matplotlib.transforms import TransformNode
    assert TransformNode.__setstate__.__module__ == "matplotlib.transforms"   # put back


def test_loading_a_pickle_that_is_no_figure_is_a_type_error():
    import pickle

    from planarm.report.figures import _load_figure

    with pytest.raises(TypeError, match="expected a pickled matplotlib Figure, got list"):
        _load_figure(pickle.dumps([1, 2]))


@pytest.mark.parametrize("forked", [True, False])
def test_a_forked_worker_and_a_new_interpreter_write_the_same_bytes(tmp_path, monkeypatch,
                                                                    request, forked):
    from planarm import _fork
    from planarm.report import figures as F

    if forked:
        request.getfixturevalue("forkable")
    else:
        monkeypatch.setattr(_fork, "available", lambda: False)
    monkeypatch.setattr(F, "_spare", [])
    (tmp_path / "ref").mkdir()
    (tmp_path / "out").mkdir()
    save_figure(line_figure("figure 0"), str(tmp_path / "ref"), "f0")
    with FigureWriter(str(tmp_path / "out"), 1) as w:
        assert isinstance(w._workers[0].proc, _fork.Child) == forked
        w.submit(line_figure("figure 0"), "f0")
        w.poll()
        while w._pending:                 # written by the worker, not by wait()
            w._pending[0][1].result(timeout=120)
            w.poll()
    for name in written("f0"):
        assert (tmp_path / "ref" / name).read_bytes() == (tmp_path / "out" / name).read_bytes()


def busy_figure():
    """Shared axes, a log axis with minor labels, an offset text, titles left and
    right, a suptitle: what the vector saves draw from the PNG's placement."""
    import numpy as np

    from planarm.report.figures import _log_y

    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t = np.linspace(0.0, 2.0, 200)
    ax1.plot(t, 1e-3 * np.sin(3 * t) + 1.0, label="offset")
    ax1.set_title("an offset axis")
    ax1.set_title("left", loc="left")
    ax1.set_ylabel("y [m]")
    ax1.legend()
    ax2.plot(t, np.exp(4 * t), label="exp")
    _log_y(ax2)
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("growth [1]")
    fig.suptitle("busy")
    return fig


def test_save_figure_leaves_the_figure_as_it_found_it(tmp_path):
    """What save_figure fixes for the vector saves (ticks, formatters, label and title
    positions) is put back: the figure saves afterwards as a figure it never saw."""
    def state(fig):
        return [(ax._autotitlepos, [(a._autolabelpos, a.get_major_locator(),
                                     a.get_major_formatter(), a.get_minor_locator(),
                                     a.get_minor_formatter(), a.isDefault_majloc,
                                     a.isDefault_majfmt, a.isDefault_minloc,
                                     a.isDefault_minfmt, a.label.get_transform())
                                    for a in (ax.xaxis, ax.yaxis)])
                for ax in fig.axes]   # (a label's position is matplotlib's on each drawing)

    fig, fresh = busy_figure(), busy_figure()
    before = state(fig)
    save_figure(fig, str(tmp_path), "f")
    assert state(fig) == before
    with matplotlib.rc_context({"svg.hashsalt": "t"}):
        fig.savefig(tmp_path / "after.svg", metadata={"Date": None})
        fresh.savefig(tmp_path / "fresh.svg", metadata={"Date": None})
    assert (tmp_path / "after.svg").read_bytes() == (tmp_path / "fresh.svg").read_bytes()


def svg_texts(path):
    """The texts of a matplotlib SVG (its comments) and each text's placement (the
    ``translate`` of its glyph group), in document order."""
    import re

    svg = path.read_text(encoding="utf-8")
    found = re.findall(r"<g id=\"text_\d+\">\s*<!-- (.*?) -->.*?"
                       r"<g transform=\"translate\(([-\d.e]+) ([-\d.e]+)\)", svg, re.S)
    return [(text, float(x), float(y)) for text, x, y in found]


def test_vector_saves_draw_the_pngs_placement(tmp_path):
    """The SVG has the texts matplotlib places itself when it draws the laid-out
    figure for SVG (the reference: the same figure, laid out at the PNG's dpi, saved
    by savefig), at the same places; an axis label is placed from its tick labels'
    extents at the PNG's dpi, as the layout is, which puts it up to 1 pt (here 0.65 pt)
    further from them than their extents at 72 dpi would."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from planarm.report.figures import STYLE

    save_figure(busy_figure(), str(tmp_path), "f")
    ref = busy_figure()
    with matplotlib.rc_context(STYLE):
        FigureCanvasAgg(ref)
        ref.dpi = DPI
        ref.get_layout_engine().execute(ref)
        ref.dpi = 100.0
        ref.set_layout_engine("none")
        ref.savefig(tmp_path / "ref.svg", metadata={"Date": None})
    got, want = svg_texts(tmp_path / "f.svg"), svg_texts(tmp_path / "ref.svg")
    assert len(want) > 15 and {"busy", "left", "time [s]", "10⁰"} <= {t for t, _, _ in want}
    assert [t for t, _, _ in got] == [t for t, _, _ in want]
    labels = {"y [m]", "growth [1]", "time [s]"}
    for (text, x, y), (_, x0, y0) in zip(got, want):
        tol = 1.0 if text in labels else 1e-3
        assert abs(x - x0) <= tol and abs(y - y0) <= tol, (text, x, y, x0, y0)


def test_vector_saves_locate_no_ticks_and_place_no_labels(tmp_path, monkeypatch):
    """The ticks are located, the axis labels and titles placed, for the layout and
    the PNG only; the SVG and PDF draw them where the PNG's drawing put them."""
    from matplotlib.axis import Axis
    from matplotlib.ticker import AutoLocator, LogLocator

    saving = []
    calls = []
    real_savefig = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        saving.append(kwargs.get("format"))
        try:
            return real_savefig(self, fname, *args, **kwargs)
        finally:
            saving.pop()

    def spy(cls, name):
        real = getattr(cls, name)

        def wrapped(self, *args, **kwargs):
            calls.append((saving[-1] if saving else "layout", name))
            return real(self, *args, **kwargs)
        monkeypatch.setattr(cls, name, wrapped)

    monkeypatch.setattr(Figure, "savefig", savefig)
    # the locators; what places an axis label (its siblings' tick label boxes) and a
    # title (the axes' top decorations' box)
    for cls, name in ((AutoLocator, "__call__"), (LogLocator, "__call__"),
                      (Axis, "_get_tick_boxes_siblings"), (Axis, "get_tightbbox")):
        spy(cls, name)
    save_figure(busy_figure(), str(tmp_path), "f")
    assert {(w, n) for w, n in calls if w == "png"} == {
        ("png", "__call__"), ("png", "_get_tick_boxes_siblings"), ("png", "get_tightbbox")}
    assert {w for w, _ in calls} == {"layout", "png"}, sorted(set(calls))


def test_font_lookups_are_remembered_only_while_saving(tmp_path):
    """Inside the block each font's files and tables are looked up once, with the
    values matplotlib finds; outside (after a failure too) matplotlib's own lookups
    are back."""
    import matplotlib.text as mtext
    from matplotlib import font_manager
    from matplotlib.font_manager import FontProperties

    from planarm.report.figures import _font_metrics_cached

    manager = font_manager.fontManager
    get_font = mtext.get_font
    prop = FontProperties(size=9)
    want = manager._find_fonts_by_props(prop)
    table = get_font(want).get_sfnt_table("head")
    with _font_metrics_cached():
        assert "_find_fonts_by_props" in vars(manager)
        with _font_metrics_cached():   # nested: one cache
            found = manager._find_fonts_by_props(prop)
        assert found == want and manager._find_fonts_by_props(prop) is found
        assert mtext.get_font(found).get_sfnt_table("head") == table
        assert mtext.get_font(found) is mtext.get_font(list(found))
    assert "_find_fonts_by_props" not in vars(manager) and mtext.get_font is get_font
    with pytest.raises(RuntimeError, match="inside"):
        with _font_metrics_cached():
            raise RuntimeError("inside")
    assert "_find_fonts_by_props" not in vars(manager) and mtext.get_font is get_font
    bad = line_figure(r"$\notacommand$")
    with pytest.raises(ValueError):
        save_figure(bad, str(tmp_path), "bad")
    assert "_find_fonts_by_props" not in vars(manager) and mtext.get_font is get_font


def test_text_extents_are_the_same_with_the_font_cache():
    """The cache changes how often the fonts are looked up, not what a text measures."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Text

    from planarm.report.figures import _font_metrics_cached

    def extents():
        fig = busy_figure()
        FigureCanvasAgg(fig).draw()
        r = fig.canvas.get_renderer()
        return [tuple(t.get_window_extent(r).bounds) for t in fig.findobj(Text)
                if t.get_text()]

    plain = extents()
    with _font_metrics_cached():
        cached = extents()
    assert len(plain) > 15 and cached == plain
