r"""Excitation design: a periodic joint trajectory that makes the identification well posed.

The standard method of Swevers, Ganseman, Tukel, De Schutter and Van Brussel (1997,
"Optimal robot excitation and identification", IEEE Trans. Robotics and Automation
13(5)): each joint follows a finite Fourier series of fundamental
:math:`\omega_f = 2\pi / T`,

.. math:: q_i(t) = q_{0,i} + \sum_{l=1}^{H} \frac{a_{il}}{\omega_f l}\sin(\omega_f l t)
          - \frac{b_{il}}{\omega_f l}\cos(\omega_f l t),

periodic (so that the data can be averaged over periods and their spectrum is known)
and band-limited to :math:`H \omega_f`. The coefficients minimise the condition number
of the identification's base regressor (:func:`planarm.identification.base_parameters`)
stacked on a time grid, subject to joint position, velocity, acceleration and torque
limits on the same grid, by SLSQP (``scipy.optimize.minimize``). Two further equality
constraints, eliminated exactly by writing :math:`a_{i1} = -\sum_{l>1} a_{il}` and
:math:`b_{i1} = -\sum_{l>1} l\, b_{il}`, make the trajectory start (and end each period)
at rest, :math:`\dot q(0) = \ddot q(0) = 0`, so that a real arm can be brought to
:math:`q(0)` and started without a jump.

The limits are imposed on the design grid and checked afterwards on a grid 100 times
finer; if the finer grid finds a violation, the amplitudes (``a, b``, not ``q0``) are
scaled down until none is left. The Coulomb friction column ``sign(qd)`` of the
regressor is replaced, for the design only, by ``tanh(qd / 0.05)`` (the optimiser needs a
smooth objective).

The result, an :class:`Excitation`, is a planarm reference (:mod:`planarm.reference`):
:func:`planarm.simulate` plays it through the tabulated piecewise-polynomial reference
(quintic Hermite pieces matching ``q``, ``qd`` and ``qdd`` of the series at knots
:math:`T / (40 H)` apart: an interpolation error below 1e-9 rad for the defaults), and
:meth:`Excitation.to_csv` writes it as a table ``t, q, qd, qdd`` for a real controller.

Examples
--------
>>> import numpy as np, planarm
>>> arm = planarm.PlanarArm([1.0, 0.8], [2.0, 1.0])
>>> ex = planarm.excitation(arm, period=4.0, harmonics=2, cycles=1, grid=40, maxiter=30)
>>> q, qd, qdd = ex.exact([0.0, 4.0])
>>> bool(np.allclose(qd, 0.0) and np.allclose(qdd, 0.0) and np.allclose(q[0], q[1]))
True
>>> bool(np.all(np.abs(ex.exact(np.linspace(0, 4, 2001))[1]) <= 2.0 + 1e-9))
True
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from ._kernels import references as kr
from .errors import ConfigError
from .model import PlanarArm
from .reference import Reference, quintic_coefficients

if TYPE_CHECKING:
    from .identification import Friction

_Arr = NDArray[np.float64]
#: the motion of a coefficient vector x: q, qd, qdd on a grid, each (T, n)
_Motion = Callable[[_Arr], tuple[_Arr, _Arr, _Arr]]

__all__ = ["excitation", "Excitation"]

#: smoothing speed [rad/s] of the Coulomb column in the design objective
DESIGN_SMOOTHING = 0.05
#: knots of the tabulated reference per period of the highest harmonic
KNOTS_PER_HARMONIC = 40
#: the limits are checked after the design on a grid this many times finer
CHECK_REFINEMENT = 100


def _basis(t: _Arr, period: float, H: int) -> tuple[_Arr, _Arr, _Arr]:
    """(T, 2H) matrices giving q - q0, qd, qdd from the stacked (a_1..a_H, b_1..b_H)."""
    w = 2.0 * np.pi / period
    lw = w * np.arange(1, H + 1)
    s, c = np.sin(np.outer(t, lw)), np.cos(np.outer(t, lw))
    Bq = np.hstack([s / lw, -c / lw])
    Bqd = np.hstack([c, s])
    Bqdd = np.hstack([-s * lw, c * lw])
    return Bq, Bqd, Bqdd


def _reduction(H: int) -> _Arr:
    """(2H, 2H-2) map from the free (a_2..a_H, b_2..b_H) to all (a, b) with
    sum_l a_l = 0 and sum_l l b_l = 0 (rest at t = 0)."""
    R = np.zeros((2 * H, 2 * H - 2))
    for l in range(1, H):
        R[l, l - 1] = 1.0
        R[0, l - 1] = -1.0
        R[H + l, H - 1 + l - 1] = 1.0
        R[H, H - 1 + l - 1] = -(l + 1.0)
    return R


@dataclass(frozen=True, repr=False)
class Excitation(Reference):
    r"""A periodic Fourier-series joint trajectory (Swevers et al.), a planarm reference.

    .. math:: q_i(t) = q_{0,i} + \sum_l \frac{a_{il}}{\omega_f l}\sin(\omega_f l t)
              - \frac{b_{il}}{\omega_f l}\cos(\omega_f l t), \quad \omega_f = 2\pi/T

    for ``0 <= t <= cycles * period``; held at rest after that (the series is at rest at
    each period's end when it was designed by :func:`excitation`).

    Parameters
    ----------
    q0 : array_like, shape (n,)
        Offsets [rad].
    a, b : array_like, shape (n, H)
        Coefficients [rad/s].
    period : float
        ``T`` [s], > 0.
    cycles : int
        Periods played, >= 1.
    cond : float
        The design's condition number (NaN when not designed).

    Examples
    --------
    >>> import numpy as np, planarm
    >>> ex = Excitation([0.1], [[0.5, -0.5]], [[0.2, -0.1]], period=2.0, cycles=1)
    >>> q, qd, qdd = ex.evaluate(planarm.PlanarArm([1.0], [1.0]), [0.3, 1.1])
    >>> bool(np.allclose(q, ex.exact([0.3, 1.1])[0], atol=1e-9))
    True
    """

    q0: _Arr
    a: _Arr
    b: _Arr
    period: float
    cycles: int = 1
    cond: float = float("nan")
    kernel = kr.SPLINE

    def __post_init__(self) -> None:
        q0 = v.numbers("Excitation: q0", self.q0, "joint offsets [rad], shape (n,)")
        a = v.numbers("Excitation: a", self.a, "coefficients [rad/s], shape (n, H)")
        b = v.numbers("Excitation: b", self.b, "coefficients [rad/s], shape (n, H)")
        if q0.ndim != 1 or q0.shape[0] < 1:
            raise ConfigError(f"Excitation: q0: expected shape (n,), got {q0.shape}")
        n = q0.shape[0]
        if a.ndim != 2 or a.shape[0] != n or a.shape[1] < 1:
            raise ConfigError(f"Excitation: a: expected shape ({n}, H) with H >= 1, got "
                              f"{a.shape}")
        if b.shape != a.shape:
            raise ConfigError(f"Excitation: b: expected shape {a.shape} (that of a), got "
                              f"{b.shape}")
        for name, arr in (("q0", q0), ("a", a), ("b", b)):
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"Excitation: {name}: expected finite values")
            arr.setflags(write=False)
        period = v.finite_scalar("Excitation: period", self.period, positive=True)
        cycles = v.integer("Excitation: cycles", self.cycles, minimum=1)
        object.__setattr__(self, "q0", q0)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "period", period)
        object.__setattr__(self, "cycles", cycles)
        object.__setattr__(self, "cond", float(self.cond))

    def __repr__(self) -> str:
        return (f"Excitation({self.n} joints, {self.harmonics} harmonics, period "
                f"{self.period:g} s x {self.cycles}, cond {self.cond:.4g})")

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q0.shape[0])

    @property
    def harmonics(self) -> int:
        """Number of harmonics ``H``."""
        return int(self.a.shape[1])

    @property
    def duration(self) -> float:
        """``cycles * period`` [s]."""
        return self.cycles * self.period

    @property
    def start(self) -> _Arr:
        """``q(0)`` [rad], shape (n,): where the arm must be before it starts."""
        return cast("_Arr", self.exact([0.0])[0][0])

    def exact(self, t: ArrayLike) -> tuple[_Arr, _Arr, _Arr]:
        """``q, qd, qdd`` of the series at times ``t`` (N,), each (N, n), evaluated
        exactly (no table); the series continues periodically beyond ``duration``."""
        t = np.atleast_1d(v.numbers("Excitation.exact: t", t, "times [s], shape (N,)"))
        if t.ndim != 1:
            raise ConfigError(f"Excitation.exact: t: expected finite times [s] of shape (N,), "
                              f"got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            i = int(np.flatnonzero(~np.isfinite(t))[0])
            raise ConfigError(f"Excitation.exact: t: expected finite times [s], got {t[i]} at "
                              f"index {i}")
        Bq, Bqd, Bqdd = _basis(t, self.period, self.harmonics)
        ab = np.hstack([self.a, self.b]).T           # (2H, n)
        return self.q0 + Bq @ ab, Bqd @ ab, Bqdd @ ab

    def pack(self, arm: PlanarArm) -> tuple[_Arr, _Arr]:
        v.check_arm(arm)
        if arm.n != self.n:
            raise ConfigError(f"Excitation: expected a {self.n}-link arm, got {arm.n} links")
        P = self.cycles * KNOTS_PER_HARMONIC * self.harmonics
        knots = np.linspace(0.0, self.duration, P + 1)
        q, qd, qdd = self.exact(knots)
        h = knots[1] - knots[0]
        c = quintic_coefficients(h, q[:-1].ravel(), q[1:].ravel(), qd[:-1].ravel(),
                                 qd[1:].ravel(), qdd[:-1].ravel(), qdd[1:].ravel())
        c = c.reshape(6, P, self.n)                    # (D, P, n)
        rt = np.zeros((P + 1, 1 + 6 * self.n))
        rt[:, 0] = knots
        for j in range(self.n):
            rt[:P, 1 + 6 * j:1 + 6 * (j + 1)] = c[:, :, j].T
        return np.array([6.0]), rt

    def describe(self) -> dict[str, Any]:
        return {"reference": "excitation", "period": self.period,
                "harmonics": self.harmonics, "cycles": self.cycles, "cond": self.cond}

    def table(self, dt: float = 0.001) -> tuple[_Arr, _Arr, _Arr, _Arr]:
        """``t, q, qd, qdd`` sampled every ``dt`` seconds over ``[0, duration]``."""
        dt = v.finite_scalar("dt", dt, positive=True)
        ratio = self.duration / dt
        steps = int(round(ratio))
        if steps < 1 or steps > 50_000_000:
            raise ConfigError(f"dt: expected a step that gives 1 to 50,000,000 samples over "
                              f"{self.duration:g} s, got {dt:g} s")
        if abs(ratio - steps) > 1e-9 * max(1.0, ratio):   # rows past the end, or short of it
            raise ConfigError(f"dt: expected a step that divides the duration {self.duration:g} "
                              f"s (a whole number of samples), got {dt:g} s: "
                              f"{ratio:.6g} samples")
        t = np.linspace(0.0, steps * dt, steps + 1)
        return (t, *self.exact(t))

    def to_csv(self, path: str | os.PathLike[str], dt: float = 0.001) -> None:
        """Write ``t, q1..qn, qd1..qdn, qdd1..qddn`` every ``dt`` seconds to ``path``
        (a header row, then one row per sample; written atomically)."""
        from ._files import atomic_write_text, check_output_file

        t, q, qd, qdd = self.table(dt)
        check_output_file(path)
        n = self.n
        header = ",".join(["t", *(f"q{i + 1}" for i in range(n)), *(f"qd{i + 1}" for i in
                           range(n)), *(f"qdd{i + 1}" for i in range(n))])
        data = np.column_stack([t, q, qd, qdd])
        rows = "\n".join(",".join(f"{x:.12g}" for x in row) for row in data)
        atomic_write_text(path, header + "\n" + rows + "\n")


#: the most SLSQP iterations :func:`excitation` takes (SciPy counts them in a C int)
MAX_ITER = 2**31 - 1


def _limits(name: str, value: ArrayLike | None, n: int, default: float | None) -> _Arr:
    if value is None:
        value = default
    a = v.numbers(name, value, f"a number or {n} numbers > 0")
    if a.shape not in ((), (n,)):
        raise ConfigError(f"{name}: expected a number or {n} numbers (one per joint), got "
                          f"shape {a.shape}")
    a = np.broadcast_to(a, (n,)).astype(np.float64)
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ConfigError(f"{name}: expected finite values > 0, got {a.tolist()}")
    return a


def _qlim(value: ArrayLike | None, arm: PlanarArm) -> _Arr:
    """The position limits: given (within the arm's own), else (-pi, pi) within the
    arm's."""
    n = arm.n
    own = np.column_stack([arm.q_min, arm.q_max])
    if value is None:
        out = np.column_stack([np.maximum(own[:, 0], -np.pi), np.minimum(own[:, 1], np.pi)])
        empty = np.nonzero(out[:, 0] >= out[:, 1])[0]
        if empty.size:   # a joint whose whole range lies beyond (-pi, pi)
            j = empty[0]
            raise ConfigError(f"q_limits: joint {j + 1}'s position limits [{own[j, 0]:g}, "
                              f"{own[j, 1]:g}] rad leave nothing of the default (-pi, pi); "
                              f"expected q_limits within them")
        return out
    a = v.numbers("q_limits", value, f"(lower, upper) [rad] per joint, shape ({n}, 2)")
    if a.shape == (2,):
        a = np.tile(a, (n, 1))
    if a.shape != (n, 2):
        raise ConfigError(f"q_limits: expected (lower, upper) [rad] per joint, shape ({n}, 2) "
                          f"or (2,), got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a[:, 1] <= a[:, 0]):
        raise ConfigError(f"q_limits: expected finite limits with lower < upper, got "
                          f"{a.tolist()}")
    out = np.nonzero((a[:, 0] < own[:, 0]) | (a[:, 1] > own[:, 1]))[0]
    if out.size:
        j = out[0]
        raise ConfigError(f"q_limits: joint {j + 1}'s [{a[j, 0]:g}, {a[j, 1]:g}] rad goes "
                          f"beyond the arm's position limits [{own[j, 0]:g}, {own[j, 1]:g}] "
                          f"rad (the trajectory would run into its stops)")
    return a


def _within(name: str, a: _Arr, own: _Arr, unit: str) -> _Arr:
    """Limits ``a`` (n,) that do not exceed the arm's ``own`` (n,; inf for none)."""
    out = np.nonzero(a > own)[0]
    if out.size:
        j = out[0]
        raise ConfigError(f"{name}: joint {j + 1}'s {a[j]:g} {unit} is above the arm's own "
                          f"limit {own[j]:g} {unit}")
    return a


def excitation(arm: PlanarArm, period: float = 10.0, harmonics: int = 5, *,
               cycles: int = 2, q_limits: ArrayLike | None = None,
               qd_max: ArrayLike | None = None,
               qdd_max: ArrayLike | None = 10.0, tau_max: ArrayLike | None = None,
               seed: int = 0, grid: int | None = None, friction: Friction = "viscous+coulomb",
               armature: bool = True, maxiter: int = 100) -> Excitation:
    r"""Design an excitation trajectory: a Fourier series minimising the regressor's
    condition number within joint limits (Swevers et al.; see the module).

    Parameters
    ----------
    arm : PlanarArm
        The nominal arm (its lengths and gravity give the regressor, its inertia the
        torques checked against ``tau_max``).
    period : float
        Fundamental period ``T`` [s], > 0. Default 10.
    harmonics : int
        ``H`` >= 2 (the rest-start constraints use one harmonic's coefficients). Default 5.
    cycles : int
        Periods the reference plays, >= 1. Default 2 (20 s with the defaults).
    q_limits : array_like, shape (n, 2) or (2,), optional
        Joint position limits (lower, upper) [rad]; default (-pi, pi) for each joint,
        narrowed to the arm's own limits (``arm.q_min``, ``arm.q_max``). Limits beyond
        the arm's are refused.
    qd_max, qdd_max : float or array_like (n,)
        Velocity [rad/s] and acceleration [rad/s^2] limits, > 0. Defaults 2 (or the
        arm's ``qd_max`` where that is lower) and 10; a ``qd_max`` above the arm's is
        refused.
    tau_max : float or array_like (n,), optional
        Torque limits [N m] (rigid-body torque of ``arm``), > 0; default the arm's
        ``tau_max`` where it has one, else none; above the arm's is refused.
    seed : int
        Seed of the random initial coefficients.
    grid : int, optional
        Design grid points per period, >= 4 H. Default 60, or 4 H for more than 15
        harmonics.
    friction, armature
        The regressor's columns, as in :func:`planarm.identify`.
    maxiter : int
        SLSQP iterations, >= 1.

    Returns
    -------
    Excitation

    Raises
    ------
    ConfigError
        A bad option, or limits no trajectory can meet (``tau_max`` below the
        gravity torque of the limits' midpoint).

    Examples
    --------
    >>> import planarm
    >>> ex = planarm.excitation(planarm.PlanarArm([1.0], [1.0]), period=2.0, harmonics=2,
    ...                         cycles=1, grid=20, maxiter=20)
    >>> ex.harmonics, ex.cycles, ex.duration
    (2, 1, 2.0)
    """
    from scipy.optimize import minimize

    from .dynamics import inverse_dynamics
    from .identification import base_parameters, full_regressor

    v.check_arm(arm)
    n = arm.n
    period = v.finite_scalar("period", period, positive=True)
    H = v.integer("harmonics", harmonics, minimum=2)
    cycles = v.integer("cycles", cycles, minimum=1)
    grid = v.integer("grid", max(60, 4 * H) if grid is None else grid, minimum=4 * H,
                     note=f" (4 points per period of the highest harmonic, for {H} "
                          f"harmonics)")
    maxiter = v.integer("maxiter", maxiter, minimum=1)
    if maxiter > MAX_ITER:   # SciPy's SLSQP counts in a C int: 2**31 wrapped to 0 iterations
        raise ConfigError(f"maxiter: expected an integer from 1 to {MAX_ITER} (SLSQP's "
                          f"counter), got {maxiter}")
    # the largest arrays, before anything is built: the constraint matrix (6 grid n rows
    # of n (2 H - 1)) and the finer check's basis (3 of grid CHECK_REFINEMENT rows of 2 H)
    v.fits_memory("grid", f"grid = {grid:,} for {arm.n} joints and {H} harmonics",
                  8.0 * (6.0 * grid * arm.n * arm.n * (2 * H - 1)
                         + 6.0 * grid * CHECK_REFINEMENT * H),
                  "linear constraints and finer check")
    seed = v.integer("seed", seed, minimum=0)
    qlim = _qlim(q_limits, arm)
    vmax = (np.minimum(2.0, arm.qd_max) if qd_max is None
            else _within("qd_max", _limits("qd_max", qd_max, n, None), arm.qd_max, "rad/s"))
    amax = _limits("qdd_max", qdd_max, n, 10.0)
    if tau_max is None:
        tmax = None if np.all(np.isinf(arm.tau_max)) else np.minimum(arm.tau_max, 1e300)
    else:
        tmax = _within("tau_max", _limits("tau_max", tau_max, n, None), arm.tau_max, "N m")
    v.flag("armature", armature)
    bp = base_parameters(arm, friction=friction, armature=armature)
    cols = [bp.columns[c] for c in bp.base]
    fc_cols = [(i, k) for i, (kind, k) in enumerate(cols) if kind == "fc"]
    mid = qlim.mean(axis=1)
    if tmax is not None:
        g0 = inverse_dynamics(arm, mid, np.zeros(n), np.zeros(n))
        bad = np.nonzero(np.abs(g0) >= tmax)[0]
        if bad.size:
            j = bad[0]
            raise ConfigError(f"tau_max: joint {j + 1}'s limit {tmax[j]:g} N m is below the "
                              f"gravity torque {abs(g0[j]):.4g} N m at the middle of q_limits: "
                              f"no trajectory there can meet it")
    t = np.linspace(0.0, period, grid, endpoint=False)
    Bq, Bqd, Bqdd = _basis(t, period, H)
    R = _reduction(H)
    m = 2 * H - 2                      # free coefficients per joint
    nx = n * (1 + m)

    def unpack(x: _Arr) -> tuple[_Arr, _Arr]:
        q0 = x[:n]
        ab = (R @ x[n:].reshape(n, m).T)             # (2H, n)
        return q0, ab

    def motion(x: _Arr, Bq: _Arr = Bq, Bqd: _Arr = Bqd,
               Bqdd: _Arr = Bqdd) -> tuple[_Arr, _Arr, _Arr]:
        q0, ab = unpack(x)
        return q0 + Bq @ ab, Bqd @ ab, Bqdd @ ab

    def objective(x: _Arr) -> float:
        q, qd, qdd = motion(x)
        Phi = full_regressor(arm, q, qd, qdd, friction=friction,
                             armature=armature)[:, :, list(bp.base)]
        for i, k in fc_cols:
            Phi[:, k, i] = np.tanh(qd[:, k] / DESIGN_SMOOTHING)
        s = np.linalg.svd(Phi.reshape(-1, len(cols)), compute_uv=False)
        return float(np.log(s[0] / max(s[-1], 1e-300)))

    # linear constraints: rows of a matrix on x, for q - q0 (plus q0), qd, qdd
    def lin(B: _Arr, with_q0: bool) -> _Arr:
        T = B.shape[0]
        M = np.zeros((T, n, nx))
        BR = B @ R
        for j in range(n):
            if with_q0:
                M[:, j, j] = 1.0
            M[:, j, n + j * m:n + (j + 1) * m] = BR
        return M.reshape(T * n, nx)

    Aq, Av, Aa = lin(Bq, True), lin(Bqd, False), lin(Bqdd, False)
    lo, hi = np.tile(qlim[:, 0], grid), np.tile(qlim[:, 1], grid)
    vm, am = np.tile(vmax, grid), np.tile(amax, grid)
    A = np.vstack([Aq, -Aq, Av, -Av, Aa, -Aa])
    ub = np.concatenate([hi, -lo, vm, vm, am, am])
    constraints = [{"type": "ineq", "fun": lambda x: ub - A @ x, "jac": lambda x: -A}]
    if tmax is not None:
        tm = np.tile(tmax, 2 * grid)

        def torque_margin(x: _Arr) -> _Arr:
            q, qd, qdd = motion(x)
            tau = inverse_dynamics(arm, q, qd, qdd).ravel()
            return cast("_Arr", tm - np.concatenate([tau, -tau]))

        constraints.append({"type": "ineq", "fun": torque_margin})
    # a feasible start: random coefficients scaled to half of the tightest limit
    rng = np.random.default_rng(seed)
    x0 = np.concatenate([mid, rng.standard_normal(n * m)])
    x0[n:] *= 0.5 / max(_peak_ratio(x0, motion, qlim, vmax, amax, tmax, arm, n), 1e-300)
    res = minimize(objective, x0, method="SLSQP", constraints=constraints,
                   options={"maxiter": maxiter, "ftol": 1e-6})
    x = res.x if np.all(np.isfinite(res.x)) else x0
    # the finer check, and a scaling of the amplitudes if it finds a violation
    tf = np.linspace(0.0, period, grid * CHECK_REFINEMENT, endpoint=False)
    fine = dict(zip(("Bq", "Bqd", "Bqdd"), _basis(tf, period, H)))

    def ratio(s: float) -> float:
        y = x.copy()
        y[n:] *= s
        return _peak_ratio(y, lambda z: motion(z, **fine), qlim, vmax, amax, tmax, arm, n)

    scale = 1.0
    if ratio(1.0) > 1.0 - 1e-9:
        lo_s, hi_s = 0.0, 1.0
        for _ in range(60):
            s = 0.5 * (lo_s + hi_s)
            if ratio(s) <= 1.0 - 1e-9:
                lo_s = s
            else:
                hi_s = s
        scale = lo_s
        if scale <= 0.0:  # pragma: no cover - x0 itself is feasible
            raise ConfigError("excitation: no amplitude meets the limits")
    x = x.copy()
    x[n:] *= scale
    q0, ab = unpack(x)
    cond = float(np.exp(objective(x)))
    return Excitation(q0, ab[:H].T.copy(), ab[H:].T.copy(), period, cycles, cond)


def _peak_ratio(x: _Arr, motion: _Motion, qlim: _Arr, vmax: _Arr, amax: _Arr,
                tmax: _Arr | None, arm: PlanarArm, n: int) -> float:
    """The largest use of a limit, max over joints and times of |value| / limit (> 1:
    violated); positions measured from the middle of their range."""
    from .dynamics import inverse_dynamics

    q, qd, qdd = motion(x)
    mid = qlim.mean(axis=1)
    half = 0.5 * (qlim[:, 1] - qlim[:, 0])
    r = max(float(np.max(np.abs(q - mid) / half)), float(np.max(np.abs(qd) / vmax)),
            float(np.max(np.abs(qdd) / amax)))
    if tmax is not None:
        tau = inverse_dynamics(arm, q, qd, qdd)
        r = max(r, float(np.max(np.abs(tau) / tmax)))
    return r
