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
from numpy.typing import NDArray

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

    def __post_init__(self) -> None:
        if not isinstance(self.text, str):
            raise ConfigError(f"Rule: text: expected a str (how the default is computed), "
                              f"got {v.shown(self.text)}")
        if not callable(self.fn):
            raise ConfigError(f"Rule {self.text!r}: fn: expected a function of a Design, got "
                              f"{v.shown(self.fn)}")

    def __str__(self) -> str:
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
    def m_max(self) -> NDArray[np.float64]:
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

    def __post_init__(self) -> None:
        # a spec is written by hand (a user's own law): its mistakes are said here, once,
        # not as an AttributeError where make() or a sweep first reads it
        where = f"Gain {self.name!r}"
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise ConfigError(f"Gain: name: expected a name such as 'kp' (a Python "
                              f"identifier, as make() takes it as a keyword), got "
                              f"{v.shown(self.name)}")
        for f in ("unit", "doc"):
            if not isinstance(getattr(self, f), str):
                raise ConfigError(f"{where}: {f}: expected a str, got "
                                  f"{v.shown(getattr(self, f))}")
        kinds = ("joint", "scalar", "choice", "task", "link")
        v.choice(f"{where}: kind", self.kind, kinds)
        for f in ("strict", "finite"):
            v.flag(f"{where}: {f}", getattr(self, f))
        if self.lower is not None:
            v.finite_scalar(f"{where}: lower", self.lower)
        if isinstance(self.choices, list):
            object.__setattr__(self, "choices", tuple(self.choices))
        if not (isinstance(self.choices, tuple) and all(isinstance(c, str) and c
                                                        for c in self.choices)):
            raise ConfigError(f"{where}: choices: expected a tuple of names, got "
                              f"{v.shown(self.choices)}")
        if self.kind == "choice":
            if not self.choices:
                raise ConfigError(f"{where}: choices: expected the names a choice gain "
                                  f"takes, got none")
            if self.default is not None and self.default not in self.choices:
                raise ConfigError(f"{where}: default: expected one of "
                                  f"{', '.join(self.choices)}, got {v.shown(self.default)}")
        elif self.choices:
            raise ConfigError(f"{where}: choices: only for kind='choice', got kind="
                              f"{self.kind!r}")
        elif self.default is not None and not isinstance(self.default, Rule):
            d = v.numbers(f"{where}: default", self.default,
                          "a number, numbers, a Rule or None (required)")
            if np.any(np.isnan(d)) or (self.finite and not np.all(np.isfinite(d))):
                raise ConfigError(f"{where}: default: expected finite values"
                                  f"{'' if self.finite else ' or inf'}, got "
                                  f"{v.shown(self.default)}")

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
    aliases: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name):
            raise ConfigError(f"LawSpec: name: expected a short name such as 'my-pd', got "
                              f"{v.shown(self.name)}")
        where = f"LawSpec {self.name!r}"
        for f in ("title", "formula"):
            if not isinstance(getattr(self, f), str):
                raise ConfigError(f"{where}: {f}: expected a str, got "
                                  f"{v.shown(getattr(self, f))}")
        if isinstance(self.gains, list):
            object.__setattr__(self, "gains", tuple(self.gains))
        if not (isinstance(self.gains, tuple) and all(isinstance(g, Gain) for g in self.gains)):
            raise ConfigError(f"{where}: gains: expected a tuple of planarm.controllers.spec."
                              f"Gain, got {v.shown(self.gains)}")
        names = [g.name for g in self.gains]
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise ConfigError(f"{where}: gains: expected distinct names, got {dup!r} twice")
        for f in ("design", "model"):
            v.flag(f"{where}: {f}", getattr(self, f))
        if self.task is not None and not any(g.name == self.task and g.kind == "choice"
                                             for g in self.gains):
            raise ConfigError(f"{where}: task: expected the name of one of its choice gains "
                              f"(or None), got {v.shown(self.task)}")
        if not (isinstance(self.aliases, dict) and all(
                isinstance(a, str) and a not in names and b in names
                for a, b in self.aliases.items())):
            raise ConfigError(f"{where}: aliases: expected a dict of old names (not its "
                              f"gains') to its gains' names ({', '.join(names) or 'none'}), got "
                              f"{v.shown(self.aliases)}")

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
        try:
            return self._rows[name]
        except (KeyError, TypeError):
            raise ConfigError(f"{self.name}: no gain {v.shown(name)}; its gains: "
                              f"{', '.join(self._rows) or 'none'}") from None

    @property
    def n_rows(self) -> int:
        return max(1, sum(g.rows for g in self.gains))

    def gain(self, name: str) -> Gain:
        for g in self.gains:
            if g.name == name:
                return g
        raise ConfigError(f"{self.name}: no gain {v.shown(name)}; its gains: "
                          f"{', '.join(self.names) or 'none'}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.gains)

    def parameters(self) -> dict[str, Any]:
        """What :func:`planarm.controllers.make` accepts: gain -> default (its text),
        then ``zeta`` and ``wn`` for designed laws."""
        d = {g.name: (g.default.text if isinstance(g.default, Rule) else g.default)
             for g in self.gains}
        if self.design:
            d |= {"zeta": 1.0, "wn": 5.0}
        return d

    # -- values ---------------------------------------------------------------------------
    def canonical(self, values: dict[str, Any], owner: str | None = None) -> dict[str, Any]:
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

    def validate(self, values: dict[str, Any], owner: str | None = None) -> dict[str, Any]:
        """Check every gain of ``values`` (already complete) and return them as
        read-only arrays (joint, task, link), floats (scalar) or strings (choice)."""
        owner = owner or self.name
        out: dict[str, Any] = {}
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
                assert m is not None   # a spec with a task gain names its task choice
                out[g.name] = _task(owner, g, val, m)
            else:
                out[g.name] = _link(owner, g, val)
        return out

    def pack(self, values: dict[str, Any], n: int, owner: str | None = None) -> NDArray[np.float64]:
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
def _per_joint(owner: str, name: str, a: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape[0] != n:
        raise ConfigError(f"{owner}: {name}: expected {n} values (one per joint), "
                          f"got {a.shape[0]}")
    return a


def _check_bound(owner: str, g: Gain, x: float, where: str) -> None:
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


def _array(owner: str, g: Gain, value: Any, what: str) -> NDArray[np.float64]:
    """``value`` as a new float64 array of real numbers: strings, None, bools, complex
    numbers and ragged nesting are refused, naming the law and the gain."""
    return np.array(v.numbers(f"{owner}: {g.name}", value, what))


def _joint(owner: str, g: Gain, value: Any) -> NDArray[np.float64]:
    a = _array(owner, g, value, "a number or one number per joint")
    if a.ndim > 1:
        raise ConfigError(f"{owner}: {g.name}: expected one number per joint, got shape "
                          f"{a.shape}: {v.shown(value)}")
    for i, x in enumerate(a.reshape(-1)):
        _check_bound(owner, g, x, f"joint {i + 1}" if a.ndim else "value")
    a.setflags(write=False)
    return a


def _scalar(owner: str, g: Gain, value: Any) -> float:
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


def _choice(owner: str, g: Gain, value: Any) -> str:
    if not isinstance(value, str) or value not in g.choices:
        raise ConfigError(f"{owner}: {g.name}: expected one of "
                          f"{', '.join(repr(c) for c in g.choices)}, got {value!r}")
    return value


def _task(owner: str, g: Gain, value: Any, m: int) -> NDArray[np.float64]:
    from .task import task_matrix

    what = f"a number, {m} numbers or a {m}x{m} matrix"
    return task_matrix(owner, g.name, _array(owner, g, value, what), m)


def _link(owner: str, g: Gain, value: Any) -> NDArray[np.float64]:
    a = _array(owner, g, value, "a number, 3 numbers or shape (n, 3)")
    if a.ndim > 2 or (a.ndim >= 1 and a.shape[-1] != 3) or not np.all(np.isfinite(a)) \
            or (g.lower is not None and np.any(a < g.lower)):
        raise ConfigError(f"{owner}: {g.name}: expected finite values {g.bound}, a scalar, "
                          f"3 values (per parameter) or shape (n, 3), got {v.shown(value)}")
    a.setflags(write=False)
    return a
