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
    """Base class of every error raised by planarm.

    Examples
    --------
    >>> import planarm
    >>> try:
    ...     planarm.PlanarArm([1.0], [-2.0])
    ... except planarm.PlanarmError as exc:
    ...     print(type(exc).__name__, "-", exc)
    ConfigError - link 1: mass must be > 0 kg, got -2.0
    """


class ConfigError(PlanarmError, ValueError):
    """An invalid parameter, argument shape, option or configuration file.

    Also a ``ValueError``, so code that already catches that keeps working.

    Examples
    --------
    >>> import planarm
    >>> try:
    ...     planarm.mass_matrix(planarm.PlanarArm.seed(), [0.0, 1.0])
    ... except ValueError as exc:
    ...     print(isinstance(exc, planarm.ConfigError))
    True
    """


class UnreachableError(PlanarmError, ValueError):
    """An inverse-kinematics target outside the arm's reachable workspace.

    Examples
    --------
    >>> import planarm
    >>> try:
    ...     planarm.ik(planarm.PlanarArm.seed(), 5.0, 0.0, 0.0)
    ... except planarm.UnreachableError:
    ...     print("out of reach")
    out of reach
    """


class ConvergenceError(PlanarmError, RuntimeError):
    """An iterative solver (numerical IK) did not converge.

    Examples
    --------
    >>> import planarm
    >>> issubclass(planarm.ConvergenceError, RuntimeError)
    True
    """


class SimulationError(PlanarmError, RuntimeError):
    """A simulation diverged or could not continue.

    Attributes
    ----------
    t : float or None
        Simulation time [s] at which it stopped.
    partial : object or None
        The result computed up to that time, when one exists.

    Examples
    --------
    >>> import planarm
    >>> err = planarm.SimulationError("the state is not finite", t=0.25)
    >>> isinstance(err, RuntimeError), err.t, err.partial
    (True, 0.25, None)
    """

    def __init__(self, message: str, *, t: float | None = None, partial=None):
        super().__init__(message)
        self.t = t
        self.partial = partial


class SingularityWarning(RuntimeWarning):
    """A task-space controller ran near a singularity, where it was damped (its
    tracking is then approximate).

    Examples
    --------
    Turned into an error, as a test suite may want:

    >>> import warnings, planarm
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", planarm.SingularityWarning)
    ...     try:
    ...         warnings.warn("damped near q = 0", planarm.SingularityWarning)
    ...     except planarm.SingularityWarning as w:
    ...         print(w)
    damped near q = 0
    """
