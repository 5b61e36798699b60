"""Figures of results. Every function returns a matplotlib ``Figure`` built without
pyplot, so nothing is shown, nothing blocks, and it works under Agg."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_result", "plot_joints", "plot_torques", "plot_path"]


def _fig(figsize):
    return Figure(figsize=figsize, layout="constrained")


def plot_joints(result, ax, *, deg: bool = False):
    """Joint angles (solid) against the reference (dashed) on ``ax``."""
    scale = 180.0 / np.pi if deg else 1.0
    for i in range(result.n):
        line, = ax.plot(result.t, result.q[:, i] * scale, label=f"$q_{i + 1}$")
        ax.plot(result.t, result.q_ref[:, i] * scale, "--", color=line.get_color(),
                label=f"$q_{{{i + 1},ref}}$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [deg]" if deg else "joint angle [rad]")
    ax.legend(ncol=2, fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_torques(result, ax):
    """Applied joint torques on ``ax``."""
    for i in range(result.n):
        ax.plot(result.t, result.tau[:, i], label=rf"$\tau_{i + 1}$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N m]")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_path(result, ax):
    """End-effector path (solid) against its reference (dashed), equal axes."""
    ax.plot(result.x_ref[:, 0], result.x_ref[:, 1], "k--", label="reference")
    ax.plot(result.x[:, 0], result.x[:, 1], label="actual")
    ax.plot(result.x[0, 0], result.x[0, 1], "o", color="C1", label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_result(result, *, deg: bool = False, figsize=(12, 3.8)) -> Figure:
    """Three panels: joint angles vs reference, torques, end-effector path."""
    fig = _fig(figsize)
    axs = fig.subplots(1, 3)
    plot_joints(result, axs[0], deg=deg)
    plot_torques(result, axs[1])
    plot_path(result, axs[2])
    title = result.controller.get("controller", "")
    if result.experiment:
        title = f"{result.experiment}: {title}"
    fig.suptitle(title)
    return fig
