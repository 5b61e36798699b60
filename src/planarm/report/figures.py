"""The report's figures, regenerated from our simulations (matplotlib, no pyplot)."""

from __future__ import annotations

import contextlib
import os
import re
from dataclasses import dataclass
from typing import Callable

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatterSciNotation

from .. import plotting
from ..kinematics import joint_positions
from ..model import PlanarArm
from ..plotting import _sub
from .printed import NAMES

__all__ = ["FigureSpec", "figure_specs", "save_figure", "STYLE"]

#: one style for every figure of the report
STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "lines.linewidth": 1.4,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "svg.hashsalt": "planarm",  # reproducible SVG ids
}


@dataclass(frozen=True)
class FigureSpec:
    """A figure of the report: an id (file stem), a caption and how to draw it."""

    id: str
    caption: str
    draw: Callable[[], Figure]
    section: str
    report_figure: str = ""


def save_figure(fig: Figure, out_dir: str, stem: str) -> tuple[str, str]:
    """Write ``stem.png`` (100 dpi) and ``stem.svg`` into ``out_dir``; returns their file
    names.

    The figure is laid out once: its layout engine (constrained layout for the report's
    figures) runs when the PNG is drawn, and the SVG reuses that layout (the engine is
    switched off for the second save and put back afterwards). Each file is written
    under a temporary name and renamed into place, so a failure leaves no half-written
    figure behind.
    """
    png, svg = f"{stem}.png", f"{stem}.svg"
    engine = fig.get_layout_engine()
    with matplotlib.rc_context(STYLE):
        with _replacing(os.path.join(out_dir, png)) as tmp:
            fig.savefig(tmp, dpi=100, format="png")
        if engine is not None:
            fig.set_layout_engine("none")
        try:
            with _replacing(os.path.join(out_dir, svg)) as tmp:
                fig.savefig(tmp, format="svg", metadata={"Date": None})
        finally:
            if engine is not None:
                fig.set_layout_engine(engine)
    return png, svg


@contextlib.contextmanager
def _replacing(path: str):
    """A temporary name beside ``path``, renamed to ``path`` when the block succeeds and
    removed when it fails."""
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


_SUP = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


class _LogFormatter(LogFormatterSciNotation):
    """matplotlib's log-axis labels (10⁻², 2×10⁻²) in Unicode instead of mathtext,
    which is parsed anew for every label drawn."""

    def __call__(self, x, pos=None):
        s = super().__call__(x, pos)
        m = re.fullmatch(r"\$\\mathdefault\{(.*)\}\$", s)
        if m is None:
            return s
        body = re.sub(r"\^\{(-?\d+)\}", lambda e: e.group(1).translate(_SUP), m.group(1))
        return body.replace(r"\times", "×")


def _log_y(ax) -> None:
    """A base-10 log scale on ``ax``'s y axis, with Unicode tick labels."""
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(_LogFormatter(10.0))
    ax.yaxis.set_minor_formatter(_LogFormatter(10.0))


def _new(figsize=(6.0, 3.4)) -> Figure:
    with matplotlib.rc_context(STYLE):
        return Figure(figsize=figsize, layout="constrained")


def _one_panel(plot, res, title, figsize=(6.0, 3.4)):
    """A drawing function: one axes filled by a :mod:`planarm.plotting` function."""
    def draw():
        fig = _new(figsize)
        ax = fig.subplots()
        with matplotlib.rc_context(STYLE):
            plot(res, ax)
        ax.set_title(title)
        return fig
    return draw


def _joints(res, title):
    return _one_panel(plotting.plot_joints, res, title)


def _torques(res, title):
    return _one_panel(plotting.plot_torques, res, title)


def _path(res, title):
    return _one_panel(plotting.plot_path, res, title, (4.6, 4.2))


def _pose(res, title):
    def draw():
        fig = _new((6.0, 4.2))
        axs = fig.subplots(2, 1, sharex=True)
        axs[0].plot(res.t, res.x[:, 0], label="x")
        axs[0].plot(res.t, res.x[:, 1], label="y")
        axs[0].plot(res.t, res.x_ref[:, 0], "k--", lw=0.8, label="initial x, y")
        axs[0].plot(res.t, res.x_ref[:, 1], "k--", lw=0.8)
        axs[0].set_ylabel("position [m]")
        axs[0].legend()
        axs[1].plot(res.t, np.rad2deg(res.x[:, 2]), label="φ")
        axs[1].plot(res.t, np.rad2deg(res.x_ref[:, 2]), "k--", lw=0.8, label="initial φ")
        axs[1].set_ylabel("orientation [deg]")
        axs[1].set_xlabel("time [s]")
        axs[1].legend()
        fig.suptitle(title)
        return fig
    return draw


def _arm_figure(arm: PlanarArm, q_deg=(30.0, 45.0, -15.0)):
    def draw():
        fig = _new((8.4, 4.0))
        ax1, ax2 = fig.subplots(1, 2)
        q = np.deg2rad(q_deg[:arm.n] if arm.n == 3 else np.full(arm.n, 20.0))
        pts = joint_positions(arm, q)
        ax1.plot(pts[:, 0], pts[:, 1], "-o", color="C0", lw=3, ms=6)
        ax1.plot(pts[0, 0], pts[0, 1], "ks", ms=9)
        for k in range(arm.n):
            mid = (pts[k] + pts[k + 1]) / 2
            ax1.annotate(f"a{_sub(k + 1)} = {arm.lengths[k]:g} m", mid,
                         textcoords="offset points", xytext=(6, -12), fontsize=8)
        ax1.annotate("end effector", pts[-1], textcoords="offset points", xytext=(6, 4),
                     fontsize=8)
        ax1.set_title("the arm at q = [" + ", ".join(f"{a:g}" for a in np.rad2deg(q))
                      + "] deg")
        ax1.set_xlabel("x [m]")
        ax1.set_ylabel("y [m]")
        ax1.set_aspect("equal", adjustable="datalim")
        ax1.annotate("", xy=(0.0, -0.6), xytext=(0.0, -0.1),
                     arrowprops={"arrowstyle": "->", "color": "gray"})
        ax1.text(0.05, -0.5, "g", color="gray")
        # reachable workspace: any orientation (annulus) and phi = 0 (sampled by IK)
        reach = arm.reach
        inner = max(0.0, 2 * arm.lengths.max() - reach)
        th = np.linspace(0, 2 * np.pi, 361)
        ax2.fill(reach * np.cos(th), reach * np.sin(th), color="C0", alpha=0.15,
                 label="reachable, any φ")
        if inner > 0:
            ax2.fill(inner * np.cos(th), inner * np.sin(th), color="white")
        if arm.n == 3:
            g = np.linspace(-reach, reach, 161)
            X, Y = np.meshgrid(g, g)
            # phi = 0: the wrist centre (x - a3, y) must lie in links 1-2's annulus
            a1, a2, a3 = arm.lengths
            rw = np.hypot(X - a3, Y)
            ok = (rw >= abs(a1 - a2) - 1e-12) & (rw <= a1 + a2 + 1e-12)
            ax2.contourf(X, Y, ok.astype(float), levels=[0.5, 1.5], colors=["C1"], alpha=0.35)
            ax2.plot([], [], "s", color="C1", alpha=0.5, label="reachable with φ = 0")
            circ = 1.5 + 0.5 * np.cos(th), 0.5 * np.sin(th)
            ax2.plot(*circ, "k--", lw=1, label="circle of Table 4")
        ax2.set_aspect("equal")
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("y [m]")
        ax2.set_title(f"workspace (reach {reach:g} m)")
        ax2.legend(loc="lower left", fontsize=7)
        return fig
    return draw


def _comparison_bars(study, experiment, metric, ylabel, title):
    def draw():
        fig = _new((6.0, 3.2))
        ax = fig.subplots()
        names = study.controllers(experiment)
        vals = []
        for c in names:
            m = study.get(experiment, c).metrics().to_dict()[metric]
            vals.append(np.mean(m) if isinstance(m, list) else m)
        ax.bar([NAMES.get(c, c) for c in names], vals, color=[f"C{i}" for i in range(len(names))])
        _log_y(ax)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.tick_params(axis="x", labelrotation=20)
        return fig
    return draw


def figure_specs(study) -> list[FigureSpec]:
    """Every figure of the report (and ours beyond it) for a study."""
    s = study
    specs = [FigureSpec("fig01_arm", "The 3-DOF planar arm (Table 2) and its reachable "
                        "workspace.", _arm_figure(s.arm), "arm", "Figure 1")]
    setpoint_figs = {"pd": ("Figure 2", "Figure 3"), "ctc": ("Figure 4", "Figure 5"),
                     "impedance": ("Figure 8", "Figure 9"), "smc": ("Figure 10", "Figure 11"),
                     "pdg": ("", ""), "pid": ("", "")}
    for c, (fj, ft) in setpoint_figs.items():
        res = s.get("setpoint", c)
        if res is None:
            continue
        nm = NAMES[c]
        specs.append(FigureSpec(f"setpoint_{c}_joints", f"Joint angles under {nm} (set point).",
                                _joints(res, f"joint angles, {nm}"), "setpoint", fj))
        specs.append(FigureSpec(f"setpoint_{c}_torques", f"Joint torques under {nm} (set point).",
                                _torques(res, f"joint torques, {nm}"), "setpoint", ft))
    for c, fig in (("open", "Figure 6"), ("gravity", "Figures 7 and 12")):
        res = s.get("hold", c)
        if res is not None:
            specs.append(FigureSpec(f"hold_{c}_joints", f"Joint angles under {NAMES[c]} "
                                    f"(holding q0 = [14, 5, -9] deg).",
                                    _joints(res, f"joint angles, {NAMES[c]}"), "hold", fig))
    res = s.get("hold", "gravity")
    if res is not None:
        specs.append(FigureSpec("hold_gravity_pose", "End-effector position and orientation "
                                "under gravity compensation.",
                                _pose(res, "end effector, gravity compensation"), "hold",
                                "Figure 13"))
    for c, fig in (("open", "Figure 14"), ("gravity", "Figure 15")):
        res = s.get("hold", c)
        if res is not None:
            specs.append(FigureSpec(f"hold_{c}_path", f"End-effector path under {NAMES[c]}.",
                                    _path(res, f"end-effector path, {NAMES[c]}"), "hold", fig))
    circle_figs = {"pd": "Figure 16", "ctc": "Figure 17", "impedance": "Figure 18",
                   "smc": "Figure 19", "pdg": "", "pid": ""}
    for c, fig in circle_figs.items():
        res = s.get("circle", c)
        if res is None:
            continue
        specs.append(FigureSpec(f"circle_{c}_path", f"End-effector circle tracking under "
                                f"{NAMES[c]}.", _path(res, f"circle tracking, {NAMES[c]}"),
                                "circle", fig))
    specs.append(FigureSpec("compare_setpoint_rms", "Mean joint RMS error on the set point, "
                            "per controller (log scale).",
                            _comparison_bars(s, "setpoint", "rms_joint", "mean RMS [rad]",
                                             "set point: joint RMS"), "comparison"))
    specs.append(FigureSpec("compare_circle_rms", "Task-space RMS error on the circle, per "
                            "controller (log scale).",
                            _comparison_bars(s, "circle", "rms_task", "RMS [m]",
                                             "circle: task-space RMS"), "comparison"))
    return specs
