"""Robustness studies at scale: batched Monte Carlo and parameter sweeps.

=====================  ==================================================================
:mod:`.spec`           sweep files (TOML): grids, distributions, seeds, scenario ids
:mod:`.db`             the SQLite results database (one row per scenario, resumable)
:mod:`.engines`        running chunks on this machine or on a Dask cluster
:mod:`.summary`        per-controller percentiles, box/violin plots, CSV
:mod:`.tune`           gain tuning on the batched kernel; the gains file
=====================  ==================================================================

Command line::

    planarm sweep FILE.toml --db results.sqlite [--engine local|dask]
                  [--scheduler tcp://HOST:8786] [--workers N] [--batch-size N]
                  [--samples N] [--set KEY=VALUE]
    planarm sweep summary results.sqlite [--metrics rms_task,peak_torque] [--out DIR]
    planarm tune FILE.toml --out gains.toml [--method es|de]

From Python::

    import planarm.sweep as sw
    s = sw.load_sweep("examples/robustness.toml", samples=10)
    sw.run_sweep(s, "results.sqlite")
    print(sw.summarize("results.sqlite").text())
    df = sw.read_results("results.sqlite")          # a pandas DataFrame, one row per scenario
"""

from __future__ import annotations

import os
import sys

from ..errors import ConfigError

__all__ = ["load_sweep", "parse_sweep", "Sweep", "Scenario", "Parameter", "run_sweep",
           "SweepRun", "run_chunk", "Job", "ResultsDB", "read_results", "read_meta",
           "summarize", "Summary", "load_tune", "tune_gains", "TuneResult", "read_gains",
           "write_gains", "register", "METRICS", "VARIATION_FIELDS", "ENGINES"]

#: public name -> submodule; imported on first use, so `planarm --help` stays fast
_LAZY = {"load_sweep": "spec", "parse_sweep": "spec", "Sweep": "spec", "Scenario": "spec",
         "Parameter": "spec", "METRICS": "spec", "VARIATION_FIELDS": "spec",
         "run_sweep": "engines", "SweepRun": "engines", "run_chunk": "engines",
         "Job": "engines", "ENGINES": "engines", "ResultsDB": "db", "read_results": "db",
         "read_meta": "db", "summarize": "summary", "Summary": "summary",
         "load_tune": "tune", "tune_gains": "tune", "TuneResult": "tune", "read_gains": "tune",
         "write_gains": "tune"}


def __getattr__(name):
    import importlib

    if name in _LAZY:
        mod = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(mod, name)
    if name in ("spec", "db", "engines", "summary", "tune"):
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


# -- command line ---------------------------------------------------------------------------
def _overrides(args) -> dict:
    from ..cli import _settings

    return _settings(getattr(args, "set", None))


def _progress(args) -> bool:
    return not args.no_progress and sys.stderr.isatty()


def cmd_sweep(args) -> None:
    from ..cli import _arm, _emit
    from .db import ResultsDB
    from .engines import run_sweep
    from .spec import load_sweep

    if args.target == "summary":
        return _cmd_summary(args)
    if args.db_pos is not None:
        raise ConfigError(f"sweep: unexpected argument {args.db_pos!r}; the database is "
                          f"given with --db (or did you mean `planarm sweep summary DB`?)")
    for opt in ("metrics", "out"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt}: only used by `planarm sweep summary DB`")
    sweep = load_sweep(args.target, arm=_arm(args), samples=args.samples,
                       overrides=_overrides(args))
    db = args.db or os.path.splitext(os.path.basename(args.target))[0] + ".sqlite"
    try:
        run = run_sweep(sweep, db, engine=args.engine, scheduler=args.scheduler,
                        workers=args.workers, batch_size=args.batch_size,
                        progress=_progress(args))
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
    _emit(args, run.to_dict() | {"sweep": sweep.name, "sweep_sha256": sweep.sha256}, text)


def _cmd_summary(args) -> None:
    from ..cli import _emit
    from .summary import summarize, write

    if args.db_pos is None:
        raise ConfigError("sweep summary: expected the results database, e.g. "
                          "`planarm sweep summary results.sqlite`")
    for opt, flag in (("db", "--db"), ("samples", "--samples"), ("scheduler", "--scheduler"),
                      ("workers", "--workers"), ("batch_size", "--batch-size"),
                      ("set", "--set")):
        if getattr(args, opt):
            raise ConfigError(f"{flag}: not used by `sweep summary`")
    s = summarize(args.db_pos, metrics=args.metrics)
    out = args.out or os.path.splitext(args.db_pos)[0] + "-summary"
    paths = write(s, out, plots=not args.no_plots)
    _emit(args, s.to_dict() | {"files": paths},
          s.text() + "\n\nwrote " + ", ".join(paths))


def cmd_tune(args) -> None:
    from ..cli import _arm, _emit
    from .tune import load_tune, provenance, tune_gains, write_gains

    spec = load_tune(args.file, arm=_arm(args), samples=args.samples,
                     overrides=_overrides(args), method=args.method,
                     generations=args.generations, population=args.population)
    res = tune_gains(spec, batch_size=args.batch_size, progress=_progress(args),
               workers=args.workers)
    out = args.out or f"{spec.controller.label}-gains.toml"
    write_gains(out, res.law, res.gains, provenance(spec, res))
    cons = "".join(f"\n  {k}: {v:.4g}" for k, v in res.constraints.items())
    text = (f"tune {spec.controller.label} ({res.law}) on {spec.sweep.name}: "
            f"{res.evaluations} candidates x {res.scenarios // max(res.evaluations, 1)} "
            f"scenarios in {res.elapsed:.1f} s ({res.method})\n"
            f"  best {spec.statistic}({spec.objective}) = {res.objective:.6g}"
            f"{'' if res.feasible else ' (NO candidate met the constraints)'}{cons}\n"
            + "\n".join(f"  {k} = {v}" for k, v in res.gains.items())
            + f"\nwrote {out}: planarm run {spec.sweep.experiment.name} --controller "
              f"{res.law} --gains {out}")
    _emit(args, res.to_dict() | {"file": out}, text)


def register(sub, add) -> None:
    """Add ``sweep`` and ``tune`` to the ``planarm`` command line (see :mod:`planarm.cli`)."""
    sp = add("sweep", cmd_sweep, "batched Monte Carlo / parameter sweep into a SQLite "
             "database (resumable); `sweep summary DB` prints percentiles and plots")
    sp.add_argument("target", metavar="FILE|summary",
                    help="a sweep TOML file, or `summary` followed by a database")
    sp.add_argument("db_pos", nargs="?", metavar="DB", help="(summary) the results database")
    sp.add_argument("--db", metavar="FILE",
                    help="results database (default ./<sweep file stem>.sqlite)")
    sp.add_argument("--engine", choices=("local", "dask"), default="local",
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
    sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="an experiment parameter, e.g. t_final=1.0 (repeatable)")
    sp.add_argument("--metrics", metavar="LIST",
                    help="(summary) comma-separated metrics (default the sweep's)")
    sp.add_argument("--out", metavar="DIR",
                    help="(summary) output directory (default <db>-summary)")
    sp.add_argument("--no-plots", action="store_true", help="(summary) CSV only")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")

    sp = add("tune", cmd_tune, "search controller gains on the batched kernel and write "
             "them as a gains TOML file")
    sp.add_argument("file", metavar="FILE", help="a tune file: a sweep file with [tune]")
    sp.add_argument("--out", metavar="FILE",
                    help="gains file to write (default ./<controller>-gains.toml)")
    sp.add_argument("--method", choices=("es", "de"),
                    help="es: evolution strategy; de: scipy differential evolution")
    sp.add_argument("--generations", type=int, metavar="N")
    sp.add_argument("--population", type=int, metavar="N")
    sp.add_argument("--samples", type=int, metavar="N", help="override sweep.samples")
    sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="an experiment parameter, e.g. t_final=2.0 (repeatable)")
    sp.add_argument("--workers", type=int, metavar="N", help="compute threads")
    sp.add_argument("--batch-size", type=int, metavar="N", help="scenarios per kernel call")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
