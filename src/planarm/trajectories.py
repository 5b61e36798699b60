r"""Trajectories beyond the report: quintic and trapezoidal point-to-point motions in
joint space, straight lines and figure-eights in task space.

Each is a :class:`planarm.reference.Reference`, evaluated exactly (polynomials and
sinusoids, no interpolation) inside the compiled loop. Task-space paths are solved
for a 3-link arm by the analytic wrist-centre IK and the Jacobian, with damped least
squares near the 2-link singularity (``|sin q2|`` small), so a path that touches the
workspace boundary is followed with a bounded, reported error instead of infinite
joint rates.

Examples
--------
>>> import numpy as np, planarm
>>> arm = planarm.PlanarArm.seed()
>>> ref = quintic([0.0, 0.0, 0.0], [0.5, 0.3, -0.2], 2.0)
>>> q, qd, qdd = ref.evaluate(arm, [0.0, 1.0, 2.0])
>>> np.allclose(q[2], [0.5, 0.3, -0.2]) and np.allclose(qd[[0, 2]], 0.0)
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate as v
from ._kernels import references as kr
from .errors import ConfigError, UnreachableError
from .kinematics import ik
from .reference import Reference

__all__ = ["PolyTrajectory", "TaskPath", "FigureEight", "quintic", "trapezoidal",
           "task_line", "quintic_coefficients"]


def quintic_coefficients(T, p0, p1, v0=0.0, v1=0.0, a0=0.0, a1=0.0) -> np.ndarray:
    """Coefficients c_0..c_5 of the quintic p(s), s in [0, T], meeting position,
    velocity and acceleration at both ends (shape (6,) or (6, k) for vectors)."""
    p0, p1, v0, v1, a0, a1 = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (p0, p1, v0, v1, a0, a1)))
    T2, T3, T4, T5 = T**2, T**3, T**4, T**5
    c0, c1, c2 = p0, v0, a0 / 2.0
    h = p1 - p0 - v0 * T - a0 * T2 / 2.0
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = 10 * h / T3 - 4 * dv / T2 + da / (2 * T)
    c4 = -15 * h / T4 + 7 * dv / T3 - da / T2
    c5 = 6 * h / T5 - 3 * dv / T4 + da / (2 * T3)
    return np.array([c0, c1, c2, c3, c4, c5])


def _limits(name, vals, n):
    if vals is None:
        return None
    a = np.broadcast_to(np.asarray(vals, dtype=np.float64), (n,)).copy()
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ConfigError(f"{name}: expected values > 0, got {np.asarray(vals).tolist()}")
    return a


@dataclass(frozen=True)
class PolyTrajectory(Reference):
    """Joint-space piecewise polynomials: ``breaks`` (P+1,) and ``coef`` (P, D, n),
    ``coef[i, p, j]`` multiplying ``(t - breaks[i])^p`` for joint j. Held outside."""

    breaks: np.ndarray
    coef: np.ndarray
    kind: str = "polynomial"
    kernel = kr.SPLINE

    def pack(self, arm):
        P, D, n = self.coef.shape
        if n != arm.n:
            raise ConfigError(f"{self.kind}: expected {arm.n} joints for this arm, got {n}")
        rt = np.zeros((P + 1, 1 + D * n))
        rt[:, 0] = self.breaks
        for j in range(n):
            rt[:P, 1 + D * j:1 + D * (j + 1)] = self.coef[:, :, j]
        return np.array([float(D)]), rt

    def describe(self):
        return {"reference": self.kind, "pieces": int(self.coef.shape[0]),
                "t_start": float(self.breaks[0]), "t_end": float(self.breaks[-1])}


def quintic(q0, q1, T: float, *, qd0=0.0, qd1=0.0, qdd0=0.0, qdd1=0.0, t0: float = 0.0,
            vmax=None, amax=None) -> PolyTrajectory:
    """Quintic point-to-point motion from ``q0`` to ``q1`` in ``T`` seconds, meeting
    the given boundary velocities and accelerations exactly (default rest to rest).

    ``vmax``/``amax`` (per joint or scalar) are checked: a motion that exceeds them
    raises :class:`planarm.ConfigError` naming the joint, before any simulation.
    """
    q0 = np.atleast_1d(np.asarray(q0, dtype=np.float64))
    q1 = np.atleast_1d(np.asarray(q1, dtype=np.float64))
    if q0.shape != q1.shape or q0.ndim != 1:
        raise ConfigError(f"quintic: q0 and q1 must have the same shape (n,), got {q0.shape} "
                          f"and {q1.shape}")
    T = v.finite_scalar("quintic: T", T, positive=True)
    c = quintic_coefficients(T, q0, q1, qd0, qd1, qdd0, qdd1)
    s = np.linspace(0.0, T, 2001)
    vel = sum(p * c[p][None, :] * s[:, None] ** (p - 1) for p in range(1, 6))
    acc = sum(p * (p - 1) * c[p][None, :] * s[:, None] ** (p - 2) for p in range(2, 6))
    for name, lim, arr in (("vmax", _limits("quintic: vmax", vmax, q0.shape[0]), vel),
                           ("amax", _limits("quintic: amax", amax, q0.shape[0]), acc)):
        if lim is None:
            continue
        peak = np.max(np.abs(arr), axis=0)
        bad = np.nonzero(peak > lim * (1 + 1e-12))[0]
        if bad.size:
            j = bad[0]
            raise ConfigError(f"quintic: joint {j + 1} needs {peak[j]:.4g} "
                              f"{'rad/s' if name == 'vmax' else 'rad/s^2'} but {name} is "
                              f"{lim[j]:.4g}; lengthen T (now {T:g} s)")
    return PolyTrajectory(np.array([t0, t0 + T]), c[None, :, :], kind="quintic")


def trapezoidal(q0, q1, vmax, amax, *, t0: float = 0.0) -> PolyTrajectory:
    """Synchronised trapezoidal-velocity motion: every joint follows the same normalised
    profile (accelerate, cruise, decelerate; a triangle when there is no room to cruise),
    timed so that no joint exceeds its ``vmax`` or ``amax`` and all arrive together."""
    q0 = np.atleast_1d(np.asarray(q0, dtype=np.float64))
    q1 = np.atleast_1d(np.asarray(q1, dtype=np.float64))
    n = q0.shape[0]
    vmax = _limits("trapezoidal: vmax", vmax, n)
    amax = _limits("trapezoidal: amax", amax, n)
    d = q1 - q0
    D = np.abs(d)
    moving = D > 0
    if not np.any(moving):
        raise ConfigError("trapezoidal: q0 and q1 are equal: nothing to move")
    # one normalised profile s(t) in [0, 1] for every joint (q = q0 + d s): its rate and
    # acceleration limits are the tightest of the joints' limits over their distances
    vs = float(np.min(vmax[moving] / D[moving]))
    a_s = float(np.min(amax[moving] / D[moving]))
    if vs * vs / a_s >= 1.0:       # no room to cruise: a triangle
        ta = np.sqrt(1.0 / a_s)
        vs = a_s * ta
        T = 2 * ta
    else:
        ta = vs / a_s
        T = 1.0 / vs + ta
    breaks = np.array([0.0, ta, T - ta, T]) + t0
    coef = np.zeros((3, 3, n))
    s1 = 0.5 * a_s * ta * ta
    s2 = s1 + vs * (T - 2 * ta)
    for i, (c0, c1, c2) in enumerate(((0.0, 0.0, 0.5 * a_s), (s1, vs, 0.0),
                                      (s2, vs, -0.5 * a_s))):
        coef[i, 0] = q0 + d * c0
        coef[i, 1] = d * c1
        coef[i, 2] = d * c2
    if T - 2 * ta <= 1e-15:   # triangle: drop the empty cruise piece
        breaks = np.array([0.0, ta, T]) + t0
        coef = coef[[0, 2]]
    return PolyTrajectory(breaks, coef, kind="trapezoidal")


def _check_reach(arm, xs, ys, phis, elbow, owner):
    if arm.n != 3:
        raise ConfigError(f"{owner}: task-space paths need a 3-link arm, this one has {arm.n}")
    for x, y, p in zip(xs, ys, phis):
        try:
            ik(arm, x, y, p, elbow=elbow)
        except UnreachableError as exc:
            raise UnreachableError(f"{owner}: the point ({x:.4g}, {y:.4g}) is unreachable: "
                                   f"{exc}") from None


@dataclass(frozen=True)
class TaskPath(Reference):
    """Task-space piecewise polynomials of (x, y, phi): ``breaks`` (P+1,), ``coef``
    (P, D, 3). Solved by IK for a 3-link arm (see the module docstring)."""

    breaks: np.ndarray
    coef: np.ndarray
    elbow: str = "down"
    kind: str = "task path"
    kernel = kr.TASK_POLY

    def task(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.empty((t.shape[0], 3))
        for k, ti in enumerate(t):
            i = int(np.clip(np.searchsorted(self.breaks, ti, side="right") - 1, 0,
                            len(self.breaks) - 2))
            s = np.clip(ti, self.breaks[0], self.breaks[-1]) - self.breaks[i]
            out[k] = sum(self.coef[i, p] * s**p for p in range(self.coef.shape[1]))
        return out[:, :2], out[:, 2]

    def pack(self, arm):
        ts = np.linspace(self.breaks[0], self.breaks[-1], 401)
        xy, phi = self.task(ts)
        _check_reach(arm, xy[:, 0], xy[:, 1], phi, self.elbow, self.kind)
        P, D, _ = self.coef.shape
        rt = np.zeros((P + 1, 1 + 3 * D))
        rt[:, 0] = self.breaks
        for j in range(3):
            rt[:P, 1 + D * j:1 + D * (j + 1)] = self.coef[:, :, j]
        return np.array([float(D), 1.0 if self.elbow == "down" else -1.0]), rt

    def describe(self):
        xy, phi = self.task(self.breaks[[0, -1]])
        return {"reference": self.kind, "start": xy[0].tolist(), "end": xy[1].tolist(),
                "phi": phi.tolist(), "elbow": self.elbow,
                "t_end": float(self.breaks[-1])}


def task_line(p0, p1, T: float, *, phi0: float = 0.0, phi1: float | None = None,
              elbow: str = "down", t0: float = 0.0) -> TaskPath:
    """A straight end-effector line from ``p0`` to ``p1`` [m] with quintic timing
    (rest to rest), the orientation going from ``phi0`` to ``phi1`` likewise."""
    p0 = np.asarray(p0, dtype=np.float64).reshape(2)
    p1 = np.asarray(p1, dtype=np.float64).reshape(2)
    T = v.finite_scalar("task_line: T", T, positive=True)
    v.choice("task_line: elbow", elbow, ("down", "up"))
    phi1 = phi0 if phi1 is None else phi1
    c = quintic_coefficients(T, np.r_[p0, phi0], np.r_[p1, phi1])
    return TaskPath(np.array([t0, t0 + T]), c[None], elbow=elbow, kind="task line")


@dataclass(frozen=True)
class FigureEight(Reference):
    r"""A figure-eight (Lissajous 1:2) at fixed orientation:

    .. math:: x = c_x + a_x \sin(\omega t),\qquad y = c_y + a_y \sin(2 \omega t)
    """

    center: tuple = (1.5, 0.0)
    ax: float = 0.4
    ay: float = 0.25
    omega: float = 0.5
    phi: float = 0.0
    elbow: str = "down"
    kernel = kr.LISSAJOUS

    def task(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        xy = np.column_stack([self.center[0] + self.ax * np.sin(self.omega * t),
                              self.center[1] + self.ay * np.sin(2 * self.omega * t)])
        return xy, np.full(t.shape, float(self.phi))

    def pack(self, arm):
        ts = np.linspace(0.0, 2 * np.pi / max(abs(self.omega), 1e-12), 721)
        xy, phi = self.task(ts)
        _check_reach(arm, xy[:, 0], xy[:, 1], phi, self.elbow, "figure-eight")
        rp = np.array([self.center[0], self.center[1], self.ax, self.ay, self.omega,
                       2 * self.omega, 0.0, 0.0, self.phi,
                       1.0 if self.elbow == "down" else -1.0])
        return rp, np.zeros((1, 1))

    def describe(self):
        return {"reference": "figure-eight", "center": list(self.center), "ax": self.ax,
                "ay": self.ay, "omega": self.omega, "phi": self.phi, "elbow": self.elbow}
