"""``planarm run``: one experiment with one controller, through
:meth:`planarm.experiments.Experiment.run`.

``--set KEY=VALUE`` pairs are split three ways: the controller's parameters
(:func:`planarm.controllers.parameters`) become gains, :data:`SIM_KEYS` go to the
simulator, and the rest replace fields of the experiment
(:meth:`~planarm.experiments.Experiment.replace`).
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from .._files import check_output_dir
from .._json import dumps
from ._common import AddCommand, UsageError, arm_of, controllers, fmt_vec, one_of, settings

if TYPE_CHECKING:
    from ..experiments import Experiment
    from ..model import PlanarArm
    from ..result import Result

#: the ``--set`` keys passed to the simulator
SIM_KEYS = ("dt_out", "rtol", "atol", "substeps", "torque_limit", "max_steps", "max_output_bytes")


def register(add: AddCommand) -> None:
    from ..experiments import EXPERIMENTS

    sp = add("run", cmd_run, "run one experiment with one controller")
    sp.add_argument("experiment", nargs="?", metavar="EXPERIMENT", help=one_of(EXPERIMENTS))
    sp.add_argument("--controller", "-c", metavar="NAME", help=one_of(controllers()))
    sp.add_argument("--method", choices=("rk45", "rk4"),
                    help="rk45: adaptive, continuous control (the default); rk4: digital "
                         "control (the default and only choice with --engine mujoco)")
    sp.add_argument("--engine", choices=("planarm", "mujoco"), default="planarm",
                    help="the plant's physics engine: planarm's compiled loop (default) or "
                         "MuJoCo (pip install planarm[mujoco]; digital control, rk4)")
    sp.add_argument("--control-dt", type=float, metavar="S",
                    help="control period for rk4 [s] (default 0.001)")
    sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="a controller, experiment or simulator parameter (repeatable)")
    sp.add_argument("--out", metavar="DIR", help="write time series, metrics and a plot")
    sp.add_argument("--gains", metavar="FILE",
                    help="a gains file (TOML, as written by planarm tune); --set overrides it")
    sp.add_argument("--list", action="store_true", help="list experiments and controllers")
    sp.add_argument("--ilc", type=int, metavar="TRIALS",
                    help="iterative learning control: repeat the run TRIALS times, learning "
                         "a feedforward torque (pd or pdg; digital control, rk4)")


def cmd_run(args: argparse.Namespace) -> None:
    from .. import controllers as ctl
    from .. import experiments

    if args.list:
        _print_list(args)
        return
    if not args.experiment:
        raise UsageError("run: expected an EXPERIMENT (or --list)")
    if args.method is None:
        args.method = "rk4" if args.engine == "mujoco" else "rk45"
    elif args.engine == "mujoco" and args.method != "rk4":
        raise UsageError(f"--engine mujoco: runs digital control on MuJoCo's RK4; expected "
                         f"--method rk4 (or none), got --method {args.method}")
    if args.out is not None:  # before the run, not after it
        check_output_dir(args.out, name="--out")
    if args.gains:
        from ..sweep.tune import read_gains

        law, file_gains = read_gains(args.gains, controller=args.controller)
        args.controller = args.controller or law
    else:
        file_gains = {}
    if not args.controller:
        raise UsageError("run: --controller NAME is required")
    exp = experiments.get(args.experiment)
    arm = arm_of(args)
    pairs = settings(args.set)
    spec = ctl.resolve(args.controller).spec
    assert spec is not None   # resolve() refuses a class without one
    cspec = set(spec.parameters()) | set(spec.aliases)   # old names: DeprecationWarning
    gains = file_gains | {k: pairs.pop(k) for k in list(pairs) if k in cspec}
    sim = {k: pairs.pop(k) for k in list(pairs) if k in SIM_KEYS}
    try:
        exp = exp.replace(**pairs)
    except TypeError as exc:  # a value of the wrong type for a reference field
        raise UsageError(f"--set: {exc}") from None
    if args.control_dt is not None:
        sim["control_dt"] = args.control_dt
    if args.method == "rk4" and args.control_dt is None:
        sim["control_dt"] = 1e-3
    if args.ilc is not None:
        if args.engine != "planarm":
            raise UsageError("--ilc: learning runs on planarm's engine; leave out --engine")
        _run_ilc(args, exp, arm, gains, sim)
        return
    try:
        res = exp.run(args.controller, arm, gains=gains, method=args.method,
                      engine=args.engine, **sim)
    except TypeError as exc:
        raise UsageError(f"--set: {exc}") from None
    m = res.metrics().to_dict()
    data = {"experiment": exp.name, "controller": args.controller} | m | {
        "params": res.controller, "reference": res.reference, "method": res.method,
        "t_final": exp.t_final}
    if args.out:
        _write_run(args.out, res, data)
    if args.json:
        print(dumps(data))
        return
    on = f" (on MuJoCo {res.method['mujoco']})" if args.engine == "mujoco" else ""
    lines = [f"{exp.name} / {args.controller}: {exp.description}{on}",
             f"  RMS joint error [rad]: {fmt_vec(m['rms_joint'], digits=4)}",
             f"  RMS task error [m]:    {m['rms_task']:.4g}",
             f"  max joint error [rad]: {fmt_vec(m['max_joint'], digits=4)}",
             f"  peak torque [N m]:     {fmt_vec(m['peak_torque'], digits=4)}",
             f"  effort [N^2 m^2 s]:    {m['effort']:.4g}",
             f"  chattering [N m/s]:    {m['chattering']:.4g}"]
    if m["settling_time"] is not None:
        # nan: that joint never stays in the 2 % band before t_final
        st = ", ".join("not settled" if v is None or v != v else f"{v:.4g}"
                       for v in m["settling_time"])
        lines.append(f"  settling time 2% [s]:  [{st}]")
    if args.out:
        lines.append(f"  wrote {args.out}/timeseries.csv, timeseries.npz, metrics.json, plot.png")
    print("\n".join(lines))


def _run_ilc(args: argparse.Namespace, exp: Experiment, arm: PlanarArm, gains: dict[str, Any],
             sim: dict[str, Any]) -> None:
    """``--ilc TRIALS``: :func:`planarm.learning.ilc` on the experiment; per-trial RMS."""
    from .. import controllers as ctl
    from ..learning import ilc

    if args.ilc < 1:
        raise UsageError(f"--ilc: expected a number of trials >= 1, got {args.ilc}")
    if args.method != "rk45" or args.out:
        raise UsageError("--ilc: runs digital control at --control-dt (rk4) and writes no "
                         "--out; leave out --method and --out")
    extra = sorted(set(sim) - {"control_dt", "torque_limit"})
    if extra:
        raise UsageError(f"--ilc: --set {extra[0]} is not used by learning runs")
    ctrl = ctl.make(args.controller, arm, **gains)
    out = ilc(arm, ctrl, exp, args.ilc, **sim)
    data = {"experiment": exp.name, "controller": args.controller, "ilc": out.to_dict()}
    if args.json:
        print(dumps(data))
        return
    lines = [f"{exp.name} / {args.controller} + ILC ({out.settings['update']} update, "
             f"gain {out.settings['learning_gain']:g}, {out.settings['q_filter']}):"]
    for i, (rt, rj) in enumerate(zip(out.rms_task, out.rms_joint), 1):
        lines.append(f"  trial {i:>2}: RMS task error [m] {rt:.4g}, joint [rad] "
                     f"{fmt_vec(rj, digits=4)}")
    print("\n".join(lines))


def _write_run(out_dir: str, res: Result, data: dict[str, Any]) -> None:
    """``--out DIR``: the time series (CSV, NPZ), the metrics (JSON) and a plot (PNG)."""
    import os

    from .._files import atomic_write as _atomic_write
    from .._files import make_output_dir

    make_output_dir(out_dir, name="--out")
    res.to_csv(os.path.join(out_dir, "timeseries.csv"))
    res.to_npz(os.path.join(out_dir, "timeseries.npz"))

    def write(p: str) -> None:
        with open(p, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
    _atomic_write(os.path.join(out_dir, "metrics.json"), write)
    fig = res.plot()
    _atomic_write(os.path.join(out_dir, "plot.png"),
                  lambda p: fig.savefig(p, dpi=110, format="png"))


def _print_list(args: argparse.Namespace) -> None:
    """``--list``: the experiments and controllers with their parameters' defaults."""
    from ..experiments import EXPERIMENTS

    laws = controllers()
    data = {"experiments": {n: {"description": e.description, "parameters": e.parameters(),
                                "report_controllers": list(e.controllers)}
                            for n, e in EXPERIMENTS.items()},
            "controllers": laws,
            "simulator": list(SIM_KEYS)}
    if args.json:
        print(dumps(data, default=str))
        return
    lines = ["experiments:"]
    for n, e in EXPERIMENTS.items():
        lines.append(f"  {n:<10} {e.description}")
        lines.append(f"  {'':<10} parameters: " + ", ".join(
            f"{k}={_short(v)}" for k, v in e.parameters().items()))
    lines.append("controllers:")
    for n, law in laws.items():
        lines.append(f"  {n:<10} {law['class']:<24} {law['formula']}")
        gains = [f"{g['name']} [{g['unit'] or '-'}] = {g['default']}" for g in law["gains"]]
        if law["design"]:
            gains.append("design: zeta = 1, wn = 5 rad/s")
        lines.append(f"  {'':<10} gains: " + ("; ".join(gains) or "none"))
    lines.append("simulator (--set): " + ", ".join(SIM_KEYS))
    print("\n".join(lines))


def _short(v: object) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{x:.4g}" if isinstance(x, float) else str(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
