"""The report page's linear-control study for its "beyond the report" section: LQR
and time-varying LQR against PD and computed torque on the report's set point and
circle, and their region of attraction (a sweep over initial states).

Every number is computed here: :func:`run_linear` runs the laws (digital control at
1 kHz, the batched loop for the sweep), :func:`linear_figures` and
:func:`linear_tables` return the figure specs and tables in the form
:mod:`planarm.report.beyond` uses.

Examples
--------
>>> from planarm.report.linear import run_linear, linear_tables, linear_figures
>>> s = run_linear(grid=3)
>>> [t.id for t in linear_tables(s)]
['beyond_linear', 'beyond_linear_roa']
>>> [f.id for f in linear_figures(s)]
['beyond_linear', 'beyond_linear_roa']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .. import experiments
from ..model import PlanarArm
from .figures import FigureSpec, _log_y, _new
from .tables import Table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..result import Result

__all__ = ["Linear", "run_linear", "linear_figures", "linear_tables", "ROA_LIMIT",
           "ROA_TOL", "SETPOINT_LAWS", "CIRCLE_LAWS", "ROA_LAWS"]

#: the laws compared on the set point and on the circle (lqr needs a set point)
SETPOINT_LAWS = ("pd", "ctc", "lqr")
CIRCLE_LAWS = ("pd", "ctc", "tvlqr")
#: the laws of the region-of-attraction sweep
ROA_LAWS = ("pdg", "ctc", "lqr")
#: actuator limits of the sweep [N m]
ROA_LIMIT = (100.0, 50.0, 20.0)
#: a start has converged when every joint ends within this of the set point [rad]
ROA_TOL = 1e-3
_NAMES = {"pd": "PD", "pdg": "PD + gravity", "ctc": "computed torque", "lqr": "LQR",
          "tvlqr": "TVLQR"}


@dataclass
class Linear:
    """Results of :func:`run_linear`: runs keyed by (experiment, law), and the
    sweep's offsets (G,) [rad] and convergence maps {law: (G, G) bool} (rows: the
    offset of q2, columns: of q1), without and with torque limits."""

    results: dict[tuple[str, str], Result] = field(default_factory=dict)
    offsets: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    converged: dict[str, NDArray[np.bool_]] = field(default_factory=dict)
    converged_limited: dict[str, NDArray[np.bool_]] = field(default_factory=dict)
    roa_time: float = 0.0


def run_linear(arm: PlanarArm | None = None, *, grid: int = 11, roa_time: float = 10.0,
               progress: Callable[[str], object] | None = None) -> Linear:
    """Run the set point and the circle under PD, computed torque, LQR / TVLQR, and
    the region-of-attraction sweep: ``grid`` x ``grid`` starts ``q_r + (d1, d2, 0)``
    with ``d1, d2`` in [-pi, pi] rad, ``roa_time`` [s] each, without and with the
    torque limits :data:`ROA_LIMIT`, in one batched call per law and limit."""
    from .. import _validate as v
    from .. import controllers
    from ..reference import Setpoint
    from ..simulate import simulate_batch

    arm = PlanarArm.seed() if arm is None else v.check_arm(arm)
    grid = v.integer("grid", grid, minimum=2)
    roa_time = v.finite_scalar("roa_time", roa_time, positive=True)
    tick = progress or (lambda label: None)
    s = Linear(roa_time=roa_time)
    opts: dict[str, Any] = {"method": "rk4", "control_dt": 1e-3}
    sp, circle = experiments.get("setpoint"), experiments.get("circle")
    for name in SETPOINT_LAWS:
        s.results[("setpoint", name)] = sp.run(name, arm, **opts)
        tick(f"setpoint {name}")
    for name in CIRCLE_LAWS:
        s.results[("circle", name)] = circle.run(name, arm, **opts)
        tick(f"circle {name}")
    setpoint = sp.reference
    assert isinstance(setpoint, Setpoint), type(setpoint)   # the report's set point
    q_r = np.asarray(setpoint.q_d, dtype=float)
    d = np.linspace(-np.pi, np.pi, grid)
    D1, D2 = np.meshgrid(d, d)
    q0 = q_r + np.column_stack([D1.ravel(), D2.ravel(), np.zeros(D1.size)])
    s.offsets = d
    for name in ROA_LAWS:
        law = controllers.make(name, arm)
        for limit, out in ((None, s.converged), (list(ROA_LIMIT), s.converged_limited)):
            br = simulate_batch(arm, [law] * len(q0), sp.reference, roa_time, q0=q0,
                                torque_limit=limit)
            ok = (np.all(np.abs(br.metrics["final_joint"]) < ROA_TOL, axis=1)
                  & (br.status == 0))
            out[name] = ok.reshape(D1.shape)
        tick(f"region of attraction {name}")
    return s


def _compare(s: Linear) -> Callable[[], Figure]:
    def draw() -> Figure:
        fig = _new((9.6, 3.4))
        ax1, ax2 = fig.subplots(1, 2)
        for name in SETPOINT_LAWS:
            r = s.results[("setpoint", name)]
            e = np.linalg.norm(r.q - r.q_ref, axis=1)
            ax1.plot(r.t, np.maximum(e, 1e-9), label=_NAMES[name])
        _log_y(ax1)
        ax1.set_xlabel("time [s]")
        ax1.set_ylabel("joint error |q - q_r| [rad]")
        ax1.set_title("set point")
        ax1.legend(fontsize=8)
        for name in CIRCLE_LAWS:
            r = s.results[("circle", name)]
            e = np.linalg.norm(r.x[:, :2] - r.x_ref[:, :2], axis=1)
            ax2.plot(r.t, np.maximum(e, 1e-9), label=_NAMES[name])
        _log_y(ax2)
        ax2.set_xlabel("time [s]")
        ax2.set_ylabel("end-effector error [m]")
        ax2.set_title("circle")
        ax2.legend(fontsize=8)
        return fig
    return draw


def _roa(s: Linear) -> Callable[[], Figure]:
    def draw() -> Figure:
        fig = _new((9.6, 3.4))
        axs = fig.subplots(1, len(ROA_LAWS), sharey=True)
        d = s.offsets
        for ax, name in zip(axs, ROA_LAWS):
            ok = s.converged_limited[name]
            ax.pcolormesh(d, d, ok.astype(float), cmap="RdYlGn", vmin=0.0, vmax=1.0,
                          shading="nearest")
            ax.set_title(f"{_NAMES[name]}: {100 * ok.mean():.0f} %")
            ax.set_xlabel("offset of q1 [rad]")
        axs[0].set_ylabel("offset of q2 [rad]")
        fig.suptitle(f"starts that converge (green) with torque limits "
                     f"{', '.join(f'{x:g}' for x in ROA_LIMIT)} N m")
        return fig
    return draw


def linear_figures(s: Linear) -> list[FigureSpec]:
    """The figure specs of the linear-control study (section ``"beyond"``)."""
    return [
        FigureSpec("beyond_linear", "LQR and time-varying LQR against PD and computed "
                   "torque: the joint error on the report's set point (left) and the "
                   "end-effector error on its circle (right), digital control at 1 kHz.",
                   _compare(s), "beyond"),
        FigureSpec("beyond_linear_roa", "Region of attraction of the set point with "
                   "torque limits: which starts q_r + (d1, d2, 0) converge to within "
                   f"{ROA_TOL:g} rad in {s.roa_time:g} s under PD + gravity, computed "
                   "torque and LQR.", _roa(s), "beyond"),
    ]


def linear_tables(s: Linear) -> list[Table]:
    """The tables of the linear-control study, each with its verdict."""
    rows: list[list[Any]] = []   # [label, task RMS, final max |e|, peak |tau|]
    for exp, laws in (("setpoint", SETPOINT_LAWS), ("circle", CIRCLE_LAWS)):
        for name in laws:
            m = s.results[(exp, name)].metrics()
            rows.append([f"{exp}: {_NAMES[name]}", m.rms_task, float(max(m.final_joint)),
                         float(max(m.peak_torque))])
    lin = Table("beyond_linear", "LQR and TVLQR against PD and computed torque "
                "(rk4, 1 kHz, exact model)",
                ["run", "task RMS [m]", "final max |e| [rad]", "peak |τ| [N m]"], rows,
                digits=4, sig=True)
    by = {r[0]: r for r in rows}
    lq, ct = by["setpoint: LQR"], by["setpoint: computed torque"]
    tv, ctc_c, pd_c = by["circle: TVLQR"], by["circle: computed torque"], by["circle: PD"]
    lin.verdict = (
        f"On the set point the LQR ends within {lq[2]:.2g} rad with a peak torque of "
        f"{lq[3]:.4g} N m against computed torque's {ct[3]:.4g} N m "
        f"({ct[3] / lq[3]:.3g} times less). On the circle TVLQR's task RMS error is "
        f"{tv[1]:.3g} m: {pd_c[1] / tv[1]:.3g} times better than PD's and "
        f"{tv[1] / ctc_c[1]:.3g} times computed torque's, at a peak torque of "
        f"{tv[3]:.4g} N m against computed torque's {ctc_c[3]:.4g} N m.")
    roa_rows: list[list[Any]] = []   # [law, converged %, converged % with limits]
    for name in ROA_LAWS:
        roa_rows.append([_NAMES[name], 100.0 * float(s.converged[name].mean()),
                         100.0 * float(s.converged_limited[name].mean())])
    g = len(s.offsets)
    roa = Table("beyond_linear_roa", f"Region of attraction: converged starts [%] of "
                f"{g} x {g} offsets of q1, q2 in [-π, π] rad ({s.roa_time:g} s)",
                ["law", "no torque limit", f"limits {', '.join(f'{x:g}' for x in ROA_LIMIT)}"
                 " N m"], roa_rows, digits=3, sig=True)
    r = {row[0]: row for row in roa_rows}
    roa.verdict = (
        f"Without limits PD + gravity, computed torque and LQR converge from "
        f"{r['PD + gravity'][1]:.3g} %, {r['computed torque'][1]:.3g} % and "
        f"{r['LQR'][1]:.3g} % of the starts; with the limits from "
        f"{r['PD + gravity'][2]:.3g} %, {r['computed torque'][2]:.3g} % and "
        f"{r['LQR'][2]:.3g} %: computed torque asks for M(q) times its gains times the "
        f"error and saturates, the LQR spends torque sparingly by design.")
    return [lin, roa]
