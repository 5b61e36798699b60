"""The reproduction of the report as a browsable HTML page (``planarm reproduce``).

:func:`run_study` runs every experiment of the report with its controllers;
:func:`build` writes, into one directory:

* ``index.html``: the report's sections, with every table showing the report's
  number, planarm's and the difference, the figures, an animation player and an
  errata section;
* ``figures/``: PNG, SVG, PDF and the data (CSV) of every figure (rendered by worker
  processes while the rest is written,
  :class:`~planarm.report.figures.FigureWriter`); ``animations/``:
  GIFs of the circle runs;
* ``tables/``: each table as CSV and Markdown (and ``tables.md`` with all);
* ``metrics.json``: every run's metrics; ``series/``: every run's time series (CSV).

The directory is written beside the target and renamed into place at the end,
so an interrupted build never leaves a half-written report.

Examples
--------
>>> import planarm, tempfile, os
>>> study = planarm.report.run_study()          # doctest: +SKIP
>>> path = planarm.report.build(study, tempfile.mkdtemp())   # doctest: +SKIP
"""

from __future__ import annotations

import html as _html
import json
import os
import shutil
import sys
from collections.abc import Collection
from typing import Callable

import numpy as np

from .. import __version__, experiments
from .._files import check_name_length, temporary_name
from .._json import strict
from .._validate import integer
from ..errors import ConfigError
from ..reference import Circle, Setpoint
from ..result import Result
from . import printed
from .animation import player_data, write_gif
from .figures import FigureSpec, FigureWriter, figure_specs
from .html import figure_html, page, player_html
from .printed import NAMES
from .study import BEYOND, PLAN, Study, run_study
from .tables import Table, build_tables

__all__ = ["run_study", "build", "start_figures", "Study", "PLAN", "BEYOND"]


def _as_study(results: object) -> Study:
    if isinstance(results, Study):
        return results
    if isinstance(results, dict) and results:
        for key, res in results.items():
            if not (isinstance(key, tuple) and len(key) == 2):
                raise ConfigError(f"results: expected keys (experiment, controller), got {key!r}")
            if not isinstance(res, Result):
                raise ConfigError(f"results[{key!r}]: expected a planarm.Result, got "
                                  f"{type(res).__name__}")
        first = next(iter(results.values()))
        st = Study(arm=first.arm, method=first.method.get("method", "rk45"))
        st.results.update(results)
        return st
    raise ConfigError(f"results: expected a Study or a dict {{(experiment, controller): Result}}, "
                      f"got {type(results).__name__}")


def _setup_table(study: Study) -> Table:
    sp, ci, ho = experiments.SETPOINT, experiments.CIRCLE, experiments.HOLD
    sp_ref, ci_ref = sp.reference, ci.reference
    assert isinstance(sp_ref, Setpoint) and isinstance(ci_ref, Circle)   # the report's
    assert sp.q0 is not None and ho.q0 is not None
    res = next(iter(study.results.values()))
    m = res.method
    solver = ("Dormand-Prince 5(4), adaptive, rtol {rtol:g}, atol {atol:g}, continuous "
              "control".format(**m) if m["method"] == "rk45" else
              "RK4, digital control at {control_dt:g} s, zero-order hold".format(**m))
    rows = [
        ["numerical solver", "ode45 (MATLAB R2024b)", solver],
        ["output step Δt [s]", "0.01", "0.01 (metrics on t = 0, 0.01, ..., T)"],
        ["set point: duration T [s]", "5", f"{sp.t_final:g}"],
        ["set point: q(0) [rad]", "[0.1, 0.1, -0.1]", str(list(sp.q0))],
        ["set point: q_d [rad]", "[π/4, π/6, -π/6]",
         "[" + ", ".join(f"{a:.4f}" for a in sp_ref.q_d) + "]"],
        ["holding: q0 [deg]", "[14, 5, -9]",
         "[" + ", ".join(f"{a:g}" for a in np.round(np.rad2deg(ho.q0), 6)) + "]"],
        ["circle: duration T [s]", "20", f"{ci.t_final:g}"],
        ["circle: centre (x0, y0) [m]", "(1.5, 0)", str(ci_ref.center)],
        ["circle: radius r [m], ω [rad/s], φ_d", "0.5, 0.5, 0",
         f"{ci_ref.radius:g}, {ci_ref.omega:g}, {ci_ref.phi:g}"],
        ["circle: q(0), q̇(0)", "IK at t = 0, zero", "IK at t = 0 (elbow down, q2 ≥ 0), zero"],
        ["references", "interpolated linearly", "analytic: IK, J⁻¹ẋ, J⁻¹(ẍ - J̇q̇)"],
    ]
    return Table("table3", "Tables 3-4: simulation parameters", ["parameter", "report",
                 "planarm"], rows, report_table="Tables 3, 4")


def _errata_html(study: Study, tables: dict[str, Table]) -> str:
    from ..validation import REASONS
    from .reasons import by_erratum, table_name

    items = [
        ("fk", "Forward kinematics example (3.1)", REASONS["fk"]),
        ("ik", "Inverse kinematics round trip (3.1)", REASONS["ik"]),
        ("M", "Inertia matrix at [14, 14, -9] deg (3.2)", REASONS["M"]),
        ("g", "Gravity vector (2.1.3, 3.2)", REASONS["G"] + " " + printed.ERRATA["g"]),
        ("c_qd", "C(q, q̇) q̇ (2.1.3)", printed.ERRATA["c_qd"]),
        ("m_max", "Maximum inertia and gains (Tables 5-7)", printed.ERRATA["m_max"]),
        ("impedance", "Impedance control (4.1.4)", printed.ERRATA["impedance"]),
        ("pd_gravity", "PD without gravity compensation (4.1.1)", printed.ERRATA["pd_gravity"]),
        ("circle_start", "Circle tracking start (4.2)", printed.ERRATA["circle_start"]),
        ("hold_bound", "Tables 10 and 12, open loop", printed.ERRATA["hold_bound"]),
        ("tables", "Tables 9-12", printed.ERRATA["tables"]),
    ]
    cells = {k: r for t in tables.values() for k, r in t.reasons.items()}
    cited = by_erratum({(r.table, k[0], k[1]): r for k, r in cells.items()})
    lis = "".join(
        f'<li id="erratum-{key}"><b>{_html.escape(h)}.</b> {_html.escape(t)}'
        + (' <span class="explains">Cells it acts on: ' + ", ".join(
            f'<a href="#{r.anchor}">{_html.escape(table_name(r.table))}: '
            f'{_html.escape(r.label)}</a>' for r in cited[key]) + ".</span>"
           if key in cited else "")
        + "</li>" for key, h, t in items)
    return (f'<ol class="errata">{lis}</ol><p class="note">Evidence: planarm\'s M, C q̇, G, '
            f"inverse and forward dynamics agree with Pinocchio and MuJoCo (loaded from "
            f"planarm's own URDF/MJCF export) and with a SymPy Euler-Lagrange derivation to "
            f"1e-10 at thousands of random states on random arms; see the test suite "
            f"(tests/test_reference_engines.py, tests/test_symbolic.py).</p>")


def _write(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)


class Figures:
    """The study's figures, being written ahead of the rest of its report: what
    :func:`start_figures` returns, for :func:`build` to finish (or :meth:`cancel`).

    Attributes
    ----------
    study : Study
    out_dir : str
        The report's directory (absolute); the figures go to its build directory.
    tables : list of Table
        The study's tables with their reasons (:func:`~planarm.report.tables.build_tables`),
        computed here while the figures render, for :func:`build`.
    """

    def __init__(self, study: Study, out_dir: str | os.PathLike[str],
                 progress: Callable[[str], None] | None, workers: int | None) -> None:
        self.study = study
        self.out_dir, self.tmp = _build_dirs(out_dir)
        tick = progress or (lambda label: None)
        self.specs = figure_specs(study)
        self.writer: FigureWriter | None = None    # for cancel(), if the writer fails
        self.tables: list[Table] = []
        try:
            self.writer = FigureWriter(
                os.path.join(self.tmp, "figures"), _workers(workers, len(self.specs)),
                done=lambda stem: tick(f"figure {stem}"))
            for spec in self.specs:
                self.writer.submit(spec.draw(), spec.id)
            # the study's tables and their reasons' reruns now, while the figures render
            # (planarm reproduce: on a cold cache, while a child still compiles what the
            # sections beyond the report run next)
            self.tables = build_tables(study)
        except BaseException:
            self.cancel()
            raise

    def cancel(self) -> None:
        """Drop the figures not written yet, stop the workers, remove the build
        directory (nothing of the report is left behind)."""
        if self.writer is not None:
            self.writer.close(cancel=True)
            self.writer = None
        shutil.rmtree(self.tmp, ignore_errors=True)


def start_figures(study: Study, out_dir: str | os.PathLike[str] = "planarm-report", *,
                  progress: Callable[[str], None] | None = None,
                  workers: int | None = None) -> Figures:
    """Start writing the figures of the study's runs (not those of ``study.extra``,
    the sections beyond the report, which may not be run yet) into the build
    directory of ``out_dir``: worker processes render them while the caller goes on
    (``planarm reproduce``: the sections beyond the report). The study's tables and
    their reasons are computed here meanwhile (``Figures.tables``). Pass the result to
    :func:`build` (``figures=``) with the same study and ``out_dir``, or
    :meth:`Figures.cancel` it.

    Parameters
    ----------
    study : Study
    out_dir, progress, workers
        As :func:`build`'s.

    Returns
    -------
    Figures

    Examples
    --------
    >>> import os, tempfile, planarm
    >>> study = planarm.report._as_study({("setpoint", "pd"):
    ...                                   planarm.experiments.get("setpoint").run("pd")})
    >>> out = os.path.join(tempfile.mkdtemp(), "page")
    >>> figs = planarm.report.start_figures(study, out, workers=0)
    >>> index = planarm.report.build(study, out, gifs=False, figures=figs)
    >>> "setpoint_pd_joints.png" in os.listdir(os.path.join(out, "figures"))
    True
    """
    return Figures(_as_study(study), out_dir, progress,
                   None if workers is None else
                   integer("workers", workers, minimum=0, what="a number of processes"))


def _build_dirs(out_dir: str | os.PathLike[str]) -> tuple[str, str]:
    """The absolute ``out_dir`` and its build directory beside it, created anew with
    its subdirectories (ConfigError when ``out_dir`` is a file)."""
    out = os.path.abspath(os.fspath(out_dir))
    if os.path.exists(out) and not os.path.isdir(out):
        raise ConfigError(f"out_dir {out}: exists and is not a directory")
    limit = check_name_length(out, f"out_dir {out}")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    tmp = temporary_name(out, limit=limit, tag="partial")   # short beside a long name
    shutil.rmtree(tmp, ignore_errors=True)
    for sub in ("figures", "tables", "series", "animations"):
        os.makedirs(os.path.join(tmp, sub))
    return out, tmp


def build(results: Study | dict[tuple[str, str], Result],
          out_dir: str | os.PathLike[str] = "planarm-report", *,
          progress: Callable[[str], None] | None = None, gifs: bool = True,
          robustness_db: str | os.PathLike[str] | None = None,
          workers: int | None = None, figures: Figures | None = None) -> str:
    """Write the HTML report of a study into ``out_dir``; returns the path of index.html.

    Parameters
    ----------
    results : Study or dict
        From :func:`run_study`, or a dict ``{(experiment, controller): Result}``.
    out_dir : path
        Created or replaced as a whole.
    progress : callable, optional
        Called with a label after each figure or animation written.
    gifs : bool
        Also write animated GIFs of the circle runs.
    robustness_db : path, optional
        A sweep's results database (``planarm sweep``): adds the robustness section
        (:mod:`planarm.report.robustness`) and copies the database into ``out_dir``.
    workers : int, optional
        Processes that render and write the figures while this one writes the tables,
        series, GIFs and the page, and then the figures no worker has started
        (:class:`planarm.report.figures.FigureWriter`); 0 writes them all here.
        Default: one less than the cores, at most 2, on a machine with two cores or
        more and at most one per 4 figures (a worker takes about as long to start as 4
        figures take to write), else 0.
    figures : Figures, optional
        The study's figures started by :func:`start_figures` (for this study and
        ``out_dir``): its workers write the rest of the figures too.

    Examples
    --------
    A page of one run (``planarm reproduce`` builds the whole study's):

    >>> import os, tempfile, planarm
    >>> res = planarm.experiments.get("setpoint").run("pd")
    >>> out = os.path.join(tempfile.mkdtemp(), "page")
    >>> index = build({("setpoint", "pd"): res}, out, gifs=False, workers=0)
    >>> os.path.basename(index), sorted(os.listdir(out))[:4]
    ('index.html', ['animations', 'figures', 'index.html', 'metrics.json'])
    """
    study = _as_study(results)
    if figures is not None:
        if figures.writer is None:
            raise ConfigError("figures: cancelled or already used by a build")
        if figures.study is not study or figures.out_dir != os.path.abspath(
                os.fspath(out_dir)):
            figures.cancel()
            raise ConfigError(f"figures: started for another study or out_dir "
                              f"({figures.out_dir}), not for this build's")
    if workers is not None:
        workers = integer("workers", workers, minimum=0, what="a number of processes")
    if robustness_db is not None:
        from ..sweep.db import check_database

        try:
            check_database(os.fspath(robustness_db),
                           f"robustness_db {os.fspath(robustness_db)}")
        except ConfigError:
            if figures is not None:
                figures.cancel()
            raise
    if figures is None:
        out_dir, tmp = _build_dirs(out_dir)
    else:
        out_dir, tmp = figures.out_dir, figures.tmp
    try:
        _build_into(study, tmp, progress, gifs, robustness_db, workers, figures)
        if os.path.isdir(out_dir):
            old = temporary_name(out_dir, tag="old")
            os.replace(out_dir, old)
            os.replace(tmp, out_dir)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out_dir)
    finally:
        if figures is not None:
            figures.cancel()     # its workers stopped (all written, or dropped on an error)
        shutil.rmtree(tmp, ignore_errors=True)
    return os.path.join(out_dir, "index.html")


def _workers(workers: int | None, n_figures: int) -> int:
    """How many figure-writing processes :func:`build` starts (see its ``workers``)."""
    if workers is not None:
        return min(workers, n_figures)
    if not sys.executable:  # an embedded interpreter: no python to start
        return 0
    from .._fork import cores as count

    cores = count()
    # this process writes figures too once the rest is written (FigureWriter.wait)
    return 0 if cores < 2 else min(cores - 1, 2, n_figures // 4)


def _build_into(study: Study, out: str, progress: Callable[[str], None] | None, gifs: bool,
                robustness_db: str | os.PathLike[str] | None = None,
                workers: int | None = None, early: Figures | None = None) -> None:
    tick = progress or (lambda label: None)
    extra_specs: list[FigureSpec] = []
    extra_tables: list[Table] = []
    if study.extra is not None:
        from .beyond import beyond_figures, beyond_tables

        extra_specs, extra_tables = beyond_figures(study.extra), beyond_tables(study.extra)
    robust_html = ""
    if robustness_db is not None:
        from .robustness import robustness_section

        robust_html, r_tables, r_figs = robustness_section(os.fspath(robustness_db))
        extra_specs += r_figs
        extra_tables += r_tables
        shutil.copyfile(robustness_db, os.path.join(out, "robustness.sqlite"))
    # figures: drawn here, rendered and written by the workers while the rest is built
    # (the study's already submitted when they were started early, start_figures)
    started = early.specs if early is not None else []
    specs = (started or figure_specs(study)) + extra_specs
    if early is not None:
        assert early.writer is not None      # build refuses cancelled figures
        first = early.writer
    else:
        first = FigureWriter(os.path.join(out, "figures"), _workers(workers, len(specs)),
                             done=lambda stem: tick(f"figure {stem}"))
    with first as writer:
        figs = {}
        for k, spec in enumerate(specs):
            if k >= len(started):
                writer.submit(spec.draw(), spec.id)
            figs[spec.id] = (spec, f"figures/{spec.id}.png", f"figures/{spec.id}.svg")
        _write_rest(study, out, tick, gifs, figs, extra_tables, robust_html, writer.poll,
                    early.tables if early is not None else None)
        writer.wait()


def _write_rest(study: Study, out: str, tick: Callable[[str], None], gifs: bool,
                figs: dict[str, tuple[FigureSpec, str, str]], extra_tables: list[Table],
                robust_html: str, poll: Callable[[], None],
                study_tables: list[Table] | None = None) -> None:
    """Everything of the report but the figures' files: tables, metrics, series, GIFs
    and the page; ``poll`` is called between the steps. ``study_tables``: the study's
    tables if computed already (:class:`Figures`), else computed here."""
    # tables
    if study_tables is None:
        study_tables = build_tables(study)
    tables = {t.id: t for t in [_setup_table(study)] + study_tables + extra_tables}
    md_all = []
    for t in tables.values():
        _write(os.path.join(out, "tables", f"{t.id}.csv"), t.to_csv())
        md = t.to_markdown()
        _write(os.path.join(out, "tables", f"{t.id}.md"), md)
        md_all.append(md)
    _write(os.path.join(out, "tables.md"), "\n".join(md_all))
    poll()
    # metrics and series
    metrics = {}
    for (exp, ctrl), res in study.results.items():
        metrics[f"{exp}/{ctrl}"] = {"experiment": exp, "controller": res.controller,
                                    "method": res.method, **res.metrics().to_dict()}
        res.to_csv(os.path.join(out, "series", f"{exp}_{ctrl}.csv"))
    _write(os.path.join(out, "metrics.json"),
           json.dumps(strict({"planarm": __version__, "arm": study.arm.to_dict(),
                                  "runs": metrics}), indent=1, allow_nan=False))
    poll()
    # animations
    runs = [player_data(f"{exp} / {NAMES.get(ctrl, ctrl)}", res)
            for (exp, ctrl), res in study.results.items()]
    gif_files = []
    if gifs:
        for (exp, ctrl), res in study.results.items():
            if exp == "circle":
                name = f"animations/circle_{ctrl}.gif"
                write_gif(res, os.path.join(out, name), title=NAMES.get(ctrl, ctrl))
                gif_files.append((ctrl, name))
                tick(f"animation {ctrl}")
                poll()

    def fig_block(prefix: str | None = None, ids: Collection[str] | None = None) -> str:
        sel = [v for k, v in figs.items() if (ids and k in ids) or
               (prefix and k.startswith(prefix))]
        return "".join(figure_html(p, spec.caption, spec.report_figure, svg)
                       for spec, p, svg in sel)

    def run_line(exp: str, ctrl: str) -> str:
        res = study.get(exp, ctrl)
        if res is None:
            return ""
        m = res.metrics()
        return (f"<li>{_html.escape(NAMES.get(ctrl, ctrl))}: RMS joint error "
                f"[{', '.join(f'{v:.4f}' for v in m.rms_joint)}] rad, task {m.rms_task:.4g} m, "
                f"peak torque {max(m.peak_torque):.4g} N m</li>")

    arm = study.arm
    sections = [
        ("arm", "The arm", tables["table1"].to_html() + tables["table2"].to_html()
         + fig_block(ids={"fig01_arm"})),
        ("validation", "Model validation (section 3)", tables["section3"].to_html()),
        ("setup", "Simulation setup (Tables 3-4)", tables["table3"].to_html()),
        ("gains", "Gain design (Tables 5-8)", tables["table5"].to_html()
         + tables["table8"].to_html()),
        ("setpoint", "Set-point regulation (section 4.1, Figures 2-11)",
         "<ul>" + "".join(run_line("setpoint", c) for c in study.controllers("setpoint"))
         + "</ul>" + fig_block(prefix="setpoint_")),
        ("hold", "Static holding (sections 4.1.3 and 4.2.1, Figures 6-7, 12-15)",
         "<ul>" + "".join(run_line("hold", c) for c in study.controllers("hold")) + "</ul>"
         + fig_block(prefix="hold_")),
        ("circle", "Circle tracking (section 4.2, Figures 16-19)",
         "<ul>" + "".join(run_line("circle", c) for c in study.controllers("circle"))
         + "</ul>" + fig_block(prefix="circle_")
         + "".join(f'<figure class="anim"><img src="{g}" alt="animation {c}"><figcaption>'
                   f'Animated GIF, {_html.escape(NAMES.get(c, c))}</figcaption></figure>'
                   for c, g in gif_files)
         + ('<p class="note print-only">The animated GIFs of these runs are in the page\'s '
            "animations/ folder (not printed).</p>" if gif_files else "")),
        ("comparison", "Comparison (section 5, Tables 9-12)",
         "".join(tables[k].to_html() for k in ("table9", "table10", "table11", "table12")
                 if k in tables) + fig_block(prefix="compare_")),
        ("beyond", "Beyond RMS",
         "".join(tables[k].to_html() for k in ("beyond_setpoint", "beyond_circle")
                 if k in tables)),
        *([("interaction", "Beyond the report: interaction, task-space, adaptive and linear "
            "control, actuators",
            '<p class="note">The report\'s "impedance control" is joint-space computed torque '
            "(its section 4.1.4) and its conclusion names adaptive control as future work. "
            "Here: Cartesian impedance (Hogan) pressing into a wall, operational-space "
            "control (Khatib) on a figure-eight and through a singularity, and adaptive "
            "computed torque (Slotine-Li) with an unknown payload.</p>"
            + tables["beyond_press"].to_html() + tables["beyond_tracking"].to_html()
            + fig_block(ids=[k for k in figs if k.startswith("beyond_")
                             and not k.startswith(("beyond_actuators", "beyond_linear"))])
            + ('<h3 id="actuators">Realistic actuators and sensors</h3><p class="note">'
               "The report's controllers (its gains, designed on the ideal arm) on the circle "
               "at 1 kHz, one actuator or sensor imperfection at a time: gear and rotor "
               "inertia, a current limit, motor friction, encoder quantisation, a "
               "computation delay and a velocity filter (planarm.uncertainty.Variation; "
               "docs/actuators.md).</p>" + tables["beyond_actuators"].to_html()
               + fig_block(ids=["beyond_actuators"])
               if "beyond_actuators" in tables else "")
            + ('<h3 id="linear">Linear control: LQR and time-varying LQR</h3><p class="note">'
               "The report's conclusion leaves linear optimal control out. Here: LQR about "
               "the set point and time-varying LQR along the circle (Riccati equations on "
               "the arm's linearisation, planarm.linear) against PD and computed torque, and "
               "the region of attraction of the set point over a grid of starts, with and "
               "without torque limits.</p>" + tables["beyond_linear"].to_html()
               + tables["beyond_linear_roa"].to_html()
               + fig_block(ids=["beyond_linear", "beyond_linear_roa"])
               if "beyond_linear" in tables else ""))] if "beyond_press" in tables else []),
        *([("robustness", "Robustness: the report's claim for sliding mode, tested",
            robust_html + tables["robustness"].to_html() + fig_block(prefix="robustness_"))]
          if "robustness" in tables else []),
        ("animation", "Animations", player_html()
         + '<p class="note">Every run, driven by the simulated data: the arm, its '
           "end-effector trace (orange) and the reference path (dashed).</p>"),
        ("errata", "Errata: where the report differs, and why", _errata_html(study, tables)),
    ]
    res0 = next(iter(study.results.values()))
    subtitle = (f"The study of \"Modeling and Control of a 3-DOF RRR Serial Manipulator\" "
                f"(Yildiz Technical University, 2025), recomputed by planarm {__version__} "
                f"for the arm {arm.name!r} with {res0.method['method']}. Every planarm number "
                f"on this page comes from these simulations; the report's printed values are "
                f"shown beside them.")
    text = page(title="planarm: the RRR report, reproduced", subtitle=subtitle,
                sections=sections, runs=runs,
                footer=f"generated by planarm {__version__}; figures in figures/, tables in "
                       f"tables/, metrics in metrics.json, time series in series/")
    _write(os.path.join(out, "index.html"), text)
