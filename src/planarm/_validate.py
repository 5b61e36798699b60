"""Input checks shared by the public facades (one place, done once per call)."""

from __future__ import annotations

import functools
import os

from collections.abc import Collection, Mapping
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConfigError

if TYPE_CHECKING:
    from .model import PlanarArm

class HasLinks(Protocol):
    """What the state checks need of an arm: its number of links."""

    @property
    def n(self) -> int: ...


_REAL_KINDS = "iuf"   # NumPy dtype kinds of real numbers (not bool, complex, text, object)


def check_arm(arm: object, where: str = "arm") -> PlanarArm:
    from .model import PlanarArm   # model.py uses this module's number checks

    if not isinstance(arm, PlanarArm):
        raise ConfigError(f"{where}: expected a planarm.PlanarArm, got {type(arm).__name__}")
    return arm


def states(arm: HasLinks, name: str, value: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    """``value`` as a C-contiguous float64 (B, n) array, and whether it was a single (n,) state."""
    a = numbers(name, value, f"numbers of shape ({arm.n},) or (B, {arm.n})", strict=False)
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


def matching(arm: HasLinks, first: tuple[NDArray[np.float64], bool], name: str,
             value: ArrayLike) -> NDArray[np.float64]:
    """Validate ``value`` as states with the same batch layout as ``first``."""
    a, single = states(arm, name, value)
    b0, s0 = first
    if single != s0 or a.shape != b0.shape:
        shape0 = (arm.n,) if s0 else b0.shape
        shape1 = (arm.n,) if single else a.shape
        raise ConfigError(f"{name}: expected shape {shape0} to match the other arguments, "
                          f"got {shape1}")
    return a


def finite_scalar(name: str, value: object, *, minimum: float | None = None,
                  positive: bool = False) -> float:
    """``value`` as a finite float: a real number (an int, a float, a NumPy number or a
    0-d array of one), not a bool, a string or None."""
    if not is_real(value) and not (isinstance(value, np.ndarray) and value.ndim == 0
                                   and value.dtype.kind in _REAL_KINDS):
        raise ConfigError(f"{name}: expected a number, got {shown(value)}")
    try:
        v = float(value)  # type: ignore[arg-type]  # a real number, checked above
    except OverflowError:   # an int beyond float64
        raise ConfigError(f"{name}: expected a finite number, got {shown(value)}") from None
    if not np.isfinite(v):
        raise ConfigError(f"{name}: expected a finite number, got {v}")
    if positive and not v > 0:
        raise ConfigError(f"{name}: expected a value > 0, got {v}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"{name}: expected a value >= {minimum}, got {v}")
    return v


def is_real(x: object) -> bool:
    """Whether ``x`` is one real number: a Python or NumPy int or float, not a bool."""
    return (isinstance(x, (int, float, np.integer, np.floating))
            and not isinstance(x, (bool, np.bool_)))


def shown(x: object, width: int = 60) -> str:
    """``repr(x)`` for a message, shortened to ``width`` characters, saying what a bool
    or None is (``True (a bool)``)."""
    r = repr(x.tolist() if isinstance(x, np.ndarray) else x)
    if len(r) > width:
        r = r[:width - 3] + "..."
    if isinstance(x, (bool, np.bool_)) or (isinstance(x, np.ndarray) and x.dtype.kind == "b"):
        return f"{r} (a bool)"
    if isinstance(x, (complex, np.complexfloating)):
        return f"{r} (a complex number)"
    return r


def _first_non_real(value: object, path: tuple[int, ...] = ()
                    ) -> tuple[tuple[int, ...], object] | None:
    """The first element of ``value`` (nested lists, tuples, arrays) that is not a real
    number, as ``(path, element)``, or None when there is none."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind in _REAL_KINDS:
            return None
        if value.dtype.kind == "O":
            return _first_non_real(value.tolist(), path)
        if value.size == 0:
            return None
        return path + tuple(int(i) for i in np.unravel_index(0, value.shape)), \
            value.reshape(-1)[0].item()
    if isinstance(value, (list, tuple)):
        for i, x in enumerate(value):
            bad = _first_non_real(x, path + (i,))
            if bad is not None:
                return bad
        return None
    if is_real(value):
        return None
    if hasattr(value, "__array__") and not isinstance(value, (str, bytes)):
        return _first_non_real(np.asarray(value), path)
    return path, value


def numbers(name: str, value: Any, what: str, *, strict: bool = True) -> NDArray[np.float64]:
    """``value`` as a float64 array of real numbers, or a ConfigError that names
    ``name``, says ``what`` was expected and shows the offending element.

    Refused: strings, None, bools, complex numbers, other objects, nested sequences of
    unequal lengths and ints beyond float64. With ``strict`` False (the per-call state
    arguments) the check is NumPy's dtype, so a bool inside a list of numbers passes as
    0 or 1; with ``strict`` every element of a list is looked at (the configuration
    values: gains, arm fields, variations).
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in _REAL_KINDS:
        return np.asarray(value, dtype=np.float64)
    if strict or not isinstance(value, (list, tuple)):
        bad = _first_non_real(value)
    else:
        try:
            kind = np.asarray(value).dtype.kind
        except (ValueError, TypeError, OverflowError):
            kind = "O"
        bad = None if kind in _REAL_KINDS else _first_non_real(value)
    if bad is not None:
        path, x = bad
        at = f" at index {list(path)}" if path else ""
        got = shown(x) if path else shown(value)
        raise ConfigError(f"{name}: expected {what}, got {got}{at}")
    try:
        return np.array(value, dtype=np.float64)
    except OverflowError:
        raise ConfigError(f"{name}: expected {what} (finite float64), got an integer "
                          f"beyond float64 in {shown(value)}") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected {what}, got nested sequences of unequal "
                          f"lengths: {shown(value)}") from None


def finite_result(where: str, out: NDArray[np.float64],
                  inputs: Mapping[str, NDArray[np.float64]], single: bool, *,
                  per_joint: bool = False, names: tuple[str, ...] = ()) -> None:
    """Raise a ConfigError when the result ``out`` (leading axis: the states) of the
    public function ``where`` holds a non-finite number: its finite inputs ``inputs``
    (name -> (B, n) array) were too large for float64 arithmetic.

    One ``isfinite`` pass over the result per call; the message (built only on failure)
    names the state, the element of the result (``joint k`` with ``per_joint``, a name
    of ``names`` for a vector result, else its index) and the largest input there.
    """
    if np.isfinite(out).all():
        return
    idx = tuple(int(i) for i in np.argwhere(~np.isfinite(out))[0])
    b, elem = idx[0], idx[1:]
    where_parts = [] if single else [f"state {b}"]
    if per_joint and len(elem) == 1:
        where_parts.append(f"joint {elem[0] + 1}")
    elif names and len(elem) == 1:
        where_parts.append(names[elem[0]])
    elif elem:
        where_parts.append(f"element {list(elem)}")
    at = f" at {', '.join(where_parts)}" if where_parts else ""
    big_name, big_j, big = "", 0, -1.0
    for key, arr in inputs.items():
        j = int(np.argmax(np.abs(arr[b])))
        if abs(arr[b, j]) > big:
            big_name, big_j, big = key, j, abs(arr[b, j])
    shown_inputs = ", ".join(f"{key} = [{', '.join(f'{x:.6g}' for x in arr[b])}]"
                             for key, arr in inputs.items())
    raise ConfigError(
        f"{where}: expected inputs small enough for a finite result, got {out[idx]}"
        f"{at} for {shown_inputs}: the arithmetic overflowed float64 (the largest "
        f"input is {big_name} joint {big_j + 1} = {inputs[big_name][b, big_j]:.6g})")


def is_number(x: object) -> bool:
    """Whether ``x`` is a number as a file or a caller writes one: an int or a float,
    not a bool (nor a string: a TOML ``"1.0"`` is text)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def integer(name: str, value: Any, *, minimum: int, what: str = "an integer", note: str = "",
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


def flag(name: str, value: Any) -> bool:
    """``value`` as a bool: True or False (numpy's too), nothing else (``'no'`` and ``1``
    are refused, not taken as true)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name}: expected True or False, got {shown(value)}")
    return bool(value)


def choice(name: str, value: Any, options: Collection[str]) -> str:
    if value not in options:
        raise ConfigError(f"{name}: expected one of {', '.join(map(repr, options))}, got {value!r}")
    return str(value)


@functools.cache
def _memory() -> int:
    """This machine's physical memory [bytes] (1 TiB where the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):   # pragma: no cover - not POSIX
        return 1 << 40


def fits_memory(name: str, got: str, nbytes: float, what: str) -> None:
    """Refuse a request whose arrays (``nbytes``, known before any work) could not fit in
    this machine's memory, rather than fail allocating them (or run for hours first)."""
    limit = _memory()
    if not nbytes <= limit:
        raise ConfigError(f"{name}: expected a request that fits in this machine's "
                          f"{limit / 2 ** 30:.3g} GiB of memory, got {got}, whose {what} "
                          f"would need {nbytes / 2 ** 30:.3g} GiB")
