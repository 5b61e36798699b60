"""The ``planarm`` command line.

Every subcommand takes ``--arm FILE.toml`` (see :mod:`planarm.io`; default the
report's arm) and ``--json`` for machine-readable output. Bad input prints one
line ``planarm: error: ...`` on stderr and exits with status 2.

One module per command. Each has ``register(add)``, which declares the command's
arguments, and the function that runs it by calling the library:

=====================  =================================================================
:mod:`.info`           ``planarm info``: parameters, reach, maximum diagonal inertia
:mod:`.fk`             ``planarm fk``: forward kinematics
:mod:`.ik`             ``planarm ik``: inverse kinematics
:mod:`.dynamics`       ``planarm dynamics``: M, C qd, G at a state
:mod:`.derive`         ``planarm derive``: M, C, G with SymPy
:mod:`.run`            ``planarm run``: one experiment with one controller
:mod:`.reproduce`      ``planarm reproduce``: the report's study and its HTML page
:mod:`.validate`       ``planarm validate``: the report's section 3 checks
:mod:`.sweep`          ``planarm sweep FILE`` and ``planarm sweep summary DB``
:mod:`.tune`           ``planarm tune``: gain search, written as a gains file
:mod:`.workspace`      ``planarm workspace``: reachable set, manipulability maps
:mod:`.docs`           ``planarm docs``: build the documentation site and serve it
:mod:`._common`        the parser class, the usage error, shared options and formatting
=====================  =================================================================

The library never imports this package; ``tests/test_architecture.py`` checks it.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import PlanarmError
from . import derive, dynamics, fk, ik, info, reproduce, run, sweep, tune, validate, workspace
from . import docs  # noqa: E402  (planarm docs)
from ._common import EXIT_USAGE, Parser, UsageError

__all__ = ["main", "build_parser", "EXIT_USAGE"]

#: the command modules, in the order ``planarm --help`` lists them
COMMANDS = (info, fk, ik, dynamics, derive, run, reproduce, validate, sweep, tune, workspace,
            docs)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = Parser(prog="planarm", description="Model, simulate and control planar serial arms.")
    p.add_argument("--version", action="version", version=f"planarm {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    def add(name, func, help_):
        """A subcommand with the options every command takes, run by ``func(args)``."""
        sp = sub.add_parser(name, help=help_, description=help_)
        sp.add_argument("--arm", metavar="FILE", help="arm TOML file (default: the report's arm)")
        sp.add_argument("--json", action="store_true", help="print one JSON object")
        sp.set_defaults(func=func)
        return sp

    for command in COMMANDS:
        command.register(add)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_USAGE
        args.func(args)
    except UsageError as exc:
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
