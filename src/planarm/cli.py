"""The ``planarm`` command line.

Every subcommand takes ``--arm FILE.toml`` (see :mod:`planarm.io`; default the
report's arm) and ``--json`` for machine-readable output. Bad input prints one
line ``planarm: error: ...`` on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .errors import PlanarmError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise _UsageError(f"{self.prog}: error: {message}")


class _UsageError(Exception):
    pass


# -- helpers -----------------------------------------------------------------------
def _arm(args):
    from .io import load_arm
    from .model import PlanarArm

    return load_arm(args.arm) if args.arm else PlanarArm.seed()


def _angles(values, deg: bool, name: str) -> np.ndarray:
    a = np.array(values, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise _UsageError(f"{name}: expected finite numbers, got {values}")
    return np.deg2rad(a) if deg else a


def _emit(args, data: dict, text: str) -> None:
    if args.json:
        print(json.dumps(data, indent=None))
    else:
        print(text)


def _fmt_vec(x, unit="", digits=6) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" for v in np.atleast_1d(x)) + "]" + (
        f" {unit}" if unit else "")


def _fmt_mat(m, digits=6, indent="  ") -> str:
    m = np.atleast_2d(m)
    width = max(len(f"{v:.{digits}g}") for v in m.ravel())
    return "\n".join(indent + "  ".join(f"{v:>{width}.{digits}g}" for v in row) for row in m)


def _needs_n(arm, q, name):
    if q.shape[0] != arm.n:
        raise _UsageError(f"{name}: expected {arm.n} joint values for this {arm.n}-link arm, "
                          f"got {q.shape[0]}")


# -- subcommands -------------------------------------------------------------------
def cmd_info(args) -> None:
    from .design import max_inertia

    arm = _arm(args)
    mx = max_inertia(arm)
    data = arm.to_dict() | {"n": arm.n, "reach": arm.reach,
                            "m_ii_max": mx.m_max.tolist(), "q_at_max": mx.q_at_max.tolist()}
    lines = [f"{arm.name}: {arm.n} revolute links in the XY plane, gravity "
             f"{arm.gravity:g} m/s^2 along -y, reach {arm.reach:g} m",
             f"{'link':>4} {'length [m]':>11} {'mass [kg]':>10} {'com [m]':>9} "
             f"{'inertia [kg m^2]':>17} {'M_ii max':>10}"]
    for k in range(arm.n):
        lines.append(f"{k + 1:>4} {arm.lengths[k]:>11.6g} {arm.masses[k]:>10.6g} "
                     f"{arm.com[k]:>9.6g} {arm.inertia[k]:>17.6g} {mx.m_max[k]:>10.6g}")
    lines.append(f"(M_ii max searched over {mx.samples} configurations of the joint workspace)")
    _emit(args, data, "\n".join(lines))


def cmd_fk(args) -> None:
    from .kinematics import fk, joint_positions

    arm = _arm(args)
    q = _angles(args.q, args.deg, "Q")
    _needs_n(arm, q, "Q")
    x, y, phi = fk(arm, q)
    pts = joint_positions(arm, q)
    phi_out = float(np.rad2deg(phi)) if args.deg else float(phi)
    unit = "deg" if args.deg else "rad"
    data = {"q": [float(a) for a in (np.rad2deg(q) if args.deg else q)], "unit": unit,
            "x": float(x), "y": float(y), "phi": phi_out, "joints": pts.tolist()}
    text = f"x = {x:.6f} m\ny = {y:.6f} m\nphi = {phi_out:.6f} {unit}"
    _emit(args, data, text)


def cmd_ik(args) -> None:
    from .kinematics import fk, ik, ik_numeric

    arm = _arm(args)
    phi = float(np.deg2rad(args.phi)) if args.deg else float(args.phi)
    if arm.n == 3:
        q = ik(arm, args.x, args.y, phi, elbow=args.elbow)
        method = f"analytic, elbow {args.elbow}"
    else:
        q = ik_numeric(arm, args.x, args.y, phi)
        method = "damped least squares"
    err = float(np.linalg.norm(fk(arm, q)[:2] - [args.x, args.y]))
    qo = np.rad2deg(q) if args.deg else q
    unit = "deg" if args.deg else "rad"
    data = {"q": qo.tolist(), "unit": unit, "method": method, "position_error": err}
    text = "\n".join(f"q{k + 1} = {qo[k]:.6f} {unit}" for k in range(arm.n))
    _emit(args, data, f"{text}\n({method}; FK position error {err:.2e} m)")


def cmd_dynamics(args) -> None:
    from .dynamics import coriolis_vector, gravity_vector, mass_matrix

    arm = _arm(args)
    q = _angles(args.q, args.deg, "Q")
    _needs_n(arm, q, "Q")
    qd = _angles(args.qd, args.deg, "--qd") if args.qd is not None else np.zeros(arm.n)
    _needs_n(arm, qd, "--qd")
    M = mass_matrix(arm, q)
    cqd = coriolis_vector(arm, q, qd)
    G = gravity_vector(arm, q)
    data = {"q": q.tolist(), "qd": qd.tolist(), "M": M.tolist(), "C_qd": cqd.tolist(),
            "G": G.tolist()}
    text = (f"q = {_fmt_vec(q, 'rad')}, qd = {_fmt_vec(qd, 'rad/s')}\n"
            f"M(q) [kg m^2] =\n{_fmt_mat(M)}\n"
            f"C(q, qd) qd [N m] = {_fmt_vec(cqd)}\n"
            f"G(q) [N m] = {_fmt_vec(G)}")
    _emit(args, data, text)


def cmd_derive(args) -> None:
    from . import symbolic

    if args.links < 1:
        raise _UsageError(f"--links: expected an integer >= 1, got {args.links}")
    d = symbolic.derive(args.links)
    if args.json:
        print(json.dumps({"links": args.links, "M": [[str(e) for e in row] for row in d.M.tolist()],
                          "C": [[str(e) for e in row] for row in d.C.tolist()],
                          "G": [str(e) for e in d.G]}))
    elif args.latex:
        print(symbolic.to_latex(d))
    else:
        print(d.pretty())


def cmd_validate(args) -> None:
    from .validation import section3

    arm = _arm(args)
    report = section3(arm)
    _emit(args, report.to_dict(), report.text())


_SIM_KEYS = ("dt_out", "rtol", "atol", "substeps", "torque_limit", "max_steps")


def _parse_value(text: str):
    """A --set value: JSON (numbers, lists, strings), else comma-separated numbers, else text."""
    try:
        return json.loads(text)
    except ValueError:
        pass
    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
        return vals if len(vals) > 1 else vals[0]
    except ValueError:
        return text


def _settings(pairs):
    out = {}
    for item in pairs or []:
        key, eq, val = item.partition("=")
        if not eq or not key:
            raise _UsageError(f"--set: expected key=value, got {item!r}")
        out[key.strip()] = _parse_value(val.strip())
    return out


def cmd_run(args) -> None:
    from . import controllers as ctl
    from . import experiments

    if args.list:
        _print_list(args)
        return
    if not args.experiment:
        raise _UsageError("run: expected an EXPERIMENT (or --list)")
    if args.gains:
        from .sweep.tune import read_gains

        law, file_gains = read_gains(args.gains, controller=args.controller)
        args.controller = args.controller or law
    else:
        file_gains = {}
    if not args.controller:
        raise _UsageError("run: --controller NAME is required")
    exp = experiments.get(args.experiment)
    arm = _arm(args)
    settings = _settings(args.set)
    cspec = ctl.parameters(args.controller)
    gains = file_gains | {k: settings.pop(k) for k in list(settings) if k in cspec}
    sim = {k: settings.pop(k) for k in list(settings) if k in _SIM_KEYS}
    try:
        exp = exp.replace(**settings)
    except TypeError as exc:  # a value of the wrong type for a reference field
        raise _UsageError(f"--set: {exc}") from None
    if args.control_dt is not None:
        sim["control_dt"] = args.control_dt
    if args.method == "rk4" and args.control_dt is None:
        sim["control_dt"] = 1e-3
    try:
        res = exp.run(args.controller, arm, gains=gains, method=args.method, **sim)
    except TypeError as exc:
        raise _UsageError(f"--set: {exc}") from None
    m = res.metrics().to_dict()
    data = {"experiment": exp.name, "controller": args.controller} | m | {
        "params": res.controller, "reference": res.reference, "method": res.method,
        "t_final": exp.t_final}
    if args.out:
        _write_run(args.out, res, data)
    if args.json:
        print(json.dumps(data, allow_nan=True))
        return
    lines = [f"{exp.name} / {args.controller}: {exp.description}",
             f"  RMS joint error [rad]: {_fmt_vec(m['rms_joint'], digits=4)}",
             f"  RMS task error [m]:    {m['rms_task']:.4g}",
             f"  max joint error [rad]: {_fmt_vec(m['max_joint'], digits=4)}",
             f"  peak torque [N m]:     {_fmt_vec(m['peak_torque'], digits=4)}",
             f"  effort [N^2 m^2 s]:    {m['effort']:.4g}",
             f"  chattering [N m/s]:    {m['chattering']:.4g}"]
    if m["settling_time"] is not None:
        lines.append(f"  settling time 2% [s]:  {_fmt_vec(m['settling_time'], digits=4)}")
    if args.out:
        lines.append(f"  wrote {args.out}/timeseries.csv, timeseries.npz, metrics.json, plot.png")
    print("\n".join(lines))


def cmd_reproduce(args) -> None:
    import os
    import time

    from . import report

    arm = _arm(args)
    if arm.n != 3:
        raise _UsageError(f"--arm: the report's study is for 3-link arms, {args.arm} has {arm.n}")
    if args.robustness < 0:
        raise _UsageError(f"--robustness: expected a number of scenarios >= 0, got "
                          f"{args.robustness}")
    if args.robustness_db is not None and not os.path.isfile(args.robustness_db):
        raise _UsageError(f"--robustness-db {args.robustness_db}: no such results database")
    t0 = time.perf_counter()
    n_runs = len(report.PLAN) + len(report.BEYOND) + 14   # + the interaction runs
    bar = _progress(total=n_runs + 30, desc="reproduce")
    study = report.run_study(arm, method=args.method, progress=lambda label: bar.update(1))
    db = args.robustness_db
    if args.robustness and db is None:
        import tempfile

        from .report.robustness import run_robustness

        tmpdir = tempfile.mkdtemp(prefix="planarm-robustness-")
        db = run_robustness(os.path.join(tmpdir, "robustness.sqlite"), args.robustness,
                            arm=arm, progress=sys.stderr.isatty())
    path = report.build(study, args.out, progress=lambda label: bar.update(1),
                        robustness_db=db)
    bar.close()
    dt = time.perf_counter() - t0
    print(f"wrote {path} ({len(study.results)} runs, {dt:.1f} s)")
    for line in _summary(study):
        print(line)
    if not args.no_open and sys.stdout.isatty() and not os.environ.get("CI"):
        import webbrowser

        webbrowser.open(f"file://{os.path.abspath(path)}")


def _summary(study):
    from .report.printed import NAMES, TABLE9, TABLE11

    yield "set point, mean joint RMS [rad] (report / planarm):"
    for c in study.controllers("setpoint"):
        m = study.get("setpoint", c).metrics()
        rep = TABLE9.get(c)
        yield (f"  {NAMES.get(c, c):<22} {('%.4f' % (sum(rep) / 3)) if rep else '   —  '} / "
               f"{sum(m.rms_joint) / len(m.rms_joint):.4f}")
    yield "circle, task-space RMS [m] (report / planarm):"
    for c in study.controllers("circle"):
        m = study.get("circle", c).metrics()
        rep = TABLE11.get(c)
        yield f"  {NAMES.get(c, c):<22} {('%.4f' % rep) if rep else '   —  '} / {m.rms_task:.4g}"


class _NoBar:
    def update(self, n=1):
        pass

    def close(self):
        pass


def _progress(total, desc):
    """A tqdm bar on stderr when it is a terminal, else nothing."""
    if not sys.stderr.isatty():
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return _NoBar()
    return tqdm(total=total, desc=desc, unit="step", leave=False)


def _write_run(out_dir, res, data):
    import os

    from .result import _atomic_write

    os.makedirs(out_dir, exist_ok=True)
    res.to_csv(os.path.join(out_dir, "timeseries.csv"))
    res.to_npz(os.path.join(out_dir, "timeseries.npz"))

    def write(p):
        with open(p, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
    _atomic_write(os.path.join(out_dir, "metrics.json"), write)
    fig = res.plot()
    _atomic_write(os.path.join(out_dir, "plot.png"),
                  lambda p: fig.savefig(p, dpi=110, format="png"))


def _print_list(args):
    from . import controllers as ctl
    from . import experiments

    data = {"experiments": {n: {"description": e.description, "parameters": e.parameters(),
                                "report_controllers": list(e.controllers)}
                            for n, e in experiments.EXPERIMENTS.items()},
            "controllers": {n: {"class": c.__name__, "parameters": ctl.parameters(n)}
                            for n, c in ctl.CONTROLLERS.items()},
            "simulator": list(_SIM_KEYS)}
    if args.json:
        print(json.dumps(data, default=str))
        return
    lines = ["experiments:"]
    for n, e in experiments.EXPERIMENTS.items():
        lines.append(f"  {n:<10} {e.description}")
        lines.append(f"  {'':<10} parameters: " + ", ".join(
            f"{k}={_short(v)}" for k, v in e.parameters().items()))
    lines.append("controllers:")
    for n, c in ctl.CONTROLLERS.items():
        p = ctl.parameters(n)
        lines.append(f"  {n:<10} {c.__name__:<20} " + (", ".join(
            f"{k}={_short(v)}" for k, v in p.items()) or "(no parameters)"))
    lines.append("simulator (--set): " + ", ".join(_SIM_KEYS))
    print("\n".join(lines))


def _short(v):
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{x:.4g}" if isinstance(x, float) else str(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


# -- parser ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = _Parser(prog="planarm", description="Model, simulate and control planar serial arms.")
    p.add_argument("--version", action="version", version=f"planarm {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def add(name, func, help_):
        sp = sub.add_parser(name, help=help_, description=help_)
        sp.add_argument("--arm", metavar="FILE", help="arm TOML file (default: the report's arm)")
        sp.add_argument("--json", action="store_true", help="print one JSON object")
        sp.set_defaults(func=func)
        return sp

    add("info", cmd_info, "the arm's parameters, reach and maximum diagonal inertia")
    sp = add("fk", cmd_fk, "forward kinematics: end-effector pose for joint angles")
    sp.add_argument("q", nargs="+", type=float, metavar="Q", help="joint angles")
    sp.add_argument("--deg", action="store_true", help="angles in degrees (default radians)")
    sp = add("ik", cmd_ik, "inverse kinematics: joint angles for an end-effector pose")
    sp.add_argument("x", type=float, help="x [m]")
    sp.add_argument("y", type=float, help="y [m]")
    sp.add_argument("phi", type=float, help="orientation")
    sp.add_argument("--elbow", choices=("down", "up"), default="down",
                    help="branch: down = q2 >= 0 (the report's), up = q2 <= 0")
    sp.add_argument("--deg", action="store_true", help="angles in degrees (default radians)")
    sp = add("dynamics", cmd_dynamics, "M(q), C(q, qd) qd and G(q) at a state")
    sp.add_argument("q", nargs="+", type=float, metavar="Q", help="joint angles")
    sp.add_argument("--qd", nargs="+", type=float, metavar="QD", help="joint velocities")
    sp.add_argument("--deg", action="store_true", help="angles in degrees, velocities in deg/s")
    sp = add("derive", cmd_derive, "derive M, C, G symbolically (Euler-Lagrange, SymPy)")
    sp.add_argument("--links", type=int, default=3, help="number of links (default 3)")
    sp.add_argument("--latex", action="store_true", help="print LaTeX")
    sp = add("run", cmd_run, "run one experiment with one controller")
    sp.add_argument("experiment", nargs="?", metavar="EXPERIMENT",
                    help="setpoint, hold or circle")
    sp.add_argument("--controller", "-c", metavar="NAME",
                    help="open, pd, ctc, gravity, impedance, smc, pdg or pid")
    sp.add_argument("--method", choices=("rk45", "rk4"), default="rk45",
                    help="rk45: adaptive, continuous control; rk4: digital control")
    sp.add_argument("--control-dt", type=float, metavar="S",
                    help="control period for rk4 [s] (default 0.001)")
    sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="a controller, experiment or simulator parameter (repeatable)")
    sp.add_argument("--out", metavar="DIR", help="write time series, metrics and a plot")
    sp.add_argument("--gains", metavar="FILE",
                    help="a gains file (TOML, as written by planarm tune); --set overrides it")
    sp.add_argument("--list", action="store_true", help="list experiments and controllers")
    sp = add("reproduce", cmd_reproduce, "rerun the report's whole study and write an HTML report")
    sp.add_argument("--out", default="planarm-report", metavar="DIR",
                    help="output directory (default ./planarm-report)")
    sp.add_argument("--method", choices=("rk45", "rk4"), default="rk45",
                    help="rk45 (continuous control, default) or rk4 (digital, 1 kHz)")
    sp.add_argument("--no-open", action="store_true", help="do not open the page in a browser")
    sp.add_argument("--robustness", type=int, default=0, metavar="N",
                    help="also run the robustness study (CTC, SMC, PD+G, PID on the circle "
                         "under payload and mass errors) with N scenarios per controller")
    sp.add_argument("--robustness-db", metavar="FILE",
                    help="add the robustness section from a sweep's results database "
                         "(planarm sweep examples/robustness.toml --db FILE)")
    add("validate", cmd_validate, "the report's section 3 checks (FK/IK round trip, M, G)")
    for register in _plugins():
        register(sub, add)
    return p


#: modules that add their own subcommands: each defines ``register(sub, add)``
_PLUGIN_MODULES = ("planarm.sweep", "planarm.workspace")


def _plugins():
    import importlib
    import importlib.util

    for name in _PLUGIN_MODULES:
        if importlib.util.find_spec(name) is not None:
            yield importlib.import_module(name).register


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_USAGE
        args.func(args)
    except _UsageError as exc:
        msg = str(exc)
        print(msg if msg.startswith("planarm") else f"planarm: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except PlanarmError as exc:
        print(f"planarm: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("planarm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into head: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
