"""What the ``planarm`` subcommands share: the parser class, the usage error, the
``--arm`` and ``--set`` options, output and formatting helpers, and the one reader of
the controller registry."""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import PlanarmError

if TYPE_CHECKING:
    from ..model import PlanarArm

#: exit status of bad input (one line ``planarm: error: ...`` on stderr)
EXIT_USAGE = 2

#: what each command's ``register`` is given: ``add(name, func, help, **parser_options)``
#: adds the subcommand ``name`` that runs ``func(args)`` and returns its parser
AddCommand = Callable[..., argparse.ArgumentParser]


#: the metavars of the arguments that name a file, a directory or a scheduler
_PATHLIKE = re.compile(r"FILE|DIR|DB|LOG|ADDRESS|\.(csv|toml|png)\b")


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are a :class:`UsageError`, not a usage dump.

    A negative number in any form (``-1e-3``, ``-.5``, ``-inf``) is a value, not an
    option (argparse knows ``-1`` and ``-0.5`` only)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        # a path given as "" would read as "not given" (``if args.out:``): refused
        if "" in arg_strings and _PATHLIKE.search(str(action.metavar or "")):
            name = "/".join(action.option_strings) or str(action.metavar)
            what = "an address" if action.metavar == "ADDRESS" else "a path"
            self.error(f"argument {name}: expected {what}, got an empty string")
        return super()._get_values(action, arg_strings)

    def error(self, message: str) -> NoReturn:  # one line, exit 2, no usage dump
        command = self.prog.partition(" ")[2]   # "planarm fk" -> "fk"
        raise UsageError(f"planarm: error: {command + ': ' if command else ''}{message}")


class UsageError(Exception):
    """Bad command-line input: :func:`planarm.cli.main` prints it on one line, exit 2."""


# -- the controller registry, as the help texts and ``run --list`` show it ----------------
def controllers() -> dict[str, dict[str, Any]]:
    """Short name -> its row of :func:`planarm.controllers.table` (class, title,
    formula, gains with units, defaults and bounds) and ``parameters`` (what
    ``make`` accepts, with defaults), in registry order: the specs of the laws.

    The one place the command line reads the controller registry.
    """
    from .. import controllers as ctl

    return {r["name"]: {k: v for k, v in r.items() if k != "name"}
            | {"parameters": ctl.parameters(r["name"])} for r in ctl.table()}


def one_of(names: Iterable[str]) -> str:
    """``a, b or c``."""
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


# -- arguments ------------------------------------------------------------------------------
@contextlib.contextmanager
def naming_the_arm(args: argparse.Namespace) -> Iterator[None]:
    """A sweep's (or tuning's) experiment that cannot run on the arm of ``--arm FILE``:
    its error (``unfit_arm``, from :func:`planarm.sweep.load_sweep`) names the file."""
    try:
        yield
    except PlanarmError as exc:
        if getattr(exc, "unfit_arm", False) and args.arm:
            raise type(exc)(f"{exc} (the arm of --arm {args.arm})") from None
        raise


def at_least_one(args: argparse.Namespace, *names: str) -> None:
    """The counts ``--NAME N`` given (not None) are >= 1, said with the flag (the
    library's message would name its argument, ``batch_size``)."""
    for name in names:
        value = getattr(args, name, None)
        if value is not None and value < 1:
            raise UsageError(f"--{name.replace('_', '-')}: expected an integer >= 1, got "
                             f"{value}")


def distinct(out_flag: str, out: str | None, in_flag: str, path: str | None,
             what: str) -> None:
    """Refuse an output that is the same file as an input (``planarm tune t.toml --out
    t.toml`` replaced the tune file by the gains): ``what`` says what would be lost."""
    import os

    if out and path and os.path.realpath(out) == os.path.realpath(path):
        raise UsageError(f"{out_flag} {out}: the same file as {in_flag} ({what} would be "
                         f"overwritten); expected another file")


def arm_of(args: argparse.Namespace) -> PlanarArm:
    """The arm of ``--arm FILE.toml``, else the report's arm."""
    from ..io import load_arm
    from ..model import PlanarArm

    return load_arm(args.arm) if args.arm else PlanarArm.seed()


def joint_values(arm: PlanarArm, values: Sequence[float], deg: bool,
                 name: str) -> NDArray[np.float64]:
    """One finite value per joint of ``arm``, in rad (or rad/s); given in degrees if ``deg``."""
    a = np.array(values, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise UsageError(f"{name}: expected finite numbers, got {values}")
    if a.shape[0] != arm.n:
        raise UsageError(f"{name}: expected {arm.n} joint values for this {arm.n}-link arm, "
                         f"got {a.shape[0]}")
    return np.deg2rad(a) if deg else a


def require_finite(command: str, name: str, value: ArrayLike, at: str) -> None:
    """Refuse to print a non-finite result: a :class:`~planarm.errors.ConfigError`
    ``{command}: {name} is not finite {at} (got [...]); the input overflows float64``,
    whatever the library returned (an inf or NaN is never output with exit status 0)."""
    a = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        from ..errors import ConfigError

        raise ConfigError(f"{command}: {name} is not finite {at} (got {fmt_vec(a.ravel())}); "
                          f"the input overflows float64")


def parse_value(text: str) -> Any:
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


def settings(pairs: Iterable[str] | None) -> dict[str, Any]:
    """The repeated ``--set KEY=VALUE`` options as a dict (values by :func:`parse_value`)."""
    out: dict[str, Any] = {}
    for item in pairs or []:
        key, eq, val = item.partition("=")
        if not eq or not key:
            raise UsageError(f"--set: expected key=value, got {item!r}")
        out[key.strip()] = parse_value(val.strip())
    return out


def show_progress(args: argparse.Namespace) -> bool:
    """A progress bar unless ``--no-progress`` or stderr is not a terminal."""
    return not args.no_progress and sys.stderr.isatty()


# -- output ---------------------------------------------------------------------------------
def emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    """Print ``data`` as one line of strict JSON with ``--json``, else ``text``."""
    if args.json:
        from .._json import dumps

        print(dumps(data))
    else:
        print(text)


def fmt_vec(x: ArrayLike, unit: str = "", digits: int = 6) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" for v in np.atleast_1d(x)) + "]" + (
        f" {unit}" if unit else "")


def fmt_mat(m: ArrayLike, digits: int = 6, indent: str = "  ") -> str:
    m = np.atleast_2d(m)
    width = max(len(f"{v:.{digits}g}") for v in m.ravel())
    return "\n".join(indent + "  ".join(f"{v:>{width}.{digits}g}" for v in row) for row in m)
