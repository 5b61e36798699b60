"""The report's three experiments as named, parameterised objects.

=============  =========================================================================
``setpoint``   Table 3: T = 5 s, q0 = [0.1, 0.1, -0.1] rad, q_d = [pi/4, pi/6, -pi/6]
``hold``       Sections 4.1.3 / 4.2.1: T = 5 s, hold q0 = [14, 5, -9] deg from rest
``circle``     Table 4: T = 20 s, centre (1.5, 0) m, r = 0.5 m, omega = 0.5 rad/s,
               phi = 0, q0 by IK at t = 0, qd0 = 0
``press``      beyond the report: from rest at (1.7, 0) m the end effector is commanded
               to (1.85, 0) m, 5 cm into a stiff wall at x = 1.8 m (T = 3 s)
``figure8``    beyond the report: a figure-eight in task space (T = 12 s)
``stretch``    beyond the report: a line to full reach, through the singularity (T = 3 s)
=============  =========================================================================

Every experiment runs any controller; ``controllers`` lists the ones the report
ran it with. :meth:`Experiment.replace` changes any parameter (for sweeps).

Examples
--------
>>> import planarm
>>> res = planarm.experiments.get("hold").run("gravity")
>>> res.metrics().rms_task < 1e-9
True
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from . import controllers as ctl
from .environment import Environment
from .errors import ConfigError
from .model import PlanarArm
from .reference import Circle, Hold, Reference, Setpoint
from .result import Result
from .simulate import _first_use, loop_name, simulate

#: simulate's arguments an experiment fixes itself (its start and its name)
_OWN = frozenset({"arm", "controller", "reference", "t_final", "q0", "qd0", "experiment"})
#: the options of planarm.simulate that Experiment.run passes on
_RUN_OPTIONS = frozenset(inspect.signature(simulate).parameters) - _OWN

if TYPE_CHECKING:
    from .environment import Environment

__all__ = ["Experiment", "EXPERIMENTS", "get", "SETPOINT", "HOLD", "CIRCLE", "PRESS", "FIGURE8",
           "STRETCH"]


@dataclass(frozen=True)
class Experiment:
    """An experiment: a reference, an initial state and a duration.

    Attributes
    ----------
    name : str
    reference : Reference
    t_final : float
        [s]
    q0, qd0 : tuple of float or None
        Initial state [rad, rad/s]; ``None`` for q0 starts on the reference.
    controllers : tuple of str
        The controllers the report ran this experiment with.
    description : str

    Examples
    --------
    The report's set point, and a variant of it run with a changed gain:

    >>> import planarm
    >>> sp = planarm.experiments.get("setpoint")
    >>> sp.t_final, sp.q0, sp.controllers[:4]
    (5.0, (0.1, 0.1, -0.1), ('pd', 'ctc', 'impedance', 'smc'))
    >>> short = sp.replace(t_final=1.0)
    >>> res = short.run("pd", gains={"wn": 8.0})
    >>> float(res.t[-1]), res.controller["controller"]
    (1.0, 'pd')
    """

    name: str
    reference: Reference
    t_final: float
    q0: tuple[float, ...] | None = None
    qd0: tuple[float, ...] | None = None
    controllers: tuple[str, ...] = ()
    description: str = ""
    options: dict[str, Any] = field(default_factory=dict)
    environment: Environment | None = None

    def __post_init__(self) -> None:
        # every field checked here, so that replace() of any of them is checked too
        from . import _validate as v

        if not (isinstance(self.name, str) and self.name):
            raise ConfigError(f"experiment: name: expected a non-empty str, got "
                              f"{v.shown(self.name)}")
        where = f"experiment {self.name!r}"
        if not isinstance(self.reference, Reference):
            raise ConfigError(f"{where}: reference: expected a planarm.reference.Reference, "
                              f"got {type(self.reference).__name__}")
        # checked, and kept as given: a sweep's scenario ids hash them (2 and 2.0 differ)
        v.finite_scalar(f"{where}: t_final", self.t_final, positive=True)
        for key in ("q0", "qd0"):
            val = getattr(self, key)
            if val is not None:
                a = v.numbers(f"{where}: {key}", val, "joint values (one per joint)")
                if a.ndim != 1 or not a.size or not np.all(np.isfinite(a)):
                    raise ConfigError(f"{where}: {key}: expected finite joint values (one per "
                                      f"joint), got {v.shown(val)}")
        if isinstance(self.controllers, list):
            object.__setattr__(self, "controllers", tuple(self.controllers))
        if not (isinstance(self.controllers, tuple)
                and all(isinstance(c, str) for c in self.controllers)):
            raise ConfigError(f"{where}: controllers: expected a tuple of controller names, "
                              f"got {v.shown(self.controllers)}")
        if not isinstance(self.description, str):
            raise ConfigError(f"{where}: description: expected a str, got "
                              f"{v.shown(self.description)}")
        if not isinstance(self.options, dict):
            raise ConfigError(f"{where}: options: expected a dict of planarm.simulate's "
                              f"options, got {v.shown(self.options)}")
        unknown = sorted(set(self.options) - _RUN_OPTIONS)
        if unknown:
            raise ConfigError(f"{where}: options: {unknown[0]!r} is not an option of "
                              f"planarm.simulate; expected some of "
                              f"{', '.join(sorted(_RUN_OPTIONS))}")
        if self.environment is not None and not isinstance(self.environment, Environment):
            raise ConfigError(f"{where}: environment: expected a planarm.environment."
                              f"Environment (a Wall, an Obstacle...) or None, got "
                              f"{type(self.environment).__name__}")

    def replace(self, **changes: Any) -> "Experiment":
        """A copy with fields changed: experiment fields (``t_final``, ``q0``, ``qd0``)
        or the reference's (``q_d``, ``center``, ``radius``, ``omega``, ``phi``,
        ``elbow``, ``phase``...: :meth:`planarm.reference.Reference.settable`; the
        ``stretch`` line's ``start``, ``end``, ``phi``, ``elbow``, ``t_end``)."""
        own = {f.name for f in dataclasses.fields(self)}
        held = getattr(self.reference, "held", False)   # a hold's pose is its q0
        ref_fields = set(self.reference.settable()) - {"held"}
        if held:
            ref_fields = (ref_fields - {"q_d"}) | {"q0"}
        mine = {k: v for k, v in changes.items() if k in own}
        ref = {("q_d" if held and k == "q0" else k): v for k, v in changes.items()
               if k in ref_fields}
        unknown = set(changes) - set(mine) - set(ref) - ({"q0"} if held else set())
        if unknown:
            raise ConfigError(f"experiment {self.name!r}: unknown parameter "
                              f"{sorted(unknown)[0]!r}; accepted: "
                              f"{', '.join(sorted({'t_final', 'q0', 'qd0'} | ref_fields))}")
        out = dataclasses.replace(self, **mine)
        if ref:
            out = dataclasses.replace(out, reference=self.reference.changed(**ref))
        return out

    def parameters(self) -> dict[str, Any]:
        """The parameters and their current values."""
        d = {"t_final": self.t_final, "q0": self.q0, "qd0": self.qd0}
        d |= {k: v for k, v in self.reference.describe().items() if k != "reference"}
        return d

    def run(self, controller: str | ctl.Controller, arm: PlanarArm | None = None, *,
            model: PlanarArm | None = None, gains: dict[str, Any] | None = None,
            **sim_options: Any) -> Result:
        """Simulate this experiment.

        Parameters
        ----------
        controller : str or Controller
            A short name (see :mod:`planarm.controllers`) built with the report's
            default gains for the arm, or a controller object.
        arm : PlanarArm, optional
            The plant (default the report's arm).
        model : PlanarArm, optional
            The controller's model when ``controller`` is a name (default the plant).
        gains : dict, optional
            Parameters for :func:`planarm.controllers.make` (``kp``, ``wn``, ``ks``...).
        **sim_options
            Passed to :func:`planarm.simulate` (``method``, ``control_dt``,
            ``torque_limit``, ``dt_out``, ``rtol``, ``engine``...).
        """
        from collections.abc import Mapping

        from ._validate import check_arm

        arm = PlanarArm.seed() if arm is None else check_arm(arm)
        if gains is not None and not isinstance(gains, Mapping):
            raise ConfigError(f"gains: expected a mapping of gain names to values (a dict), "
                              f"got {type(gains).__name__}")
        if not isinstance(controller, str) and gains:
            raise ConfigError("gains: only used when the controller is given by name")
        unknown = sorted(set(sim_options) - _RUN_OPTIONS)
        if unknown:
            own = " (the experiment's own)" if unknown[0] in _OWN else ""
            raise ConfigError(f"{unknown[0]}: not an option of the {self.name!r} experiment's run"
                              f"{own}; expected model, gains or an option of "
                              f"planarm.simulate: {', '.join(sorted(_RUN_OPTIONS))}")
        opts = self.options | sim_options
        if self.environment is not None:
            opts.setdefault("environment", self.environment)
        # on first use the loop's child starts before the design compiles anything,
        # and one line announces all that is compiled
        loop = (loop_name(opts.get("method", "rk45"))
                if opts.get("engine", "planarm") == "planarm" else None)   # MuJoCo: none
        with _first_use(loop, isinstance(controller, str), arm.n,
                        _law_kernels(controller) if isinstance(controller, str) else (),
                        (self.reference.kernel,)):
            if isinstance(controller, str):
                _announce_law(controller)
                controller = ctl.make(controller, arm, model=model, **(gains or {}))
            return simulate(arm, controller, self.reference, self.t_final, q0=self.q0,
                            qd0=self.qd0, experiment=self.name, **opts)

    def __repr__(self) -> str:
        from ._display import experiment_repr

        return experiment_repr(self)

    def _repr_html_(self) -> str:
        from ._display import experiment_html

        return experiment_html(self)


def _law_kernels(name: str) -> tuple[Any, ...]:
    """The compiled law of the controller called ``name``, as a 1-tuple (empty for an
    unknown name or a law with no kernel: make() reports those)."""
    try:
        cls = ctl.resolve(name)
    except ConfigError:
        return ()
    return (cls.kernel(),) if cls.law is not None and cls.spec is not None else ()


def _announce_law(name: str) -> None:
    """Name the law in a first use's announcement before its design compiles anything
    (when the law itself is not in numba's cache)."""
    from ._kernels import fn, warm

    for f in _law_kernels(name):
        if warm.cold(f.dispatcher):
            fn.will_compile(f.label)


SETPOINT = Experiment(
    name="setpoint",
    reference=Setpoint((np.pi / 4, np.pi / 6, -np.pi / 6)),
    t_final=5.0,
    q0=(0.1, 0.1, -0.1),
    qd0=(0.0, 0.0, 0.0),
    controllers=("pd", "ctc", "impedance", "smc", "open", "gravity"),
    description="joint set-point regulation (report section 4.1, Table 3)",
)

HOLD = Experiment(
    name="hold",
    reference=Hold(tuple(np.deg2rad([14.0, 5.0, -9.0]))),
    t_final=5.0,
    q0=tuple(np.deg2rad([14.0, 5.0, -9.0])),
    qd0=(0.0, 0.0, 0.0),
    controllers=("open", "gravity"),
    description="static holding at q0 = [14, 5, -9] deg (report sections 4.1.3 and 4.2.1)",
)

CIRCLE = Experiment(
    name="circle",
    reference=Circle(center=(1.5, 0.0), radius=0.5, omega=0.5, phi=0.0, elbow="down"),
    t_final=20.0,
    q0=None,
    qd0=(0.0, 0.0, 0.0),
    controllers=("pd", "ctc", "impedance", "smc"),
    description="end-effector circle tracking (report section 4.2, Table 4)",
)

def _press() -> Experiment:
    from .environment import Wall
    from .kinematics import ik

    arm = PlanarArm.seed()
    return Experiment(
        name="press",
        reference=Setpoint(tuple(ik(arm, 1.85, 0.0, 0.0))),
        t_final=3.0,
        q0=tuple(ik(arm, 1.7, 0.0, 0.0)),
        qd0=(0.0, 0.0, 0.0),
        controllers=("cartesian", "ctc"),
        description="press 5 cm into a wall at x = 1.8 m (stiffness 1e6 N/m; beyond the report)",
        environment=Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e6, damping=500.0),
    )


PRESS = _press()


def _paths() -> tuple[Experiment, Experiment]:
    from .trajectories import FigureEight, task_line

    fig8 = Experiment(
        name="figure8",
        reference=FigureEight(center=(1.5, 0.0), ax=0.4, ay=0.25, omega=2 * np.pi / 12.0,
                              phi=0.0),
        t_final=12.0, q0=None, qd0=None, controllers=("ctc", "smc", "osc"),
        description="a figure-eight (Lissajous 1:2) traced once in 12 s, starting at rest on "
                    "the path (beyond the report)")
    stretch = Experiment(
        name="stretch",
        reference=task_line((2.3, 0.0), (2.8, 0.0), 2.0, phi0=0.0),
        t_final=3.0, q0=None, qd0=None, controllers=("ctc", "osc"),
        description="a straight line to full reach (2.8 m), the stretched-arm singularity; "
                    "damped least squares near it (beyond the report)")
    return fig8, stretch


FIGURE8, STRETCH = _paths()

#: name -> experiment
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (SETPOINT, HOLD, CIRCLE, PRESS, FIGURE8,
                                                           STRETCH)}


def get(name: str) -> Experiment:
    """The experiment called ``name``.

    Examples
    --------
    >>> list(EXPERIMENTS)
    ['setpoint', 'hold', 'circle', 'press', 'figure8', 'stretch']
    >>> get("circle").t_final
    20.0
    >>> get("orbit")
    Traceback (most recent call last):
    ...
    planarm.errors.ConfigError: unknown experiment 'orbit'; expected one of setpoint, hold, ...
    """
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise ConfigError(f"unknown experiment {name!r}; expected one of "
                          f"{', '.join(EXPERIMENTS)}") from None
