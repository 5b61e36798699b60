r"""Task-space laws: Cartesian impedance (Hogan 1985) and operational-space control
(Khatib 1987). Beyond the report, whose "impedance control" is joint-space computed
torque (section 4.1.4).

Task coordinates are ``x = (x, y, phi)``; ``task="position"`` controls (x, y) only
(m = 2) and leaves the redundant degree of freedom to the null space,
``task="pose"`` controls all three (m = 3). The desired task motion is the forward
kinematics of the joint reference, so any reference works (for a circle it is the
circle). ``e = x_d - x``, ``J`` the end-effector Jacobian of the controller's
model.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._kernels import sim as _sim
from ..errors import ConfigError
from .base import Controller

__all__ = ["CartesianImpedance", "OperationalSpace", "task_matrix"]


def task_matrix(owner: str, name: str, value, m: int, *, psd: bool = True) -> np.ndarray:
    """A task-space gain as an m x m matrix: a scalar (times I), m diagonal values or an
    m x m matrix, which must be symmetric positive semi-definite."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{owner}: {name}: expected a number, {m} numbers or a {m}x{m} "
                          f"matrix, got {value!r}") from None
    if a.ndim == 0:
        a = a * np.eye(m)
    elif a.ndim == 1 and a.shape[0] == m:
        a = np.diag(a)
    if a.shape != (m, m):
        raise ConfigError(f"{owner}: {name}: expected a {m}x{m} matrix for the "
                          f"{'position' if m == 2 else 'pose'} task, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{owner}: {name}: expected finite values")
    if psd:
        if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12):
            raise ConfigError(f"{owner}: {name}: expected a symmetric matrix, got {a.tolist()}")
        w = np.linalg.eigvalsh(a)
        if w.min() < -1e-12 * max(1.0, abs(w).max()):
            raise ConfigError(f"{owner}: {name}: expected a positive semi-definite matrix, "
                              f"got eigenvalues {np.round(w, 6).tolist()}")
    a.setflags(write=False)
    return a


def _dims(owner, task):
    if task not in ("position", "pose"):
        raise ConfigError(f"{owner}: task: expected 'position' or 'pose', got {task!r}")
    return 2 if task == "position" else 3


def _pack_task(name, stiffness, damping, null_damping, K, opt, n):
    """The task-space gains into the kernels' ``K`` (rows 5-7 and 8-10), the null-space
    damping into ``K[1, 0]`` and the task dimension into ``opt[3]``."""
    m = stiffness.shape[0]
    if m == 3 and n < 3:
        raise ConfigError(f"{name}: task 'pose' needs at least 3 joints, got {n}")
    K[5:5 + m, :m] = stiffness
    K[8:8 + m, :m] = damping
    K[1, 0] = null_damping
    opt[3] = m


class CartesianImpedance(Controller):
    r"""Cartesian impedance control (Hogan 1985): a spring-damper at the end effector.

    .. math:: \tau = J^T\,(K_x (x_d - x) + D_x (\dot x_d - \dot x)) + G(q)
              - k_n (I - J^+ J)\,\dot q

    At rest against a stiff environment the end effector pushes with
    ``F = K_x (x_d - x)``. The last term damps the redundant (null-space) motion
    when only the position is controlled (``J^+ = J^T (J J^T)^{-1}``). No inertia
    shaping: the apparent inertia is the arm's own.

    Parameters
    ----------
    kx : float, (m,) or (m, m)
        Stiffness [N/m; N m/rad for phi], symmetric positive semi-definite.
    dx : float, (m,) or (m, m)
        Damping [N s/m], symmetric positive semi-definite.
    task : {"position", "pose"}
    null_damping : float
        ``k_n`` [N m s/rad], >= 0.
    """

    name = "cartesian"
    code = _sim.CARTESIAN
    _gains = ("kx", "dx", "task", "null_damping")

    def __init__(self, kx, dx, *, task: Literal["position", "pose"] = "position",
                 null_damping: float = 0.0, model=None):
        super().__init__(model=model)
        m = _dims(self.name, task)
        self.task = task
        self.kx = task_matrix(self.name, "kx", kx, m)
        self.dx = task_matrix(self.name, "dx", dx, m)
        kn = float(null_damping)
        if not (np.isfinite(kn) and kn >= 0):
            raise ConfigError(f"{self.name}: null_damping: expected a value >= 0, got {kn}")
        self.null_damping = kn

    def _pack_gains(self, K, opt, n):
        _pack_task(self.name, self.kx, self.dx, self.null_damping, K, opt, n)


class OperationalSpace(Controller):
    r"""Operational-space control (Khatib 1987): task-space computed torque.

    .. math:: \Lambda = (J M^{-1} J^T)^{-1},\quad
              a^* = \ddot x_d + K_d (\dot x_d - \dot x) + K_p (x_d - x) - \dot J \dot q,

    .. math:: \tau = J^T \Lambda\,(a^* + J M^{-1} (C \dot q + G))
              + (I - J^T \Lambda J M^{-1})(-k_n \dot q)

    With an exact model the task error obeys ``e'' + K_d e' + K_p e = 0``,
    decoupled. Near singularities ``Lambda`` is damped:
    ``(J M^-1 J^T + d I)^-1`` with ``d = lambda^2 (1 - (w / w_0)^2)`` when the
    manipulability ``w = sqrt(det J J^T)`` falls below ``w_0`` (Nakamura);
    :func:`planarm.simulate` warns (:class:`planarm.SingularityWarning`) when that
    happens or when the smallest singular value of ``J`` falls below ``warn_sigma``.

    Parameters
    ----------
    kp, kd : float, (m,) or (m, m)
        Task stiffness [1/s^2] and damping [1/s], symmetric positive semi-definite.
    task : {"position", "pose"}
    null_damping : float
        ``k_n`` >= 0.
    dls_lambda : float
        ``lambda`` >= 0 (0 disables the damping).
    dls_threshold : float
        ``w_0`` >= 0.
    warn_sigma : float
        :func:`planarm.simulate` warns when the Jacobian's smallest singular value
        falls below it along the run (>= 0).
    """

    name = "osc"
    code = _sim.OSC
    _gains = ("kp", "kd", "task", "null_damping", "dls_lambda", "dls_threshold", "warn_sigma")

    def __init__(self, kp, kd, *, task: Literal["position", "pose"] = "pose",
                 null_damping: float = 0.0, dls_lambda: float = 0.05,
                 dls_threshold: float = 0.02, warn_sigma: float = 0.05, model=None):
        super().__init__(model=model)
        m = _dims(self.name, task)
        self.task = task
        self.kp = task_matrix(self.name, "kp", kp, m)
        self.kd = task_matrix(self.name, "kd", kd, m)
        for name, val in (("null_damping", null_damping), ("dls_lambda", dls_lambda),
                          ("dls_threshold", dls_threshold), ("warn_sigma", warn_sigma)):
            x = float(val)
            if not (np.isfinite(x) and x >= 0):
                raise ConfigError(f"{self.name}: {name}: expected a value >= 0, got {x}")
            setattr(self, name, x)

    def _pack_gains(self, K, opt, n):
        _pack_task(self.name, self.kp, self.kd, self.null_damping, K, opt, n)
        opt[4] = self.dls_lambda
        opt[5] = self.dls_threshold
