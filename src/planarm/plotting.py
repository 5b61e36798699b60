"""Figures of results. Every function returns a matplotlib ``Figure`` built without
pyplot, so nothing is shown, nothing blocks, and it works under Agg."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_result", "plot_joints", "plot_torques", "plot_path", "plot_force"]


_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _sub(k: int) -> str:
    """``k`` as Unicode subscript digits: 12 -> '₁₂' (labels without mathtext)."""
    return str(k).translate(_SUB)


def _fig(figsize):
    return Figure(figsize=figsize, layout="constrained")


def plot_joints(result, ax, *, deg: bool = False):
    """Joint angles (solid) against the reference (dashed) on ``ax``.

    Examples
    --------
    >>> import planarm
    >>> from matplotlib.figure import Figure
    >>> res = planarm.experiments.get("setpoint").run("pd")
    >>> ax = Figure().subplots()
    >>> plot_joints(res, ax, deg=True)
    >>> len(ax.lines), ax.get_ylabel()         # three joints and their references
    (6, 'joint angle [deg]')
    """
    scale = 180.0 / np.pi if deg else 1.0
    for i in range(result.n):
        line, = ax.plot(result.t, result.q[:, i] * scale, label=f"q{_sub(i + 1)}")
        ax.plot(result.t, result.q_ref[:, i] * scale, "--", color=line.get_color(),
                label=f"q{_sub(i + 1)},ref")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle [deg]" if deg else "joint angle [rad]")
    ax.legend(ncol=2, fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_torques(result, ax):
    """Applied joint torques on ``ax``.

    Examples
    --------
    >>> import planarm
    >>> from matplotlib.figure import Figure
    >>> res = planarm.experiments.get("setpoint").run("pd")
    >>> ax = Figure().subplots()
    >>> plot_torques(res, ax)
    >>> [line.get_label() for line in ax.lines]
    ['τ₁', 'τ₂', 'τ₃']
    """
    for i in range(result.n):
        ax.plot(result.t, result.tau[:, i], label=f"τ{_sub(i + 1)}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N m]")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_path(result, ax):
    """End-effector path (solid) against its reference (dashed), equal axes.

    Examples
    --------
    >>> import planarm
    >>> from matplotlib.figure import Figure
    >>> res = planarm.experiments.get("circle").run("ctc")
    >>> ax = Figure().subplots()
    >>> plot_path(res, ax)
    >>> [line.get_label() for line in ax.lines]
    ['reference', 'actual', 'start']
    """
    ax.plot(result.x_ref[:, 0], result.x_ref[:, 1], "k--", label="reference")
    ax.plot(result.x[:, 0], result.x[:, 1], label="actual")
    ax.plot(result.x[0, 0], result.x[0, 1], "o", color="C1", label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_force(result, ax):
    """The environment's force on the end effector.

    Examples
    --------
    >>> import planarm
    >>> from matplotlib.figure import Figure
    >>> res = planarm.experiments.get("press").run("cartesian")
    >>> ax = Figure().subplots()
    >>> plot_force(res, ax)
    >>> [line.get_label() for line in ax.lines]
    ['$F_x$', '$F_y$', '|F|']
    """
    ax.plot(result.t, result.force[:, 0], label="$F_x$")
    ax.plot(result.t, result.force[:, 1], label="$F_y$")
    ax.plot(result.t, np.hypot(result.force[:, 0], result.force[:, 1]), "k--", lw=0.8,
            label="|F|")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("contact force [N]")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_result(result, *, deg: bool = False, figsize=None) -> Figure:
    """Panels: joint angles vs reference, torques, end-effector path, and the contact
    force when there was one.

    Examples
    --------
    >>> import planarm
    >>> fig = plot_result(planarm.experiments.get("circle").run("ctc"))
    >>> len(fig.axes), fig.get_suptitle()
    (3, 'circle: ctc')
    >>> import io
    >>> fig.savefig(io.BytesIO(), format="png")     # Agg: no window, nothing blocks
    """
    contact = result.force is not None and bool(np.any(result.force != 0))
    fig = _fig(figsize or ((16, 3.8) if contact else (12, 3.8)))
    axs = fig.subplots(1, 4 if contact else 3)
    plot_joints(result, axs[0], deg=deg)
    plot_torques(result, axs[1])
    plot_path(result, axs[2])
    if contact:
        plot_force(result, axs[3])
    title = result.controller.get("controller", "")
    if result.experiment:
        title = f"{result.experiment}: {title}"
    fig.suptitle(title)
    return fig
