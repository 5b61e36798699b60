r"""Reference motions: joint set points, holding, task-space circles, joint splines.

A reference gives ``q_r(t), qd_r(t), qdd_r(t)`` to the controller. Task-space
references are solved analytically for the controller's model of the arm:

.. math:: q_r = \mathrm{IK}(x_r),\quad \dot q_r = J^{-1} \dot x_r,\quad
          \ddot q_r = J^{-1} (\ddot x_r - \dot J \dot q_r)

(no finite differences and no interpolation; the report interpolated linearly).

Beyond the report: quintic and trapezoidal point-to-point motions in joint space
(:class:`PolyTrajectory`), straight lines (:class:`TaskPath`) and figure-eights
(:class:`FigureEight`) in task space. Each is evaluated exactly (polynomials and
sinusoids, no interpolation) inside the compiled loop. Task-space paths are solved
for a 3-link arm by the analytic wrist-centre IK and the Jacobian, with damped least
squares near the 2-link singularity (``|sin q2|`` small), so a path that touches the
workspace boundary is followed with a bounded, reported error instead of infinite
joint rates. Every reference validates its fields when it is made.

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

import dataclasses
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from ._kernels import fn as kfn
from ._kernels import references as kr
from .errors import ConfigError, UnreachableError
from .kinematics import fk, ik
from .model import PlanarArm

__all__ = ["Reference", "Setpoint", "Hold", "Circle", "JointTrajectory", "PolyTrajectory",
           "TaskPath", "FigureEight", "quintic", "trapezoidal", "via_points", "task_line",
           "quintic_coefficients"]

#: relative slack of the limit checks (a time-scaled trajectory touches its limits)
LIMIT_RTOL = 1e-9


def _finite(ref: "Reference", out: NDArray[np.float64], t: NDArray[np.float64]) -> None:
    """A ConfigError naming the first time and quantity where the reference's values
    ``out`` (N, 3, n) are not finite numbers (fields whose products pass float64)."""
    if not np.all(np.isfinite(out)):
        k, what, j = np.argwhere(~np.isfinite(out))[0]
        raise ConfigError(f"{type(ref).__name__}: its {('angle', 'rate', 'acceleration')[what]} "
                          f"of joint {j + 1} is {out[k, what, j]} at t = {t[k]:g} s: not a "
                          f"finite number; expected fields whose values stay within float64 "
                          f"(got {ref.describe()})")


class Reference:
    """Base class: a desired joint motion over time.

    ``kernel`` is its compiled evaluation (:mod:`planarm._kernels.references`);
    ``is_setpoint`` says whether it is a constant set point (for the metrics'
    settling time).

    Examples
    --------
    Every reference is evaluated by the same compiled code the simulator runs:

    >>> import numpy as np, planarm
    >>> from planarm.reference import *
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd, qdd = Setpoint([0.1, 0.2, 0.3]).evaluate(arm, [0.0, 1.0])
    >>> q.tolist(), qd.tolist()
    ([[0.1, 0.2, 0.3], [0.1, 0.2, 0.3]], [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    """

    #: the compiled evaluation; None here, each concrete reference sets its own
    kernel: ClassVar[kfn.Fn] = None  # type: ignore[assignment]  # set by every subclass
    is_setpoint: bool = False

    if TYPE_CHECKING:
        # every concrete reference is a frozen dataclass (dataclasses.fields and
        # dataclasses.replace take any reference: Experiment.replace does)
        __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    def pack(self, arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Parameters ``rp`` (m,) and table ``rt`` (r, c) for the compiled loop."""
        raise NotImplementedError

    def initial_state(self, arm: PlanarArm) -> NDArray[np.float64]:
        """Where the reference starts at t = 0, shape (n,) [rad] (one call of the
        kernel: a simulation's first use compiles nothing more for it)."""
        v.check_arm(arm)
        rp, rt = self.pack(arm)
        out = np.empty((1, 3, arm.n))
        with kfn.compiling(self.kernel):
            self.kernel.compile()
        if self.kernel(np.ascontiguousarray(rp, dtype=np.float64),
                       np.ascontiguousarray(rt, dtype=np.float64), np.array(arm.params), 0.0,
                       1.0, out) >= 0:
            raise ConfigError(f"{type(self).__name__}: not defined at t = 0 s "
                              f"(target unreachable or singular)")
        _finite(self, out, np.zeros(1))
        q0: NDArray[np.float64] = out[0, 0].copy()
        return q0

    def evaluate(self, arm: PlanarArm, t: ArrayLike
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``q_r, qd_r, qdd_r`` at times ``t`` (N,), each shape (N, n)."""
        v.check_arm(arm)
        rp, rt = self.pack(arm)
        t = _times(f"{type(self).__name__}.evaluate: t", t)
        n = arm.n
        out = np.empty((t.shape[0], 3, n))
        with kfn.compiling(self.kernel):
            self.kernel.compile()
        bad = kr.evaluate(self.kernel, np.ascontiguousarray(rp, dtype=np.float64),
                          np.ascontiguousarray(rt, dtype=np.float64), np.array(arm.params), t,
                          out)
        if bad >= 0:
            raise ConfigError(f"{type(self).__name__}: not defined at t = {t[bad]:g} s "
                              f"(target unreachable or singular)")
        _finite(self, out, t)
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()

    def check_limits(self, arm: PlanarArm, t: ArrayLike | None = None, *,
                     amax: ArrayLike | None = None) -> None:
        """Raise a ConfigError if the reference leaves the arm's joint limits.

        Checked at the times ``t`` (N,) [s]: positions against ``q_min, q_max``,
        speeds against ``qd_max`` and, when given, accelerations against ``amax``
        (a number or one per joint [rad/s^2]). The message names the reference, the
        joint, the time, the value and the limit. (:class:`PolyTrajectory` checks its
        polynomials exactly when ``t`` is None.)
        """
        v.check_arm(arm)
        owner = self.describe().get("reference", type(self).__name__)
        if t is None:
            raise ConfigError(f"{owner}: check_limits: expected the times t [s] to check, "
                              f"got None")
        t = _times(f"{owner}: check_limits: t", t)
        amax = _limits(f"{owner}: amax", amax, arm.n)
        q, qd, qdd = self.evaluate(arm, t)
        _raise_first_violation(owner, arm, amax, [
            (float(t[i]), j, kind, float(arr[i, j]))
            for kind, arr in (("q", q), ("qd", qd), ("qdd", qdd))
            for i, j in zip(*np.nonzero(_over(arm, amax, kind, arr)))])

    def describe(self) -> dict[str, Any]:
        raise NotImplementedError

    def settable(self) -> tuple[str, ...]:
        """The parameters :meth:`changed` takes (and so :meth:`planarm.experiments.
        Experiment.replace`, a sweep's experiment parameters and ``planarm run --set``):
        the dataclass fields, unless a reference describes itself otherwise."""
        return tuple(f.name for f in dataclasses.fields(self))

    def changed(self, **changes: Any) -> "Reference":
        """A copy with some of :meth:`settable`'s parameters changed (validated as
        the constructor validates them)."""
        return dataclasses.replace(self, **changes)


def _bound(arm: PlanarArm, amax: NDArray[np.float64] | None, kind: str
           ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower and upper bounds (n,) of the quantity ``kind`` ("q", "qd", "qdd")."""
    if kind == "q":
        return arm.q_min, arm.q_max
    lim = arm.qd_max if kind == "qd" else (np.full(arm.n, np.inf) if amax is None else amax)
    return -lim, lim


def _over(arm: PlanarArm, amax: NDArray[np.float64] | None, kind: str, values: NDArray[np.float64],
          j: int | None = None) -> NDArray[np.bool_]:
    """Where ``values`` (..., n) lie outside the bounds of ``kind`` (beyond the slack);
    with ``j``, ``values`` are joint j's."""
    lo, hi = _bound(arm, amax, kind)
    if j is not None:
        lo, hi = lo[j], hi[j]
    with np.errstate(invalid="ignore"):
        slack = LIMIT_RTOL * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
        slack = np.where(np.isfinite(slack), slack, 0.0)
        return (values < lo - slack) | (values > hi + slack)


_LIMIT_WORDS = {"q": ("position", "rad", "q_min", "q_max"),
                "qd": ("speed", "rad/s", "-qd_max", "qd_max"),
                "qdd": ("acceleration", "rad/s^2", "-amax", "amax")}


def _raise_first_violation(owner: str, arm: PlanarArm, amax: NDArray[np.float64] | None,
                           found: list[tuple[float, int, str, float]]) -> None:
    """The ConfigError of the earliest ``(t, joint, kind, value)`` in ``found``, if any."""
    if not found:
        return
    t, j, kind, value = min(found)
    lo, hi = _bound(arm, amax, kind)
    word, unit, lo_name, hi_name = _LIMIT_WORDS[kind]
    below = value < lo[j]
    name, limit = (lo_name, lo[j]) if below else (hi_name, hi[j])
    raise ConfigError(f"{owner}: joint {j + 1} leaves its {word} limit at t = {t:.6g} s: "
                      f"{kind} = {value:.6g} {unit}, {'below' if below else 'above'} "
                      f"{name} = {limit:.6g} {unit}")


def _floats(name: str, value: Any, what: str = "numbers") -> NDArray[np.float64]:
    # strict: a bool or a numeric string ("2.3") is refused, not converted
    return np.array(v.numbers(name, value, what))


def _times(name: str, value: Any) -> NDArray[np.float64]:
    """Finite times [s] as a (N,) float array (a scalar is one time)."""
    t = _floats(name, value, "finite times [s], shape (N,)")
    if t.ndim > 1 or not np.all(np.isfinite(t)):
        raise ConfigError(f"{name}: expected finite times [s], shape (N,), got "
                          f"{value!r}" if t.ndim <= 1 else
                          f"{name}: expected finite times [s], shape (N,), got shape {t.shape}")
    return np.atleast_1d(t)


def _finite_floats(name: str, value: Any) -> NDArray[np.float64]:
    a = _floats(name, value, "finite numbers")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: expected finite numbers, got {value!r}")
    return a


def _q(name: str, value: Any) -> NDArray[np.float64]:
    a = _floats(name, value, "joint angles").reshape(-1)
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: expected finite joint angles, got {value!r}")
    a.setflags(write=False)
    return a


def _point(owner: str, value: Any, field: str = ": center") -> tuple[float, float]:
    """Two finite numbers (x, y) [m]."""
    c = _floats(f"{owner}{field}", value, "two finite numbers (x, y)")
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ConfigError(f"{owner}{field}: expected two finite numbers (x, y), "
                          f"got {value!r}")
    return (float(c[0]), float(c[1]))


def _pieces(owner: str, breaks: Any, coef: Any, dims: int | None = None
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validated ``breaks`` (P+1,) strictly increasing and ``coef`` (P, D, m), finite,
    as read-only float arrays (m = ``dims`` when given)."""
    b = _floats(f"{owner}: breaks", breaks, "finite, strictly increasing times [s]")
    c = _floats(f"{owner}: coef", coef, "finite polynomial coefficients, shape (P, D, m)")
    if b.ndim != 1 or b.shape[0] < 2 or not np.all(np.isfinite(b)) or np.any(np.diff(b) <= 0):
        raise ConfigError(f"{owner}: breaks: expected at least two finite, strictly "
                          f"increasing times [s], got {np.asarray(breaks).tolist()!r}")
    if c.ndim != 3 or c.shape[0] != b.shape[0] - 1 or c.shape[1] < 1:
        raise ConfigError(f"{owner}: coef: expected shape ({b.shape[0] - 1}, D, "
                          f"{dims or 'n'}) for {b.shape[0] - 1} pieces, got shape {c.shape}")
    if dims is not None and c.shape[2] != dims:
        raise ConfigError(f"{owner}: coef: expected {dims} components (x, y, phi), got "
                          f"{c.shape[2]}")
    if not np.all(np.isfinite(c)):
        raise ConfigError(f"{owner}: coef: expected finite coefficients")
    b.setflags(write=False)
    c.setflags(write=False)
    return b, c


def _check_n(ref: Reference, arm: PlanarArm, a: NDArray[np.float64], name: str) -> None:
    if a.shape[0] != arm.n:
        owner = "Hold" if getattr(ref, "held", False) else type(ref).__name__
        raise ConfigError(f"{owner}: {name}: expected {arm.n} joint values for "
                          f"this {arm.n}-link arm, got {a.shape[0]}")


@dataclass(frozen=True)
class Setpoint(Reference):
    """A constant joint set point ``q_d`` [rad] (report Table 3: [pi/4, pi/6, -pi/6]).

    ``Setpoint.hold(q0)`` holds the initial pose ``q0`` (the report's static
    holding, section 4.1.3): the same reference, described as a hold.

    Examples
    --------
    >>> import numpy as np
    >>> s = Setpoint([np.pi / 4, np.pi / 6, -np.pi / 6])       # the report's Table 3
    >>> s.is_setpoint, s.describe()["reference"], Setpoint.hold([0.1, 0.0, 0.0]).describe()
    (True, 'setpoint', {'reference': 'hold', 'q0': [0.1, 0.0, 0.0]})
    """

    q_d: NDArray[np.float64]   # read-only (n,), from the array_like given
    held: bool = False
    kernel = kr.SETPOINT
    is_setpoint = True

    if TYPE_CHECKING:   # the constructor takes array_like (see PlanarArm's)
        def __init__(self, q_d: ArrayLike, held: bool = False) -> None: ...

    def __post_init__(self) -> None:
        what = "Hold: q0" if self.held else "Setpoint: q_d"
        object.__setattr__(self, "q_d", _q(what, self.q_d))

    @classmethod
    def hold(cls, q0: ArrayLike) -> "Setpoint":
        """Hold the pose ``q0`` [rad]: a set point at the initial configuration."""
        return cls(q0, held=True)

    @property
    def q0(self) -> NDArray[np.float64]:
        """The held pose (= ``q_d``)."""
        return self.q_d

    def pack(self, arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        _check_n(self, arm, self.q_d, "q0" if self.held else "q_d")
        return np.array(self.q_d, dtype=np.float64), np.zeros((1, 1))

    def describe(self) -> dict[str, Any]:
        if self.held:
            return {"reference": "hold", "q0": self.q_d.tolist()}
        return {"reference": "setpoint", "q_d": self.q_d.tolist()}


def Hold(q0: ArrayLike) -> Setpoint:
    """Hold the pose ``q0`` [rad] (section 4.1.3): ``Setpoint.hold(q0)``.

    Examples
    --------
    >>> h = Hold([0.2, 0.1, -0.1])
    >>> isinstance(h, Setpoint), h.held, h.q0.tolist()
    (True, True, [0.2, 0.1, -0.1])
    """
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

    center: tuple[float, float] = (1.5, 0.0)
    radius: float = 0.5
    omega: float = 0.5
    phi: float = 0.0
    elbow: Literal["down", "up"] = "down"
    phase: float = 0.0
    kernel = kr.CIRCLE

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point("Circle", self.center))
        v.finite_scalar("Circle: radius", self.radius, positive=True)
        v.finite_scalar("Circle: omega", self.omega)
        v.finite_scalar("Circle: phi", self.phi)
        v.finite_scalar("Circle: phase", self.phase)
        v.choice("Circle: elbow", self.elbow, ("down", "up"))

    def pack(self, arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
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

    def task(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Desired end-effector position (N, 2) [m] and orientation (N,) [rad] at ``t``."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        a = self.omega * t + self.phase
        xy = np.column_stack([self.center[0] + self.radius * np.cos(a),
                              self.center[1] + self.radius * np.sin(a)])
        return xy, np.full(t.shape, float(self.phi))

    def describe(self) -> dict[str, Any]:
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

    Examples
    --------
    Through its samples, as scipy's spline, and held after the last one:

    >>> import numpy as np, planarm
    >>> from planarm.reference import *
    >>> arm = planarm.PlanarArm.seed()
    >>> from scipy.interpolate import CubicSpline
    >>> ts = np.array([0.0, 1.0, 2.0, 3.0])
    >>> qs = np.column_stack([np.sin(ts), np.cos(ts), ts / 3])
    >>> ref = JointTrajectory(ts, qs, bc="clamped")
    >>> q, qd, _ = ref.evaluate(arm, [0.5, 2.5, 4.0])
    >>> bool(np.allclose(q[:2], CubicSpline(ts, qs, bc_type="clamped")([0.5, 2.5])))
    True
    >>> q[2].round(12).tolist() == qs[-1].round(12).tolist(), qd[2].tolist()
    (True, [0.0, 0.0, 0.0])
    """

    t: NDArray[np.float64]   # read-only (N,) and (N, n), from the array_like given
    q: NDArray[np.float64]
    bc: str = "clamped"
    kernel = kr.SPLINE

    if TYPE_CHECKING:   # the constructor takes array_like (see PlanarArm's)
        def __init__(self, t: ArrayLike, q: ArrayLike, bc: str = "clamped") -> None: ...

    def __post_init__(self) -> None:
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

    def pack(self, arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        from scipy.interpolate import CubicSpline

        _check_n(self, arm, self.q[0], "q")
        with np.errstate(all="ignore"):
            cs = CubicSpline(self.t, self.q, axis=0, bc_type=self.bc)
        if not np.all(np.isfinite(cs.c)):
            raise ConfigError(f"JointTrajectory: t: samples {np.diff(self.t).min():g} s apart "
                              f"make a spline whose coefficients pass float64; expected samples "
                              f"further apart (or angles that change less between them)")
        m = self.t.shape[0] - 1
        rt = np.zeros((m + 1, 1 + 4 * arm.n))
        rt[:, 0] = self.t
        for p in range(4):  # scipy's c[k] multiplies (t - t_i)^(3 - k)
            rt[:m, 1 + p::4] = cs.c[3 - p]
        rt[m, 1::4] = self.q[-1]
        return np.array([4.0]), rt

    def describe(self) -> dict[str, Any]:
        return {"reference": "joint trajectory", "samples": int(self.t.shape[0]),
                "t_start": float(self.t[0]), "t_end": float(self.t[-1]), "bc": self.bc}


@functools.lru_cache(maxsize=256)
def _unreachable_point(center: tuple[float, float], radius: float, phi: float,
                       lengths: tuple[float, ...]) -> tuple[float, float] | None:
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


# -- trajectories beyond the report ---------------------------------------------------------

def quintic_coefficients(T: float, p0: ArrayLike, p1: ArrayLike, v0: ArrayLike = 0.0,
                         v1: ArrayLike = 0.0, a0: ArrayLike = 0.0, a1: ArrayLike = 0.0
                         ) -> NDArray[np.float64]:
    """Coefficients c_0..c_5 of the quintic p(s), s in [0, T], meeting position,
    velocity and acceleration at both ends (shape (6,) or (6, k) for vectors).

    Examples
    --------
    Rest to rest from 0 to 1 in 1 s: ``10 s^3 - 15 s^4 + 6 s^5``.

    >>> quintic_coefficients(1.0, 0.0, 1.0).round(12).tolist()
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0]
    """
    T = v.finite_scalar("quintic: T", T, positive=True)
    names = ("p0", "p1", "v0", "v1", "a0", "a1")
    vals = [_finite_floats(f"quintic: {k}", x) for k, x in zip(names, (p0, p1, v0, v1, a0, a1))]
    try:
        p0, p1, v0, v1, a0, a1 = np.broadcast_arrays(*vals)
    except ValueError:
        raise ConfigError(f"quintic: expected boundary values of matching shapes, got "
                          f"{', '.join(f'{k} {a.shape}' for k, a in zip(names, vals))}") from None
    if p0.ndim > 1:
        raise ConfigError(f"quintic: expected boundary values of shape () or (k,), got {p0.shape}")
    T = np.float64(T)   # a Python float's ** raises OverflowError; numpy gives inf
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        T2, T3, T4, T5 = T**2, T**3, T**4, T**5
        c0, c1, c2 = p0, v0, a0 / 2.0
        h = p1 - p0 - v0 * T - a0 * T2 / 2.0
        dv = v1 - v0 - a0 * T
        da = a1 - a0
        c3 = 10 * h / T3 - 4 * dv / T2 + da / (2 * T)
        c4 = -15 * h / T4 + 7 * dv / T3 - da / T2
        c5 = 6 * h / T5 - 3 * dv / T4 + da / (2 * T3)
        c = np.array([c0, c1, c2, c3, c4, c5])
    if not np.all(np.isfinite(c)):
        raise ConfigError(f"quintic: the coefficients overflow float64 for T = {T:g} s and "
                          f"these boundary values; expected a duration and boundary values "
                          f"whose ratios (h / T^5 and its like) float64 can hold")
    return c


@overload
def _limits(name: str, vals: None, n: int) -> None: ...
@overload
def _limits(name: str, vals: ArrayLike, n: int) -> NDArray[np.float64]: ...
def _limits(name: str, vals: ArrayLike | None, n: int) -> NDArray[np.float64] | None:
    if vals is None:
        return None
    a = _floats(name, vals, f"a number or {n} numbers > 0")
    if a.shape not in ((), (1,), (n,)):
        raise ConfigError(f"{name}: expected a number or {n} numbers > 0 (one per joint), "
                          f"got shape {a.shape}")
    a = np.broadcast_to(a, (n,)).copy()
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ConfigError(f"{name}: expected values > 0, got {np.asarray(vals).tolist()}")
    return a


@dataclass(frozen=True)
class PolyTrajectory(Reference):
    """Joint-space piecewise polynomials: ``breaks`` (P+1,) and ``coef`` (P, D, n),
    ``coef[i, p, j]`` multiplying ``(t - breaks[i])^p`` for joint j. Held outside.

    Examples
    --------
    One piece, joint 1 at ``t^2`` on [0, 1] (the others still), held after it:

    >>> import numpy as np, planarm
    >>> from planarm.reference import *
    >>> arm = planarm.PlanarArm.seed()
    >>> coef = np.zeros((1, 3, 3))
    >>> coef[0, 2, 0] = 1.0
    >>> q, qd, qdd = PolyTrajectory([0.0, 1.0], coef).evaluate(arm, [0.5, 2.0])
    >>> q[:, 0].tolist(), qd[:, 0].tolist(), qdd[:, 0].tolist()
    ([0.25, 1.0], [1.0, 0.0], [2.0, 0.0])
    """

    breaks: NDArray[np.float64]   # read-only (P+1,) and (P, D, n), from the array_like given
    coef: NDArray[np.float64]
    kind: str = "polynomial"
    kernel = kr.SPLINE

    if TYPE_CHECKING:   # the constructor takes array_like (see PlanarArm's)
        def __init__(self, breaks: ArrayLike, coef: ArrayLike,
                     kind: str = "polynomial") -> None: ...

    def __post_init__(self) -> None:
        b, c = _pieces(self.kind, self.breaks, self.coef)
        object.__setattr__(self, "breaks", b)
        object.__setattr__(self, "coef", c)

    def pack(self, arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        P, D, n = self.coef.shape
        if n != arm.n:
            raise ConfigError(f"{self.kind}: expected {arm.n} joints for this arm, got {n}")
        rt = np.zeros((P + 1, 1 + D * n))
        rt[:, 0] = self.breaks
        for j in range(n):
            rt[:P, 1 + D * j:1 + D * (j + 1)] = self.coef[:, :, j]
        return np.array([float(D)]), rt

    def check_limits(self, arm: PlanarArm, t: ArrayLike | None = None, *,
                     amax: ArrayLike | None = None) -> None:
        """:meth:`Reference.check_limits`; with ``t`` None, exactly: each piece's
        position, speed and acceleration at its ends and where its derivative is zero
        (the real roots of the derivative polynomial)."""
        if t is not None:
            return super().check_limits(arm, t, amax=amax)
        v.check_arm(arm)
        P, D, n = self.coef.shape
        if n != arm.n:
            raise ConfigError(f"{self.kind}: expected {arm.n} joints for this arm, got {n}")
        amax = _limits(f"{self.kind}: amax", amax, n)
        P_ = np.polynomial.polynomial
        found = []
        for i in range(P):
            h = float(self.breaks[i + 1] - self.breaks[i])
            for j in range(n):
                c: NDArray[np.floating[Any]] = self.coef[i, :, j]
                for kind in ("q", "qd", "qdd"):
                    dc = P_.polyder(c) if len(c) > 1 else np.zeros(1)
                    roots: ArrayLike = P_.polyroots(dc) if np.any(dc != 0) and len(dc) > 1 else []
                    s_ = [0.0, h] + [float(r.real) for r in np.atleast_1d(roots)
                                     if abs(r.imag) <= 1e-12 * max(1.0, abs(r)) and
                                     0.0 < r.real < h]
                    vals = P_.polyval(np.array(s_), c)
                    for k in np.nonzero(_over(arm, amax, kind, vals, j))[0]:
                        found.append((float(self.breaks[i] + s_[k]), j, kind, float(vals[k])))
                    c = dc
        _raise_first_violation(self.kind, arm, amax, found)

    def describe(self) -> dict[str, Any]:
        return {"reference": self.kind, "pieces": int(self.coef.shape[0]),
                "t_start": float(self.breaks[0]), "t_end": float(self.breaks[-1])}



def quintic(q0: ArrayLike, q1: ArrayLike, T: float, *, qd0: ArrayLike = 0.0,
            qd1: ArrayLike = 0.0, qdd0: ArrayLike = 0.0, qdd1: ArrayLike = 0.0,
            t0: float = 0.0, vmax: ArrayLike | None = None, amax: ArrayLike | None = None,
            arm: PlanarArm | None = None) -> PolyTrajectory:
    """Quintic point-to-point motion from ``q0`` to ``q1`` in ``T`` seconds, meeting
    the given boundary velocities and accelerations exactly (default rest to rest).

    ``vmax``/``amax`` (per joint or scalar) are checked: a motion that exceeds them
    raises :class:`planarm.ConfigError` naming the joint, before any simulation.
    With ``arm``, the motion is also checked exactly against the arm's joint limits
    (position ``q_min, q_max`` and speed ``qd_max``, and ``amax``): a violation
    raises a ConfigError naming the joint, the time and the limit.

    Examples
    --------
    Rest to rest in 2 s: halfway at 1 s, at ``15 / 8 * (q1 - q0) / T`` the fastest:

    >>> import numpy as np, planarm
    >>> from planarm.reference import *
    >>> arm = planarm.PlanarArm.seed()
    >>> ref = quintic([0.0, 0.0, 0.0], [1.0, 0.5, -0.5], 2.0)
    >>> q, qd, _ = ref.evaluate(arm, [1.0])
    >>> q.round(12).tolist(), qd.round(12).tolist()
    ([[0.5, 0.25, -0.25]], [[0.9375, 0.46875, -0.46875]])
    """
    q0 = np.atleast_1d(_finite_floats("quintic: q0", q0))
    q1 = np.atleast_1d(_finite_floats("quintic: q1", q1))
    if q0.shape != q1.shape or q0.ndim != 1 or q0.size == 0:
        raise ConfigError(f"quintic: q0 and q1 must have the same shape (n,), got {q0.shape} "
                          f"and {q1.shape}")
    for k, x in (("qd0", qd0), ("qd1", qd1), ("qdd0", qdd0), ("qdd1", qdd1)):
        a = _finite_floats(f"quintic: {k}", x)
        if a.shape not in ((), (1,), q0.shape):
            raise ConfigError(f"quintic: {k}: expected a number or shape {q0.shape}, "
                              f"got shape {a.shape}")
    t0 = v.finite_scalar("quintic: t0", t0)
    T = v.finite_scalar("quintic: T", T, positive=True)
    c = quintic_coefficients(T, q0, q1, qd0, qd1, qdd0, qdd1)
    s = np.linspace(0.0, T, 2001)
    with np.errstate(over="ignore", invalid="ignore"):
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
    traj = PolyTrajectory(np.array([t0, t0 + T]), c[None, :, :], kind="quintic")
    if arm is not None:
        traj.check_limits(v.check_arm(arm), amax=amax)
    return traj


def trapezoidal(q0: ArrayLike, q1: ArrayLike, vmax: ArrayLike | None, amax: ArrayLike, *,
                t0: float = 0.0, arm: PlanarArm | None = None) -> PolyTrajectory:
    """Synchronised trapezoidal-velocity motion: every joint follows the same normalised
    profile (accelerate, cruise, decelerate; a triangle when there is no room to cruise),
    timed so that no joint exceeds its ``vmax`` or ``amax`` and all arrive together.

    With ``arm``, ``vmax=None`` takes the arm's ``qd_max`` (each given ``vmax`` is
    also capped by it), and ``q0``, ``q1`` must lie within its position limits (the
    motion between them is monotone), else a ConfigError names the joint and limit.
    Without an arm, ``vmax`` is required (None raises a ConfigError), and ``amax``
    always is.

    Examples
    --------
    The joint with the longest way sets the time; all arrive together, none faster
    than ``vmax``:

    >>> import numpy as np, planarm
    >>> from planarm.reference import *
    >>> arm = planarm.PlanarArm.seed()
    >>> ref = trapezoidal([0.0, 0.0, 0.0], [1.0, 0.5, 0.2], vmax=1.0, amax=2.0)
    >>> T = ref.breaks[-1]
    >>> round(float(T), 6)                    # 1 rad at 1 rad/s plus 0.5 s of ramps
    1.5
    >>> q, qd, _ = ref.evaluate(arm, np.linspace(0.0, T, 301))
    >>> q[-1].round(12).tolist(), bool(np.abs(qd).max() <= 1.0 + 1e-12)
    ([1.0, 0.5, 0.2], True)
    """
    q0 = np.atleast_1d(_finite_floats("trapezoidal: q0", q0))
    q1 = np.atleast_1d(_finite_floats("trapezoidal: q1", q1))
    if q0.shape != q1.shape or q0.ndim != 1 or q0.size == 0:
        raise ConfigError(f"trapezoidal: q0 and q1 must have the same shape (n,), got "
                          f"{q0.shape} and {q1.shape}")
    t0 = v.finite_scalar("trapezoidal: t0", t0)
    n = q0.shape[0]
    if arm is not None:
        v.check_arm(arm)
        if arm.n != n:
            raise ConfigError(f"trapezoidal: expected {arm.n} joints for this arm, got {n}")
        vmax = _arm_speeds("trapezoidal", arm, vmax, required=True)
    vmax = _limits("trapezoidal: vmax", vmax, n)
    if vmax is None:   # (with an arm, _arm_speeds takes its qd_max or refuses)
        raise ConfigError("trapezoidal: vmax: expected a speed limit [rad/s] (a number or "
                          "one per joint) or an arm with qd_max, got None")
    if amax is None:
        raise ConfigError("trapezoidal: amax: expected an acceleration limit [rad/s^2] (a "
                          "number or one per joint), got None")
    amax = _limits("trapezoidal: amax", amax, n)
    d = q1 - q0
    D = np.abs(d)
    if not np.all(np.isfinite(d)):
        raise ConfigError("trapezoidal: q1 - q0 overflows float64; expected smaller angles")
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
    traj = PolyTrajectory(breaks, coef, kind="trapezoidal")
    if arm is not None:
        traj.check_limits(arm, amax=amax)
    return traj


def _arm_speeds(owner: str, arm: PlanarArm, vmax: ArrayLike | None, *, required: bool
                ) -> NDArray[np.float64] | None:
    """``vmax`` capped by the arm's ``qd_max`` (None: the arm's, where finite)."""
    if vmax is None:
        if not arm.has_velocity_limits:
            if required:
                raise ConfigError(f"{owner}: vmax: expected a speed limit [rad/s] or an arm "
                                  f"with qd_max, got None and an arm without speed limits")
            return None
        if not np.all(np.isfinite(arm.qd_max)):
            j = int(np.nonzero(~np.isfinite(arm.qd_max))[0][0])
            raise ConfigError(f"{owner}: vmax: joint {j + 1} of the arm has no qd_max; give "
                              f"vmax")
        return arm.qd_max.copy()
    return np.minimum(_limits(f"{owner}: vmax", vmax, arm.n), arm.qd_max)


def _segment_time(D: NDArray[np.float64], vmax: NDArray[np.float64] | None,
                  amax: NDArray[np.float64] | None) -> float:
    """Shortest rest-to-rest time [s] over distances ``D`` (n,) under the limits (n,)
    or None: trapezoidal (or triangular) with both, ``D / vmax`` or ``2 sqrt(D / amax)``
    with one; the slowest joint's."""
    T = np.zeros_like(D)
    if vmax is not None and amax is not None:
        tri = D <= vmax * vmax / amax
        T = np.where(tri, 2.0 * np.sqrt(D / amax), D / vmax + vmax / amax)
    elif vmax is not None:
        T = D / vmax
    else:
        assert amax is not None, "via_points asks for vmax or amax"
        T = 2.0 * np.sqrt(D / amax)
    return float(np.max(T))


def via_points(q: ArrayLike, *, vmax: ArrayLike | None = None, amax: ArrayLike | None = None,
               arm: PlanarArm | None = None, t0: float = 0.0) -> PolyTrajectory:
    r"""A joint trajectory through via points, timed within speed and acceleration limits.

    A C2 cubic spline (``scipy.interpolate.CubicSpline``, clamped: at rest at the
    first and last points) passes exactly through every row of ``q``, at break times
    whose segment lengths start from the shortest rest-to-rest (trapezoidal) time of
    each segment. The whole spline is then time-scaled by

    .. math:: \lambda = \max\left(\max_{t,j} \frac{|\dot q_j|}{v_j},\;
              \sqrt{\max_{t,j} \frac{|\ddot q_j|}{a_j}}\right)

    (peaks found exactly: a cubic's speed peaks at its ends or where ``qdd = 0``, its
    acceleration at its ends), so that the tightest limit is just met and none is
    exceeded: ``q(t) = s(t / lambda)``. The result gives exact ``q, qd, qdd`` at any
    time (the trajectory's velocities and accelerations, never None).

    Parameters
    ----------
    q : array_like, shape (N, n)
        Via points [rad], N >= 2, consecutive rows different.
    vmax : float or array_like (n,), optional
        Speed limits [rad/s]; default the arm's ``qd_max`` (given ones are capped by it).
    amax : float or array_like (n,), optional
        Acceleration limits [rad/s^2]. At least one of ``vmax``, ``amax`` (or the
        arm's ``qd_max``) is needed.
    arm : PlanarArm, optional
        Its joint limits are applied; the spline between via points must stay within
        its position limits (a cubic may overshoot a via point), else a ConfigError
        names the joint, the time and the limit.
    t0 : float
        Start time [s].

    Returns
    -------
    PolyTrajectory
        Of kind ``"via points"``; ``breaks`` are the times [s] at the via points.

    Raises
    ------
    ConfigError
        For bad shapes, non-finite or equal consecutive points, no limits, or a
        trajectory that leaves the arm's position limits.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> pts = [[0.0, 0.0, 0.0], [0.5, -0.5, 0.2], [1.0, 0.5, 0.9], [1.5, 0.0, 0.0]]
    >>> ref = via_points(pts, vmax=2.0, amax=4.0)
    >>> q, qd, qdd = ref.evaluate(planarm.PlanarArm.seed(), ref.breaks)
    >>> np.allclose(q, pts), np.allclose(qd[[0, -1]], 0.0)
    (True, True)
    >>> t = np.linspace(ref.breaks[0], ref.breaks[-1], 2001)
    >>> q, qd, qdd = ref.evaluate(planarm.PlanarArm.seed(), t)
    >>> bool(np.abs(qd).max() <= 2.0 + 1e-9 and np.abs(qdd).max() <= 4.0 + 1e-9)
    True
    """
    from scipy.interpolate import CubicSpline

    Q = _floats("via_points: q", q, "joint angles of shape (N, n)")
    if Q.ndim != 2 or Q.shape[0] < 2 or Q.shape[1] < 1:
        raise ConfigError(f"via_points: q: expected shape (N, n) with N >= 2 via points, "
                          f"got shape {Q.shape}")
    if not np.all(np.isfinite(Q)):
        i, j = np.argwhere(~np.isfinite(Q))[0]
        raise ConfigError(f"via_points: q: expected finite angles [rad], got {Q[i, j]} at "
                          f"point {i}, joint {j + 1}")
    N, n = Q.shape
    t0 = v.finite_scalar("via_points: t0", t0)
    if arm is not None:
        v.check_arm(arm)
        if arm.n != n:
            raise ConfigError(f"via_points: q: expected {arm.n} joints for this arm, got {n}")
        vmax = _arm_speeds("via_points", arm, vmax, required=False)
    vmax = _limits("via_points: vmax", vmax, n)
    amax = _limits("via_points: amax", amax, n)
    if vmax is None and amax is None:
        raise ConfigError("via_points: expected vmax or amax (or an arm with qd_max), "
                          "got neither")
    D = np.abs(np.diff(Q, axis=0))
    same = np.nonzero(np.all(D == 0.0, axis=1))[0]
    if same.size:
        raise ConfigError(f"via_points: q: points {same[0]} and {same[0] + 1} are equal; "
                          f"expected consecutive via points that differ")
    dt = np.array([_segment_time(D[i], vmax, amax) for i in range(N - 1)])
    breaks = np.concatenate([[0.0], np.cumsum(dt)])
    if not np.all(np.isfinite(breaks)) or np.any(np.diff(breaks) <= 0):
        raise ConfigError("via_points: the segment times overflow float64; expected "
                          "smaller angles or larger limits")
    sp = CubicSpline(breaks, Q, axis=0, bc_type="clamped")
    coef = np.stack([sp.c[3 - p] for p in range(4)], axis=1)     # (P, 4, n), c_p (t - t_i)^p
    h = np.diff(breaks)[:, None]
    # speed: a quadratic, extreme at the ends or at its vertex s* = -c2 / (3 c3)
    c1, c2, c3 = coef[:, 1], coef[:, 2], coef[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        s_star = np.where(c3 != 0.0, -c2 / (3.0 * c3), 0.0)
    s_star = np.clip(s_star, 0.0, h)
    speed = np.max(np.abs(np.stack([c1, c1 + 2 * c2 * h + 3 * c3 * h * h,
                                    c1 + 2 * c2 * s_star + 3 * c3 * s_star ** 2])), axis=0)
    accel = np.maximum(np.abs(2 * c2), np.abs(2 * c2 + 6 * c3 * h))
    lam = 0.0
    if vmax is not None:
        lam = max(lam, float(np.max(speed / vmax)))
    if amax is not None:
        lam = max(lam, float(np.sqrt(np.max(accel / amax))))
    coef = coef / lam ** np.arange(4)[None, :, None]
    traj = PolyTrajectory(t0 + lam * breaks, coef, kind="via points")
    if arm is not None:
        traj.check_limits(arm, amax=amax)
    return traj


def _check_reach(arm: PlanarArm, xs: NDArray[np.float64], ys: NDArray[np.float64],
                 phis: NDArray[np.float64], elbow: Literal["down", "up"], owner: str) -> None:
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
    (P, D, 3). Solved by IK for a 3-link arm (see the module docstring).

    Examples
    --------
    Its joint motion puts the end effector on the path:

    >>> import numpy as np, planarm
    >>> from planarm.reference import *
    >>> arm = planarm.PlanarArm.seed()
    >>> path = task_line((1.2, 0.0), (1.8, 0.4), 2.0)
    >>> q, _, _ = path.evaluate(arm, [0.0, 1.0, 2.0])
    >>> xy, phi = path.task([0.0, 1.0, 2.0])
    >>> bool(np.allclose(planarm.fk(arm, q), np.column_stack([xy, phi])))
    True
    """

    breaks: NDArray[np.float64]   # read-only (P+1,) and (P, D, 3), from the array_like given
    coef: NDArray[np.float64]
    elbow: Literal["down", "up"] = "down"
    kind: str = "task path"
    kernel = kr.TASK_POLY

    if TYPE_CHECKING:   # the constructor takes array_like (see PlanarArm's)
        def __init__(self, breaks: ArrayLike, coef: ArrayLike,
                     elbow: Literal["down", "up"] = "down",
                     kind: str = "task path") -> None: ...

    def __post_init__(self) -> None:
        b, c = _pieces(self.kind, self.breaks, self.coef, dims=3)
        object.__setattr__(self, "breaks", b)
        object.__setattr__(self, "coef", c)
        v.choice(f"{self.kind}: elbow", self.elbow, ("down", "up"))

    def task(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.empty((t.shape[0], 3))
        for k, ti in enumerate(t):
            i = int(np.clip(np.searchsorted(self.breaks, ti, side="right") - 1, 0,
                            len(self.breaks) - 2))
            s = np.clip(ti, self.breaks[0], self.breaks[-1]) - self.breaks[i]
            out[k] = sum(self.coef[i, p] * s**p for p in range(self.coef.shape[1]))
        return out[:, :2], out[:, 2]

    def pack(self, arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        ts = np.linspace(self.breaks[0], self.breaks[-1], 401)
        xy, phi = self.task(ts)
        _check_reach(arm, xy[:, 0], xy[:, 1], phi, self.elbow, self.kind)
        P, D, _ = self.coef.shape
        rt = np.zeros((P + 1, 1 + 3 * D))
        rt[:, 0] = self.breaks
        for j in range(3):
            rt[:P, 1 + D * j:1 + D * (j + 1)] = self.coef[:, :, j]
        return np.array([float(D), 1.0 if self.elbow == "down" else -1.0]), rt

    def describe(self) -> dict[str, Any]:
        xy, phi = self.task(self.breaks[[0, -1]])
        return {"reference": self.kind, "start": xy[0].tolist(), "end": xy[1].tolist(),
                "phi": phi.tolist(), "elbow": self.elbow,
                "t_end": float(self.breaks[-1])}

    def settable(self) -> tuple[str, ...]:
        """A line (:func:`task_line`) is changed by what it describes: ``start``,
        ``end`` [m], ``phi`` (at the start and the end) [rad], ``elbow`` and ``t_end``
        [s]; any other path by its fields."""
        if self.kind == "task line":
            return ("start", "end", "phi", "elbow", "t_end")
        return super().settable()

    def changed(self, **changes: Any) -> "TaskPath":
        """A copy with parameters changed; a line is drawn again by :func:`task_line`.

        Examples
        --------
        >>> line = task_line((2.3, 0.0), (2.8, 0.0), 2.0)
        >>> longer = line.changed(end=[2.7, 0.1], t_end=3.0)
        >>> longer.describe()["end"], longer.describe()["t_end"]
        ([2.7, 0.1], 3.0)
        """
        if self.kind != "task line":
            return dataclasses.replace(self, **changes)
        unknown = sorted(set(changes) - set(self.settable()))
        if unknown:
            raise ConfigError(f"task line: unknown parameter {unknown[0]!r}; accepted: "
                              f"{', '.join(self.settable())}")
        d = self.describe() | changes
        start = _point("task line", d["start"], ": start")
        end = _point("task line", d["end"], ": end")
        phi = v.numbers("task line: phi", d["phi"], "2 angles (start, end) [rad]")
        if phi.shape != (2,) or not np.all(np.isfinite(phi)):
            raise ConfigError(f"task line: phi: expected 2 finite angles (start, end) [rad], "
                              f"got {v.shown(d['phi'])}")
        v.choice("task line: elbow", d["elbow"], ("down", "up"))
        t0 = float(self.breaks[0])
        t_end = v.finite_scalar("task line: t_end", d["t_end"])
        if not t_end > t0:
            raise ConfigError(f"task line: t_end: expected a time after the line's start "
                              f"t = {t0:g} s, got {t_end:g}")
        return task_line(start, end, t_end - t0, phi0=float(phi[0]),
                         phi1=float(phi[1]), elbow=d["elbow"], t0=t0)


def task_line(p0: ArrayLike, p1: ArrayLike, T: float, *, phi0: float = 0.0,
              phi1: float | None = None, elbow: Literal["down", "up"] = "down",
              t0: float = 0.0) -> TaskPath:
    """A straight end-effector line from ``p0`` to ``p1`` [m] with quintic timing
    (rest to rest), the orientation going from ``phi0`` to ``phi1`` likewise.

    Examples
    --------
    >>> line = task_line((1.2, 0.0), (1.8, 0.4), 2.0, phi1=0.5)
    >>> xy, phi = line.task([0.0, 1.0, 2.0])
    >>> xy.round(12).tolist(), phi.round(12).tolist()
    ([[1.2, 0.0], [1.5, 0.2], [1.8, 0.4]], [0.0, 0.25, 0.5])
    """
    p0 = _point("task_line: p0", p0, "")
    p1 = _point("task_line: p1", p1, "")
    T = v.finite_scalar("task_line: T", T, positive=True)
    phi0 = v.finite_scalar("task_line: phi0", phi0)
    phi1 = None if phi1 is None else v.finite_scalar("task_line: phi1", phi1)
    t0 = v.finite_scalar("task_line: t0", t0)
    v.choice("task_line: elbow", elbow, ("down", "up"))
    phi1 = phi0 if phi1 is None else phi1
    c = quintic_coefficients(T, np.r_[p0, phi0], np.r_[p1, phi1])
    return TaskPath(np.array([t0, t0 + T]), c[None], elbow=elbow, kind="task line")


@dataclass(frozen=True)
class FigureEight(Reference):
    r"""A figure-eight (Lissajous 1:2) at fixed orientation:

    .. math:: x = c_x + a_x \sin(\omega t),\qquad y = c_y + a_y \sin(2 \omega t)

    Examples
    --------
    At a quarter period the end effector is at the right end of the eight:

    >>> import numpy as np, planarm
    >>> from planarm.reference import *
    >>> arm = planarm.PlanarArm.seed()
    >>> eight = FigureEight(center=(1.5, 0.0), ax=0.4, ay=0.25, omega=0.5)
    >>> q, _, _ = eight.evaluate(arm, [np.pi / 2 / 0.5])
    >>> planarm.fk(arm, q[0]).round(9).tolist()
    [1.9, 0.0, 0.0]
    """

    center: tuple[float, float] = (1.5, 0.0)
    ax: float = 0.4
    ay: float = 0.25
    omega: float = 0.5
    phi: float = 0.0
    elbow: Literal["down", "up"] = "down"
    kernel = kr.LISSAJOUS

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point("FigureEight", self.center))
        for name in ("ax", "ay"):
            object.__setattr__(self, name, v.finite_scalar(f"FigureEight: {name}",
                                                           getattr(self, name),
                                                           positive=True))
        for name in ("omega", "phi"):
            object.__setattr__(self, name, v.finite_scalar(f"FigureEight: {name}",
                                                           getattr(self, name)))
        v.choice("FigureEight: elbow", self.elbow, ("down", "up"))

    def task(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        xy = np.column_stack([self.center[0] + self.ax * np.sin(self.omega * t),
                              self.center[1] + self.ay * np.sin(2 * self.omega * t)])
        return xy, np.full(t.shape, float(self.phi))

    def pack(self, arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        ts = np.linspace(0.0, 2 * np.pi / max(abs(self.omega), 1e-12), 721)
        xy, phi = self.task(ts)
        _check_reach(arm, xy[:, 0], xy[:, 1], phi, self.elbow, "figure-eight")
        rp = np.array([self.center[0], self.center[1], self.ax, self.ay, self.omega,
                       2 * self.omega, 0.0, 0.0, self.phi,
                       1.0 if self.elbow == "down" else -1.0])
        return rp, np.zeros((1, 1))

    def describe(self) -> dict[str, Any]:
        return {"reference": "figure-eight", "center": list(self.center), "ax": self.ax,
                "ay": self.ay, "omega": self.omega, "phi": self.phi, "elbow": self.elbow}


def task_reference(reference: Reference, arm: PlanarArm, t: ArrayLike) -> NDArray[np.float64]:
    """The desired end-effector pose (N, 3) for a reference: the circle's own path, or
    the forward kinematics of the joint reference."""
    if hasattr(reference, "task"):
        xy, phi = reference.task(t)
        return np.column_stack([xy, phi])
    q, _, _ = reference.evaluate(arm, t)
    return fk(arm, q)
