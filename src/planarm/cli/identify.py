"""``planarm identify LOG.csv`` (:func:`planarm.identify` on a lab log, validated on its
held-out end, written as an arm TOML file) and ``planarm excitation`` (:func:`planarm.excitation`,
written as a CSV table for a real controller)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .. import _validate as v
from .._files import atomic_write, check_output_file
from ..errors import ConfigError
from ._common import AddCommand, UsageError, arm_of, distinct, emit, fmt_vec

if TYPE_CHECKING:
    from ..identification import Identification, Validation

FRICTION = ("viscous+coulomb", "viscous", "coulomb", "none")


def register(add: AddCommand) -> None:
    sp = add("identify", cmd_identify, "identify the arm's base inertial parameters, armature "
             "and friction from a lab log (CSV: t, q1..qn, [qd1..qdn,] tau1..taun)")
    sp.add_argument("log", metavar="LOG.csv",
                    help="header row t, q1..qn, tau1..taun, optionally qd1..qdn; one row per "
                         "sample, uniformly sampled")
    sp.add_argument("--out", metavar="FILE.toml", help="write the identified arm (TOML)")
    sp.add_argument("--cutoff", type=float, metavar="HZ",
                    help="low-pass cut-off (default: chosen from the signal)")
    sp.add_argument("--holdout", type=float, default=0.25, metavar="FRACTION",
                    help="the last FRACTION of the log is held out to validate the model "
                         "(default 0.25; 0: none)")
    sp.add_argument("--plot", metavar="FILE.png",
                    help="measured against predicted torque on the held-out data")
    sp.add_argument("--friction", default="viscous+coulomb", metavar="MODEL",
                    help=f"friction fitted per joint: {', '.join(FRICTION)} (default "
                         f"viscous+coulomb)")
    sp.add_argument("--consistent", action="store_true",
                    help="enforce physical consistency (constrained least squares)")
    sp.add_argument("--qd-threshold", type=float, default=0.05, metavar="RAD/S",
                    help="leave out samples slower than this (Coulomb friction; default 0.05)")
    sp.add_argument("--sampled-torque", action="store_true",
                    help="tau is sampled with q (a torque sensor), not a command held until "
                         "the next sample")
    ex = add("excitation", cmd_excitation, "design an excitation trajectory for "
             "identification (Fourier series, minimal condition number) and write it as CSV")
    ex.add_argument("--out", metavar="FILE.csv", required=True,
                    help="the trajectory: t, q1..qn, qd1..qdn, qdd1..qddn")
    ex.add_argument("--period", type=float, default=10.0, metavar="S", help="default 10 s")
    ex.add_argument("--harmonics", type=int, default=5, metavar="H", help="default 5")
    ex.add_argument("--cycles", type=int, default=2, metavar="N", help="periods (default 2)")
    ex.add_argument("--q-limits", type=float, nargs=2, metavar=("LOW", "HIGH"),
                    help="joint position limits [rad], every joint (default -pi pi, "
                         "within the arm's own limits)")
    ex.add_argument("--qd-max", type=float, nargs="+", metavar="RAD/S",
                    help="velocity limit, one or one per joint (default 2, or the arm's "
                         "qd_max where lower)")
    ex.add_argument("--qdd-max", type=float, nargs="+", default=[10.0], metavar="RAD/S2",
                    help="acceleration limit, one or one per joint (default 10)")
    ex.add_argument("--tau-max", type=float, nargs="+", metavar="NM",
                    help="torque limit, one or one per joint (default the arm's tau_max, "
                         "else none)")
    ex.add_argument("--seed", type=int, default=0, help="seed of the initial guess")
    ex.add_argument("--dt", type=float, default=0.001, metavar="S",
                    help="sample period of the CSV (default 0.001 s)")


def _limit(values: list[float] | None) -> float | list[float] | None:
    return values[0] if values is not None and len(values) == 1 else values


def cmd_identify(args: argparse.Namespace) -> None:
    from ..identification import MIN_SAMPLES, identify, read_log
    from ..io import save_arm

    arm = arm_of(args)
    holdout = v.finite_scalar("--holdout", args.holdout, minimum=0.0)
    if holdout >= 0.9:
        raise UsageError(f"--holdout: expected a fraction in [0, 0.9), got {holdout:g}")
    if args.plot and holdout == 0.0:
        raise UsageError("--plot: needs held-out data to plot (--holdout > 0)")
    v.choice("--friction", args.friction, FRICTION)
    if args.cutoff is not None:
        v.finite_scalar("--cutoff", args.cutoff, positive=True)
    v.finite_scalar("--qd-threshold", args.qd_threshold, minimum=0.0)
    for name in ("out", "plot"):
        if getattr(args, name):
            check_output_file(getattr(args, name), name=f"--{name}")   # before the work
    distinct("--plot", args.plot, "--out", args.out, "the identified arm")
    distinct("--out", args.out, "the log", args.log, "the log")
    distinct("--plot", args.plot, "the log", args.log, "the log")
    t, q, qd, tau = read_log(args.log, arm)
    N = t.shape[0]
    cut = int(round(N * (1.0 - holdout)))
    if holdout > 0 and N >= MIN_SAMPLES > cut:   # enough, until the hold-out took its part
        raise ConfigError(f"{args.log}: --holdout {holdout:g} keeps the last {N - cut} of "
                          f"its {N} samples for validation and leaves {cut} to identify "
                          f"from; expected at least {MIN_SAMPLES} (a smaller --holdout, or "
                          f"--holdout 0, or a longer log)")
    part = slice(0, cut)
    try:
        ident = identify(arm, t[part], q[part], None if qd is None else qd[part], tau=tau[part],
                         friction=args.friction, cutoff=args.cutoff,
                         consistent=args.consistent, qd_threshold=args.qd_threshold,
                         zoh=not args.sampled_torque)
        val = None
        if holdout > 0:
            rest = slice(cut, N)
            val = ident.validate(t[rest], q[rest], tau[rest],
                                 qd=None if qd is None else qd[rest])
    except ConfigError as exc:
        raise ConfigError(f"{args.log}: {exc}") from None
    if args.out and ident.arm is None:
        raise ConfigError(f"{args.log}: the identified parameters are not physical "
                          f"({ident.violations[0]}); nothing written to {args.out}: rerun with "
                          f"--consistent to enforce consistency")
    if args.out:
        assert ident.arm is not None   # checked above
        save_arm(ident.arm, args.out)
    if args.plot:
        assert val is not None   # --plot needs --holdout > 0, checked above
        fig = val.plot()
        atomic_write(args.plot, lambda tmp: fig.savefig(tmp, format="png", dpi=100))
    data = ident.to_dict() | {"log": args.log, "samples_fit": cut, "samples_held_out": N - cut,
                              "validation": None if val is None else val.to_dict(),
                              "out": args.out, "plot": args.plot}
    emit(args, data, _text(args, ident, val, t, cut))


def _text(args: argparse.Namespace, ident: Identification, val: Validation | None,
          t: NDArray[np.float64], cut: int) -> str:
    width = max(len(s) for s in ident.names)
    lines = [f"identified {len(ident.names)} base parameters from {cut} samples "
             f"(t = {t[0]:g} .. {t[cut - 1]:g} s), {ident.samples} rows used: cutoff "
             f"{ident.cutoff:.3g} Hz ({ident.cutoff_rule}), decimation {ident.decimation}, "
             f"cond {ident.cond:.3g}",
             f"  {'parameter':<{width}}  {'value':>12}  {'std':>10}"]
    for name, x, s in zip(ident.names, ident.values, ident.std):
        lines.append(f"  {name:<{width}}  {x:>12.6g}  {s:>10.3g}")
    lines.append(f"viscous friction {fmt_vec(ident.viscous, 'N m s/rad', 4)}, Coulomb "
                 f"{fmt_vec(ident.coulomb, 'N m', 4)}, armature "
                 f"{fmt_vec(ident.armature, 'kg m^2', 4)} (nan: not identifiable or not fitted)")
    lines.append("not identifiable:")
    lines += [f"  {s}" for s in ident.unidentifiable]
    lines.append(f"residual rms {fmt_vec(ident.residual_rms, 'N m', 4)}")
    if ident.violations:
        lines.append("NOT physical:")
        lines += [f"  {s}" for s in ident.violations]
    if val is not None:
        lines.append(f"held out: the last {t.shape[0] - cut} samples: rms "
                     f"{fmt_vec(val.rms, 'N m', 4)}, relative "
                     f"[{', '.join(f'{x:.2%}' for x in val.relative)}]")
    if args.out:
        lines.append(f"wrote {args.out}")
    if args.plot:
        lines.append(f"wrote {args.plot}")
    return "\n".join(lines)


def cmd_excitation(args: argparse.Namespace) -> None:
    from ..excitation import excitation

    arm = arm_of(args)
    check_output_file(args.out, name="--out")
    v.finite_scalar("--dt", args.dt, positive=True)
    ex = excitation(arm, args.period, args.harmonics, cycles=args.cycles,
                    q_limits=args.q_limits, qd_max=_limit(args.qd_max),
                    qdd_max=_limit(args.qdd_max), tau_max=_limit(args.tau_max),
                    seed=args.seed)
    t, q, qd, qdd = ex.table(args.dt)
    ex.to_csv(args.out, dt=args.dt)
    peaks = {"qd": np.abs(qd).max(axis=0).tolist(), "qdd": np.abs(qdd).max(axis=0).tolist()}
    data = ex.describe() | {"start": ex.start.tolist(), "rows": int(t.shape[0]),
                            "out": args.out, "peaks": peaks,
                            "q0": ex.q0.tolist(), "a": ex.a.tolist(), "b": ex.b.tolist()}
    n = arm.n
    text = (f"excitation: {n} joints, {ex.harmonics} harmonics, period {ex.period:g} s x "
            f"{ex.cycles}, cond {ex.cond:.4g}\n"
            f"  start at rest at q = {fmt_vec(ex.start, 'rad', 5)}\n"
            f"  peak |qd| {fmt_vec(peaks['qd'], 'rad/s', 4)}, peak |qdd| "
            f"{fmt_vec(peaks['qdd'], 'rad/s^2', 4)}\n"
            f"wrote {args.out}: {t.shape[0]} rows, columns t, q1..q{n}, qd1..qd{n}, "
            f"qdd1..qdd{n}")
    emit(args, data, text)
