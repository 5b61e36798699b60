"""``planarm sweep FILE.toml`` and ``planarm sweep summary DB``.

``sweep FILE.toml`` reads the sweep file (:func:`planarm.sweep.load_sweep`) and runs
its scenarios into a SQLite database (:func:`planarm.sweep.run_sweep`); ``sweep
summary DB`` reads the database back (:func:`planarm.sweep.summarize`) and writes the
percentiles as CSV and plots (:func:`planarm.sweep.summary.write`).
"""

from __future__ import annotations

import argparse
import os
import sys

from .._files import check_output_dir, check_output_file
from ..errors import ConfigError
from ._common import (AddCommand, UsageError, arm_of, at_least_one, distinct, emit,
                      naming_the_arm, settings, show_progress)


def register(add: AddCommand) -> None:
    from ..sweep.engines import ENGINES

    sp = add("sweep", cmd_sweep, "batched Monte Carlo / parameter sweep into a SQLite "
             "database (resumable); `sweep summary DB` prints percentiles and plots")
    sp.add_argument("target", metavar="FILE|summary",
                    help="a sweep TOML file, or `summary` followed by a database")
    sp.add_argument("db_pos", nargs="?", metavar="DB", help="(summary) the results database")
    sp.add_argument("--db", metavar="FILE",
                    help="results database (default ./<sweep file stem>.sqlite)")
    sp.add_argument("--engine", choices=ENGINES, default=None,
                    help="local: the batched kernel on this machine (default); dask: a Dask "
                         "cluster")
    sp.add_argument("--scheduler", metavar="ADDRESS",
                    help="dask: a running scheduler, e.g. tcp://10.0.0.1:8786 (default a "
                         "LocalCluster on 127.0.0.1)")
    sp.add_argument("--workers", type=int, metavar="N",
                    help="local: threads; dask: LocalCluster worker processes")
    sp.add_argument("--batch-size", type=int, metavar="N",
                    help="scenarios per chunk (default sweep.batch_size; results never "
                         "depend on it)")
    sp.add_argument("--samples", type=int, metavar="N", help="override sweep.samples")
    sp.add_argument("--max-scenarios", type=int, metavar="N",
                    help="refuse a sweep of more scenarios (controllers x grid points x "
                         "samples) than N (default sweep.max_scenarios, else 1000000)")
    sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="an experiment parameter, e.g. t_final=1.0 (repeatable)")
    sp.add_argument("--metrics", metavar="LIST",
                    help="(summary) comma-separated metrics (default the sweep's)")
    sp.add_argument("--out", metavar="DIR",
                    help="(summary) output directory (default <db>-summary)")
    sp.add_argument("--no-plots", action="store_true", help="(summary) CSV only")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_sweep(args: argparse.Namespace) -> None:
    from ..sweep.db import ResultsDB
    from ..sweep.engines import run_sweep
    from ..sweep.spec import load_sweep

    if args.target == "summary":
        return cmd_summary(args)
    if args.db_pos is not None:
        raise ConfigError(f"sweep: unexpected argument {args.db_pos!r}; the database is "
                          f"given with --db (or did you mean `planarm sweep summary DB`?)")
    for opt in ("metrics", "out"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt}: only used by `planarm sweep summary DB`")
    at_least_one(args, "samples", "max_scenarios", "batch_size", "workers")
    if args.scheduler is not None:
        if (args.engine or "local") != "dask":
            raise UsageError("--scheduler: only used with --engine dask")
        _check_scheduler(args.scheduler)
    db = args.db or os.path.splitext(os.path.basename(args.target))[0] + ".sqlite"
    distinct("--db" if args.db else "the results database", db, "the sweep file", args.target,
             "the sweep file")
    check_output_file(db, name="--db" if args.db else "the results database")
    try:
        with naming_the_arm(args):
            sweep = load_sweep(args.target, arm=arm_of(args), samples=args.samples,
                               overrides=settings(args.set), max_scenarios=args.max_scenarios)
    except ConfigError as exc:
        if getattr(exc, "limit", None) is None:
            raise
        raise ConfigError(f"{exc} (on the command line: --max-scenarios "
                          f"{exc.scenarios})") from None  # type: ignore[attr-defined]
    try:
        run = run_sweep(sweep, db, engine=args.engine or "local", scheduler=args.scheduler,
                        workers=args.workers, batch_size=args.batch_size,
                        progress=show_progress(args))
    except KeyboardInterrupt:
        try:
            with ResultsDB(db, sweep) as d:
                stored = d.count()
            print(f"planarm: sweep interrupted: {stored} of {len(sweep.scenarios)} scenarios "
                  f"are in {db}; run the same command again to compute the rest",
                  file=sys.stderr)
        except Exception:  # pragma: no cover - best effort message
            pass
        raise
    workers = f", {run.workers} workers" if run.workers else ""
    text = (f"{sweep.name}: {run.total} scenarios in {run.db}: {run.existing} already there, "
            f"{run.computed} computed")
    if run.computed:
        text += (f" ({run.failed} diverged) in {run.elapsed:.1f} s on {run.engine}{workers}: "
                 f"{run.scenarios_per_second:.3g} scenarios/s, "
                 f"{run.steps_per_second:.3g} steps/s")
    if run.retried:
        text += f"; {run.retried} chunks submitted again after a lost worker"
    text += f"\nsummary: planarm sweep summary {run.db}"
    emit(args, run.to_dict() | {"sweep": sweep.name, "sweep_sha256": sweep.sha256}, text)


def _check_scheduler(address: str) -> None:
    """``--scheduler``: an address Dask can parse (``tcp://host:port``), checked before
    the sweep file is expanded; without Dask installed the engine says so."""
    try:
        from distributed.comm.addressing import get_address_host_port, parse_address
    except ImportError:  # pragma: no cover - depends on the environment
        return
    try:
        scheme, _ = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss", "ucx"):
            get_address_host_port(address)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"--scheduler {address!r}: expected the address of a Dask "
                          f"scheduler such as tcp://10.0.0.1:8786 ({exc})") from None


def cmd_summary(args: argparse.Namespace) -> None:
    """``planarm sweep summary DB``."""
    from ..sweep.summary import summarize, write

    if args.db_pos is None:
        raise ConfigError("sweep summary: expected the results database, e.g. "
                          "`planarm sweep summary results.sqlite`")
    for opt, flag in (("db", "--db"), ("samples", "--samples"), ("scheduler", "--scheduler"),
                      ("max_scenarios", "--max-scenarios"), ("engine", "--engine"),
                      ("arm", "--arm"), ("no_progress", "--no-progress"),
                      ("workers", "--workers"), ("batch_size", "--batch-size"),
                      ("set", "--set")):
        if getattr(args, opt):
            raise ConfigError(f"{flag}: not used by `sweep summary`")
    out = args.out or os.path.splitext(args.db_pos)[0] + "-summary"
    check_output_dir(out, name="--out" if args.out else "the summary directory")
    s = summarize(args.db_pos, metrics=args.metrics)
    paths = write(s, out, plots=not args.no_plots)
    emit(args, s.to_dict() | {"files": paths},
         s.text() + "\n\nwrote " + ", ".join(paths))
