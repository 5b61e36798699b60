"""``planarm workspace``: the reachable set (:func:`planarm.workspace.annulus`, via the
map) and a manipulability or condition-number map
(:func:`planarm.workspace.manipulability_map`, :func:`planarm.workspace.condition_map`),
optionally plotted to a PNG."""

from __future__ import annotations

import argparse
import os
from typing import TYPE_CHECKING

import numpy as np

from .. import _validate as v
from .._files import check_output_file
from ..errors import ConfigError
from ._common import AddCommand, UsageError, arm_of, emit, fmt_vec

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def register(add: AddCommand) -> None:
    sp = add("workspace", cmd_workspace,
             "reachable workspace and a manipulability or condition-number map")
    sp.add_argument("--phi", type=float, default=None,
                    help="fixed end-effector orientation (default: any orientation)")
    sp.add_argument("--deg", action="store_true", help="--phi in degrees (default radians)")
    sp.add_argument("--measure", default="manipulability", metavar="MEASURE",
                    help="manipulability (default) or condition")
    sp.add_argument("--task", default="position", metavar="TASK",
                    help="Jacobian rows: position (x, y; default) or pose (x, y, phi)")
    sp.add_argument("--elbow", default=None, metavar="BRANCH",
                    help="analytic 3-link branch at a fixed phi: down (q2 >= 0) or up")
    sp.add_argument("--resolution", type=int, default=101, metavar="N",
                    help="grid points per axis (default 101)")
    sp.add_argument("--out", metavar="FILE.png", help="write the map as a PNG")


def cmd_workspace(args: argparse.Namespace) -> None:
    from ..workspace import MEASURES, condition_map, manipulability_map

    arm = arm_of(args)
    v.choice("--measure", args.measure, MEASURES)
    v.choice("--task", args.task, ("position", "pose"))
    if args.elbow is not None:   # was ignored (and reported) where no branch is chosen
        v.choice("--elbow", args.elbow, ("down", "up"))
        if args.phi is None or arm.n != 3:
            raise UsageError(f"--elbow {args.elbow}: chooses the analytic branch of a 3-link "
                             f"arm at a fixed --phi; "
                             + ("give --phi too" if arm.n == 3 else f"this arm has {arm.n} "
                                f"links"))
    if args.deg and args.phi is None:
        raise UsageError("--deg: the unit of --phi; give --phi too")
    if args.resolution < 2:
        raise ConfigError(f"--resolution: expected an integer >= 2 (grid points per axis), "
                          f"got {args.resolution}")
    phi = None
    if args.phi is not None:
        phi = v.finite_scalar("--phi", args.phi)
        phi = float(np.deg2rad(phi)) if args.deg else phi
    if args.out is not None and not str(args.out).lower().endswith(".png"):
        raise ConfigError(f"--out: expected a file name ending in .png, got {args.out!r}")
    if args.out is not None:  # before the map is computed
        check_output_file(args.out, name="--out")
    fn = manipulability_map if args.measure == "manipulability" else condition_map
    m = fn(arm, phi=phi, task=args.task, resolution=args.resolution, elbow=args.elbow or "down")
    ann = m.annulus
    ext = m.extremes()
    if args.out is not None:
        _write_png(m.plot(), args.out)
    unit = "deg" if args.deg else "rad"
    phi_out = None if phi is None else (float(args.phi) if args.deg else phi)
    finite = int(np.isfinite(m.values).sum())
    data = {"arm": arm.name, "n": arm.n, "reach": arm.reach, "phi": phi_out, "unit": unit,
            "centre": list(ann.centre), "inner_radius": ann.r_inner,
            "outer_radius": ann.r_outer, "area": ann.area, "measure": m.measure,
            "measure_unit": m.unit, "task": m.task, "elbow": m.elbow,
            "settings": m.settings, "points": finite, "max": ext["max"], "min": ext["min"],
            "singular": ext["singular"], "out": args.out}
    if phi is None:
        where = "any orientation: annulus about the base"
    else:
        where = (f"phi = {phi_out:.6g} {unit}: annulus of links 1-{arm.n - 1} about "
                 f"({ann.centre[0]:.6g}, {ann.centre[1]:.6g}) m, shifted by "
                 f"a{arm.n} = {arm.lengths[-1]:g} m along phi")
    name = "manipulability w [m^2]" if m.measure == "manipulability" else "condition number"
    lines = [f"{arm.name}: {arm.n} links, reach {arm.reach:.6g} m",
             f"reachable set for {where}",
             f"  inner radius {ann.r_inner:.6g} m, outer radius {ann.r_outer:.6g} m, "
             f"area {ann.area:.6g} m^2",
             f"{name} of the {m.task} Jacobian, {args.resolution} x {args.resolution} grid, "
             f"{finite} reachable points",
             f"  configuration: {m.settings['method']}"]
    for key in ("max", "min"):
        e = ext[key]
        if e is None:
            lines.append(f"  {key}: no reachable grid point")
            continue
        lines.append(f"  {key} {e['value']:.6g} at (x, y) = ({e['x']:.4g}, {e['y']:.4g}) m, "
                     f"q = {fmt_vec(e['q'], 'rad', 4)}")
    if ext["singular"]:
        lines.append(f"  {ext['singular']} grid points exactly singular (kappa = inf), "
                     f"left out of max/min")
    if m.settings["unsolved"]:
        lines.append(f"  {m.settings['unsolved']} reachable points where the IK did not "
                     f"converge (NaN)")
    if args.out is not None:
        lines.append(f"wrote {args.out}")
    emit(args, data, "\n".join(lines))


def _write_png(fig: Figure, path: str | os.PathLike[str]) -> None:
    """Save ``fig`` as PNG to ``path`` through a temporary file, so that ``path`` is never
    a half-written file."""
    from .._files import atomic_write as _atomic_write

    path = os.fspath(path)
    try:
        _atomic_write(path, lambda p: fig.savefig(p, dpi=120, format="png"))
    except OSError as exc:
        raise ConfigError(f"--out: cannot write {path}: {exc.strerror or exc}") from None
