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

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._kernels import planar as k
from .._kernels import task as kt
from ..errors import ConfigError
from .base import Controller, LawArray, law_kernel
from .spec import Gain, LawSpec, Rule

__all__ = ["CartesianImpedance", "OperationalSpace", "task_matrix"]


def task_matrix(owner: str, name: str, value: ArrayLike, m: int, *,
                psd: bool = True) -> NDArray[np.float64]:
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


_TASK = Gain("task", "", "the controlled task coordinates: position (x, y) or pose "
             "(x, y, phi)", kind="choice", choices=("position", "pose"))
_NULL = Gain("null_damping", "N m s/rad", "null-space damping k_n", kind="scalar")


# -- Cartesian impedance ----------------------------------------------------------------------
CARTESIAN_SPEC = LawSpec(
    "cartesian", "Cartesian-impedance", "tau = J^T (Kx e_x + Dx e_x') + G - kn (I - J^+ J) qd",
    (Gain("kx", "N/m; N m/rad for phi", "task stiffness", kind="task", default=2000.0),
     Gain("dx", "N s/m", "task damping", kind="task", default=150.0),
     Gain(**{**_TASK.__dict__, "default": "position"}),
     Gain(**{**_NULL.__dict__, "default": 2.0})),
    task="task")
_KX, _DX, _CTASK, _CNULL = (CARTESIAN_SPEC.row(g) for g in ("kx", "dx", "task",
                                                             "null_damping"))


@law_kernel
def cartesian_law(G: LawArray, model: Any, t: float, q: LawArray, qd: LawArray,
                  cs: LawArray, qr: LawArray, qdr: LawArray, qddr: LawArray, z: LawArray,
                  tlim: LawArray, tau: LawArray, zd: LawArray, w: LawArray) -> None:
    # tau = J^T (Kx e + Dx ed) + G(q) - kn (I - J^+ J) qd
    n = q.shape[0]
    m = 2 + int(G[_CTASK, 0])
    T = w[k.MROW + n:, :]
    kt._task_state(model, q, qd, qr, qdr, qddr, w, T)
    e = T[2, :3]
    ed = T[3, :3]
    F = T[4, :3]
    J = T[5:8, :n]
    for r in range(m):
        f = 0.0
        for c in range(m):
            f += G[_KX + r, c] * e[c] + G[_DX + r, c] * ed[c]
        F[r] = f
    model.gravity(model.P, model.g, cs, tau, w)
    for j in range(n):
        for r in range(m):
            tau[j] += J[r, j] * F[r]
    kn = G[_CNULL, 0]
    if m < n and kn != 0.0:
        kt._null_damping(kn, J, qd, tau, T, m)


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
        ``k_n`` [N m s/rad], >= 0 (default 2).

    Examples
    --------
    The press experiment asks for a point 5 cm inside a wall of stiffness
    ``k = 1e6`` N/m: at rest the two springs are in series,
    ``F = K_x k / (K_x + k) * 0.05``:

    >>> import planarm
    >>> press = planarm.experiments.get("press")
    >>> res = press.run("cartesian")
    >>> kx = planarm.controllers.make("cartesian", res.arm).kx[0, 0]
    >>> k = press.environment.stiffness
    >>> round(-float(res.force[-1, 0]), 3), round(float(kx * k / (kx + k) * 0.05), 3)
    (99.8, 99.8)
    """

    spec = CARTESIAN_SPEC
    law = staticmethod(cartesian_law)


# -- operational space -------------------------------------------------------------------------
OSC_SPEC = LawSpec(
    "osc", "operational-space", "tau = J^T Lambda (a* + J M^-1 h) + N^T (-kn qd), Khatib",
    (Gain("kp", "1/s^2", "task stiffness", kind="task",
          default=Rule("wn^2", lambda d: d.wn ** 2)),
     Gain("kd", "1/s", "task damping", kind="task",
          default=Rule("2 zeta wn", lambda d: 2.0 * d.zeta * d.wn)),
     Gain(**{**_TASK.__dict__, "default": "pose"}),
     Gain(**{**_NULL.__dict__, "default": 0.0}),
     Gain("dls_lambda", "", "damping lambda of the task inertia near singularities "
          "(0: none)", kind="scalar", default=0.05),
     Gain("dls_threshold", "", "manipulability w_0 below which Lambda is damped",
          kind="scalar", default=0.02),
     Gain("warn_sigma", "", "simulate warns when the Jacobian's smallest singular value "
          "falls below it", kind="scalar", default=0.05)),
    design=True, task="task")
_OKP, _OKD, _OTASK, _ONULL, _OLAM, _OTHR = (OSC_SPEC.row(g) for g in (
    "kp", "kd", "task", "null_damping", "dls_lambda", "dls_threshold"))


@law_kernel
def operational_space_law(G: LawArray, model: Any, t: float, q: LawArray, qd: LawArray,
                          cs: LawArray, qr: LawArray, qdr: LawArray, qddr: LawArray, z: LawArray,
                          tlim: LawArray, tau: LawArray, zd: LawArray, w: LawArray) -> None:
    # a* = xdd_d + Kd ed + Kp e - Jdot qd;  tau = J^T Lambda (a* + J M^-1 h) + N^T tau_0
    n = q.shape[0]
    m = 2 + int(G[_OTASK, 0])
    T = w[k.MROW + n:, :]
    kt._task_state(model, q, qd, qr, qdr, qddr, w, T)
    ref = T[0, :9]
    cur = T[1, :9]
    e = T[2, :3]
    ed = T[3, :3]
    J = T[5:8, :n]
    astar = T[15, :3]
    for r in range(m):
        acc = ref[6 + r] - cur[6 + r]
        for c in range(m):
            acc += G[_OKP + r, c] * e[c] + G[_OKD + r, c] * ed[c]
        astar[r] = acc
    a = w[k.MROW + n + 24 + n, :n]    # = T[24 + n, :n], C-contiguous as model.rnea takes it
    for j in range(n):
        a[j] = 0.0
    model.rnea(model.P, model.g, cs, qd, a, tau, w)          # tau <- h = C qd + G
    kt._osc_finish(G[_ONULL, 0], G[_OLAM, 0], G[_OTHR, 0], model, q, qd, tau, w, T, a, m,
                   astar, J)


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

    Examples
    --------
    The task error follows ``e'' + K_d e' + K_p e = 0`` with an exact model: on the
    figure eight, started on the path, the end effector stays within millimetres:

    >>> import planarm
    >>> res = planarm.experiments.get("figure8").run("osc")
    >>> res.metrics().rms_task < 0.005                     # [m]
    True
    """

    spec = OSC_SPEC
    law = staticmethod(operational_space_law)
    # (set from the spec's gains; read by planarm.simulate's singularity warning)
    task: Literal["position", "pose"]
    dls_lambda: float
    dls_threshold: float
    warn_sigma: float
