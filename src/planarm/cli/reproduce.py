"""``planarm reproduce``: the report's whole study (:func:`planarm.report.run_study`),
optionally the robustness study, and the HTML report (:func:`planarm.report.build`)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING

from .._files import check_output_dir
from ._common import AddCommand, UsageError, arm_of

if TYPE_CHECKING:
    from ..report.study import Study


def register(add: AddCommand) -> None:
    sp = add("reproduce", cmd_reproduce, "rerun the report's whole study and write an HTML report")
    sp.add_argument("--out", default="planarm-report", metavar="DIR",
                    help="output directory (default ./planarm-report)")
    sp.add_argument("--method", choices=("rk45", "rk4"), default="rk45",
                    help="rk45 (continuous control, default) or rk4 (digital, 1 kHz)")
    sp.add_argument("--no-open", action="store_true", help="do not open the page in a browser")
    sp.add_argument("--robustness", type=int, default=None, metavar="N",
                    help="scenarios per controller of the robustness study (CTC, SMC, PD+G, "
                         "PID on the circle under payload and mass errors); default 50 (a "
                         "reduced study of 200 scenarios), 0 to leave it out, 1000 for the "
                         "full study")
    sp.add_argument("--robustness-db", metavar="FILE",
                    help="add the robustness section from a sweep's results database "
                         "(planarm sweep examples/robustness.toml --db FILE)")


def cmd_reproduce(args: argparse.Namespace) -> None:
    import time

    from .. import report
    from .._progress import progress_bar

    arm = arm_of(args)
    if arm.n != 3:
        raise UsageError(f"--arm: the report's study is for 3-link arms, {args.arm} has {arm.n}")
    from ..report.robustness import MAX_SAMPLES, REDUCED

    samples = REDUCED if args.robustness is None else args.robustness
    if not 0 <= samples <= MAX_SAMPLES:   # checked before any work (was exit 1, mid-run)
        raise UsageError(f"--robustness: expected a number of scenarios per controller from "
                         f"0 to {MAX_SAMPLES:,}, got {args.robustness}")
    if args.robustness is not None and args.robustness_db is not None:
        raise UsageError("--robustness: not used with --robustness-db (the section is read "
                         "from the database); give one of them")
    if args.robustness_db is not None:  # a results database, before the study runs
        from ..sweep.db import check_database, read_meta

        check_database(args.robustness_db, f"--robustness-db {args.robustness_db}")

        read_meta(args.robustness_db)
    check_output_dir(args.out, name="--out")  # before the study, not after it
    t0 = time.perf_counter()
    from ..report import _workers
    from ..report.figures import start_workers

    start_workers(_workers(None, 8))   # as many as build takes: they start during the study
    from .._kernels import warm
    from .._kernels.fn import compiling
    from ..report.beyond import ahead_kernels, run_beyond

    # on a cold cache, a child compiles what the sections beyond the report run (their
    # laws, references, contact and actuator models, then the rk4 loop of the robustness
    # study and of the actuator and linear sections) at a low priority while the study
    # runs here
    warm.start(["rk4_batch"], ahead=True, fns=ahead_kernels())
    db = args.robustness_db
    job = tmpdir = figures = None

    def start_robustness() -> None:
        nonlocal job, tmpdir
        import tempfile

        from ..report.robustness import start_robustness

        tmpdir = tempfile.mkdtemp(prefix="planarm-robustness-")
        job = start_robustness(os.path.join(tmpdir, "robustness.sqlite"), samples, arm=arm)

    try:
        from ..report.robustness import kernels_cached

        if samples and db is None and kernels_cached():
            # a warm cache: the robustness study runs in a background process from the
            # start, on the core the study's single thread leaves free
            start_robustness()
        # one line on stderr for all the study compiles on a cold cache (the first
        # compile that takes a second prints it)
        with compiling("the report's kernels"):
            n_runs = len(report.PLAN) + len(report.BEYOND) + 16   # + the beyond runs
            bar = progress_bar(n_runs + 30, "reproduce", enabled=sys.stderr.isatty(),
                               unit="step", leave=False)
            study = report.run_study(arm, method=args.method, interaction=False,
                                     progress=lambda label: bar.update(1))
            import gc

            gc.freeze()   # the modules and the study stay to the end: the garbage
            # collector no longer walks them while the figures are drawn
            if samples and db is None and job is None:
                # on a cold cache, in a background process started now, when the laws it
                # runs are in numba's cache (compiled by the report's runs), so that they
                # are not compiled twice at once
                start_robustness()
            # the study's figures render in the figure workers while the sections beyond the
            # report run here
            figures = report.start_figures(study, args.out, progress=lambda label: bar.update(1))
            study.extra = run_beyond(arm, method=args.method, progress=lambda label: bar.update(1))
            if job is not None:
                db = job.wait()
                job = None
            path = report.build(study, args.out, progress=lambda label: bar.update(1),
                                robustness_db=db, figures=figures)
            figures = None
            bar.close()
    finally:
        if figures is not None:
            figures.cancel()
        if job is not None:
            job.cancel()
        if tmpdir is not None:
            import shutil

            shutil.rmtree(tmpdir, ignore_errors=True)
    dt = time.perf_counter() - t0
    if getattr(args, "json", False):
        from .._json import dumps

        print(dumps({"out": path, "runs": len(study.results), "seconds": dt,
                     "method": args.method,
                     "metrics": {f"{e}/{c}": res.metrics().to_dict()
                                 for (e, c), res in study.results.items()}}))
    else:
        print(f"wrote {path} ({len(study.results)} runs, {dt:.1f} s)")
        for line in _summary(study):
            print(line)
    if not args.no_open and sys.stdout.isatty() and not os.environ.get("CI"):
        import webbrowser

        webbrowser.open(f"file://{os.path.abspath(path)}")


def _summary(study: Study) -> Iterator[str]:
    """The printed report's numbers beside planarm's, a few lines for the terminal."""
    from ..report.printed import NAMES, TABLE9, TABLE11

    yield "set point, mean joint RMS [rad] (report / planarm):"
    for c in study.controllers("setpoint"):
        m = study.results["setpoint", c].metrics()
        rep = TABLE9.get(c)
        yield (f"  {NAMES.get(c, c):<22} {('%.4f' % (sum(rep) / 3)) if rep else '   —  '} / "
               f"{sum(m.rms_joint) / len(m.rms_joint):.4f}")
    yield "circle, task-space RMS [m] (report / planarm):"
    for c in study.controllers("circle"):
        m = study.results["circle", c].metrics()
        rep_task = TABLE11.get(c)
        yield (f"  {NAMES.get(c, c):<22} {('%.4f' % rep_task) if rep_task else '   —  '} / "
               f"{m.rms_task:.4g}")
