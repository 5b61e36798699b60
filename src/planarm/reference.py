r"""Reference motions: joint set points, holding, task-space circles, joint splines.

A reference gives ``q_r(t), qd_r(t), qdd_r(t)`` to the controller. Task-space
references are solved analytically for the controller's model of the arm:

.. math:: q_r = \mathrm{IK}(x_r),\quad \dot q_r = J^{-1} \dot x_r,\quad
          \ddot q_r = J^{-1} (\ddot x_r - \dot J \dot q_r)

(no finite differences and no interpolation; the report interpolated linearly).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import _validate as v
from ._kernels import fn as kfn
from ._kernels import references as kr
from .errors import ConfigError, UnreachableError
from .kinematics import fk, ik
from .model import PlanarArm

__all__ = ["Reference", "Setpoint", "Hold", "Circle", "JointTrajectory"]


class Reference:
    """Base class: a desired joint motion over time.

    ``kernel`` is its compiled evaluation (:mod:`planarm._kernels.references`);
    ``is_setpoint`` says whether it is a constant set point (for the metrics'
    settling time)."""

    kernel = None
    is_setpoint: bool = False

    def pack(self, arm: PlanarArm) -> tuple[np.ndarray, np.ndarray]:
        """Parameters ``rp`` (m,) and table ``rt`` (r, c) for the compiled loop."""
        raise NotImplementedError

    def initial_state(self, arm: PlanarArm) -> np.ndarray:
        """Where the reference starts at t = 0, shape (n,) [rad]."""
        q, _, _ = self.evaluate(arm, np.zeros(1))
        return q[0]

    def evaluate(self, arm: PlanarArm, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q_r, qd_r, qdd_r`` at times ``t`` (N,), each shape (N, n)."""
        v.check_arm(arm)
        rp, rt = self.pack(arm)
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        n = arm.n
        out = np.empty((3, t.shape[0], n))
        with kfn.compiling(self.kernel):
            self.kernel.compile()
        bad = kr.evaluate(self.kernel, np.ascontiguousarray(rp, dtype=np.float64),
                          np.ascontiguousarray(rt, dtype=np.float64), np.array(arm.params), t,
                          out[0], out[1], out[2])
        if bad >= 0:
            raise ConfigError(f"{type(self).__name__}: not defined at t = {t[bad]:g} s "
                              f"(target unreachable or singular)")
        return out[0], out[1], out[2]

    def describe(self) -> dict:
        raise NotImplementedError


def _floats(name, value, what="numbers"):
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected {what}, got {value!r}") from None


def _q(name, value):
    a = _floats(name, value, "joint angles").reshape(-1)
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: expected finite joint angles, got {value!r}")
    a.setflags(write=False)
    return a


def _check_n(ref, arm, a, name):
    if a.shape[0] != arm.n:
        owner = "Hold" if getattr(ref, "held", False) else type(ref).__name__
        raise ConfigError(f"{owner}: {name}: expected {arm.n} joint values for "
                          f"this {arm.n}-link arm, got {a.shape[0]}")


@dataclass(frozen=True)
class Setpoint(Reference):
    """A constant joint set point ``q_d`` [rad] (report Table 3: [pi/4, pi/6, -pi/6]).

    ``Setpoint.hold(q0)`` holds the initial pose ``q0`` (the report's static
    holding, section 4.1.3): the same reference, described as a hold."""

    q_d: np.ndarray
    held: bool = False
    kernel = kr.SETPOINT
    is_setpoint = True

    def __post_init__(self):
        what = "Hold: q0" if self.held else "Setpoint: q_d"
        object.__setattr__(self, "q_d", _q(what, self.q_d))

    @classmethod
    def hold(cls, q0) -> "Setpoint":
        """Hold the pose ``q0`` [rad]: a set point at the initial configuration."""
        return cls(q0, held=True)

    @property
    def q0(self) -> np.ndarray:
        """The held pose (= ``q_d``)."""
        return self.q_d

    def pack(self, arm):
        _check_n(self, arm, self.q_d, "q0" if self.held else "q_d")
        return np.array(self.q_d, dtype=np.float64), np.zeros((1, 1))

    def describe(self):
        if self.held:
            return {"reference": "hold", "q0": self.q_d.tolist()}
        return {"reference": "setpoint", "q_d": self.q_d.tolist()}


def Hold(q0) -> Setpoint:
    """Hold the pose ``q0`` [rad] (section 4.1.3): ``Setpoint.hold(q0)``."""
    return Setpoint.hold(q0)


@dataclass(frozen=True)
class Circle(Reference):
    r"""A task-space circle at fixed orientation (report section 4.2, Table 4).

    .. math:: x_r = c_x + r \cos(\omega t + \theta_0),\quad
              y_r = c_y + r \sin(\omega t + \theta_0),\quad \phi_r = \phi

    Parameters
    ----------
    center : (float, float)
        Centre [m] (report: (1.5, 0)).
    radius : float
        [m] (report: 0.5), > 0.
    omega : float
        Angular rate [rad/s] (report: 0.5).
    phi : float
        End-effector orientation [rad] (report: 0).
    elbow : {"down", "up"}
        IK branch: ``"down"`` is ``q2 >= 0``, the report's.
    phase : float
        Starting angle ``theta_0`` on the circle [rad] (default 0: the point
        ``(c_x + r, c_y)``).

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> c = Circle()
    >>> q, qd, qdd = c.evaluate(arm, [0.0, 1.0])
    >>> np.allclose(planarm.fk(arm, q[1])[:2], [1.5 + 0.5 * np.cos(0.5), 0.5 * np.sin(0.5)])
    True
    """

    center: tuple = (1.5, 0.0)
    radius: float = 0.5
    omega: float = 0.5
    phi: float = 0.0
    elbow: Literal["down", "up"] = "down"
    phase: float = 0.0
    kernel = kr.CIRCLE

    def __post_init__(self):
        c = _floats("Circle: center", self.center, "two finite numbers (x, y)").reshape(-1)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ConfigError(f"Circle: center: expected two finite numbers (x, y), "
                              f"got {self.center!r}")
        object.__setattr__(self, "center", (float(c[0]), float(c[1])))
        v.finite_scalar("Circle: radius", self.radius, positive=True)
        v.finite_scalar("Circle: omega", self.omega)
        v.finite_scalar("Circle: phi", self.phi)
        v.finite_scalar("Circle: phase", self.phase)
        v.choice("Circle: elbow", self.elbow, ("down", "up"))

    def pack(self, arm):
        if arm.n != 3:
            raise ConfigError(f"Circle: the analytic reference needs a 3-link arm, this one "
                              f"has {arm.n}; sample the path with planarm.ik_path and use "
                              f"JointTrajectory")
        # reachability over the whole circle, checked before any simulation
        bad = _unreachable_point(self.center, float(self.radius), float(self.phi),
                                 tuple(arm.lengths))
        if bad is not None:
            try:
                ik(arm, bad[0], bad[1], self.phi, elbow=self.elbow)
            except UnreachableError as exc:
                raise UnreachableError(f"Circle: the point ({bad[0]:.4g}, {bad[1]:.4g}) is "
                                       f"unreachable: {exc}") from None
        rp = np.array([self.center[0], self.center[1], float(self.radius), float(self.omega),
                       float(self.phi), 1.0 if self.elbow == "down" else -1.0,
                       float(self.phase)])
        return rp, np.zeros((1, 1))

    def task(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Desired end-effector position (N, 2) [m] and orientation (N,) [rad] at ``t``."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        a = self.omega * t + self.phase
        xy = np.column_stack([self.center[0] + self.radius * np.cos(a),
                              self.center[1] + self.radius * np.sin(a)])
        return xy, np.full(t.shape, float(self.phi))

    def describe(self):
        return {"reference": "circle", "center": list(self.center), "radius": self.radius,
                "omega": self.omega, "phi": self.phi, "elbow": self.elbow, "phase": self.phase}


@dataclass(frozen=True)
class JointTrajectory(Reference):
    """A joint trajectory through samples, interpolated by a C2 cubic spline.

    Before the first and after the last sample the reference holds still.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing sample times [s], N >= 2.
    q : array_like, shape (N, n)
        Joint angles [rad].
    bc : {"not-a-knot", "clamped", "natural"}
        Spline end conditions (scipy's ``CubicSpline``); ``"clamped"`` starts
        and ends at rest.
    """

    t: np.ndarray
    q: np.ndarray
    bc: str = "clamped"
    kernel = kr.SPLINE

    def __post_init__(self):
        t = _floats("JointTrajectory: t", self.t).reshape(-1)   # own copies: frozen below
        q = _floats("JointTrajectory: q", self.q)
        if q.ndim == 1:
            q = q.reshape(-1, 1)
        if t.shape[0] < 2:
            raise ConfigError(f"JointTrajectory: t: expected at least 2 samples, got {t.shape[0]}")
        if q.ndim != 2 or q.shape[0] != t.shape[0]:
            raise ConfigError(f"JointTrajectory: q: expected shape ({t.shape[0]}, n) to match t, "
                              f"got {q.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise ConfigError("JointTrajectory: expected finite t and q")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            raise ConfigError(f"JointTrajectory: t: expected strictly increasing times, got "
                              f"t[{bad[0]}] = {t[bad[0]]} >= t[{bad[0] + 1}] = {t[bad[0] + 1]}")
        v.choice("JointTrajectory: bc", self.bc, ("not-a-knot", "clamped", "natural"))
        t.setflags(write=False)
        q.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)

    def pack(self, arm):
        from scipy.interpolate import CubicSpline

        _check_n(self, arm, self.q[0], "q")
        cs = CubicSpline(self.t, self.q, axis=0, bc_type=self.bc)
        m = self.t.shape[0] - 1
        rt = np.zeros((m + 1, 1 + 4 * arm.n))
        rt[:, 0] = self.t
        for p in range(4):  # scipy's c[k] multiplies (t - t_i)^(3 - k)
            rt[:m, 1 + p::4] = cs.c[3 - p]
        rt[m, 1::4] = self.q[-1]
        return np.array([4.0]), rt

    def describe(self):
        return {"reference": "joint trajectory", "samples": int(self.t.shape[0]),
                "t_start": float(self.t[0]), "t_end": float(self.t[-1]), "bc": self.bc}


@functools.lru_cache(maxsize=256)
def _unreachable_point(center, radius, phi, lengths):
    """A point of the circle (sampled every half degree) whose wrist centre is outside
    links 1-2's annulus, or None; cached, as sweeps pack the same circle many times."""
    a1, a2, a3 = lengths
    th = np.linspace(0.0, 2.0 * np.pi, 721)
    x = center[0] + radius * np.cos(th)
    y = center[1] + radius * np.sin(th)
    rw = np.hypot(x - a3 * np.cos(phi), y - a3 * np.sin(phi))
    c2 = (rw**2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    out = np.nonzero(np.abs(c2) > 1.0 + 1e-9)[0]
    return None if out.size == 0 else (float(x[out[0]]), float(y[out[0]]))


def task_reference(reference: Reference, arm: PlanarArm, t) -> np.ndarray:
    """The desired end-effector pose (N, 3) for a reference: the circle's own path, or
    the forward kinematics of the joint reference."""
    if hasattr(reference, "task"):
        xy, phi = reference.task(t)
        return np.column_stack([xy, phi])
    q, _, _ = reference.evaluate(arm, t)
    return fk(arm, q)
