"""``planarm info``: the arm's parameters, reach and maximum diagonal inertia."""

from __future__ import annotations

import argparse

from ._common import AddCommand, arm_of, emit, require_finite


def register(add: AddCommand) -> None:
    add("info", cmd_info, "the arm's parameters, reach and maximum diagonal inertia")


def cmd_info(args: argparse.Namespace) -> None:
    from ..design import max_inertia

    arm = arm_of(args)
    mx = max_inertia(arm)
    com, inertia = arm.com, arm.inertia
    assert com is not None and inertia is not None   # (PlanarArm fills in the defaults)
    where = f"for the arm in {args.arm}" if args.arm else f"for {arm.name}"
    for name, value in (("the reach", arm.reach), ("the link inertias", inertia),
                        ("M_ii max", mx.m_max)):
        require_finite("info", name, value, where)
    data = arm.to_dict() | {"n": arm.n, "reach": arm.reach,
                            "m_ii_max": mx.m_max.tolist(), "q_at_max": mx.q_at_max.tolist()}
    lines = [f"{arm.name}: {arm.n} revolute links in the XY plane, gravity "
             f"{arm.gravity:g} m/s^2 along -y, reach {arm.reach:g} m",
             f"{'link':>4} {'length [m]':>11} {'mass [kg]':>10} {'com [m]':>9} "
             f"{'inertia [kg m^2]':>17} {'M_ii max':>10}"]
    for k in range(arm.n):
        lines.append(f"{k + 1:>4} {arm.lengths[k]:>11.6g} {arm.masses[k]:>10.6g} "
                     f"{com[k]:>9.6g} {inertia[k]:>17.6g} {mx.m_max[k]:>10.6g}")
    lines.append(f"(M_ii max searched over {mx.samples} configurations of the joint workspace)")
    emit(args, data, "\n".join(lines))
