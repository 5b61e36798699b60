"""The report page's actuator study: how far real motors, gears and sensors move the
report's controllers from their ideal circle.

Every controller of :data:`CONTROLLERS` (the report's gains, designed on the nominal
arm, which knows nothing of the actuators) tracks the report's circle (Table 4,
20 s) under digital control at 1 kHz, once on the ideal plant and once per option
of :data:`OPTIONS` (one :class:`planarm.uncertainty.Variation` each, see
``docs/actuators.md``), all in one :func:`planarm.simulate_batch` call. The table
gives each run's task-space RMS error and its ratio to the ideal run's; the figure
draws the ratios.

Reproduce the table of ``docs/actuators.md`` with::

    python -m planarm.report.actuators
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import experiments
from ..controllers import make
from ..model import PlanarArm
from ..uncertainty import Variation
from .figures import FigureSpec, _log_x, _new
from .tables import Cell, Table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..controllers import Controller

__all__ = ["CONTROLLERS", "OPTIONS", "ActuatorStudy", "run_actuators", "actuator_table",
           "actuator_figure", "CONTROL_DT"]

#: the report's controllers compared (short names of planarm.controllers.make)
CONTROLLERS = ("pd", "ctc", "smc")
#: the digital controller's period [s]
CONTROL_DT = 1e-3
#: a harmonic-drive-like gear of the three joints
_N = 100.0

#: one row of :data:`OPTIONS`: option, value as shown, short label, Variation fields
Option = tuple[str, str, str, dict[str, Any]]

#: (option, value as shown, short label of the figure, Variation fields): one change
#: from the ideal plant per row, then all of them at once (a geared arm with its motors,
#: encoders and drive electronics)
OPTIONS: tuple[Option, ...] = (
    ("armature", "N = 100, J_m = 1e-5 kg m²", "J_m = 1e-5",
     {"gear_ratio": _N, "rotor_inertia": 1e-5}),
    ("armature", "N = 100, J_m = 5e-5 kg m²", "J_m = 5e-5",
     {"gear_ratio": _N, "rotor_inertia": 5e-5}),
    ("current limit", "N = 100, K_t = 0.1 N m/A, I_max = 6, 3, 1 A (60, 30, 10 N m)",
     "60/30/10 N m",
     {"gear_ratio": _N, "torque_constant": 0.1, "current_limit": [6.0, 3.0, 1.0]}),
    ("motor friction", "N = 100, b_m = 1e-4 N m s/rad, f_m = 0.01 N m", "N = 100",
     {"gear_ratio": _N, "motor_viscous": 1e-4, "motor_coulomb": 0.01}),
    ("encoder", "1024 counts/rev, direct drive (N = 1)", "1024",
     {"encoder_counts": 1024}),
    ("encoder", "4096 counts/rev, direct drive (N = 1)", "4096",
     {"encoder_counts": 4096}),
    ("delay", "1 tick (1 ms)", "1 ms", {"delay": 1}),
    ("delay", "5 ticks (5 ms)", "5 ms", {"delay": 5}),
    ("velocity filter", "100 Hz", "100 Hz", {"velocity_cutoff": 100.0}),
    ("velocity filter", "20 Hz", "20 Hz", {"velocity_cutoff": 20.0}),
    ("all of them", "the first row of each, the encoder's 4096 counts on the motor "
     "(N = 100)", "realistic",
     {"gear_ratio": _N, "rotor_inertia": 1e-5, "torque_constant": 0.1,
      "current_limit": [6.0, 3.0, 1.0], "motor_viscous": 1e-4, "motor_coulomb": 0.01,
      "encoder_counts": 4096, "delay": 1, "velocity_cutoff": 100.0}),
)


@dataclass
class ActuatorStudy:
    """Task-space RMS errors [m] of the circle: ``ideal[c]`` per controller and
    ``rms[(i, c)]`` for option ``OPTIONS[i]`` (NaN where the run diverged)."""

    controllers: tuple[str, ...]
    options: tuple[Option, ...]
    ideal: dict[str, float] = field(default_factory=dict)
    rms: dict[tuple[int, str], float] = field(default_factory=dict)

    def ratio(self, i: int, c: str) -> float:
        """RMS of option ``i`` over the ideal RMS of controller ``c``."""
        return self.rms[(i, c)] / self.ideal[c]


def run_actuators(arm: PlanarArm | None = None, *, controllers: Sequence[str] = CONTROLLERS,
                  options: Sequence[Option] = OPTIONS,
                  t_final: float | None = None) -> ActuatorStudy:
    """Run the study: every controller on the ideal plant and under every option.

    Parameters
    ----------
    arm : PlanarArm, optional
        The nominal arm (default the report's); the controllers' model.
    controllers : sequence of str
        Short names for :func:`planarm.controllers.make` (the report's gains).
    options : sequence of (str, str, str, dict)
        Rows of :data:`OPTIONS`: option, value as shown, short label, Variation fields.
    t_final : float, optional
        Duration [s] (default the circle's, 20 s).

    Returns
    -------
    ActuatorStudy
    """
    from ..simulate import simulate_batch

    arm = PlanarArm.seed() if arm is None else arm
    circle = experiments.get("circle")
    T = circle.t_final if t_final is None else t_final
    variations = [Variation()] + [Variation(**fields) for *_, fields in options]
    study = ActuatorStudy(tuple(controllers), tuple(options))
    ctrls: list[Controller] = []
    vs: list[Variation] = []
    keys: list[tuple[int, str]] = []
    for c in controllers:
        ctrl = make(c, arm)
        for i, v in enumerate(variations):
            ctrls.append(ctrl)
            vs.append(v)
            keys.append((i - 1, c))
    br = simulate_batch(arm, ctrls, circle.reference, T, variations=vs, q0=circle.q0,
                        control_dt=CONTROL_DT)
    for (i, c), rms in zip(keys, br.metrics["rms_task"]):
        if i < 0:
            study.ideal[c] = float(rms)
        else:
            study.rms[(i, c)] = float(rms)
    return study


def actuator_table(study: ActuatorStudy) -> Table:
    """Option, value, then per controller the RMS [m] and its ratio to the ideal run."""
    from .printed import NAMES

    names = [NAMES.get(c, c) for c in study.controllers]
    columns = ["option", "value"]
    for name in names:
        columns += [f"{name} RMS [m]", f"{name} / ideal"]
    rows: list[list[Cell]] = [
        ["ideal", "—"] + [x for c in study.controllers for x in (study.ideal[c], 1.0)]]
    for i, (option, value, *_) in enumerate(study.options):
        rows.append([option, value] + [x for c in study.controllers
                                       for x in (study.rms[(i, c)], study.ratio(i, c))])
    t = Table("beyond_actuators", "Actuators and sensors: task-space RMS error on the "
              "report's circle (digital control at 1 kHz)", columns, rows, digits=3,
              sig=True)
    single = range(len(study.options) - 1) if study.options[-1][0] == "all of them" \
        else range(len(study.options))
    parts: list[str] = []
    for c in study.controllers:
        worst = max(single, key=lambda i: _finite(abs(math.log(study.ratio(i, c)))))
        r = study.ratio(worst, c)
        parts.append(f"{NAMES.get(c, c)} {_times(r)} under the {study.options[worst][0]} "
                     f"({study.options[worst][2]})")
    t.verdict = (
        "The largest single change of each controller's circle RMS: " + "; ".join(parts)
        + ". The controllers keep the report's gains and their model of the nominal arm, "
        "which knows nothing of the actuators. Ratios below 1 are the sampled sliding "
        "mode's: its error at 1 kHz comes from its switching between ticks (far above its "
        "continuous-time error), and an option that changes the switching moves that "
        "error either way; they do not make it a better controller.")
    return t


def _finite(x: float) -> float:
    return math.inf if math.isnan(x) else x


def _times(r: float) -> str:
    return "diverges" if math.isnan(r) else f"moves to {r:.3g} times its ideal RMS"


def actuator_figure(study: ActuatorStudy) -> FigureSpec:
    """The ratios to the ideal RMS per option and controller, on a log axis."""

    def draw() -> Figure:
        from .printed import NAMES

        fig = _new((6.0, 4.2))
        ax = fig.subplots()
        k = len(study.options)
        y = np.arange(k)
        for j, (c, marker) in enumerate(zip(study.controllers, "osD^v<>")):
            r = np.array([study.ratio(i, c) for i in range(k)])
            ax.plot(r, y + 0.15 * (j - (len(study.controllers) - 1) / 2), marker,
                    ls="none", label=NAMES.get(c, c))
        _log_x(ax)
        ax.axvline(1.0, color="k", lw=0.8)
        ax.set_yticks(y, [f"{o} ({short})" for o, _, short, _ in study.options])
        ax.invert_yaxis()
        ax.grid(True, axis="x", which="major", alpha=0.3)
        ax.set_xlabel("task RMS / ideal task RMS")
        fig.legend(loc="outside upper center", ncols=len(study.controllers))
        return fig

    return FigureSpec("beyond_actuators", "How far each actuator and sensor option moves "
                      "the report's controllers from their ideal circle: task-space RMS "
                      "error over the ideal run's (log scale; 1 = no change).", draw, "beyond")


def markdown(study: ActuatorStudy) -> str:
    """The table as Markdown (what ``docs/actuators.md`` shows)."""
    t = actuator_table(study)
    lines = ["| " + " | ".join(t.columns) + " |", "|" + "---|" * len(t.columns)]
    lines += ["| " + " | ".join(t.fmt(v) for v in row) + " |" for row in t.rows]
    return "\n".join(lines)


if __name__ == "__main__":   # pragma: no cover - the docs' command
    print(markdown(run_actuators()))
