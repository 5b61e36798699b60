"""The exceptions planarm raises.

Every error subclasses :class:`PlanarmError` and a builtin, so callers can catch
either ``planarm.PlanarmError`` or the builtin they already expect.
"""

from __future__ import annotations

__all__ = [
    "PlanarmError",
    "ConfigError",
    "UnreachableError",
    "ConvergenceError",
    "SimulationError",
    "SingularityWarning",
]


class PlanarmError(Exception):
    """Base class of every error raised by planarm."""


class ConfigError(PlanarmError, ValueError):
    """An invalid parameter, argument shape, option or configuration file."""


class UnreachableError(PlanarmError, ValueError):
    """An inverse-kinematics target outside the arm's reachable workspace."""


class ConvergenceError(PlanarmError, RuntimeError):
    """An iterative solver (numerical IK) did not converge."""


class SimulationError(PlanarmError, RuntimeError):
    """A simulation diverged or could not continue.

    Attributes
    ----------
    t : float or None
        Simulation time [s] at which it stopped.
    partial : object or None
        The result computed up to that time, when one exists.
    """

    def __init__(self, message: str, *, t: float | None = None,
                 partial: object = None) -> None:
        super().__init__(message)
        self.t = t
        self.partial = partial


class SingularityWarning(RuntimeWarning):
    """A task-space controller ran near a singularity, where it was damped (its
    tracking is then approximate)."""
