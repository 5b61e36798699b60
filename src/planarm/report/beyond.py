"""The report page's "beyond the report" section: interaction, task-space and adaptive
control, richer paths, the report's controllers on realistic actuators and sensors
(:mod:`.actuators`), and LQR / time-varying LQR against them (:mod:`.linear`), each run
here and drawn from its own results."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .. import experiments
from ..model import PlanarArm
from ..uncertainty import Variation
from .figures import FigureSpec, _log_y, _new
from .tables import Table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..result import Result
    from .actuators import ActuatorStudy
    from .linear import Linear

__all__ = ["Beyond", "run_beyond", "beyond_figures", "beyond_tables", "STIFFNESSES",
           "PAYLOAD"]

#: Cartesian stiffnesses of the press study [N/m]
STIFFNESSES = (250.0, 500.0, 1000.0, 2000.0, 4000.0)
#: the unknown payload of the adaptive study [kg]
PAYLOAD = 1.0


@dataclass
class Beyond:
    """Results of the beyond-the-report runs, keyed by a label."""

    results: dict[tuple[str, str], Result] = field(default_factory=dict)
    press_depth: float = 0.05
    #: the actuator and sensor study (:class:`.actuators.ActuatorStudy`), when run
    actuators: ActuatorStudy | None = None
    #: the linear-control study (:class:`.linear.Linear`), when run
    linear: Linear | None = None

    def get(self, key: tuple[str, str]) -> Result | None:
        return self.results.get(key)

    def _run(self, key: tuple[str, str]) -> Result:
        """The run ``key``, which :func:`run_beyond` made."""
        r = self.results.get(key)
        assert r is not None, f"no beyond-the-report run {key}"
        return r


def _force(r: Result) -> NDArray[np.float64]:
    """The contact force of a run in an environment (the press runs)."""
    assert r.force is not None, "a run without an environment has no contact force"
    return r.force


def run_beyond(arm: PlanarArm | None = None, *, method: str = "rk45",
               progress: Callable[[str], object] | None = None) -> Beyond:
    """Run the interaction, task-space, adaptive and path experiments."""
    import warnings

    from ..errors import SingularityWarning

    arm = PlanarArm.seed() if arm is None else arm
    b = Beyond()
    opts: dict[str, Any] = {"method": method}
    if method == "rk4":
        opts["control_dt"] = 1e-3
    tick = progress or (lambda label: None)
    press = experiments.get("press")
    for kx in STIFFNESSES:
        b.results[("press", f"cartesian kx={kx:g}")] = press.run(
            "cartesian", arm, gains={"kx": kx, "dx": 2.0 * np.sqrt(kx * 2.0)}, **opts)
        tick(f"press kx={kx:g}")
    b.results[("press", "ctc")] = press.run("ctc", arm, **opts)
    tick("press ctc")
    circle = experiments.get("circle")
    v = Variation(payload=PAYLOAD)
    for c in ("ctc", "adaptive"):
        b.results[("payload", c)] = circle.run(c, arm, variation=v, **opts)
        tick(f"payload {c}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)   # reported in the table
        for exp in ("figure8", "stretch"):
            for c in ("ctc", "osc"):
                b.results[(exp, c)] = experiments.get(exp).run(c, arm, **opts)
                tick(f"{exp} {c}")
    from .actuators import run_actuators

    b.actuators = run_actuators(arm)      # digital control (rk4) whatever ``method``
    tick("actuators and sensors")
    from .linear import run_linear

    b.linear = run_linear(arm)            # likewise
    tick("LQR and TVLQR")
    return b


def ahead_kernels() -> list[Any]:
    """The compiled functions (:class:`planarm._kernels.fn.Fn`) of :func:`run_beyond`'s
    rk45 runs that the report's own runs do not run, in the order it first needs them:
    ``planarm reproduce`` has them compiled ahead, on a cold cache, by a child process
    while the report's runs go on, and then the rk4 loop. What the digital-control
    studies add (the plant's RK4 steps, the actuator models, the linear laws) is
    compiled by the process that runs them, while that child compiles the loop
    (:func:`planarm.simulate_batch` compiles every call's functions before it waits
    for the loop): in the child too, they would hold the loop back (about 4 s of CPU)."""
    from .._kernels import sim
    from ..controllers import CONTROLLERS

    def law(name: str) -> Any:
        return CONTROLLERS[name].kernel()

    return [law("cartesian"), sim.CONTACT, law("adaptive"),
            experiments.get("figure8").reference.kernel, law("osc"),
            experiments.get("stretch").reference.kernel]


def _press_force(b: Beyond) -> Callable[[], Figure]:
    def draw() -> Figure:
        fig = _new((9.6, 3.4))
        ax1, ax2 = fig.subplots(1, 2)
        finals = []
        for kx in STIFFNESSES:
            r = b._run(("press", f"cartesian kx={kx:g}"))
            f = np.hypot(_force(r)[:, 0], _force(r)[:, 1])
            ax1.plot(r.t, f, label=f"impedance, Kₓ = {kx:g} N/m")
            finals.append(f[-1])
        r = b._run(("press", "ctc"))
        ax1.plot(r.t, np.hypot(_force(r)[:, 0], _force(r)[:, 1]), "k--",
                 label="computed torque")
        ax1.set_xlabel("time [s]")
        ax1.set_ylabel("contact force |F| [N]")
        ax1.legend(fontsize=7)
        k = np.array(STIFFNESSES)
        ax2.plot(k, finals, "o", label="simulated, at t = 3 s")
        ax2.plot(k, k * b.press_depth, "-", lw=1, label="Kₓ · 5 cm")
        ax2.set_xlabel("Cartesian stiffness Kₓ [N/m]")
        ax2.set_ylabel("static force [N]")
        ax2.legend(fontsize=8)
        fig.suptitle("pressing 5 cm into a wall (stiffness 1e6 N/m)")
        return fig
    return draw


def _adaptive(b: Beyond) -> Callable[[], Figure]:
    def draw() -> Figure:
        fig = _new((9.6, 3.4))
        ax1, ax2 = fig.subplots(1, 2)
        for c, label in (("ctc", "computed torque"), ("adaptive", "adaptive (Slotine-Li)")):
            r = b._run(("payload", c))
            e = np.linalg.norm(r.x[:, :2] - r.x_ref[:, :2], axis=1)
            ax1.plot(r.t, np.maximum(e, 1e-12), label=label)
        _log_y(ax1)
        ax1.set_xlabel("time [s]")
        ax1.set_ylabel("end-effector error [m]")
        ax1.set_title(f"circle with an unknown {PAYLOAD:g} kg payload")
        ax1.legend(fontsize=8)
        r = b._run(("payload", "adaptive"))
        theta = r.theta
        assert theta is not None, "the adaptive run records its estimates"
        for j, name in enumerate(("m₃", "m₃r₃", "I₃ + m₃r₃²")):
            ax2.plot(r.t, theta[:, 6 + j], label=name)
        ax2.set_xlabel("time [s]")
        ax2.set_ylabel("estimate")
        ax2.set_title("link-3 parameter estimates")
        ax2.legend(fontsize=8)
        return fig
    return draw


def _paths(b: Beyond) -> Callable[[], Figure]:
    def draw() -> Figure:
        fig = _new((9.6, 3.6))
        axs = fig.subplots(1, 2)
        for ax, exp, title in ((axs[0], "figure8", "figure-eight"),
                               (axs[1], "stretch", "line to full reach (singular)")):
            ref = b._run((exp, "ctc"))
            ax.plot(ref.x_ref[:, 0], ref.x_ref[:, 1], "k--", label="reference")
            for c in ("ctc", "osc"):
                r = b._run((exp, c))
                ax.plot(r.x[:, 0], r.x[:, 1], label={"ctc": "computed torque",
                                                     "osc": "operational space"}[c])
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            ax.set_title(title)
            ax.set_aspect("equal", adjustable="datalim")
            ax.legend(fontsize=7)
        return fig
    return draw


def beyond_figures(b: Beyond) -> list[FigureSpec]:
    from .actuators import actuator_figure
    from .linear import linear_figures

    extra: list[FigureSpec] = ([] if b.actuators is None else [actuator_figure(b.actuators)]) + (
        [] if b.linear is None else linear_figures(b.linear))
    return [
        FigureSpec("beyond_press", "Cartesian impedance pressing into a wall: the contact "
                   "force over time for five stiffnesses and computed torque (left), the "
                   "static force against K_x times the commanded 5 cm (right).",
                   _press_force(b), "beyond"),
        FigureSpec("beyond_adaptive", "Adaptive computed torque against computed torque "
                   "with an unknown payload on the report's circle, and the estimates.",
                   _adaptive(b), "beyond"),
        FigureSpec("beyond_paths", "A figure-eight and a line through the stretched-arm "
                   "singularity under computed torque and operational-space control.",
                   _paths(b), "beyond"),
    ] + extra


def beyond_tables(b: Beyond) -> list[Table]:
    rows: list[list[Any]] = []   # [label, K_x depth, force, relative difference]
    for kx in STIFFNESSES:
        r = b._run(("press", f"cartesian kx={kx:g}"))
        f = float(np.hypot(*_force(r)[-1]))
        rows.append([f"impedance K_x = {kx:g} N/m", kx * b.press_depth, f,
                     f / (kx * b.press_depth) - 1.0])
    r = b._run(("press", "ctc"))
    rows.append(["computed torque", None, float(np.hypot(*_force(r)[-1])), None])
    press = Table("beyond_press", "Pressing 5 cm into a wall: static force [N]",
                  ["controller", "K_x · 5 cm", "planarm", "relative difference"], rows,
                  digits=4, sig=True)
    worst = max(abs(row[3]) for row in rows if row[3] is not None)
    press.verdict = (
        f"Cartesian impedance presses with K_x times the commanded penetration to within "
        f"{100 * worst:.2f} % (the wall's own compliance, 1e6 N/m in series, takes the rest). "
        f"Computed torque, which knows nothing of the wall, ends at "
        f"{rows[-1][2]:.3g} N: it is a position controller, and the force it applies is "
        f"whatever its joint errors make it.")
    rows2: list[list[Any]] = []   # [label, RMS, max, final, peak torque]
    for key, label in ((("payload", "ctc"), f"circle, {PAYLOAD:g} kg payload: computed torque"),
                       (("payload", "adaptive"), f"circle, {PAYLOAD:g} kg payload: adaptive"),
                       (("figure8", "ctc"), "figure-eight: computed torque"),
                       (("figure8", "osc"), "figure-eight: operational space"),
                       (("stretch", "ctc"), "line to full reach: computed torque"),
                       (("stretch", "osc"), "line to full reach: operational space")):
        r = b._run(key)
        m = r.metrics()
        rows2.append([label, m.rms_task, m.max_task, m.final_task, max(m.peak_torque)])
    tracking = Table("beyond_tracking", "Task-space tracking beyond the report",
                     ["run", "RMS [m]", "max [m]", "final [m]", "peak |τ| [N m]"], rows2,
                     digits=4, sig=True)
    a, c = rows2[1], rows2[0]
    tracking.verdict = (
        f"With an unknown {PAYLOAD:g} kg payload, computed torque with the report's gains "
        f"ends {c[3]:.3g} m off the circle; the adaptive law ends {a[3]:.2g} m off "
        f"({'better' if a[3] < c[3] else 'not better'}). Through the singularity both laws "
        f"finish; their errors are in the table.")
    from .actuators import actuator_table
    from .linear import linear_tables

    return ([press, tracking] + ([] if b.actuators is None else [actuator_table(b.actuators)])
            + ([] if b.linear is None else linear_tables(b.linear)))
