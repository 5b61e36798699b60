"""``planarm validate``: the report's section 3 checks (FK/IK round trip, M, G)."""

from __future__ import annotations

import argparse

from ._common import AddCommand, arm_of, emit


def register(add: AddCommand) -> None:
    add("validate", cmd_validate, "the report's section 3 checks (FK/IK round trip, M, G)")


def cmd_validate(args: argparse.Namespace) -> None:
    from ..validation import section3

    arm = arm_of(args)
    report = section3(arm)
    emit(args, report.to_dict(), report.text())
