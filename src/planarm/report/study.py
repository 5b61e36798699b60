"""The report's study: every experiment with the controllers it was run with."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

from .. import experiments
from ..model import PlanarArm
from ..result import Result

if TYPE_CHECKING:
    from .beyond import Beyond

__all__ = ["Study", "PLAN", "BEYOND", "run_study"]

#: (experiment, controller) pairs the report ran
PLAN = (
    [("setpoint", c) for c in ("pd", "ctc", "impedance", "smc", "open", "gravity")]
    + [("hold", c) for c in ("open", "gravity")]
    + [("circle", c) for c in ("pd", "ctc", "impedance", "smc")]
)
#: pairs beyond the report: the two controllers its readers ask for next
BEYOND = [("setpoint", "pdg"), ("setpoint", "pid"), ("circle", "pdg"), ("circle", "pid")]


@dataclass
class Study:
    """Results keyed by ``(experiment, controller)``, with the arm and method used.

    Examples
    --------
    >>> import planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> study = Study(arm, "rk45")
    >>> study.results[("setpoint", "pd")] = planarm.experiments.get("setpoint").run("pd", arm)
    >>> study.controllers("setpoint"), study.get("circle", "pd") is None
    (['pd'], True)
    """

    arm: PlanarArm
    method: str
    results: dict[tuple[str, str], Result] = field(default_factory=dict)
    gains: dict[str, Any] = field(default_factory=dict)
    extra: Beyond | None = None          # report.beyond.Beyond, when run

    def get(self, experiment: str, controller: str) -> Result | None:
        return self.results.get((experiment, controller))

    def controllers(self, experiment: str) -> list[str]:
        return [c for (e, c) in self.results if e == experiment]


def run_study(arm: PlanarArm | None = None, *, method: str = "rk45",
              control_dt: float = 1e-3, beyond: bool = True, interaction: bool = True,
              progress: Callable[[str], None] | None = None) -> Study:
    """Run every experiment x controller pair of :data:`PLAN` (and :data:`BEYOND`), and
    with ``interaction`` the runs of :mod:`planarm.report.beyond` (contact, task-space
    and adaptive control, new paths).

    ``progress`` is called with a label after each run.

    Examples
    --------
    The report's own pairs only (no runs beyond it):

    >>> from planarm.report import PLAN
    >>> study = run_study(beyond=False, interaction=False)
    >>> sorted(study.results) == sorted(PLAN), study.method
    (True, 'rk45')
    """
    arm = PlanarArm.seed() if arm is None else arm
    study = Study(arm=arm, method=method)
    opts: dict[str, Any] = {"method": method}
    if method == "rk4":
        opts["control_dt"] = control_dt
    for exp_name, ctrl in PLAN + (BEYOND if beyond else []):
        res = experiments.get(exp_name).run(ctrl, arm, **opts)
        study.results[(exp_name, ctrl)] = res
        if progress is not None:
            progress(f"{exp_name}/{ctrl}")
    if interaction:
        from .beyond import run_beyond

        study.extra = run_beyond(arm, method=method, progress=progress)
    return study
