"""Input checks shared by the public facades (one place, done once per call)."""

from __future__ import annotations

import numpy as np

from .errors import ConfigError
from .model import PlanarArm


def check_arm(arm, where: str = "arm") -> PlanarArm:
    if not isinstance(arm, PlanarArm):
        raise ConfigError(f"{where}: expected a planarm.PlanarArm, got {type(arm).__name__}")
    return arm


def states(arm: PlanarArm, name: str, value) -> tuple[np.ndarray, bool]:
    """``value`` as a C-contiguous float64 (B, n) array, and whether it was a single (n,) state."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):   # OverflowError: an int beyond float
        raise ConfigError(f"{name}: expected numbers of shape ({arm.n},) or (B, {arm.n}), "
                          f"got {value!r}") from None
    if a.ndim == 1 and a.shape[0] == arm.n:
        single = True
        a = a.reshape(1, arm.n)
    elif a.ndim == 2 and a.shape[1] == arm.n:
        single = False
    else:
        raise ConfigError(f"{name}: expected shape ({arm.n},) or (B, {arm.n}) for this "
                          f"{arm.n}-link arm, got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        where = f"joint {bad[1] + 1}" if single else f"row {bad[0]}, joint {bad[1] + 1}"
        raise ConfigError(f"{name}: expected finite values, got {a[tuple(bad)]} at {where}")
    return np.ascontiguousarray(a), single


def matching(arm: PlanarArm, first: tuple[np.ndarray, bool], name: str, value):
    """Validate ``value`` as states with the same batch layout as ``first``."""
    a, single = states(arm, name, value)
    b0, s0 = first
    if single != s0 or a.shape != b0.shape:
        shape0 = (arm.n,) if s0 else b0.shape
        shape1 = (arm.n,) if single else a.shape
        raise ConfigError(f"{name}: expected shape {shape0} to match the other arguments, "
                          f"got {shape1}")
    return a


def finite_scalar(name: str, value, *, minimum=None, positive=False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):   # OverflowError: an int beyond float
        raise ConfigError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ConfigError(f"{name}: expected a finite number, got {v}")
    if positive and not v > 0:
        raise ConfigError(f"{name}: expected a value > 0, got {v}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"{name}: expected a value >= {minimum}, got {v}")
    return v


def is_number(x) -> bool:
    """Whether ``x`` is a number as a file or a caller writes one: an int or a float,
    not a bool (nor a string: a TOML ``"1.0"`` is text)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def integer(name: str, value, *, minimum: int, what: str = "an integer", note: str = "",
            whole_floats: bool = False) -> int:
    """``value`` as an int when it is an integer ``>= minimum``: a Python or NumPy
    integer, not a bool (with ``whole_floats``, also a float with a whole value such
    as 2.0).

    The message reads ``{name}: expected {what} >= {minimum}{note}, got {value}``.
    """
    whole = isinstance(value, (int, np.integer)) or (
        whole_floats and isinstance(value, (float, np.floating)) and float(value).is_integer())
    if isinstance(value, bool) or not whole or value < minimum:
        shown = value if whole and not isinstance(value, bool) else repr(value)
        raise ConfigError(f"{name}: expected {what} >= {minimum}{note}, got {shown}")
    return int(value)


def choice(name: str, value, options) -> str:
    if value not in options:
        raise ConfigError(f"{name}: expected one of {', '.join(map(repr, options))}, got {value!r}")
    return value
