"""The ``planarm`` command line.

Every subcommand takes ``--arm FILE.toml`` (see :mod:`planarm.io`; default the
report's arm) and ``--json`` for machine-readable output. Bad input (a
:class:`~planarm.errors.PlanarmError`, a usage error, an operating-system error on a
file, running out of memory) prints one line ``planarm: error: ...`` on stderr and
exits with status 2; so does a result that is not finite. Any other exception is a
bug in planarm: one line ``planarm: error: internal error: ...`` asking for a report,
exit status 1. ``--debug`` (before or after the command) or the environment variable
``PLANARM_DEBUG=1`` adds the traceback to either. Ctrl-C prints ``planarm:
interrupted`` and exits with status 130.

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
:mod:`.identify`       ``planarm identify LOG.csv`` and ``planarm excitation``: lab identification
:mod:`.docs`           ``planarm docs``: build the documentation site and serve it
:mod:`._common`        the parser class, the usage error, shared options and formatting
=====================  =================================================================

The library never imports this package; ``tests/test_architecture.py`` checks it.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
import warnings
from collections.abc import Callable, Sequence

from ..errors import PlanarmError
from . import (derive, dynamics, fk, identify, ik, info, reproduce, run, sweep, tune, validate,
               workspace)
from . import docs  # noqa: E402  (planarm docs)
from ._common import EXIT_USAGE, Parser, UsageError

__all__ = ["main", "build_parser", "EXIT_USAGE", "EXIT_INTERNAL"]

#: exit status of an unexpected exception (a bug: one line asking for a report)
EXIT_INTERNAL = 1

_DEBUG_HELP = "on an error, also print the traceback (or set PLANARM_DEBUG=1)"

#: the command modules, in the order ``planarm --help`` lists them
COMMANDS = (info, fk, ik, dynamics, derive, run, reproduce, validate, sweep, tune, workspace,
            identify, docs)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = Parser(prog="planarm", description="Model, simulate and control planar serial arms.")
    p.add_argument("--version", action="version", version=f"planarm {__version__}")
    p.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    def add(name: str, func: Callable[[argparse.Namespace], None],
            help_: str) -> argparse.ArgumentParser:
        """A subcommand with the options every command takes, run by ``func(args)``."""
        sp = sub.add_parser(name, help=help_, description=help_)
        sp.add_argument("--arm", metavar="FILE", help="arm TOML file (default: the report's arm)")
        sp.add_argument("--json", action="store_true", help="print one JSON object")
        # after the command too; SUPPRESS keeps a --debug given before it
        sp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help=_DEBUG_HELP)
        sp.set_defaults(func=func)
        return sp

    for command in COMMANDS:
        command.register(add)
    return p


def _debug(argv: Sequence[str] | None, args: argparse.Namespace | None) -> bool:
    """``--debug`` or ``PLANARM_DEBUG`` set to anything but ``""`` or ``0``."""
    if os.environ.get("PLANARM_DEBUG", "") not in ("", "0"):
        return True
    if args is not None:
        return bool(getattr(args, "debug", False))
    return "--debug" in (sys.argv[1:] if argv is None else argv)


def _error(message: str) -> None:
    """One line on stderr, whatever the message holds (newlines become spaces)."""
    message = str(message)
    if "\n" in message or "\r" in message:
        message = " ".join(part.strip() for part in message.splitlines() if part.strip())
    print(message, file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``planarm`` command line on ``argv`` (default ``sys.argv[1:]``) and
    return its exit status: 0, 2 (bad input, one line), 1 (internal error, one line)
    or 130 (interrupted)."""
    args = None
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_USAGE
        with warnings.catch_warnings():
            if not _debug(argv, args):
                # numpy's floating-point warnings (an overflow on the way to the check
                # that refuses the input): the command says what is wrong in its one
                # line; planarm's own warnings still show
                warnings.filterwarnings("ignore", category=RuntimeWarning, message=(
                    r"(overflow|invalid value|divide by zero|underflow) encountered"))
            args.func(args)
    except UsageError as exc:
        msg = str(exc)
        _error(msg if msg.startswith("planarm") else f"planarm: error: {msg}")
        return EXIT_USAGE
    except PlanarmError as exc:
        if _debug(argv, args):
            traceback.print_exc()
        _error(f"planarm: error: {exc}")
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("planarm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into head: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a file the checks could not foresee (disk full, removed, ...)
        if _debug(argv, args):
            traceback.print_exc()
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"planarm: error: {where}{exc.strerror or exc}")
        return EXIT_USAGE
    except MemoryError as exc:  # a request too large for this machine, not a bug
        if _debug(argv, args):
            traceback.print_exc()
        _error(f"planarm: error: out of memory: {exc or 'an allocation failed'} (ask for "
               f"less: fewer samples, grid points or output times)")
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback on request
        debug = _debug(argv, args)
        if debug:
            traceback.print_exc()
        how = ("and the traceback above" if debug
               else "rerun with --debug for the traceback")
        _error(f"planarm: error: internal error: {type(exc).__name__}: {exc} (please report "
               f"this, with the command that caused it; {how})")
        return EXIT_INTERNAL
    return 0
