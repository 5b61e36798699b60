r"""Declarative specs of control laws: the one place a law's gains are declared.

A :class:`LawSpec` names a law and lists its :class:`Gain`\ s (name, unit, shape,
bounds, default or design rule). Everything else is derived from it:
:func:`planarm.controllers.make` and :func:`planarm.controllers.parameters`, the
controller's constructor and validation, the rows of the gains array ``G`` that the
compiled law reads (:meth:`LawSpec.row`), ``planarm run --list`` and the help
texts, a sweep's gain validation and bounds, and the table of controllers in the
docs.

The gains array ``G`` has shape ``(spec.n_rows, max(n, 3))``. Each gain takes
rows in the order declared:

=========  ===========================  ========================================
kind       value                        rows of ``G``
=========  ===========================  ========================================
joint      a number or one per joint    1 row, ``G[r, :n]``
scalar     a number                     ``G[r, 0]``
choice     one of ``choices``           ``G[r, 0]``, the index in ``choices``
task       scalar, m values or (m, m)   3 rows, ``G[r:r + m, :m]`` (m = 2 or 3)
link       scalar, (3,) or (n, 3)       3 rows, ``G[r + p, j]`` for link j, parameter p
=========  ===========================  ========================================
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Callable, Literal

import numpy as np

from .. import _validate as v
from ..errors import ConfigError

__all__ = ["Gain", "Rule", "LawSpec", "Design"]

Kind = Literal["joint", "scalar", "choice", "task", "link"]


@dataclass(frozen=True)
class Rule:
    """A default computed when a controller is made: ``text`` says how (for help
    texts and docs), ``fn(design)`` computes it from a :class:`Design`.

    Examples
    --------
    >>> import planarm
    >>> rule = Rule("wn^2 M_ii,max", lambda d: d.wn ** 2 * d.m_max)
    >>> str(rule), rule.fn(Design(planarm.PlanarArm.seed(), wn=2.0)).round(4).tolist()
    ('wn^2 M_ii,max', [39.92, 10.0533, 0.8533])
    """

    text: str
    fn: Callable[["Design"], Any]

    def __str__(self):
        return self.text


@dataclass(frozen=True)
class Design:
    """What design rules read: the arm the gains are designed on and the design
    parameters ``zeta`` (damping ratio) and ``wn`` (natural frequency [rad/s]).

    Examples
    --------
    ``m_max`` is the largest diagonal inertia of each joint over the configurations
    (the report's Table 5, recomputed):

    >>> import planarm
    >>> Design(planarm.PlanarArm.seed()).m_max.round(4).tolist()
    [9.98, 2.5133, 0.2133]
    """

    arm: Any
    zeta: float = 1.0
    wn: float = 5.0

    @functools.cached_property
    def m_max(self) -> np.ndarray:
        """The arm's largest diagonal inertia per joint, ``M_ii,max`` [kg m^2]."""
        from ..design import max_inertia_gains

        return max_inertia_gains(self.arm, zeta=self.zeta, wn=self.wn).m_max


@dataclass(frozen=True)
class Gain:
    """One gain (or option) of a law.

    ``default`` is a value, a :class:`Rule`, or None (required). ``lower`` and
    ``strict`` bound the values (``> lower`` when strict); ``finite`` False admits
    ``inf`` (an absent bound).

    Examples
    --------
    >>> g = Gain("eps", "rad/s", "boundary-layer width", kind="scalar", default=0.01,
    ...          strict=True)
    >>> g.bound, g.default_text(), g.rows
    ('> 0', '0.01', 1)
    """

    name: str
    unit: str
    doc: str
    kind: Kind = "joint"
    default: Any = None
    lower: float | None = 0.0
    strict: bool = False
    finite: bool = True
    choices: tuple[str, ...] = ()

    @property
    def rows(self) -> int:
        return 3 if self.kind in ("task", "link") else 1

    @property
    def bound(self) -> str:
        """The bound as text (``>= 0``, ``> 0``, ``one of ...``)."""
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "task":
            return "symmetric positive semi-definite"
        if self.lower is None:
            return "any"
        return f"{'>' if self.strict else '>='} {self.lower:g}"

    def default_text(self) -> str:
        if self.default is None:
            return "required"
        if isinstance(self.default, Rule):
            return self.default.text
        if isinstance(self.default, float) and np.isinf(self.default):
            return "none (inf)"
        return repr(self.default) if isinstance(self.default, str) else \
            str(np.asarray(self.default).tolist())


@dataclass(frozen=True)
class LawSpec:
    """A control law: its short name, title, formula, gains and what it reads.

    Parameters
    ----------
    name : str
        Short name (``planarm.controllers.make(name, ...)``, ``--controller``).
    title : str
        Human name ("sliding mode"), for messages and docs.
    formula : str
        The law in one line of plain text (docs table, ``--list``).
    gains : tuple of Gain
    design : bool
        Whether its defaults use the design parameters ``zeta`` and ``wn``.
    model : bool
        Whether it reads the controller's model (M, C, G or J).
    task : str, optional
        The name of the choice gain (``"position"``/``"pose"``) that sets the size
        m of its task-space gains.
    aliases : dict
        Deprecated gain names -> current names.

    Examples
    --------
    The gains' rows in the array ``G`` the compiled law reads:

    >>> spec = LawSpec("my-pd", "my PD", "tau = kp e + kd e'",
    ...                (Gain("kp", "N m/rad", "stiffness"), Gain("kd", "N m s/rad", "damping")),
    ...                model=False)
    >>> spec.row("kp"), spec.row("kd"), spec.n_rows
    (0, 1, 2)
    >>> spec.parameters()                 # no default: required
    {'kp': None, 'kd': None}
    """

    name: str
    title: str
    formula: str
    gains: tuple[Gain, ...] = ()
    design: bool = False
    model: bool = True
    task: str | None = None
    aliases: dict = field(default_factory=dict)

    def __post_init__(self):
        names = [g.name for g in self.gains]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate gain names {names}")

    # -- layout ---------------------------------------------------------------------------
    @functools.cached_property
    def _rows(self) -> dict[str, int]:
        out, r = {}, 0
        for g in self.gains:
            out[g.name] = r
            r += g.rows
        return out

    def row(self, name: str) -> int:
        """The first row of gain ``name`` in ``G``."""
        return self._rows[name]

    @property
    def n_rows(self) -> int:
        return max(1, sum(g.rows for g in self.gains))

    def gain(self, name: str) -> Gain:
        for g in self.gains:
            if g.name == name:
                return g
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.gains)

    def parameters(self) -> dict:
        """What :func:`planarm.controllers.make` accepts: gain -> default (its text),
        then ``zeta`` and ``wn`` for designed laws."""
        d = {g.name: (g.default.text if isinstance(g.default, Rule) else g.default)
             for g in self.gains}
        if self.design:
            d |= {"zeta": 1.0, "wn": 5.0}
        return d

    # -- values ---------------------------------------------------------------------------
    def canonical(self, values: dict, owner: str | None = None) -> dict:
        """Replace deprecated aliases by their names (with a DeprecationWarning)."""
        out = dict(values)
        for old, new in self.aliases.items():
            if old in out:
                import warnings

                warnings.warn(f"{owner or self.name}: {old!r} is deprecated, use {new!r}",
                              DeprecationWarning, stacklevel=4)
                if new in out:
                    raise ConfigError(f"{owner or self.name}: give {new!r} or its old name "
                                      f"{old!r}, not both")
                out[new] = out.pop(old)
        return out

    def validate(self, values: dict, owner: str | None = None) -> dict:
        """Check every gain of ``values`` (already complete) and return them as
        read-only arrays (joint, task, link), floats (scalar) or strings (choice)."""
        owner = owner or self.name
        out = {}
        m = None
        if self.task is not None:
            out[self.task] = _choice(owner, self.gain(self.task), values[self.task])
            m = 2 if out[self.task] == "position" else 3
        for g in self.gains:
            if g.name in out:
                continue
            val = values[g.name]
            if g.kind == "choice":
                out[g.name] = _choice(owner, g, val)
            elif g.kind == "scalar":
                out[g.name] = _scalar(owner, g, val)
            elif g.kind == "joint":
                out[g.name] = _joint(owner, g, val)
            elif g.kind == "task":
                out[g.name] = _task(owner, g, val, m)
            else:
                out[g.name] = _link(owner, g, val)
        return out

    def pack(self, values: dict, n: int, owner: str | None = None) -> np.ndarray:
        """The gains array ``G`` (n_rows, max(n, 3)) of validated ``values``."""
        owner = owner or self.name
        G = np.zeros((self.n_rows, max(n, 3)))
        for g in self.gains:
            r = self.row(g.name)
            val = values[g.name]
            if g.kind == "choice":
                G[r, 0] = g.choices.index(val)
            elif g.kind == "scalar":
                G[r, 0] = val
            elif g.kind == "joint":
                G[r, :n] = _per_joint(owner, g.name, val, n)
            elif g.kind == "task":
                m = val.shape[0]
                if m > n:
                    raise ConfigError(f"{owner}: task 'pose' needs at least 3 joints, got {n}")
                G[r:r + m, :m] = val
            else:
                a = np.broadcast_to(val, (n, 3)) if val.ndim < 2 else val
                if a.shape != (n, 3):
                    raise ConfigError(f"{owner}: {g.name}: expected shape ({n}, 3), got "
                                      f"{a.shape}")
                G[r:r + 3, :n] = a.T
        return G


# -- validation by kind --------------------------------------------------------------------
def _per_joint(owner, name, a, n):
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape[0] != n:
        raise ConfigError(f"{owner}: {name}: expected {n} values (one per joint), "
                          f"got {a.shape[0]}")
    return a


def _check_bound(owner, g, x, where):
    if g.finite and not np.isfinite(x):
        raise ConfigError(f"{owner}: {g.name}: expected finite values, got {x} at {where}")
    if np.isnan(x):
        raise ConfigError(f"{owner}: {g.name}: expected a number, got nan at {where}")
    if g.lower is not None:
        if g.strict and not x > g.lower:
            raise ConfigError(f"{owner}: {g.name}: expected values > {g.lower:g}, got {x} "
                              f"at {where}")
        if not g.strict and x < g.lower:
            raise ConfigError(f"{owner}: {g.name}: expected values >= {g.lower}, got {x} "
                              f"at {where}")


def _array(owner, g, value, what):
    """``value`` as a new float64 array of real numbers: strings, None, bools, complex
    numbers and ragged nesting are refused, naming the law and the gain."""
    return np.array(v.numbers(f"{owner}: {g.name}", value, what))


def _joint(owner, g, value):
    a = _array(owner, g, value, "a number or one number per joint")
    if a.ndim > 1:
        raise ConfigError(f"{owner}: {g.name}: expected one number per joint, got shape "
                          f"{a.shape}: {v.shown(value)}")
    for i, x in enumerate(a.reshape(-1)):
        _check_bound(owner, g, x, f"joint {i + 1}" if a.ndim else "value")
    a.setflags(write=False)
    return a


def _scalar(owner, g, value):
    a = _array(owner, g, value, "a number")
    if a.ndim != 0:
        raise ConfigError(f"{owner}: {g.name}: expected a number (one value for all joints), "
                          f"got {v.shown(value)} of shape {a.shape}")
    x = float(a)
    bad = np.isnan(x) or (g.finite and not np.isfinite(x))
    if g.lower is not None:
        bad = bad or (not x > g.lower if g.strict else x < g.lower)
    if bad:
        bound = "" if g.lower is None else f" {'>' if g.strict else '>='} {g.lower:g}"
        raise ConfigError(f"{owner}: {g.name}: expected a {'finite ' if g.finite else ''}"
                          f"value{bound}, got {x}")
    return x


def _choice(owner, g, value):
    if not isinstance(value, str) or value not in g.choices:
        raise ConfigError(f"{owner}: {g.name}: expected one of "
                          f"{', '.join(repr(c) for c in g.choices)}, got {value!r}")
    return value


def _task(owner, g, value, m):
    from .task import task_matrix

    what = f"a number, {m} numbers or a {m}x{m} matrix"
    return task_matrix(owner, g.name, _array(owner, g, value, what), m)


def _link(owner, g, value):
    a = _array(owner, g, value, "a number, 3 numbers or shape (n, 3)")
    if a.ndim > 2 or (a.ndim >= 1 and a.shape[-1] != 3) or not np.all(np.isfinite(a)) \
            or (g.lower is not None and np.any(a < g.lower)):
        raise ConfigError(f"{owner}: {g.name}: expected finite values {g.bound}, a scalar, "
                          f"3 values (per parameter) or shape (n, 3), got {v.shown(value)}")
    a.setflags(write=False)
    return a
