r"""Gain tuning on the batched kernel, and the gains file that ``planarm run`` reads.

A tune file is a sweep file (the experiment, the uncertainty as
``[parameters]`` with ``sweep.samples`` draws) with a ``[tune]`` table::

    [tune]
    controller = "smc"        # a label of [controllers] (its fixed gains kept) or a law
    objective = "rms_task"    # a metric (a joint metric: max over joints)
    statistic = "p95"         # over the scenarios: mean, p50, p95 or max
    method = "es"             # "es" (evolution strategy) or "de" (scipy differential_evolution)
    generations = 20
    population = 16

    [tune.gains]              # the searched gains: bounds, linear or log scale
    lam = {low = 1.0, high = 40.0, scale = "log"}
    ks = {low = 1.0, high = 200.0, scale = "log", per_link = true}
    eps = {low = 0.001, high = 0.2, scale = "log"}

    [tune.constraints]        # statistic (default max) of a metric, bounded
    peak_torque = {max = 150.0}
    chattering = {max = 2000.0, statistic = "p95"}

Every candidate is evaluated on the same scenarios (the sweep's grid points and
samples, same seeds), so candidates are ranked without sampling noise; a
generation is one batch of ``population x scenarios`` simulations. Candidates
are ranked by the objective when they meet every constraint; any infeasible one
ranks after every feasible one, by its total relative violation (a diverged
scenario makes a candidate infeasible).

``es`` is a (mu/mu_w, lambda) evolution strategy on the unit cube of the
(log-)scaled gains: lambda candidates from N(m, diag(sigma^2)), reflected into
the bounds, the best half recombined with log weights into the new mean and
(EMNA-style) the new per-gain spread, smoothed by 1/2; the start mean is the
controller's own gains when they lie in the bounds. ``de`` is
:func:`scipy.optimize.differential_evolution` (vectorized, deferred updating,
``popsize = ceil(population / dims)``). Both are seeded by ``sweep.seed``.

Gains file (``planarm tune --out``, ``planarm run --gains``)::

    controller = "smc"                 # the law (planarm.controllers short name)

    [gains]                            # keyword arguments of planarm.controllers.make
    lam = 12.5
    ks = [61.2, 40.3, 22.9]            # one value per joint, or one value
    eps = 0.0123

    [tune]                             # provenance; readers ignore it
    file = "tune.toml"
    ...

:func:`read_gains` reads it back, checks every key against
:func:`planarm.controllers.parameters` and returns ``(law, gains)``.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import __version__
from .. import controllers as ctl
from .. import _validate
from .._files import atomic_write_text, path_arg, read_toml
from .._validate import integer, is_number, shown
from ..errors import ConfigError, SimulationError
from .engines import Job, run_chunk
from .spec import (JOINT_METRICS, ControllerSpec, _gain_bound, check_metrics, parse_sweep,
                   sample_points)

if TYPE_CHECKING:
    from .._files import StrPath
    from ..model import PlanarArm
    from .spec import Sweep

#: the best candidate so far: (fitness, gains, objective, constraint values, feasible)
_Best = tuple[float, dict[str, Any], float, dict[str, float], bool]

__all__ = ["TuneSpec", "TuneResult", "tune_gains", "load_tune", "read_gains", "write_gains",
           "gains_toml"]

_TUNE_KEYS = {"controller", "objective", "statistic", "method", "generations", "population",
              "gains", "constraints"}
_STATS = ("mean", "p50", "p95", "max")
_METHODS = ("es", "de")
_BIG = 1e12


# -- the gains file -------------------------------------------------------------------------
def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def _gain_problem(law: str, key: str, value: Any) -> str | None:
    """What a gains file's value ``value`` of gain ``key`` of ``law`` should have been
    (None when it is one): by the law's spec, a choice's name, else a number or a
    (nested) list of numbers, finite unless the gain takes ``inf`` (PID's
    ``integral_limit``). Shared by :func:`write_gains` and :func:`read_gains`."""
    spec = ctl.resolve(law).spec
    assert spec is not None   # resolve() refuses a class without one
    name = spec.aliases.get(key, key)
    g = spec.gain(name) if name in spec.names else None   # zeta, wn: design numbers
    if g is not None and g.kind == "choice":
        ok = isinstance(value, str) and value in g.choices
        return None if ok else f"one of {', '.join(map(repr, g.choices))}"
    matrix = g is not None and g.kind == "task"   # task-space gains: a matrix too
    what = ("a number, a non-empty list or a matrix of numbers" if matrix else
            "a number or a non-empty list of numbers")
    if isinstance(value, str):
        return "a number or a list of numbers"
    try:
        a = _validate.numbers(key, value, what)
    except ConfigError:
        return what
    if a.size == 0 or a.ndim > (2 if matrix else 1):
        return what
    if np.isnan(a).any() or ((g is None or g.finite) and not np.all(np.isfinite(a))):
        return "finite numbers" if g is None or g.finite else "numbers or inf"
    return None


def _gain_to_write(law: str, key: str, value: Any) -> Any:
    """A gain as :func:`read_gains` reads it back, or a ConfigError naming ``gains.{key}``
    and showing the value."""
    problem = _gain_problem(law, key, value)
    if problem is not None:
        raise ConfigError(f"gains.{key}: expected {problem}, got {shown(value)}")
    return value if isinstance(value, str) else np.asarray(value, dtype=np.float64).tolist()


def gains_toml(law: str, gains: Mapping[str, Any],
               provenance: Mapping[str, Any] | None = None) -> str:
    """The text of a gains file.

    Raises
    ------
    ConfigError
        An unknown ``law``; ``gains`` not a mapping of the law's gain names (those of
        :func:`planarm.controllers.parameters`) to finite numbers, non-empty lists of
        them or (``switching``) a string; ``provenance`` not a mapping of names to
        numbers, strings, booleans, lists or tables.
    """
    if not isinstance(law, str) or law not in ctl.CONTROLLERS:
        raise ConfigError(f"controller: unknown {shown(law)}; expected one of "
                          f"{', '.join(ctl.CONTROLLERS)}")
    if not isinstance(gains, Mapping):
        raise ConfigError(f"gains: expected a mapping of gain names to values (a dict), got "
                          f"{shown(gains)}")
    if provenance is not None and not isinstance(provenance, Mapping):
        raise ConfigError(f"provenance: expected a mapping of names to values (a dict) or "
                          f"None, got {shown(provenance)}")
    accepted = ctl.parameters(law)
    values: dict[str, str | float | list[float]] = {}
    for k, v in gains.items():
        if not isinstance(k, str) or k not in accepted:
            raise ConfigError(f"gains: {shown(k)}: unknown gain of {law!r}; accepted: "
                              f"{', '.join(accepted) or 'none'}")
        values[k] = _gain_to_write(law, k, v)
    lines = [f"# planarm gains: planarm run EXPERIMENT --controller {law} --gains THIS_FILE",
             f"controller = {json.dumps(law)}", "", "[gains]"]
    lines += [f"{_key(k)} = {_toml_value(v)}" for k, v in values.items()]
    if provenance:
        lines += ["", "[tune]  # where these gains came from; readers ignore this table"]
        for k, v in provenance.items():
            if v is None:
                continue
            if not isinstance(k, str):
                raise ConfigError(f"provenance: expected names (str) as keys, got {shown(k)}")
            try:
                lines.append(f"{_key(k)} = {_toml_value(v)}")
            except TypeError:
                raise ConfigError(f"provenance: {k}: expected a number, a string, a boolean, "
                                  f"a list or a table, got {shown(v)}") from None
    return "\n".join(lines) + "\n"


def write_gains(path: StrPath, law: str, gains: Mapping[str, Any],
                provenance: Mapping[str, Any] | None = None) -> None:
    """Write a gains file (schema in this module's docstring), atomically.

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> path = os.path.join(tempfile.mkdtemp(), "gains.toml")
    >>> sw.write_gains(path, "smc", {"lam": 12.5, "ks": [60.0, 40.0, 20.0]})
    >>> sw.read_gains(path)
    ('smc', {'lam': 12.5, 'ks': [60.0, 40.0, 20.0]})

    Raises
    ------
    ConfigError
        A ``path`` that is not a file name or cannot be written, and what
        :func:`gains_toml` refuses (checked before anything is written): the file
        written is one :func:`read_gains` reads back.
    """
    path = path_arg("write_gains: path", path)
    atomic_write_text(path, gains_toml(law, gains, provenance))


def read_gains(path: StrPath, *, controller: str | None = None) -> tuple[str, dict[str, Any]]:
    """Read a gains file: ``(law, gains)`` for :func:`planarm.controllers.make`.

    Parameters
    ----------
    path : str
    controller : str, optional
        The law the caller expects (``planarm run --controller``); a file for
        another law is an error.

    Raises
    ------
    ConfigError
        Naming the file and the key: unknown keys, a gain the law does not take,
        a value that is not a number, a list of numbers or (``switching``) a string.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "g.toml")
    >>> write_gains(p, "smc", {"lam": 12.0, "ks": [60.0, 40.0, 20.0]})
    >>> read_gains(p)
    ('smc', {'lam': 12.0, 'ks': [60.0, 40.0, 20.0]})
    """
    path = path_arg("read_gains: path", path)
    if controller is not None and not isinstance(controller, str):
        raise ConfigError(f"read_gains: controller: expected a law's name (a str) or None, "
                          f"got {shown(controller)}")
    law, gains, _ = _read_gains(path, controller=controller)
    return law, gains


def _read_gains(path: StrPath, *, controller: str | None = None,
                quiet: bool = False) -> tuple[str, dict[str, Any], bytes]:
    """:func:`read_gains` and the file's bytes; ``quiet``: the errors name the keys,
    never the file's values (a file referenced by a sweep, whatever it holds)."""
    path = os.fspath(path)
    data, raw = read_toml(path)

    def got(v: object) -> str:
        return "" if quiet else f", got {v!r}"

    unknown = set(data) - {"controller", "gains", "tune"}
    if unknown:
        raise ConfigError(f"{path}: unknown key {sorted(unknown)[0]!r}; a gains file has "
                          f"controller, [gains] and (ignored) [tune]")
    law = data.get("controller")
    if law is None:
        raise ConfigError(f"{path}: controller: required, missing (e.g. controller = \"smc\")")
    if law not in ctl.CONTROLLERS:
        what = "not a known controller" if quiet else f"unknown controller {law!r}"
        raise ConfigError(f"{path}: controller: {what}; expected one of "
                          f"{', '.join(ctl.CONTROLLERS)}")
    if controller is not None and controller != law:
        raise ConfigError(f"{path}: holds gains for {law!r}, but the controller is "
                          f"{controller!r}")
    gains = data.get("gains", {})
    if not isinstance(gains, dict):
        raise ConfigError(f"{path}: gains: expected a [gains] table{got(gains)}")
    accepted = ctl.parameters(law)
    out: dict[str, Any] = {}
    for k, v in gains.items():
        if k not in accepted:
            raise ConfigError(f"{path}: gains.{k}: unknown gain of {law!r}; accepted: "
                              f"{', '.join(accepted) or 'none'}")
        problem = _gain_problem(law, k, v)
        if problem is not None:
            raise ConfigError(f"{path}: gains.{k}: expected {problem}{got(v)}")
        out[k] = v if isinstance(v, str) else np.asarray(v, dtype=np.float64).tolist()
    return law, out, raw


# -- the tune specification -----------------------------------------------------------------
@dataclass(frozen=True)
class Gain:
    """A searched gain: bounds, scale, and whether it has one value per joint."""

    name: str
    low: float
    high: float
    scale: str = "linear"
    per_link: bool = False

    def value(self, u: ArrayLike) -> NDArray[np.float64]:
        u = np.asarray(u, dtype=np.float64)
        if self.scale == "log":
            return self.low * (self.high / self.low) ** u
        return self.low + u * (self.high - self.low)

    def unit(self, x: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=np.float64)
        if self.scale == "log":
            out: NDArray[np.float64] = np.log(x / self.low) / np.log(self.high / self.low)
            return out
        return (x - self.low) / (self.high - self.low)


@dataclass(frozen=True, eq=False)
class TuneSpec:
    sweep: Sweep
    controller: ControllerSpec
    objective: str
    statistic: str
    method: str
    generations: int
    population: int
    gains: tuple[Gain, ...]
    # (metric, statistic, kind "max"/"min", limit)
    constraints: tuple[tuple[str, str, str, float], ...]

    @property
    def dims(self) -> int:
        return sum(self.sweep.arm.n if g.per_link else 1 for g in self.gains)

    def decode(self, u: NDArray[np.float64]) -> dict[str, Any]:
        """Gains (plain Python) at a point ``u`` (dims,) of the unit cube."""
        out: dict[str, Any] = {}
        i = 0
        n = self.sweep.arm.n
        for g in self.gains:
            k = n if g.per_link else 1
            v = g.value(u[i:i + k])
            out[g.name] = [float(x) for x in v] if g.per_link else float(v[0])
            i += k
        return out

    def start(self) -> NDArray[np.float64]:
        """The controller's own gains in the unit cube where known and in bounds, else 0.5."""
        n = self.sweep.arm.n
        defaults = ctl.parameters(self.controller.law) | self.controller.gains
        u: list[float] = []
        for g in self.gains:
            k = n if g.per_link else 1
            d = defaults.get(g.name)
            try:
                x = np.broadcast_to(np.asarray(d, dtype=np.float64), (k,))
                v = g.unit(x)
                v = np.where((v >= 0) & (v <= 1), v, 0.5)
            except (TypeError, ValueError):
                v = np.full(k, 0.5)
            u.extend(float(a) for a in v)
        return np.array(u)


def load_tune(path: StrPath, *, arm: PlanarArm | None = None, samples: int | None = None,
              overrides: dict[str, Any] | None = None, method: str | None = None,
              generations: int | None = None, population: int | None = None) -> TuneSpec:
    """Read and validate a tune file (a sweep file with a ``[tune]`` table).

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> path = os.path.join(tempfile.mkdtemp(), "tune.toml")
    >>> _ = open(path, "w").write('''
    ... [sweep]
    ... experiment = "circle"
    ... samples = 2
    ... [experiment]
    ... t_final = 0.5
    ... [controllers.pd]
    ... [parameters.payload]
    ... values = [0.0, 1.0]
    ... [tune]
    ... controller = "pd"
    ... objective = "rms_task"
    ... statistic = "max"
    ... generations = 3
    ... population = 4
    ... [tune.gains]
    ... kp = {low = 10.0, high = 1000.0, scale = "log"}
    ... ''')
    >>> spec = sw.load_tune(path)
    >>> spec.controller.label, spec.method, spec.dims, len(spec.sweep.scenarios)
    ('pd', 'es', 1, 4)
    """
    path = path_arg("load_tune: path", path)
    if method is not None and (not isinstance(method, str) or method not in _METHODS):
        raise ConfigError(f"load_tune: method: expected one of {', '.join(_METHODS)} or None, "
                          f"got {shown(method)}")
    data, raw = read_toml(path)
    t = data.get("tune")
    if isinstance(t, dict) and isinstance(t.get("controller"), str):
        cs = data.get("controllers")
        if (cs is None or isinstance(cs, dict)) and t["controller"] not in (cs or {}) \
                and t["controller"] in ctl.CONTROLLERS:
            # the tuned law is the sweep's controller (gains in [parameters] reach it)
            data = data | {"controllers": (cs or {}) | {t["controller"]: {}}}
    sweep = parse_sweep(data, raw=raw, source=path, arm=arm, samples=samples,
                        overrides=overrides, require_controllers=False)
    where = f"{path}: tune"
    t = sweep.tune
    if t is None:
        raise ConfigError(f"{path}: [tune]: required table, missing (see planarm.sweep.tune)")
    unknown = set(t) - _TUNE_KEYS
    if unknown:
        raise ConfigError(f"{where}.{sorted(unknown)[0]}: unknown key; expected one of "
                          f"{', '.join(sorted(_TUNE_KEYS))}")
    label = t.get("controller")
    labels = {c.label: c for c in sweep.controllers}
    if label in labels:
        cspec = labels[label]
    elif label in ctl.CONTROLLERS:
        cspec = ControllerSpec(label, label, {})
    else:
        raise ConfigError(f"{where}.controller: expected a label of [controllers] "
                          f"({', '.join(labels) or 'none'}) or a law "
                          f"({', '.join(ctl.CONTROLLERS)}), got {label!r}")
    n = sweep.arm.n
    objective = t.get("objective", "rms_task")
    check_metrics([objective], f"{where}.objective", n)
    statistic = t.get("statistic", "mean")
    if statistic not in _STATS:
        raise ConfigError(f"{where}.statistic: expected one of {', '.join(_STATS)}, got "
                          f"{statistic!r}")
    method = method or t.get("method", "es")
    if method not in _METHODS:
        raise ConfigError(f"{where}.method: expected one of {', '.join(_METHODS)}, got "
                          f"{method!r}")
    gens = generations if generations is not None else t.get("generations", 20)
    pop = population if population is not None else t.get("population", 16)
    gens = integer(f"{where}.generations", gens, minimum=1)
    pop = integer(f"{where}.population", pop, minimum=2)
    per_generation = pop * sweep.grid_size * sweep.samples
    if per_generation > sweep.max_scenarios:   # a generation is held in memory at once
        raise ConfigError(f"{where}.population: {pop} candidates x {sweep.grid_size} grid "
                          f"points x {sweep.samples} samples = {per_generation:,} scenarios "
                          f"per generation, more than the limit of {sweep.max_scenarios:,}; "
                          f"use fewer, or raise max_scenarios in [sweep]")
    gtab = t.get("gains")
    if not isinstance(gtab, dict) or not gtab:
        raise ConfigError(f"{where}.gains: expected a table of searched gains, e.g. "
                          f"lam = {{low = 1.0, high = 40.0}}")
    accepted = ctl.parameters(cspec.law)
    swept = {p.field for p in sweep.parameters if p.target == "gain"
             and (p.scope in (None, cspec.label))}
    gains = []
    for name, g in gtab.items():
        w = f"{where}.gains.{name}"
        if name not in accepted:
            raise ConfigError(f"{w}: unknown gain of {cspec.law!r}; accepted: "
                              f"{', '.join(accepted) or 'none'}")
        if name == "switching":
            raise ConfigError(f"{w}: a choice, not a number; fix it in [controllers]")
        if name in swept:
            raise ConfigError(f"{w}: also a [parameters] entry; a gain is either tuned or "
                              f"swept")
        if not isinstance(g, dict):
            raise ConfigError(f"{w}: expected {{low = ..., high = ...}}, got {g!r}")
        bad = set(g) - {"low", "high", "scale", "per_link"}
        if bad:
            raise ConfigError(f"{w}.{sorted(bad)[0]}: unknown key; expected low, high, "
                              f"scale, per_link")
        for k in ("low", "high"):
            if not is_number(g.get(k)) or not math.isfinite(g[k]):
                raise ConfigError(f"{w}.{k}: expected a finite number, got {g.get(k)!r}")
        lo, hi = float(g["low"]), float(g["high"])
        if not lo < hi:
            raise ConfigError(f"{w}: expected low < high, got {lo:g}, {hi:g}")
        bound, strict = _gain_bound(name, [cspec.law])   # candidates out of the gain's domain
        if bound is not None and (lo < bound or (strict and lo <= bound)):   # would all fail
            raise ConfigError(f"{w}.low: expected a value {'>' if strict else '>='} {bound:g} "
                              f"(the bound of {name}), got {lo:g}")
        scale = g.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise ConfigError(f"{w}.scale: expected 'linear' or 'log', got {scale!r}")
        if scale == "log" and lo <= 0:
            raise ConfigError(f"{w}.low: a log scale needs low > 0, got {lo:g}")
        per_link = g.get("per_link", False)
        if not isinstance(per_link, bool):
            raise ConfigError(f"{w}.per_link: expected true or false, got {per_link!r}")
        gains.append(Gain(name, lo, hi, scale, per_link))
    ctab = t.get("constraints", {})
    if not isinstance(ctab, dict):
        raise ConfigError(f"{where}.constraints: expected a table, got {ctab!r}")
    cons = []
    for m, c in ctab.items():
        w = f"{where}.constraints.{m}"
        check_metrics([m], w, n)
        if is_number(c):
            c = {"max": c}
        if not isinstance(c, dict):
            raise ConfigError(f"{w}: expected {{max = ...}} or {{min = ...}}, got {c!r}")
        bad = set(c) - {"max", "min", "statistic"}
        if bad:
            raise ConfigError(f"{w}.{sorted(bad)[0]}: unknown key; expected max, min, "
                              f"statistic")
        st = c.get("statistic", "max")
        if st not in _STATS:
            raise ConfigError(f"{w}.statistic: expected one of {', '.join(_STATS)}, got {st!r}")
        kinds = [k for k in ("max", "min") if k in c]
        if not kinds:
            raise ConfigError(f"{w}: expected a bound, max = ... or min = ...")
        for k in kinds:
            if not is_number(c[k]) or not np.isfinite(float(c[k])):
                raise ConfigError(f"{w}.{k}: expected a finite number, got {c[k]!r}")
            cons.append((m, st, k, float(c[k])))
    spec = TuneSpec(sweep, cspec, objective, statistic, method, gens, pop, tuple(gains),
                    tuple(cons))
    try:  # the law takes these gains, before any simulation
        ctl.make(cspec.law, sweep.arm, model=sweep.arm,
                 **(cspec.gains | spec.decode(np.full(spec.dims, 0.5))))
    except ConfigError as exc:
        raise ConfigError(f"{where}.gains: {exc}") from None
    return spec


# -- evaluation and search ------------------------------------------------------------------
def _stat(v: NDArray[np.float64], st: str) -> float:
    if st == "mean":
        return float(np.mean(v))
    if st == "max":
        return float(np.max(v))
    return float(np.percentile(v, 50 if st == "p50" else 95))


def _metric(records: Sequence[Mapping[str, Any]], metric: str, n: int) -> NDArray[np.float64]:
    if metric in JOINT_METRICS:
        return np.array([max(r[f"{metric}_{k + 1}"] for k in range(n)) for r in records])
    return np.array([r[metric] for r in records])


@dataclass
class TuneResult:
    """The best gains found and how they were found.

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> path = os.path.join(tempfile.mkdtemp(), "tune.toml")
    >>> _ = open(path, "w").write('''
    ... [sweep]
    ... experiment = "circle"
    ... samples = 2
    ... [experiment]
    ... t_final = 0.5
    ... [controllers.pd]
    ... [parameters.payload]
    ... values = [0.0, 1.0]
    ... [tune]
    ... controller = "pd"
    ... objective = "rms_task"
    ... statistic = "max"
    ... generations = 3
    ... population = 4
    ... [tune.gains]
    ... kp = {low = 10.0, high = 1000.0, scale = "log"}
    ... ''')
    >>> res = sw.tune_gains(sw.load_tune(path))
    >>> res.law, sorted(res.gains), res.feasible, res.evaluations
    ('pd', ['kp'], True, 12)
    >>> bool(10.0 <= res.gains["kp"] <= 1000.0 and res.objective == min(res.history))
    True
    """

    law: str
    gains: dict[str, Any]
    objective: float
    constraints: dict[str, float]
    feasible: bool
    evaluations: int
    scenarios: int
    elapsed: float
    history: list[float | None] = field(default_factory=list)
    method: str = "es"

    def to_dict(self) -> dict[str, Any]:
        return {"controller": self.law, "gains": self.gains, "objective": self.objective,
                "constraints": self.constraints, "feasible": self.feasible,
                "evaluations": self.evaluations, "scenarios": self.scenarios,
                "elapsed": self.elapsed, "method": self.method, "history": self.history}


class _Evaluator:
    def __init__(self, spec: TuneSpec, batch_size: int, progress: bool) -> None:
        self.spec = spec
        sw = spec.sweep
        self.points = sample_points(sw)
        self.job = Job.of(sw)
        self.batch = batch_size
        self.count = 0
        self.scenarios = 0
        self.best: _Best | None = None
        self.progress = progress

    def __call__(self, U: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fitness of each row of ``U`` (P, dims)."""
        spec = self.spec
        n = spec.sweep.arm.n
        cands = [spec.controller.gains | spec.decode(u) for u in U]
        tasks: list[tuple[str, str, dict[str, Any], dict[str, Any]]] = []
        for gains in cands:
            for _, _, seed, values in self.points:
                var: dict[str, Any] = {}
                point = dict(gains)
                for p in spec.sweep.parameters:
                    if p.target == "variation":
                        var[p.field] = values[p.name]
                    elif p.scope in (None, spec.controller.label) and \
                            spec.controller.accepts(p.field):
                        point[p.field] = values[p.name]
                tasks.append(("", spec.controller.law, point, var | {"seed": seed}))
        recs: list[dict[str, Any]] = []
        for i in range(0, len(tasks), self.batch):
            recs.extend(run_chunk(self.job, tasks[i:i + self.batch], True))
        S = len(self.points)
        fit = np.empty(len(cands))
        for c, gains in enumerate(cands):
            rs = recs[c * S:(c + 1) * S]
            ok = all(r["status"] == 0 for r in rs)
            obj = _stat(_metric(rs, spec.objective, n), spec.statistic) if ok else math.nan
            cvals: dict[str, float] = {}
            viol = 0.0
            for m, st, kind, lim in spec.constraints:
                val = _stat(_metric(rs, m, n), st) if ok else math.nan
                cvals[f"{st}({m}) {'<=' if kind == 'max' else '>='} {lim:g}"] = val
                if ok:
                    over = val - lim if kind == "max" else lim - val
                    viol += max(0.0, over) / max(abs(lim), 1e-12)
            feasible = ok and viol == 0.0 and math.isfinite(obj)
            if not ok or not math.isfinite(obj):
                f = _BIG * 1e3
            elif viol > 0:
                f = _BIG * (1.0 + viol)
            else:
                f = obj
            fit[c] = f
            if self.best is None or f < self.best[0]:
                self.best = (f, gains, obj, cvals, feasible)
        self.count += len(cands)
        self.scenarios += len(tasks)
        return fit


def tune_gains(spec: TuneSpec, *, batch_size: int | None = None, progress: bool = False,
         workers: int | None = None) -> TuneResult:
    """Search ``spec.gains`` to minimise the objective under the constraints.

    Returns
    -------
    TuneResult
        With the full gains (the controller's fixed ones and the tuned ones).

    Examples
    --------
    Every generation keeps the best candidate so far, so the history never rises:

    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> path = os.path.join(tempfile.mkdtemp(), "tune.toml")
    >>> _ = open(path, "w").write('''
    ... [sweep]
    ... experiment = "circle"
    ... samples = 2
    ... [experiment]
    ... t_final = 0.5
    ... [controllers.pd]
    ... [parameters.payload]
    ... values = [0.0, 1.0]
    ... [tune]
    ... controller = "pd"
    ... objective = "rms_task"
    ... statistic = "max"
    ... generations = 3
    ... population = 4
    ... [tune.gains]
    ... kp = {low = 10.0, high = 1000.0, scale = "log"}
    ... ''')
    >>> res = tune_gains(sw.load_tune(path))
    >>> len(res.history), all(b <= a for a, b in zip(res.history, res.history[1:]))
    (3, True)
    """
    import numba

    from .. import _validate as v
    from .engines import threads

    n_threads = None if workers is None else threads(workers)
    batch = (spec.sweep.batch_size if batch_size is None
             else v.integer("batch_size", batch_size, minimum=1))
    old = numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(n_threads)
    try:
        return _tune(spec, batch, progress)
    finally:
        numba.set_num_threads(old)


def _tune(spec: TuneSpec, batch: int, progress: bool) -> TuneResult:
    from .engines import _bar

    t0 = time.perf_counter()
    ev = _Evaluator(spec, max(batch, 1), progress)
    rng = np.random.default_rng(np.random.SeedSequence(spec.sweep.seed).spawn(2)[1])
    d, lam = spec.dims, spec.population
    bar = _bar(spec.generations, f"tune {spec.controller.label}", progress)
    history: list[float | None] = []

    def best() -> _Best:
        assert ev.best is not None   # the evaluator has run
        return ev.best

    try:
        if spec.method == "es":
            mu = lam // 2
            w = np.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
            w /= w.sum()
            m = spec.start()
            sigma = np.full(d, 0.25)
            for gen in range(spec.generations):
                U = m + sigma * rng.standard_normal((lam, d))
                if gen == 0:
                    U[0] = m
                U = np.abs(U)  # reflect into [0, 1]
                U = np.where(U > 1.0, 2.0 - U, U)
                U = np.clip(U, 0.0, 1.0)
                fit = ev(U)
                sel = U[np.argsort(fit, kind="stable")[:mu]]
                new_m = w @ sel
                spread = np.sqrt(w @ (sel - m) ** 2)
                m = new_m
                sigma = np.maximum(0.5 * sigma + 0.5 * spread, 1e-4)
                history.append(float(best()[0]) if best()[4] else None)
                bar.update(1)
        else:
            from scipy.optimize import differential_evolution

            def f(X: NDArray[np.float64]) -> NDArray[np.float64]:
                return ev(np.clip(X.T, 0.0, 1.0))

            def cb(*_a: Any, **_k: Any) -> None:
                history.append(float(best()[0]) if best()[4] else None)
                bar.update(1)

            differential_evolution(f, [(0.0, 1.0)] * d, maxiter=spec.generations,
                                   popsize=max(1, math.ceil(lam / d)), rng=rng,
                                   vectorized=True, updating="deferred", polish=False,
                                   x0=spec.start(), tol=1e-8, callback=cb)
    finally:
        bar.close()
    fbest, gains, obj, cvals, feasible = best()
    if not math.isfinite(obj):
        raise SimulationError(f"tune: none of the {ev.count} candidates ran all its "
                              f"scenarios to a finite {spec.statistic}({spec.objective}) (every "
                              f"one failed or diverged); expected narrower gain bounds")
    return TuneResult(spec.controller.law, gains, obj, cvals, feasible, ev.count,
                      ev.scenarios, time.perf_counter() - t0, history, spec.method)


def provenance(spec: TuneSpec, res: TuneResult) -> dict[str, Any]:
    sw = spec.sweep
    return {"planarm_version": __version__, "file": sw.path, "sweep_sha256": sw.sha256,
            "experiment": sw.experiment.name, "arm": sw.arm.name,
            "controller_label": spec.controller.label, "objective": spec.objective,
            "statistic": spec.statistic, "value": res.objective, "feasible": res.feasible,
            "constraints": res.constraints, "method": res.method,
            "evaluations": res.evaluations, "scenarios": res.scenarios,
            "samples": len(sample_points(sw))}
