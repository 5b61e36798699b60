"""``planarm dynamics``: M(q), C(q, qd) qd and G(q) at one state."""

from __future__ import annotations

import argparse

import numpy as np

from ._common import AddCommand, arm_of, emit, fmt_mat, fmt_vec, joint_values, require_finite


def register(add: AddCommand) -> None:
    sp = add("dynamics", cmd_dynamics, "M(q), C(q, qd) qd and G(q) at a state")
    sp.add_argument("q", nargs="+", type=float, metavar="Q", help="joint angles")
    sp.add_argument("--qd", nargs="+", type=float, metavar="QD", help="joint velocities")
    sp.add_argument("--deg", action="store_true", help="angles in degrees, velocities in deg/s")


def cmd_dynamics(args: argparse.Namespace) -> None:
    from ..dynamics import coriolis_vector, gravity_vector, mass_matrix

    arm = arm_of(args)
    q = joint_values(arm, args.q, args.deg, "Q")
    qd = joint_values(arm, args.qd, args.deg, "--qd") if args.qd is not None else np.zeros(arm.n)
    M = mass_matrix(arm, q)
    cqd = coriolis_vector(arm, q, qd)
    G = gravity_vector(arm, q)
    at = f"at q = {fmt_vec(q)} rad, qd = {fmt_vec(qd)} rad/s"
    for name, value in (("M(q)", M), ("C(q, qd) qd", cqd), ("G(q)", G)):
        require_finite("dynamics", name, value, at)
    data = {"q": q.tolist(), "qd": qd.tolist(), "M": M.tolist(), "C_qd": cqd.tolist(),
            "G": G.tolist()}
    text = (f"q = {fmt_vec(q, 'rad')}, qd = {fmt_vec(qd, 'rad/s')}\n"
            f"M(q) [kg m^2] =\n{fmt_mat(M)}\n"
            f"C(q, qd) qd [N m] = {fmt_vec(cqd)}\n"
            f"G(q) [N m] = {fmt_vec(G)}")
    emit(args, data, text)
