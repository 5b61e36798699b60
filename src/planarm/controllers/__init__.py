"""Controllers: the report's five laws and more, each declared by one spec.

Every built-in law is a class with a :class:`LawSpec` (its gains, units, bounds
and defaults) and a compiled law beside it (:mod:`.laws`, :mod:`.task`,
:mod:`.adaptive`). :data:`CONTROLLERS` maps short names to classes; :func:`make`
builds one by short name (or ``"module:Class"`` for a user's own) with the
report's default gains; :func:`table` is the list of laws that ``planarm run
--list`` and the docs show.

Adding a built-in law: write its spec, its compiled law and its class side by
side in one module of this package (a class with a spec and a law defined here is
registered by :class:`Controller` itself; see docs/custom-controllers.md).
"""

from __future__ import annotations

import importlib
from typing import Any

from .._validate import finite_scalar, shown
from ..errors import ConfigError, PlanarmError
from ..model import PlanarArm
from .base import BUILT_IN, Controller, law_kernel
from .spec import Design, Gain, LawSpec, Rule
# the modules of the built-in laws, in the order --list and the docs show them
from .laws import (PD, PID, REPORT_KS, ComputedTorque, GravityCompensation,  # noqa: E402
                   JointImpedance, OpenLoop, PDGravity, SlidingMode)
from .task import CartesianImpedance, OperationalSpace  # noqa: E402
from .adaptive import AdaptiveComputedTorque  # noqa: E402
from .linear import LQR, TVLQR  # noqa: E402

__all__ = ["Controller", "OpenLoop", "PD", "PDGravity", "PID", "GravityCompensation",
           "ComputedTorque", "JointImpedance", "SlidingMode", "CartesianImpedance",
           "OperationalSpace", "AdaptiveComputedTorque", "LQR", "TVLQR", "CONTROLLERS", "make",
           "parameters", "resolve", "table", "markdown_table", "LawSpec", "Gain", "Rule", "Design",
           "law_kernel", "REPORT_KS"]

#: short name -> class of every built-in law, from each class's spec
CONTROLLERS: dict[str, type[Controller]] = BUILT_IN


def resolve(name: str | type[Controller]) -> type[Controller]:
    """The controller class of a short name (``"smc"``), of ``"module:Class"`` (a
    user's own, imported), or the class itself.

    Examples
    --------
    >>> resolve("smc").__name__, resolve("planarm.controllers:PD").__name__
    ('SlidingMode', 'PD')
    >>> resolve("lqg")
    Traceback (most recent call last):
    ...
    planarm.errors.ConfigError: unknown controller 'lqg'; expected one of open, pd, ...
    """
    if isinstance(name, type) and issubclass(name, Controller):
        cls = name
    elif isinstance(name, str) and name in CONTROLLERS:
        return CONTROLLERS[name]
    elif isinstance(name, str) and ":" in name:
        mod, _, attr = name.partition(":")
        if not mod or not attr:
            raise ConfigError(f"controller {name!r}: expected 'module:Class' (a module to "
                              f"import and a Controller subclass in it), got an empty "
                              f"{'module' if not mod else 'class'} name")
        try:
            module = importlib.import_module(mod)
        except (Exception, SystemExit) as exc:   # not only ImportError: the module's own
            what = "" if isinstance(exc, ImportError) else f"{type(exc).__name__}: "
            raise ConfigError(f"controller {name!r}: cannot import module {mod!r}: "   # errors
                              f"{what}{exc}") from None   # (a SyntaxError, a raise, exit())
        if not hasattr(module, attr):
            raise ConfigError(f"controller {name!r}: module {mod!r} has no {attr!r}")
        cls = getattr(module, attr)
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise ConfigError(f"controller {name!r}: expected a planarm.controllers."
                              f"Controller subclass, got {type(cls).__name__}")
    else:
        raise ConfigError(f"unknown controller {name!r}; expected one of "
                          f"{', '.join(CONTROLLERS)} or 'module:Class'")
    if cls.spec is None:
        raise ConfigError(f"controller {name!r}: {cls.__name__} has no spec (a LawSpec "
                          f"naming its gains); make() and sweeps need one")
    return cls


def parameters(name: str | type[Controller]) -> dict[str, Any]:
    """The parameters :func:`make` accepts for a controller, with their defaults
    (design rules as text).

    Examples
    --------
    >>> parameters("pd")
    {'kp': 'wn^2 M_ii,max', 'kd': '2 zeta wn M_ii,max', 'zeta': 1.0, 'wn': 5.0}
    """
    spec = resolve(name).spec
    assert spec is not None   # resolve() refuses a class without one
    return spec.parameters()


def make(name: str | type[Controller], arm: PlanarArm, *, model: PlanarArm | None = None,
         **params: Any) -> Controller:
    """Build a controller by short name with the report's default gains for ``arm``.

    Gains not given take their spec's default; designed gains follow the rule the
    spec names, on ``model`` (default ``arm``) with ``zeta`` (default 1) and ``wn``
    (default 5 rad/s): for PD, ``kd = 2 zeta wn M_ii,max``, ``kp = wn^2 M_ii,max``
    (the maximum-inertia method of the report's Tables 5-7, which computed torque
    also uses); PID places a triple pole at ``-wn`` on each joint's ``M_ii,max``;
    sliding mode takes ``lam = 2 zeta wn`` and Table 8's ``ks``. ``planarm run
    --list`` and :func:`parameters` list every law's gains and rules.

    Examples
    --------
    >>> import planarm
    >>> c = make("ctc", planarm.PlanarArm.seed())
    >>> type(c).__name__, round(float(c.kp[2]), 4)
    ('ComputedTorque', 5.3333)
    >>> make("smc", planarm.PlanarArm.seed(), ks=20).ks.tolist()
    20.0
    """
    from .._validate import check_arm

    check_arm(arm)
    if model is not None:
        check_arm(model, "model")
    cls = resolve(name)
    spec = cls.spec
    assert spec is not None   # resolve() refuses a class without one
    label = spec.name
    params = spec.canonical(params, f"controller {label!r}")
    accepted = spec.parameters()
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise ConfigError(f"controller {label!r}: unknown parameter {unknown[0]!r}; "
                          f"accepted: {', '.join(accepted) or 'none'}")
    zeta, wn = (finite_scalar(f"controller {label!r}: {k}", params.pop(k, d), positive=True)
                for k, d in (("zeta", 1.0), ("wn", 5.0)))
    design = Design(arm if model is None else model, zeta, wn)
    for g in spec.gains:
        if g.name not in params and g.default is not None:
            params[g.name] = (_designed(g, design, label) if isinstance(g.default, Rule)
                              else g.default)
    ctrl = cls(model=model, **params)
    ctrl.pack(arm.n)   # per-joint gain sizes checked against the arm now, not at the first run
    return ctrl


def _designed(g: Gain, design: Design, label: str) -> Any:
    """The gain ``g`` by its design rule, or a ConfigError where the rule's numbers
    pass float64 (a natural frequency of 1e200 rad/s, for one)."""
    import numpy as np

    assert isinstance(g.default, Rule)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            value = g.default.fn(design)
    except OverflowError:   # Python floats raise where numpy's give inf
        value = np.inf
    except PlanarmError:       # the design's own (the arm's maxima)
        raise
    except Exception as exc:   # a rule of a user's spec that fails
        raise ConfigError(f"controller {label!r}: {g.name}'s design rule {g.default} "
                          f"failed: {type(exc).__name__}: {exc}") from None
    if isinstance(value, str) and g.kind == "choice":   # a designed option
        return value
    try:
        numbers = np.asarray(value)
    except ValueError:   # ragged
        numbers = np.asarray(None)
    if numbers.dtype.kind not in "biuf":
        raise ConfigError(f"controller {label!r}: {g.name}'s design rule {g.default} gave "
                          f"{shown(value)}; expected numbers")
    finite = bool(np.all(np.isfinite(numbers)))
    if not finite:
        raise ConfigError(f"controller {label!r}: {g.name} = {g.default} with zeta = "
                          f"{design.zeta:g}, wn = {design.wn:g} rad/s is not a finite number; "
                          f"expected a smaller zeta or wn, or give {g.name}")
    return value


def table() -> list[dict[str, Any]]:
    """One row per built-in law: short name, class, formula and gains (name, unit,
    default or rule, bound); what ``planarm run --list`` and the docs show.

    Examples
    --------
    >>> row = next(r for r in table() if r["name"] == "pd")
    >>> row["formula"], [(g["name"], g["unit"], g["bound"]) for g in row["gains"]]
    ("tau = Kp e + Kd e'", [('kp', 'N m/rad', '>= 0'), ('kd', 'N m s/rad', '>= 0')])
    """
    rows = []
    for name, cls in CONTROLLERS.items():
        s = cls.spec
        assert s is not None   # a built-in law has a spec
        rows.append({"name": name, "class": cls.__name__, "title": s.title,
                     "formula": s.formula,
                     "gains": [{"name": g.name, "unit": g.unit, "default": g.default_text(),
                                "bound": g.bound, "doc": g.doc} for g in s.gains],
                     "design": ["zeta", "wn"] if s.design else []})
    return rows


def markdown_table() -> str:
    """The controllers of :func:`table` as the Markdown table of docs/simulation.md
    (checked equal to the docs by the test suite).

    Examples
    --------
    >>> for line in markdown_table().splitlines()[:3]:
    ...     print(line)
    | name | class | law | gains: unit, default (bound) |
    |---|---|---|---|
    | `open` | `OpenLoop` | tau = 0 | none |
    """
    lines = ["| name | class | law | gains: unit, default (bound) |", "|---|---|---|---|"]
    for r in table():
        gains = "; ".join(f"`{g['name']}` [{g['unit'] or '-'}] {g['default']} ({g['bound']})"
                          for g in r["gains"]) or "none"
        if r["design"]:
            gains += "; design: `zeta` = 1, `wn` = 5 rad/s"
        lines.append(f"| `{r['name']}` | `{r['class']}` | {r['formula']} | {gains} |")
    return "\n".join(lines)
