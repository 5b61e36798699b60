"""Trajectories beyond the report: quintic and trapezoidal point-to-point motions in
joint space, via-point trajectories timed within speed and acceleration limits,
straight lines and figure-eights in task space.

They live with the other references in :mod:`planarm.reference`; this module
re-exports them under their old home.
"""

from .reference import (FigureEight, PolyTrajectory, TaskPath, quintic,  # noqa: F401
                        quintic_coefficients, task_line, trapezoidal, via_points)

__all__ = ["PolyTrajectory", "TaskPath", "FigureEight", "quintic", "trapezoidal",
           "via_points", "task_line", "quintic_coefficients"]
