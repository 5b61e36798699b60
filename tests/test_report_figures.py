"""Tests of :class:`planarm.report.figures.FigureWriter` and :func:`save_figure`: the
figures written by worker processes are the ones written in this process; failures
name the figure and leave no file behind; a script needs no ``__main__`` guard."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import matplotlib
import pytest
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from planarm.report.figures import FigureWriter, _LogFormatter, save_figure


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


@pytest.mark.parametrize("workers", [0, 1, 2])
def test_writer_writes_png_and_svg_and_reports_each(tmp_path, workers):
    done = []
    with FigureWriter(str(tmp_path), workers, done=done.append) as w:
        for k in range(3):
            w.submit(line_figure(f"figure {k}"), f"f{k}")
        w.wait()
    assert sorted(done) == ["f0", "f1", "f2"]
    assert files(tmp_path) == [f"f{k}.{ext}" for k in range(3) for ext in ("png", "svg")]


def assert_worker_writes_what_this_process_writes(tmp_path):
    (tmp_path / "here").mkdir()
    (tmp_path / "there").mkdir()
    save_figure(line_figure(), str(tmp_path / "here"), "f")
    with FigureWriter(str(tmp_path / "there"), 1) as w:
        w.submit(line_figure(), "f")
        w.wait()
    for name in ("f.png", "f.svg"):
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


@pytest.mark.parametrize("workers", [0, 1])
def test_a_figure_that_fails_to_render_is_named_and_leaves_no_file(tmp_path, workers):
    bad = line_figure(r"$\notacommand$")  # mathtext fails when drawn, not before
    with pytest.raises(RuntimeError, match=r"figure 'bad' could not be written: ValueError"):
        with FigureWriter(str(tmp_path), workers) as w:
            w.submit(line_figure(), "good")
            w.submit(bad, "bad")
            w.wait()
    assert files(tmp_path) == ["good.png", "good.svg"]


def test_worker_error_carries_its_traceback(tmp_path):
    with pytest.raises(RuntimeError) as exc:
        with FigureWriter(str(tmp_path), 1) as w:
            w.submit(line_figure(r"$\notacommand$"), "bad")
            w.wait()
    cause = str(exc.value.__cause__)
    assert "in the worker process" in cause and "Traceback" in cause and "savefig" in cause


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
    assert done == ["f"] and files(tmp_path) == ["f.png", "f.svg"]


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
    assert files(out) == ["f.png", "f.svg"]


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
