"""The study's figures started ahead of the report (``report.start_figures``, as
``planarm reproduce`` does while the sections beyond the report run): the same
files as a build that draws them itself, nothing left behind when cancelled, and a
clear error when handed to another build."""

from __future__ import annotations

import os

import pytest

import planarm
from planarm import report
from planarm.errors import ConfigError

pytestmark = pytest.mark.xdist_group("report-early-figures")


@pytest.fixture(scope="module")
def study():
    runs = {(e, c): planarm.experiments.get(e).run(c) for e, c in
            (("setpoint", "pd"), ("setpoint", "ctc"), ("circle", "ctc"))}
    return report._as_study(runs)


def _files(root):
    out = {}
    for d, _, names in os.walk(root):
        for n in names:
            p = os.path.join(d, n)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, root)] = fh.read()
    return out


@pytest.mark.parametrize("workers", [0, 1])
def test_figures_started_early_give_the_files_of_a_plain_build(tmp_path, study, workers):
    plain = report.build(study, tmp_path / "plain", gifs=False, workers=0)
    ticks = []
    figs = report.start_figures(study, tmp_path / "early", workers=workers,
                                progress=ticks.append)
    assert os.path.isdir(figs.tmp) and not os.path.exists(tmp_path / "early")
    early = report.build(study, tmp_path / "early", gifs=False, figures=figs)
    a, b = _files(os.path.dirname(plain)), _files(os.path.dirname(early))
    assert sorted(a) == sorted(b) and any(k.endswith(".pdf") for k in a)
    assert [k for k in a if a[k] != b[k]] == []
    assert sorted(ticks) == sorted(f"figure {s.id}" for s in figs.specs)
    assert not os.path.exists(figs.tmp)      # renamed into place
    with pytest.raises(ConfigError, match="^figures: cancelled or already used by a build"):
        report.build(study, tmp_path / "early", figures=figs)


def test_cancelled_figures_leave_nothing_behind(tmp_path, study):
    figs = report.start_figures(study, tmp_path / "page", workers=1)
    figs.cancel()
    assert os.listdir(tmp_path) == []
    figs.cancel()                             # twice: nothing more to do


def test_figures_of_another_build_are_refused_and_cleaned_up(tmp_path, study):
    figs = report.start_figures(study, tmp_path / "page", workers=0)
    with pytest.raises(ConfigError, match=r"^figures: started for another study or out_dir "
                                          r"\(.*page\), not for this build's"):
        report.build(study, tmp_path / "other", gifs=False, figures=figs)
    assert os.listdir(tmp_path) == []
    other = report._as_study(dict(study.results))
    figs = report.start_figures(study, tmp_path / "page", workers=0)
    with pytest.raises(ConfigError, match="^figures: started for another study"):
        report.build(other, tmp_path / "page", gifs=False, figures=figs)
    assert os.listdir(tmp_path) == []


def test_start_figures_refuses_a_file_as_out_dir(tmp_path, study):
    f = tmp_path / "page"
    f.write_text("x")
    with pytest.raises(ConfigError, match="^out_dir .*page: exists and is not a directory"):
        report.start_figures(study, f, workers=0)
    with pytest.raises(ConfigError, match="^workers: expected a number of processes"):
        report.start_figures(study, tmp_path / "p2", workers=-1)


def test_the_tables_are_computed_with_the_early_figures_and_not_again(tmp_path, study,
                                                                       monkeypatch):
    """start_figures computes the study's tables (and their reasons' reruns) while the
    figures render; build takes them instead of computing them a second time."""
    calls = []
    real = report.build_tables

    def counted(st, **kw):
        calls.append(st)
        return real(st, **kw)

    monkeypatch.setattr(report, "build_tables", counted)
    figs = report.start_figures(study, tmp_path / "page", workers=0)
    assert calls == [study] and [t.id for t in figs.tables] == [t.id for t in real(study)]
    index = report.build(study, tmp_path / "page", gifs=False, figures=figs)
    assert calls == [study]
    with open(index, encoding="utf-8") as fh:
        page = fh.read()
    assert all(t.title.split(":")[0] in page for t in figs.tables)


def test_a_writer_that_cannot_start_is_the_error_and_nothing_is_left(tmp_path, study,
                                                                      monkeypatch):
    def no_writer(*a, **kw):
        raise RuntimeError("no figure-writing process")

    monkeypatch.setattr(report, "FigureWriter", no_writer)
    with pytest.raises(RuntimeError, match="^no figure-writing process$"):
        report.start_figures(study, tmp_path / "page", workers=1)
    assert os.listdir(tmp_path) == []
