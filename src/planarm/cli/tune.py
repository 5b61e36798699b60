"""``planarm tune FILE.toml``: gains searched on the batched kernel
(:func:`planarm.sweep.tune_gains`) and written as a gains file
(:func:`planarm.sweep.write_gains`) that ``planarm run --gains`` reads."""

from __future__ import annotations

import argparse

from .._files import check_output_file
from ._common import (AddCommand, UsageError, arm_of, at_least_one, distinct, emit, naming_the_arm,
                      settings, show_progress)


def register(add: AddCommand) -> None:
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


def cmd_tune(args: argparse.Namespace) -> None:
    from ..sweep.tune import load_tune, provenance, tune_gains, write_gains

    at_least_one(args, "samples", "generations", "batch_size", "workers")
    if args.population is not None and args.population < 2:   # a generation compares them
        raise UsageError(f"--population: expected an integer >= 2, got {args.population}")
    distinct("--out", args.out, "the tune file", args.file, "the tune file")
    with naming_the_arm(args):
        spec = load_tune(args.file, arm=arm_of(args), samples=args.samples,
                         overrides=settings(args.set), method=args.method,
                         generations=args.generations, population=args.population)
    out = args.out or f"{spec.controller.label}-gains.toml"
    distinct("--out" if args.out else "the gains file", out, "the tune file", args.file,
             "the tune file")
    check_output_file(out, name="--out" if args.out else "the gains file")  # before tuning
    res = tune_gains(spec, batch_size=args.batch_size, progress=show_progress(args),
                     workers=args.workers)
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
    emit(args, res.to_dict() | {"file": out}, text)
