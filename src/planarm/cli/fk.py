"""``planarm fk``: forward kinematics, the end-effector pose for joint angles."""

from __future__ import annotations

import argparse

import numpy as np

from ._common import AddCommand, arm_of, emit, fmt_vec, joint_values, require_finite


def register(add: AddCommand) -> None:
    sp = add("fk", cmd_fk, "forward kinematics: end-effector pose for joint angles")
    sp.add_argument("q", nargs="+", type=float, metavar="Q", help="joint angles")
    sp.add_argument("--deg", action="store_true", help="angles in degrees (default radians)")


def cmd_fk(args: argparse.Namespace) -> None:
    from ..kinematics import fk, joint_positions

    arm = arm_of(args)
    q = joint_values(arm, args.q, args.deg, "Q")
    x, y, phi = fk(arm, q)
    pts = joint_positions(arm, q)
    require_finite("fk", "the pose (x, y, phi)", [x, y, phi], f"at q = {fmt_vec(q)} rad")
    require_finite("fk", "the joint positions", pts, f"at q = {fmt_vec(q)} rad")
    phi_out = float(np.rad2deg(phi)) if args.deg else float(phi)
    unit = "deg" if args.deg else "rad"
    data = {"q": [float(a) for a in (np.rad2deg(q) if args.deg else q)], "unit": unit,
            "x": float(x), "y": float(y), "phi": phi_out, "joints": pts.tolist()}
    # phi is the sum of the angles: 1e308 rad printed in full was 300 digits
    shown = f"{phi_out:.6f}" if abs(phi_out) < 1e9 else f"{phi_out:.6e}"
    text = f"x = {x:.6f} m\ny = {y:.6f} m\nphi = {shown} {unit}"
    emit(args, data, text)
