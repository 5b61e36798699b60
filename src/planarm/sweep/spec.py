r"""Sweep files: the TOML schema, its validation, sampling and scenario ids.

A sweep file names an experiment, the controllers to compare and, for each
varied parameter, a grid or a distribution::

    [sweep]
    name = "robustness"            # optional, default the file's stem
    experiment = "circle"          # setpoint, hold or circle
    seed = 2024                    # base seed of every random draw (default 0)
    samples = 1000                 # draws of the distributions (required with any)
    metrics = ["rms_task", "peak_torque", "chattering"]   # what `summary` shows
    batch_size = 64                # scenarios per kernel call (results never depend on it)
    max_scenarios = 1000000        # the largest sweep accepted (the default)

    [experiment]                   # the experiment's parameters (Experiment.replace)
    t_final = 20.0

    [simulation]                   # planarm.simulate_batch options (digital control, RK4)
    control_dt = 0.001
    substeps = 1
    dt_out = 0.01
    # torque_limit = 200.0

    [controllers.ctc]              # a label; the law is the label ...
    [controllers.smc]
    ks = [50.0, 40.0, 30.0]        # ... with fixed gains (planarm.controllers.make)
    [controllers.smc_tuned]
    law = "smc"                    # ... or named by `law`
    file = "smc-gains.toml"        # gains written by `planarm tune`

    [parameters.payload]           # a distribution ...
    distribution = "uniform"
    low = 0.0
    high = 2.0
    [parameters.mass_scale]
    distribution = "normal"        # normal: mean, std; lognormal: median, sigma
    mean = 1.0
    std = 0.1
    low = 0.8                      # optional bounds (truncation by rejection)
    high = 1.2
    per_link = true                # one independent draw per link
    [parameters.wn]                # ... or a grid: values = [...], linspace or
    values = [3.0, 5.0, 8.0]       # geomspace = [start, stop, num]
    [parameters."smc.eps"]         # a gain of one controller only
    geomspace = [0.001, 0.1, 3]
    [parameters]
    dist_noise = 0.5               # a constant (a number, or one per link)

Parameters are the fields of :class:`planarm.uncertainty.Variation` (plant,
friction, disturbances, noise, actuators and sensors; ``encoder_counts`` and
``delay`` take whole numbers, as grids of values) and controller gains (``kp, kd, kv, ki, zeta,
wn, lam, ks, eps, ...``). A gain without a ``label.`` prefix goes to every
controller whose law takes it; one that a law does not take is recorded with
the scenario but has no effect on it.

Scenarios
---------
Every controller runs every grid point and every sample: ``C x G x S``
scenarios. The draws of sample ``s`` (and the seed of its disturbances and
noise) come from the ``s``-th child of ``numpy.random.SeedSequence(seed).spawn``,
shared by all controllers and grid points (common random numbers: controllers
are compared on the same plants). A scenario's numbers therefore depend on the
base seed and ``s`` only, never on the batch, the worker or the machine, and
raising ``samples`` keeps every existing scenario.

A scenario's id is a SHA-256 of its full definition: the arm, the experiment's
parameters, the simulation options, the controller (label, law, gains), the
parameter values and the seed.

The number of scenarios is counted from the file before any grid or sample is
built, and a sweep of more than ``max_scenarios`` is refused; :attr:`Sweep.scenarios`
builds scenarios as they are used (:class:`Scenarios`), so memory does not grow
with the sweep.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import operator
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast, overload

import numpy as np
from numpy.typing import NDArray

from .. import controllers as ctl
from .. import _validate, experiments
from .._files import read_toml  # the parsed file and its bytes; errors name the file
from ..errors import ConfigError
from ..model import PlanarArm
from ..simulate import MAX_OUTPUT_BYTES, _output_size, _size
from ..uncertainty import REFLECTED_FIELDS, Variation, reflected_products

if TYPE_CHECKING:
    from typing_extensions import TypeIs

__all__ = ["Sweep", "Scenario", "Scenarios", "Parameter", "ControllerSpec", "load_sweep",
           "parse_sweep", "VARIATION_FIELDS", "METRICS", "JOINT_METRICS", "MAX_SCENARIOS",
           "read_toml"]

FORMAT = 1

#: the default largest sweep (controllers x grid points x samples); ``max_scenarios``
#: (the ``[sweep]`` key or the argument of :func:`load_sweep`) raises it
MAX_SCENARIOS = 1_000_000
#: samples whose draws an iteration over the scenarios keeps (a few hundred bytes each)
_DRAW_CACHE = 4096

#: Variation field -> (lower bound, strict, per-link allowed, unit)
_VARIATION = {
    "mass_scale": (0.0, True, True, ""),
    "com_scale": (0.0, True, True, ""),
    "inertia_scale": (0.0, True, True, ""),
    "length_scale": (0.0, True, True, ""),
    "payload": (0.0, False, False, "kg"),
    "viscous": (0.0, False, True, "N m s/rad"),
    "coulomb": (0.0, False, True, "N m"),
    "coulomb_width": (0.0, True, False, "rad/s"),
    "dist_constant": (None, False, True, "N m"),
    "dist_amplitude": (None, False, True, "N m"),
    "dist_frequency": (0.0, False, False, "Hz"),
    "dist_noise": (0.0, False, True, "N m"),
    "dist_bandwidth": (0.0, True, False, "Hz"),
    "noise_q": (0.0, False, True, "rad"),
    "noise_qd": (0.0, False, True, "rad/s"),
    # actuators and sensors (planarm.uncertainty, docs/actuators.md)
    "gear_ratio": (0.0, True, True, ""),
    "rotor_inertia": (0.0, False, True, "kg m^2"),
    "torque_constant": (0.0, True, True, "N m/A"),
    "current_limit": (0.0, True, True, "A"),
    "motor_viscous": (0.0, False, True, "N m s/rad"),
    "motor_coulomb": (0.0, False, True, "N m"),
    "encoder_counts": (1.0, False, True, "counts/rev"),
    "delay": (0.0, False, False, "ticks"),
    "velocity_cutoff": (0.0, True, True, "Hz"),
}
VARIATION_FIELDS = tuple(_VARIATION)
#: Variation fields that take whole numbers only (grids of values, not distributions)
INTEGER_FIELDS = ("encoder_counts", "delay")

def _gain_bound(name: str,
                laws: Sequence[str] | None = None) -> tuple[float | None, bool]:
    """A gain's (lower bound, strict) from the laws' specs (the first law of ``laws``,
    default every built-in law, that has it with a numeric bound); ``(None, False)``
    when none bounds it (matrices, options: checked by planarm.controllers.make)."""
    if name in ("zeta", "wn"):
        return (0.0, True)
    for law in (laws if laws is not None else ctl.CONTROLLERS):
        spec = ctl.resolve(law).spec
        assert spec is not None   # resolve() refuses a class without one
        name_ = spec.aliases.get(name, name)
        if name_ in spec.names:
            g = spec.gain(name_)
            if g.kind in ("joint", "scalar") and g.lower is not None:
                return (g.lower, g.strict)
    return (None, False)


def _gain_unit(name: str, law: str) -> str | None:
    spec = ctl.resolve(law).spec
    assert spec is not None   # resolve() refuses a class without one
    name = spec.aliases.get(name, name)
    if name in ("zeta", "wn"):
        return "design"
    return spec.gain(name).unit if name in spec.names else None

#: per-scenario metrics of planarm.simulate_batch
METRICS = ("rms_task", "max_task", "final_task", "effort", "chattering", "rms_joint",
           "max_joint", "final_joint", "peak_torque")
JOINT_METRICS = ("rms_joint", "max_joint", "final_joint", "peak_torque")
DEFAULT_METRICS = ("rms_task", "peak_torque", "chattering")

_TOP = {"sweep", "experiment", "simulation", "controllers", "parameters", "tune"}
_SWEEP_KEYS = {"name", "experiment", "seed", "samples", "metrics", "batch_size",
               "max_scenarios"}
_SIM_KEYS = {"method", "control_dt", "substeps", "dt_out", "torque_limit"}
_DIST_KEYS = {"uniform": ({"low", "high"}, set()),
              "normal": ({"mean", "std"}, {"low", "high"}),
              "lognormal": ({"median", "sigma"}, {"low", "high"})}
_MAX_REJECT = 1000


# -- small helpers -----------------------------------------------------------------------
def _is_num(x: object) -> TypeIs[int | float]:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _num(where: str, x: object, *, integer: bool = False, positive: bool = False,
         minimum: float | None = None) -> float:
    if not _is_num(x) or (integer and not isinstance(x, int)):
        raise ConfigError(f"{where}: expected {'an integer' if integer else 'a number'}, "
                          f"got {x!r}")
    if not math.isfinite(x):
        raise ConfigError(f"{where}: expected a finite number, got {x!r}")
    if positive and not x > 0:
        raise ConfigError(f"{where}: expected a value > 0, got {x!r}")
    if minimum is not None and x < minimum:
        raise ConfigError(f"{where}: expected a value >= {minimum}, got {x!r}")
    return x


def _plain(x: Any) -> Any:
    """JSON-able plain Python (floats, lists, strings) for ids and the database."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    return x


def canonical(obj: Any) -> str:
    """The JSON text hashed for ids: sorted keys, no spaces, exact float repr."""
    return _dumps(_plain(obj))


#: :func:`canonical` of what is already plain Python (a scenario's definition)
_dumps = functools.partial(json.dumps, sort_keys=True, separators=(",", ":"), allow_nan=True)


# -- the parts of a sweep ----------------------------------------------------------------
@dataclass(frozen=True)
class ControllerSpec:
    """A controller of the comparison: its label, law and fixed gains."""

    label: str
    law: str
    gains: dict[str, Any] = field(default_factory=dict)

    def accepts(self, gain: str) -> bool:
        spec = ctl.resolve(self.law).spec
        assert spec is not None   # resolve() refuses a class without one
        return gain in spec.parameters() or gain in spec.aliases


@dataclass(frozen=True)
class Parameter:
    """A varied parameter.

    Attributes
    ----------
    name : str
        As in the file: ``payload``, ``wn``, ``smc.ks``.
    target : {"variation", "gain"}
    field : str
        The Variation field or gain name.
    scope : str or None
        The controller label a scoped gain applies to.
    kind : {"grid", "distribution"}
        A constant is a grid of one value.
    values : tuple
        Grid values (float, list of n floats, or str).
    dist : dict or None
        ``{"distribution": ..., parameters...}``.
    per_link : bool
        Whether each value is a list of n floats (one per link).

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> p = s.parameters[0]
    >>> p.name, p.target, p.kind, p.values, p.columns(3)
    ('payload', 'variation', 'grid', (0.0, 1.0), ['payload'])
    """

    name: str
    target: str
    field: str
    scope: str | None
    kind: str
    values: tuple[Any, ...] = ()
    dist: dict[str, Any] | None = None
    per_link: bool = False

    def columns(self, n: int) -> list[str]:
        return [f"{self.name}_{k + 1}" for k in range(n)] if self.per_link else [self.name]


@dataclass(frozen=True)
class Scenario:
    """One simulation: a controller, a parameter point and a seed.

    ``values`` holds every parameter's value (in the file's units), ``gains`` and
    ``variation`` what reaches :func:`planarm.controllers.make` and
    :class:`planarm.uncertainty.Variation` (``variation["seed"] == seed``).

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> sc = s.scenarios[0]
    >>> sc.controller, sc.grid, sc.sample, sc.values
    ('pd', 0, 0, {'payload': 0.0})
    >>> sc.variation["seed"] == sc.seed, len(sc.id)
    (True, 32)
    """

    id: str
    controller: str
    law: str
    grid: int
    sample: int
    seed: int
    values: dict[str, Any]
    gains: dict[str, Any]
    variation: dict[str, Any]
    definition: str

    def task(self) -> tuple[str, str, dict[str, Any], dict[str, Any]]:
        """What a worker needs: ``(id, law, gains, variation kwargs)``, plain Python."""
        return (self.id, self.law, self.gains, self.variation)


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: what to run, where it came from, and its scenarios
    (:attr:`scenarios`, expanded on demand).

    Examples
    --------
    Controllers x grid points x samples scenarios, controller-major:

    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> len(s.scenarios), [sc.controller for sc in s.scenarios][::4]
    (8, ['pd', 'ctc'])
    >>> s.simulation["method"], s.experiment.name
    ('rk4', 'circle')
    """

    name: str
    path: str | None
    sha256: str
    text: str
    arm: PlanarArm
    experiment: experiments.Experiment
    experiment_overrides: dict[str, Any]
    simulation: dict[str, Any]
    controllers: tuple[ControllerSpec, ...]
    parameters: tuple[Parameter, ...]
    samples: int
    seed: int
    batch_size: int
    metrics: tuple[str, ...]
    common: str
    tune: dict[str, Any] | None = None
    #: ``{label: {"file": as written, "sha256": of its bytes}}``: the gains files
    references: dict[str, dict[str, str]] = field(default_factory=dict)
    max_scenarios: int = MAX_SCENARIOS

    @property
    def grid_size(self) -> int:
        """Number of grid points (1 without grid parameters)."""
        return math.prod(len(p.values) for p in self.parameters if p.kind == "grid")

    @functools.cached_property
    def scenarios(self) -> "Scenarios":
        """Every scenario, controller-major: a sequence of ``C x G x S``
        :class:`Scenario` built when iterated or indexed, never all held at once."""
        return Scenarios(self)

    def parameter_columns(self) -> list[str]:
        return [c for p in self.parameters for c in p.columns(self.arm.n)]

    def steps_per_scenario(self) -> int:
        """Plant RK4 steps of one scenario."""
        return int(round(self.experiment.t_final / self.simulation["control_dt"])) * int(
            self.simulation["substeps"])

    def describe(self) -> dict[str, str]:
        """What the database records about this sweep (checked when resuming)."""
        return {"name": self.name, "sweep_sha256": self.sha256, "sweep_file": self.path or "",
                "arm": canonical(self.arm.to_dict()),
                "overrides": canonical(self.experiment_overrides),
                "references": canonical(self.references),
                "experiment": self.experiment.name,
                "controllers": canonical([[c.label, c.law] for c in self.controllers]),
                "metrics": canonical(list(self.metrics)), "common": self.common}


class Scenarios(Sequence[Scenario]):
    """The scenarios of a sweep, ``C x G x S`` of them, controller-major (then grid
    point, then sample), built on demand.

    ``len``, indexing, slicing and iteration work as on a tuple, but a scenario
    exists only while it is used: iterating holds one scenario (and the draws of at
    most :data:`_DRAW_CACHE` samples) at a time, so a sweep's memory does not grow
    with its size. Scenario ``i`` is controller ``i // (G S)``, grid point
    ``i // S % G``, sample ``i % S``.
    """

    def __init__(self, sweep: Sweep) -> None:
        self.sweep = sweep
        order = sorted(sweep.parameters, key=lambda p: p.name)
        self._grids = [p for p in order if p.kind == "grid"]
        self._dists = [p for p in order if p.kind == "distribution"]
        self._G = sweep.grid_size
        self._S = sweep.samples
        self._n = len(sweep.controllers) * self._G * self._S
        byname = {p.name: p for p in sweep.parameters}
        # per controller: where each parameter goes (the Variation, a gain, or nowhere)
        self._routes = [
            {name: ("variation" if p.target == "variation" else
                    "gain" if p.scope == c.label or (p.scope is None and c.accepts(p.field))
                    else None, p.field) for name, p in byname.items()}
            for c in sweep.controllers]

    def __len__(self) -> int:
        return self._n

    @overload
    def __getitem__(self, i: int) -> Scenario: ...

    @overload
    def __getitem__(self, i: slice) -> tuple[Scenario, ...]: ...

    def __getitem__(self, i: int | slice) -> Scenario | tuple[Scenario, ...]:
        if isinstance(i, slice):
            start, stop, step = i.indices(self._n)
            if step == 1:
                return tuple(self._generate(start, max(start, stop)))
            return tuple(self[k] for k in range(start, stop, step))
        i = operator.index(i)
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError(f"scenario index out of range (the sweep has {self._n})")
        return next(self._generate(i, i + 1))

    def __iter__(self) -> Iterator[Scenario]:
        return self._generate(0, self._n)

    def chunks(self, size: int) -> Iterator[list[Scenario]]:
        """Lists of ``size`` consecutive scenarios (the last one shorter)."""
        it = iter(self)
        while True:
            chunk = list(itertools.islice(it, size))
            if not chunk:
                return
            yield chunk

    def grid_point(self, g: int) -> dict[str, Any]:
        """The grid parameters' values at grid point ``g`` (the last parameter in
        name order varies fastest, as :func:`itertools.product`)."""
        out = {}
        for p in reversed(self._grids):
            g, k = divmod(g, len(p.values))
            out[p.name] = p.values[k]
        return {p.name: out[p.name] for p in self._grids}

    def _generate(self, start: int, stop: int) -> Iterator[Scenario]:
        sweep = self.sweep
        S, GS = self._S, self._G * self._S
        draws: dict[int, tuple[int, dict[str, Any]]] = {}
        prefix = sweep.common + "\n"
        i = start
        while i < stop:
            c, r = divmod(i, GS)
            g, s0 = divmod(r, S)
            ctrl, routes = sweep.controllers[c], self._routes[c]
            fixed = self.grid_point(g)
            s1 = min(S, s0 + stop - i)
            for s in range(s0, s1):
                got = draws.get(s)
                if got is None:
                    if len(draws) >= _DRAW_CACHE:
                        draws.clear()
                    got = draws[s] = _sample(sweep, self._dists, s)
                vseed, drawn = got
                values = fixed | drawn
                gains = dict(ctrl.gains)
                var: dict[str, Any] = {}
                for name, val in values.items():
                    to, fname = routes[name]
                    if to == "variation":
                        var[fname] = val
                    elif to == "gain":
                        gains[fname] = val
                var["seed"] = vseed
                definition = _dumps({"controller": ctrl.label, "law": ctrl.law, "gains": gains,
                                     "variation": var, "values": values})
                sid = hashlib.sha256((prefix + definition).encode()).hexdigest()[:32]
                yield Scenario(sid, ctrl.label, ctrl.law, g, s, vseed, values, gains, var,
                               definition)
            i += s1 - s0


# -- parsing -----------------------------------------------------------------------------
def load_sweep(path: str | os.PathLike[str], *, arm: PlanarArm | None = None,
               samples: int | None = None, overrides: dict[str, Any] | None = None,
               require_controllers: bool = True, max_scenarios: int | None = None) -> Sweep:
    """Read and validate a sweep file; its scenarios are built on demand.

    Parameters
    ----------
    path : str
        The TOML file (schema in this module's docstring).
    arm : PlanarArm, optional
        The nominal arm (default the report's).
    samples : int, optional
        Overrides ``sweep.samples`` (a quick run of a large study; the first
        ``samples`` samples are the same either way).
    overrides : dict, optional
        Experiment parameters over the file's ``[experiment]`` table (``t_final``...).
    max_scenarios : int, optional
        The largest number of scenarios (controllers x grid points x samples)
        accepted; overrides ``sweep.max_scenarios`` (default
        :data:`MAX_SCENARIOS`, one million).

    Raises
    ------
    ConfigError
        Naming the file and the field, before any simulation: unknown keys or
        parameters, empty grids, bad distributions, values out of their domain
        after sampling (a negative mass scale, ...), more scenarios than
        ``max_scenarios`` (counted before anything is expanded), a scenario whose
        time grid would be too large to hold.

    Examples
    --------
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"experiment": "circle", "seed": 1, "samples": 4},
    ...                     "controllers": {"ctc": {}, "smc": {}},
    ...                     "parameters": {"payload": {"distribution": "uniform",
    ...                                                "low": 0.0, "high": 2.0}}})
    >>> len(s.scenarios), s.scenarios[0].seed == s.scenarios[4].seed
    (8, True)
    """
    from .._files import path_arg

    path = path_arg("load_sweep: path", path)
    data, raw = read_toml(path)
    return parse_sweep(data, raw=raw, source=path, arm=arm, samples=samples,
                       overrides=overrides, require_controllers=require_controllers,
                       max_scenarios=max_scenarios)


def parse_sweep(data: dict[str, Any], *, raw: bytes | None = None, source: str = "sweep",
                arm: PlanarArm | None = None, samples: int | None = None,
                overrides: dict[str, Any] | None = None, require_controllers: bool = True,
                max_scenarios: int | None = None) -> Sweep:
    """:func:`load_sweep` on an already parsed table (``source`` names it in errors).

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> s.name, [c.label for c in s.controllers]
    ('demo', ['pd', 'ctc'])
    >>> sw.parse_sweep({"sweep": {"experiment": "orbit"}, "controllers": {"pd": {}}})
    Traceback (most recent call last):
    ...
    planarm.errors.ConfigError: sweep: sweep.experiment: unknown experiment 'orbit'; expected one of ...
    """  # noqa: E501 (a doctest's output line)
    if not isinstance(source, str) or not source:
        raise ConfigError(f"parse_sweep: source: expected a name for the messages (a "
                          f"non-empty str, such as the file's name), got {_validate.shown(source)}")
    where = source
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table of [sweep], [controllers], ..., got "
                          f"{type(data).__name__}")
    if raw is None:
        raw = canonical(data).encode()
    elif not isinstance(raw, bytes):
        raise ConfigError(f"parse_sweep: raw: expected the file's bytes (bytes) or None, got "
                          f"{type(raw).__name__}")
    if arm is not None:
        _validate.check_arm(arm, "parse_sweep: arm")
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ConfigError(f"parse_sweep: overrides: expected a mapping of experiment "
                          f"parameters (a dict such as {{'t_final': 1.0}}) or None, got "
                          f"{_validate.shown(overrides)}")
    if overrides is not None and not all(isinstance(k, str) for k in overrides):
        bad = next(k for k in overrides if not isinstance(k, str))
        raise ConfigError(f"parse_sweep: overrides: expected parameter names (str) as keys, "
                          f"got {_validate.shown(bad)}")
    _validate.flag("parse_sweep: require_controllers", require_controllers)
    unknown = set(data) - _TOP
    if unknown:
        raise ConfigError(f"{where}: unknown table {sorted(unknown)[0]!r}; expected "
                          f"{', '.join(sorted(_TOP))}")
    arm = PlanarArm.seed() if arm is None else arm
    head = _table(data, "sweep", where, required=True)
    _known(head, _SWEEP_KEYS, f"{where}: sweep")
    name = head.get("name", os.path.splitext(os.path.basename(source))[0])
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: sweep.name: expected a non-empty string, got {name!r}")
    if "experiment" not in head:
        raise ConfigError(f"{where}: sweep.experiment: required, missing (expected one of "
                          f"{', '.join(experiments.EXPERIMENTS)})")
    ename = head["experiment"]
    if not isinstance(ename, str) or ename not in experiments.EXPERIMENTS:
        raise ConfigError(f"{where}: sweep.experiment: unknown experiment {ename!r}; "
                          f"expected one of {', '.join(experiments.EXPERIMENTS)}")
    seed = int(_num(f"{where}: sweep.seed", head.get("seed", 0), integer=True, minimum=0))
    batch = int(_num(f"{where}: sweep.batch_size", head.get("batch_size", 64), integer=True,
                     minimum=1))
    if max_scenarios is not None:
        limit = _validate.integer("max_scenarios", max_scenarios, minimum=1)
    else:
        limit = int(_num(f"{where}: sweep.max_scenarios",
                         head.get("max_scenarios", MAX_SCENARIOS), integer=True, minimum=1))
    metrics = head.get("metrics", list(DEFAULT_METRICS))
    metrics = tuple(check_metrics(metrics, f"{where}: sweep.metrics", arm.n))

    # the experiment
    eover = dict(_table(data, "experiment", where))
    eover.update(overrides or {})
    exp = experiments.get(ename)
    if "t_final" in eover:
        _num(f"{where}: experiment.t_final", eover["t_final"], positive=True)
    for key in ("q0", "qd0", "q_d"):
        if key in eover and eover[key] is not None:
            eover[key] = tuple(eover[key]) if isinstance(eover[key], list) else eover[key]
    try:
        exp = exp.replace(**eover)
    except ConfigError as exc:
        raise ConfigError(f"{where}: experiment: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: experiment: {exc}") from None

    sim = _simulation(_table(data, "simulation", where), exp, f"{where}: simulation", arm.n)
    _check_fit(exp, arm, where)

    # the controllers
    base = os.path.dirname(os.path.abspath(source)) if os.path.exists(source) else os.getcwd()
    references: dict[str, dict[str, str]] = {}
    cspecs = _controllers(data.get("controllers"), where, base, arm, references)
    if require_controllers and not cspecs:
        raise ConfigError(f"{where}: controllers: expected at least one controller, e.g. "
                          f"[controllers.ctc]")
    labels = {c.label: c for c in cspecs}

    # how many scenarios, before any grid or sample is expanded
    ptab = _table(data, "parameters", where)
    if samples is not None:
        S = int(_num("samples", samples, integer=True, minimum=1))
    elif "samples" in head:
        S = int(_num(f"{where}: sweep.samples", head["samples"], integer=True, minimum=1))
    else:
        S = 1
    _check_count(where, len(cspecs), [_grid_length(v) for v in ptab.values()], S, limit)

    # the parameters
    params = tuple(_parameter(k, v, f"{where}: parameters.{k}", labels, arm.n)
                   for k, v in ptab.items())
    has_dist = [p.name for p in params if p.kind == "distribution"]
    if samples is None and "samples" not in head and has_dist:
        raise ConfigError(f"{where}: sweep.samples: required when a parameter has a "
                          f"distribution ({has_dist[0]})")

    common = canonical({"format": FORMAT, "arm": arm.to_dict(), "experiment": exp.name,
                        "experiment_parameters": exp.parameters(), "simulation": sim})
    tune = data.get("tune")
    if tune is not None and not isinstance(tune, dict):
        raise ConfigError(f"{where}: tune: expected a table, got {tune!r}")
    sweep = Sweep(name=name, path=source, sha256=hashlib.sha256(raw).hexdigest(),
                  text=raw.decode("utf-8", "replace"), arm=arm, experiment=exp,
                  experiment_overrides=_plain(eover), simulation=sim, controllers=tuple(cspecs),
                  parameters=params, samples=S, seed=seed, batch_size=batch, metrics=metrics,
                  common=common, tune=tune, references=references, max_scenarios=limit)
    _validate_points(sweep, where)
    return sweep


def _check_fit(exp: experiments.Experiment, arm: PlanarArm, where: str) -> None:
    """Refuse, before any scenario is built (or a results database made), an experiment
    that cannot run on ``arm``: a reference the arm cannot follow (a task-space circle on
    an arm of other than 3 links, a set point of another size, an unreachable target)
    or a start ``q0``/``qd0`` of another size."""
    from ..errors import UnreachableError

    what = (f"experiment {exp.name!r} cannot run on the sweep's {arm.n}-link arm "
            f"({arm.name!r})")
    err: ConfigError | UnreachableError | None = None
    try:
        exp.reference.pack(arm)   # the reference's own checks of the arm; nothing compiled
    except UnreachableError as exc:
        err = UnreachableError(f"{where}: {what}: {exc}")
    except ConfigError as exc:
        err = ConfigError(f"{where}: {what}: {exc}")
    for key in ("q0", "qd0"):
        val = getattr(exp, key)
        if err is None and val is not None and len(val) != arm.n:
            err = ConfigError(f"{where}: {what}: its {key} has {len(val)} values (one per "
                              f"joint), expected {arm.n}; give an arm of {len(val)} links or "
                              f"set experiment.{key} for this one")
    if err is None and arm.has_position_limits:   # every scenario runs with joint stops
        from ..limits import check_start

        q0 = exp.q0 if exp.q0 is not None else exp.reference.initial_state(arm)
        try:
            check_start(arm, q0)
        except ConfigError as exc:   # its advice (joint_stops=False) is not a sweep's
            err = ConfigError(f"{where}: {what}: {str(exc).partition('; start within')[0]}; "
                              f"expected a start within the arm's position limits (experiment."
                              f"q0, or the reference's start)")
    if err is not None:
        err.unfit_arm = True   # type: ignore[union-attr]  # the CLI names its --arm file
        raise err from None


def _grid_length(spec: Any) -> int:
    """The number of values of a parameter's grid, read without building it (1 for a
    distribution, a constant or a malformed entry, which parsing then reports)."""
    if not isinstance(spec, dict) or "distribution" in spec:
        return 1
    if isinstance(spec.get("values"), list):
        return max(1, len(spec["values"]))
    for kind in ("linspace", "geomspace"):
        raw = spec.get(kind)
        if isinstance(raw, list) and len(raw) == 3 and isinstance(raw[2], int) \
                and not isinstance(raw[2], bool):
            return max(1, raw[2])
    return 1


def _check_count(where: str, controllers: int, grids: list[int], samples: int,
                 limit: int) -> None:
    """Refuse a sweep of more than ``limit`` scenarios (``controllers`` x grid points x
    ``samples``; a tune file without controllers counts its points)."""
    G = math.prod(grids)
    total = max(controllers, 1) * G * samples
    if total <= limit:
        return

    def n(k: int, what: str) -> str:
        return f"{k:,} {what}{'' if k == 1 else 's'}"

    parts = ([n(controllers, "controller")] if controllers else []) + [
        n(G, "grid point"), n(samples, "sample")]
    exc = ConfigError(
        f"{where}: {' x '.join(parts)} = {total:,} scenarios, more than the limit of "
        f"{limit:,}; to run them, raise the limit (max_scenarios = {total} in [sweep], or "
        f"the max_scenarios argument), or use fewer grid points or samples")
    # the counts, for a front end's message
    exc.scenarios, exc.limit = total, limit  # type: ignore[attr-defined]
    raise exc


def check_metrics(metrics: Any, where: str, n: int) -> list[str]:
    """Metric names: a scalar metric, a joint metric (``peak_torque``: max over joints)
    or one joint's column (``peak_torque_2``)."""
    if isinstance(metrics, str):
        metrics = [metrics]
    if not isinstance(metrics, (list, tuple)) or not metrics:
        raise ConfigError(f"{where}: expected a non-empty list of metric names, got "
                          f"{metrics!r}")
    for m in metrics:
        if not isinstance(m, str) or not _metric_ok(m, n):
            raise ConfigError(f"{where}: unknown metric {m!r}; expected one of "
                              f"{', '.join(METRICS)} (a joint metric is the max over joints; "
                              f"rms_joint_1 is joint 1's)")
    return list(metrics)


def _metric_ok(m: str, n: int) -> bool:
    if m in METRICS:
        return True
    base, _, k = m.rpartition("_")
    return base in JOINT_METRICS and k.isdigit() and 1 <= int(k) <= n


def _table(data: dict[str, Any], key: str, where: str,
           required: bool = False) -> dict[str, Any]:
    t = data.get(key)
    if t is None:
        if required:
            raise ConfigError(f"{where}: [{key}]: required table, missing")
        return {}
    if not isinstance(t, dict):
        raise ConfigError(f"{where}: {key}: expected a table, got {t!r}")
    return t


def _known(table: dict[str, Any], keys: set[str], where: str) -> None:
    unknown = set(table) - set(keys)
    if unknown:
        raise ConfigError(f"{where}.{sorted(unknown)[0]}: unknown key; expected one of "
                          f"{', '.join(sorted(keys))}")


def _simulation(t: dict[str, Any], exp: experiments.Experiment, where: str,
                n: int) -> dict[str, Any]:
    _known(t, _SIM_KEYS, where)
    if t.get("method", "rk4") != "rk4":
        raise ConfigError(f"{where}.method: sweeps run the batched digital-control loop, "
                          f"expected 'rk4', got {t['method']!r}")
    opts = {k: v for k, v in exp.options.items() if k in _SIM_KEYS - {"method"}}
    opts.update({k: v for k, v in t.items() if k != "method"})
    cdt = float(_num(f"{where}.control_dt", opts.get("control_dt", 1e-3), positive=True))
    dto = float(_num(f"{where}.dt_out", opts.get("dt_out", 0.01), positive=True))
    sub = int(_num(f"{where}.substeps", opts.get("substeps", 1), integer=True, minimum=1))
    samples, size = _output_size(exp.t_final, dto, n)
    if not size <= MAX_OUTPUT_BYTES:   # what planarm.simulate_batch would refuse
        raise ConfigError(f"{where}: t_final = {exp.t_final:g} s at dt_out = {dto:g} s would "
                          f"give each scenario a time grid of {samples:.4g} samples "
                          f"({_size(size)} of output), more than the limit of "
                          f"{_size(MAX_OUTPUT_BYTES)} per run; lengthen dt_out or shorten "
                          f"t_final")
    for _what, big, small, bname, sname in (("dt_out", dto, cdt, "dt_out", "control_dt"),
                                           ("t_final", exp.t_final, dto, "t_final", "dt_out")):
        r = big / small
        if abs(r - round(r)) > 1e-9 * max(1.0, r) or round(r) < 1:
            raise ConfigError(f"{where}: expected {bname} ({big:g} s) to be a whole number "
                              f"of {sname} ({small:g} s), got a ratio of {r:.6g}")
    lim = opts.get("torque_limit")
    if lim is not None:
        vals = lim if isinstance(lim, list) else [lim]
        if len(vals) not in (1, n):
            raise ConfigError(f"{where}.torque_limit: expected one value or {n}, got "
                              f"{len(vals)}")
        for v in vals:
            _num(f"{where}.torque_limit", v, positive=True)
        lim = [float(v) for v in vals] if isinstance(lim, list) else float(lim)
    return {"method": "rk4", "control_dt": cdt, "dt_out": dto, "substeps": sub,
            "torque_limit": lim}


def _controllers(spec: Any, where: str, base: str, arm: PlanarArm,
                 references: dict[str, dict[str, str]] | None = None) -> list[ControllerSpec]:
    """The ``[controllers]`` table; ``references`` receives, per label with a gains
    ``file``, that file's name (as written) and the SHA-256 of its bytes."""
    if spec is None:
        return []
    if isinstance(spec, list):
        if not all(isinstance(s, str) for s in spec):
            raise ConfigError(f"{where}: controllers: expected a list of law names or "
                              f"[controllers.LABEL] tables, got {spec!r}")
        spec = {k: {} for k in spec}
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: controllers: expected a table of [controllers.LABEL], "
                          f"got {spec!r}")
    out = []
    for label, table in spec.items():
        w = f"{where}: controllers.{label}"
        if "." in label:
            raise ConfigError(f"{w}: a label cannot contain '.'")
        if not isinstance(table, dict):
            raise ConfigError(f"{w}: expected a table of gains, got {table!r}")
        table = dict(table)
        law = table.pop("law", label)
        if not isinstance(law, str) or (law not in ctl.CONTROLLERS and ":" not in law):
            hint = "" if "law" in spec[label] else " (give law = ... when the label is not one)"
            raise ConfigError(f"{w}.law: unknown controller {law!r}; expected one of "
                              f"{', '.join(ctl.CONTROLLERS)} or 'module:Class' (a user's "
                              f"compiled law){hint}")
        try:
            cls = ctl.resolve(law)
        except ConfigError as exc:
            raise ConfigError(f"{w}.law: {exc}") from None
        if cls.law is None:   # a Python compute(): simulate runs it, the batched loop cannot
            raise ConfigError(f"{w}.law: {law!r}: {cls.__name__} has no compiled law (its "
                              f"compute() runs in Python, one run at a time with "
                              f"planarm.simulate); a sweep runs compiled laws only (a "
                              f"Controller with a numba law, see 'Writing your own "
                              f"controller')")
        gains: dict[str, Any] = {}
        if "file" in table:
            fpath = table.pop("file")
            if not isinstance(fpath, str):
                raise ConfigError(f"{w}.file: expected a path, got {fpath!r}")
            fgains, raw = _gains_file(w, os.path.join(base, fpath), law, arm)
            if references is not None:
                references[label] = {"file": fpath, "sha256": hashlib.sha256(raw).hexdigest()}
            gains.update(fgains)
        accepted = ctl.parameters(law)
        lspec = ctl.resolve(law).spec
        assert lspec is not None   # resolve() refuses a class without one
        table = lspec.canonical(table, f"{w}")   # deprecated gain names
        for k, v in table.items():
            if k not in accepted:
                raise ConfigError(f"{w}.{k}: unknown gain of {law!r}; accepted: "
                                  f"{', '.join(accepted) or 'none'}")
            gains[k] = _gain_value(f"{w}.{k}", k, v, arm.n)
        try:
            ctl.make(law, arm, model=arm, **gains)
        except ConfigError as exc:
            raise ConfigError(f"{w}: {exc}") from None
        out.append(ControllerSpec(label, law, gains))
    return out


def _gains_file(w: str, path: str, law: str, arm: PlanarArm) -> tuple[dict[str, Any], bytes]:
    """The gains of a ``file =`` reference and the file's bytes. Its errors name the
    file and the key, never a value: the file is not the sweep's, and whatever it
    holds is not repeated."""
    from .tune import _read_gains

    try:
        flaw, fgains, raw = _read_gains(path, quiet=True)
    except ConfigError as exc:
        raise ConfigError(f"{w}.file: {exc}") from None
    if flaw != law:
        raise ConfigError(f"{w}.file: {path} holds gains for {flaw!r}, the law is {law!r}")
    for k, val in fgains.items():
        if isinstance(val, list) and len(val) != arm.n:
            raise ConfigError(f"{w}.file: {path}: gains.{k}: expected one value or {arm.n} "
                              f"(one per joint), got {len(val)}")
    try:
        ctl.make(law, arm, model=arm, **fgains)
    except ConfigError:
        for k, val in fgains.items():
            try:
                ctl.make(law, arm, model=arm, **{k: val})
            except ConfigError:
                raise ConfigError(f"{w}.file: {path}: gains.{k}: not accepted by {law!r} "
                                  f"(outside its domain or of the wrong size; the value is "
                                  f"not repeated here)") from None
        raise ConfigError(f"{w}.file: {path}: the gains ({', '.join(fgains)}) are not "
                          f"accepted together by {law!r}") from None
    return fgains, raw


def _gain_value(where: str, name: str, v: Any, n: int) -> str | float | list[float]:
    if isinstance(v, str):
        return v
    if isinstance(v, list):
        if len(v) != n:
            raise ConfigError(f"{where}: expected {n} values (one per joint), got {len(v)}")
        vals = [float(_num(where, x)) for x in v]
    else:
        vals = [float(_num(where, v))]
    lo, strict = _gain_bound(name)
    if lo is not None:
        for x in vals:
            if x < lo or (strict and x == lo):
                raise ConfigError(f"{where}: expected {'>' if strict else '>='} {lo:g}, got "
                                  f"{x:g}")
    return vals if isinstance(v, list) else vals[0]


def _parameter(name: str, spec: Any, where: str, labels: dict[str, ControllerSpec],
               n: int) -> Parameter:
    scope: str | None = None
    fieldname = name
    if "." in name:
        scope, _, fieldname = name.partition(".")
        if scope not in labels:
            raise ConfigError(f"{where}: no controller labelled {scope!r}; the controllers "
                              f"are {', '.join(labels) or 'none'}")
        if not labels[scope].accepts(fieldname):
            raise ConfigError(f"{where}: unknown gain {fieldname!r} of {labels[scope].law!r}; "
                              f"accepted: {', '.join(ctl.parameters(labels[scope].law))}")
        target = "gain"
    elif name in _VARIATION:
        target = "variation"
    elif name == "seed":
        raise ConfigError(f"{where}: the seed is derived from sweep.seed, not a parameter")
    else:
        takers = [c.label for c in labels.values() if c.accepts(name)]
        units = {c.label: _gain_unit(name, c.law) for c in labels.values() if c.accepts(name)}
        if len(set(units.values())) > 1:
            raise ConfigError(
                f"{where}: {name!r} would set one number for laws whose {name} has different "
                f"units ({'; '.join(f'{lab}: {u or chr(45)}' for lab, u in units.items())}); "
                f"give it per controller as \"LABEL.{name}\"")
        if not takers:
            gains = sorted({g for c in labels.values() for g in ctl.parameters(c.law)})
            raise ConfigError(
                f"{where}: unknown parameter {name!r}; expected a Variation field "
                f"({', '.join(VARIATION_FIELDS)}) or a gain of the sweep's controllers "
                f"({', '.join(gains) or 'none'})")
        target = "gain"
    per_link_ok = _VARIATION[fieldname][2] if target == "variation" else True
    if not isinstance(spec, dict):
        spec = {"value": spec}
    keys = set(spec)
    kinds = keys & {"value", "values", "linspace", "geomspace", "distribution"}
    if len(kinds) != 1:
        raise ConfigError(f"{where}: expected exactly one of values = [...], linspace, "
                          f"geomspace, distribution or value, got "
                          f"{', '.join(sorted(kinds)) or 'none'}")
    kind = kinds.pop()
    if kind == "distribution" and target == "variation" and fieldname in INTEGER_FIELDS:
        raise ConfigError(f"{where}: {fieldname} takes whole numbers; give them as values = "
                          f"[...], not as a distribution")
    if kind == "distribution":
        return _distribution(name, target, fieldname, scope, spec, where, per_link_ok, n)
    _known(spec, {kind}, where)
    raw = spec[kind]
    if kind == "value":
        values = [raw]
    elif kind == "values":
        values = raw
        if not isinstance(values, list):
            raise ConfigError(f"{where}.values: expected a list, got {values!r}")
        if not values:
            raise ConfigError(f"{where}.values: empty grid; give at least one value")
    else:
        if not (isinstance(raw, list) and len(raw) == 3):
            raise ConfigError(f"{where}.{kind}: expected [start, stop, num], got {raw!r}")
        a = float(_num(f"{where}.{kind}[0]", raw[0]))
        b = float(_num(f"{where}.{kind}[1]", raw[1]))
        num = int(_num(f"{where}.{kind}[2]", raw[2], integer=True))
        if num < 1:
            raise ConfigError(f"{where}.{kind}: empty grid (num = {num}); expected num >= 1")
        if kind == "geomspace" and (a <= 0 or b <= 0):
            raise ConfigError(f"{where}.geomspace: expected start and stop > 0, got {a:g}, "
                              f"{b:g}")
        values = (np.linspace if kind == "linspace" else np.geomspace)(a, b, num).tolist()
    per_link = any(isinstance(v, list) for v in values)
    if per_link and not per_link_ok:
        raise ConfigError(f"{where}: {fieldname} takes one value, not one per link")
    out: list[Any] = []
    for i, v in enumerate(values):
        w = f"{where}.{kind}" + (f"[{i}]" if kind != "value" else "")
        if isinstance(v, str):
            if target != "gain" or fieldname != "switching":
                raise ConfigError(f"{w}: expected a number, got {v!r}")
            out.append(v)
            continue
        if per_link:
            vec = v if isinstance(v, list) else [v] * n
            if len(vec) != n:
                raise ConfigError(f"{w}: expected {n} values (one per link), got {len(vec)}")
            vec = [float(_num(w, x)) for x in vec]
            for k, x in enumerate(vec):
                _domain(name, target, fieldname, x, f"{w}, link {k + 1}")
            out.append(vec)
        else:
            x = float(_num(w, v))
            _domain(name, target, fieldname, x, w)
            out.append(x)
    seen: dict[str, int] = {}
    for i, v in enumerate(out):
        key = canonical(v)
        if key in seen:
            raise ConfigError(f"{where}.{kind}: value {i} repeats value {seen[key]} "
                              f"({v!r}); a grid point would be computed twice")
        seen[key] = i
    return Parameter(name, target, fieldname, scope, "grid", values=tuple(out),
                     per_link=per_link)


def _distribution(name: str, target: str, fieldname: str, scope: str | None,
                  spec: dict[str, Any], where: str, per_link_ok: bool, n: int) -> Parameter:
    d = spec["distribution"]
    if d not in _DIST_KEYS:
        raise ConfigError(f"{where}.distribution: unknown distribution {d!r}; expected "
                          f"{', '.join(_DIST_KEYS)}")
    need, optional = _DIST_KEYS[d]
    _known(spec, need | optional | {"distribution", "per_link"}, where)
    for k in sorted(need):
        if k not in spec:
            raise ConfigError(f"{where}.{k}: required for a {d} distribution, missing")
    per_link = spec.get("per_link", False)
    if not isinstance(per_link, bool):
        raise ConfigError(f"{where}.per_link: expected true or false, got {per_link!r}")
    if per_link and not per_link_ok:
        raise ConfigError(f"{where}.per_link: {fieldname} takes one value, not one per link")
    args = {k: float(_num(f"{where}.{k}", spec[k])) for k in need | optional if k in spec}
    if d == "uniform" and not args["low"] <= args["high"]:
        raise ConfigError(f"{where}: expected low <= high, got low = {args['low']:g}, "
                          f"high = {args['high']:g}")
    if d == "normal" and args["std"] < 0:
        raise ConfigError(f"{where}.std: expected a value >= 0, got {args['std']:g}")
    if d == "lognormal":
        if args["median"] <= 0:
            raise ConfigError(f"{where}.median: expected a value > 0, got {args['median']:g}")
        if args["sigma"] < 0:
            raise ConfigError(f"{where}.sigma: expected a value >= 0, got {args['sigma']:g}")
    if "low" in args and "high" in args and args["low"] > args["high"]:
        raise ConfigError(f"{where}: expected low <= high, got low = {args['low']:g}, "
                          f"high = {args['high']:g}")
    return Parameter(name, target, fieldname, scope, "distribution",
                     dist={"distribution": d, **args}, per_link=per_link)


def _domain(name: str, target: str, fieldname: str, x: float, where: str) -> None:
    if target == "variation":
        lo, strict, _, unit = _VARIATION[fieldname]
    else:
        lo, strict = _gain_bound(fieldname)
        unit = ""
    if lo is None:
        return
    if x < lo or (strict and x == lo):
        raise ConfigError(f"{where}: expected {fieldname} {'>' if strict else '>='} {lo:g}"
                          f"{' ' + unit if unit else ''}, got {x:g}")
    if target == "variation" and fieldname in INTEGER_FIELDS and not float(x).is_integer():
        raise ConfigError(f"{where}: expected {fieldname} a whole number"
                          f"{' of ' + unit if unit else ''}, got {x:g}")


# -- sampling and expansion --------------------------------------------------------------
def sample_seed(seed: int, s: int) -> tuple[np.random.SeedSequence, int]:
    """Sample ``s``'s SeedSequence of parameter draws and its scenario seed.

    Sample ``s`` uses ``SeedSequence(seed).spawn(samples)[s]`` (built directly, as
    ``SeedSequence(seed, spawn_key=(s,))``, without spawning the ``s`` before it),
    itself spawned in two: parameter draws and the Variation's seed (63 bits)."""
    draws, sim = np.random.SeedSequence(seed, spawn_key=(s,)).spawn(2)
    return draws, int(sim.generate_state(1, np.uint64)[0] >> np.uint64(1))


def sample_seeds(seed: int, samples: int) -> list[tuple[np.random.SeedSequence, int]]:
    """:func:`sample_seed` of samples ``0 .. samples - 1``."""
    return [sample_seed(seed, s) for s in range(samples)]


def _draw(rng: np.random.Generator, d: dict[str, Any], size: int) -> NDArray[np.float64]:
    kind = d["distribution"]
    if kind == "uniform":
        return rng.uniform(d["low"], d["high"], size)
    if kind == "normal":
        return rng.normal(d["mean"], d["std"], size)
    return cast("NDArray[np.float64]",
                d["median"] * np.exp(d["sigma"] * rng.standard_normal(size)))


def _sample_one(rng: np.random.Generator, p: Parameter, n: int, where: str,
                s: int) -> float | list[float]:
    d = p.dist
    assert d is not None   # a distribution parameter
    size = n if p.per_link else 1
    x = _draw(rng, d, size)
    lo, hi = d.get("low", -np.inf), d.get("high", np.inf)
    if d["distribution"] != "uniform":
        for _ in range(_MAX_REJECT):
            bad = (x < lo) | (x > hi)
            if not bad.any():
                break
            x[bad] = _draw(rng, d, int(bad.sum()))
        else:
            raise ConfigError(f"{where}: low/high leave too little probability: no draw in "
                              f"[{lo:g}, {hi:g}] after {_MAX_REJECT} tries (sample {s})")
    vals = [float(v) for v in x]
    for k, v in enumerate(vals):
        if not math.isfinite(v):
            link = f", link {k + 1}" if p.per_link else ""
            raise ConfigError(f"{where}: sample {s}{link} drew {v:g}, expected a finite "
                              f"value; narrow the {d['distribution']} distribution")
        try:
            _domain(p.name, p.target, p.field, v, where)
        except ConfigError:
            link = f", link {k + 1}" if p.per_link else ""
            lower = _VARIATION[p.field][:2] if p.target == "variation" else _gain_bound(p.field)
            raise ConfigError(
                f"{where}: sample {s}{link} drew {v:g}, expected {p.field} "
                f"{'>' if lower[1] else '>='} {lower[0]:g}; bound the {d['distribution']} "
                f"distribution with low = ... (or narrow it)") from None
    return vals if p.per_link else vals[0]


def _sample(sweep: Sweep, dists: list[Parameter], s: int,
            where: str = "sweep") -> tuple[int, dict[str, Any]]:
    """``(scenario seed, {name: drawn value})`` of sample ``s`` (``dists``: the
    distribution parameters in name order)."""
    ss, vseed = sample_seed(sweep.seed, s)
    if not dists:
        return vseed, {}
    rng = np.random.default_rng(ss)
    n = sweep.arm.n
    return vseed, {p.name: _sample_one(rng, p, n, f"{where}: parameters.{p.name}", s)
                   for p in dists}


def sample_points(sweep: Sweep,
                  where: str = "sweep") -> list[tuple[int, int, int, dict[str, Any]]]:
    """``[(grid index, sample, seed, {name: value})]`` for every point, grid-major
    (``G x S`` of them, in a list: for sweeps small enough to hold, as tuning's)."""
    sc = Scenarios(sweep)
    per_sample = [_sample(sweep, sc._dists, s, where) for s in range(sweep.samples)]
    out = []
    for g in range(sweep.grid_size):
        fixed = sc.grid_point(g)
        for s, (vseed, drawn) in enumerate(per_sample):
            out.append((g, s, vseed, fixed | drawn))
    return out


def _first_overflow(fixed: dict[str, Any], rows: list[dict[str, Any]],
                    byname: dict[str, Parameter]) -> int | None:
    """The first sample whose gear reflections overflow (:func:`reflected_products`),
    its draws ``rows[s]`` beside the ``fixed`` (grid) values, or None: all samples at
    once, one row each."""
    S = len(rows)
    fields: dict[str, NDArray[np.float64]] = {}
    for name, value in fixed.items():
        p = byname[name]
        if p.target == "variation" and p.field in REFLECTED_FIELDS and value is not None:
            fields[p.field] = np.asarray(value, dtype=np.float64).reshape(1, -1)
    for name in rows[0] if rows else ():
        p = byname[name]
        if p.target == "variation" and p.field in REFLECTED_FIELDS:
            fields[p.field] = np.asarray([r[name] for r in rows], dtype=np.float64).reshape(S, -1)
    for _, _, value in reflected_products(fields):
        if value is None:   # sizes that do not broadcast: each sample's Variation says so
            return 0
        ok = np.isfinite(value).reshape(value.shape[0], -1).all(axis=1)
        if not ok.all():
            return int(np.argmin(ok)) if ok.shape[0] == S else 0
    return None


def _validate_points(sweep: Sweep, where: str) -> None:
    """Every draw of every sample in its domain, every Variation valid, every
    controller built with the swept gains: the checks of expanding every scenario,
    without holding them (a Variation's fields are checked independently of each
    other, so each sample's draws and each grid value are checked once; the draws
    by the domains of :data:`_VARIATION`, which are the Variation's)."""
    sc = Scenarios(sweep)
    byname = {p.name: p for p in sweep.parameters}
    first = sc.grid_point(0)

    ticks = round(sweep.experiment.t_final / sweep.simulation["control_dt"])

    def variation(values: dict[str, Any], seed: int, what: str) -> None:
        var = {byname[k].field: v for k, v in values.items()
               if byname[k].target == "variation"}
        try:
            Variation(**var, seed=seed).check_delay(ticks)   # as simulate_batch checks it
        except ConfigError as exc:
            raise ConfigError(f"{where}: parameters: {what}: {exc}") from None

    grids = [p for p in sc._grids if p.target == "variation"]
    for p in grids:
        for k, val in enumerate(p.values):
            variation({p.name: val}, 0, f"{p.name} value {k}")
    def size(x: Any) -> float:   # None (an ideal sensor) and the like: smallest
        try:
            return float(np.max(np.abs(np.asarray(x, dtype=np.float64))))
        except (TypeError, ValueError):
            return -math.inf

    largest = {p.name: max(p.values, key=size) for p in grids}   # each grid's largest
    if len(grids) > 1:   # products of fields (a gear's N^2 J_m) overflow only together
        variation(largest, 0, "the largest values of " + ", ".join(largest))
    # every draw in its domain and finite (what a Variation checks of it); the first
    # sample also builds its Variation
    vseed, drawn = _sample(sweep, sc._dists, 0, where)
    point0 = first | drawn
    variation(point0, vseed, "grid point 0, sample 0")
    # a gear's reflections are products of fields drawn together (N^2 J_m...): each
    # sample's draws with the grids' largest values, which some grid point takes
    fields = {p.field for p in sweep.parameters if p.target == "variation"}
    drawn_fields = {p.field for p in sc._dists if p.target == "variation"}
    together = ("gear_ratio" in fields and len(fields & REFLECTED_FIELDS) > 1
                and bool(drawn_fields & REFLECTED_FIELDS))
    rows: list[dict[str, Any]] = [drawn] if together else []
    for s in range(1, sweep.samples if sc._dists else 1):
        vseed, drawn = _sample(sweep, sc._dists, s, where)
        if together:
            rows.append(drawn)
    if together:   # one pass over the samples' products; the first that overflows, named
        bad = _first_overflow(largest, rows, byname)
        if bad is not None:
            with_grid = " with the largest values of " + ", ".join(largest) if grids else ""
            variation(largest | rows[bad], 0, f"sample {bad}{with_grid}")
    for c, routes in zip(sweep.controllers, sc._routes):
        gains = dict(c.gains)
        for name, val in point0.items():
            to, fname = routes[name]
            if to == "gain":
                gains[fname] = val
        try:   # the law takes these gains (names, shapes, values)
            ctl.make(c.law, sweep.arm, model=sweep.arm, **gains)
        except ConfigError as exc:
            raise ConfigError(f"{where}: controllers.{c.label} with the swept "
                              f"parameters: {exc}") from None
