"""``planarm ik``: inverse kinematics, the joint angles for an end-effector pose."""

from __future__ import annotations

import argparse
from typing import Literal

import numpy as np

from ._common import AddCommand, UsageError, arm_of, emit


def register(add: AddCommand) -> None:
    sp = add("ik", cmd_ik, "inverse kinematics: joint angles for an end-effector pose")
    sp.add_argument("x", type=float, help="x [m]")
    sp.add_argument("y", type=float, help="y [m]")
    sp.add_argument("phi", type=float, help="orientation")
    sp.add_argument("--elbow", choices=("down", "up", "auto"), default=None,
                    help="3-link arms: the branch, down = q2 >= 0 (the report's and the "
                         "default), up = q2 <= 0, auto = down if it is within the arm's joint "
                         "limits, else up")
    sp.add_argument("--deg", action="store_true", help="angles in degrees (default radians)")


def cmd_ik(args: argparse.Namespace) -> None:
    from ..kinematics import fk, ik, ik_numeric

    arm = arm_of(args)
    phi = float(np.deg2rad(args.phi)) if args.deg else float(args.phi)
    if arm.n == 3:
        elbow: Literal["down", "up", "auto"] = args.elbow or "down"
        q = ik(arm, args.x, args.y, phi, elbow=elbow)
        branch = ("down" if q[1] >= 0 else "up") if elbow == "auto" else elbow
        method = f"analytic, elbow {branch}" + (" (auto)" if elbow == "auto" else "")
    elif args.elbow is not None:
        raise UsageError(f"--elbow {args.elbow}: chooses a branch of the 3-link arm's "
                         f"analytic solution; this arm has {arm.n} links and is solved "
                         f"numerically (damped least squares)")
    else:
        q = ik_numeric(arm, args.x, args.y, phi)
        method = "damped least squares"
    err = float(np.linalg.norm(fk(arm, q)[:2] - [args.x, args.y]))
    qo = np.rad2deg(q) if args.deg else q
    unit = "deg" if args.deg else "rad"
    data = {"q": qo.tolist(), "unit": unit, "method": method, "position_error": err}
    text = "\n".join(f"q{k + 1} = {qo[k]:.6f} {unit}" for k in range(arm.n))
    emit(args, data, f"{text}\n({method}; FK position error {err:.2e} m)")
