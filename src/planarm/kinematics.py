r"""Kinematics of a planar arm: DH frames, forward and inverse kinematics, Jacobians.

Forward kinematics (report section 2.1.1) with ``theta_k = q_1 + ... + q_k``:

.. math:: x = \sum_k a_k \cos\theta_k,\quad y = \sum_k a_k \sin\theta_k,\quad
          \phi = \theta_n

Inverse kinematics for three links is the analytic wrist-centre solution of
section 2.1.2; other link counts use damped least squares.

As in :mod:`planarm.dynamics`, every function returns finite numbers or raises a
ConfigError naming the input (angles whose sum overflows float64, for instance).

Examples
--------
>>> import numpy as np, planarm
>>> arm = planarm.PlanarArm.seed()
>>> q = np.deg2rad([30.0, 45.0, -15.0])
>>> np.round(planarm.fk(arm, q), 4)
array([1.5248, 2.1587, 1.0472])
>>> np.allclose(planarm.ik(arm, *planarm.fk(arm, q)), q)
True
"""

from __future__ import annotations

from typing import Any, Literal, cast, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from ._kernels import batch as kb
from .errors import ConfigError, ConvergenceError, UnreachableError
from .model import PlanarArm

__all__ = [
    "frames",
    "fk",
    "joint_positions",
    "jacobian",
    "jacobian_dot",
    "com_jacobians",
    "ik",
    "ik_numeric",
    "ik_path",
    "manipulability",
    "sigma_min",
    "is_singular",
    "wrap_angle",
]

Elbow = Literal["up", "down", "auto"]
#: relative tolerance on the law-of-cosines argument at the workspace boundary
BOUNDARY_TOL = 1e-9

#: a float or an array of them (the two-link solution works on either)
_FloatOrArray = float | NDArray[np.float64]
#: a joint beyond its position limit: (joint index, value [rad], "q_min" or "q_max", limit)
_Violation = tuple[int, float, str, float]


def _out(x: NDArray[np.float64], single: bool) -> NDArray[np.float64]:
    return x[0] if single else x


def wrap_angle(a: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to (-pi, pi], element by element (the shape of ``a``).

    A NaN stays NaN (a missing value); an infinite angle has no wrapped value and
    raises a ConfigError.

    Examples
    --------
    >>> import numpy as np
    >>> wrap_angle([np.pi, -np.pi, 3 * np.pi / 2, 7.0]).round(6).tolist()
    [3.141593, 3.141593, -1.570796, 0.716815]
    """
    a = v.numbers("wrap_angle: a", a, "angles [rad]", strict=False)
    if np.isinf(a).any():
        at = np.argwhere(np.isinf(a))[0].tolist() if a.ndim else None
        raise ConfigError(f"wrap_angle: a: expected finite angles [rad], got "
                          f"{a[tuple(at)] if at is not None else a}"
                          f"{f' at index {at}' if at is not None else ''}")
    return _wrap(a)


def _wrap(a: _FloatOrArray) -> NDArray[np.float64]:
    """:func:`wrap_angle` without its checks, on float64 values or arrays (internal)."""
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def frames(arm: PlanarArm, q: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous DH transforms ``T_0^0, T_1^0, ..., T_n^0`` (section 2.1.1).

    ``T_k^0`` is the frame at the end of link k (``T_0^0`` the identity, the base).

    Returns
    -------
    ndarray, shape (n+1, 4, 4) or (B, n+1, 4, 4)

    Examples
    --------
    The last frame's origin and rotation are the end-effector pose:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q = np.deg2rad([30.0, 45.0, -15.0])
    >>> T = frames(arm, q)
    >>> T.shape, bool(np.allclose(T[0], np.eye(4)))
    ((4, 4, 4), True)
    >>> x, y, phi = planarm.fk(arm, q)
    >>> bool(np.allclose(T[-1][:2, 3], [x, y])
    ...      and np.isclose(np.arctan2(T[-1][1, 0], T[-1][0, 0]), phi))
    True
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty((Q.shape[0], arm.n + 1, 4, 4))
    kb.frames(arm.params, Q, out)
    v.finite_result("frames", out, {"q": Q}, single)
    return _out(out, single)


def fk(arm: PlanarArm, q: ArrayLike) -> NDArray[np.float64]:
    """End-effector pose ``(x [m], y [m], phi [rad])``, shape (3,) or (B, 3).

    ``phi = q_1 + ... + q_n`` is not wrapped.

    Examples
    --------
    The report's section 3.1 pose (its printed values are wrong: see the errata):

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> fk(arm, np.deg2rad([30.0, 45.0, -15.0])).round(4).tolist()
    [1.5248, 2.1587, 1.0472]
    >>> fk(arm, np.zeros((2, 3))).tolist()                 # a batch: stretched along x
    [[2.8, 0.0, 0.0], [2.8, 0.0, 0.0]]
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty((Q.shape[0], 3))
    kb.fk(arm.params, Q, out)
    v.finite_result("fk", out, {"q": Q}, single, names=("x", "y", "phi"))
    return _out(out, single)


def joint_positions(arm: PlanarArm, q: ArrayLike) -> NDArray[np.float64]:
    """Base, joint and end-effector points for drawing, shape (n+1, 2) or (B, n+1, 2) [m].

    Examples
    --------
    >>> import numpy as np, planarm
    >>> joint_positions(planarm.PlanarArm.seed(), [np.pi / 2, -np.pi / 2, 0.0]).round(12)
    array([[0. , 0. ],
           [0. , 1. ],
           [1. , 1. ],
           [1.8, 1. ]])
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty((Q.shape[0], arm.n + 1, 2))
    kb.joint_points(arm.params, Q, out)
    v.finite_result("joint_positions", out, {"q": Q}, single)
    return _out(out, single)


def jacobian(arm: PlanarArm, q: ArrayLike) -> NDArray[np.float64]:
    """End-effector Jacobian ``d(x, y, phi)/dq``, shape (3, n) or (B, 3, n).

    Examples
    --------
    Against central differences of :func:`fk`:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, h = np.array([0.3, -0.4, 0.8]), 1e-6
    >>> fd = np.column_stack([(planarm.fk(arm, q + h * e) - planarm.fk(arm, q - h * e)) / (2 * h)
    ...                       for e in np.eye(3)])
    >>> bool(np.allclose(jacobian(arm, q), fd, atol=1e-8))
    True
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty((Q.shape[0], 3, arm.n))
    kb.jacobian(arm.params, Q, out)
    v.finite_result("jacobian", out, {"q": Q}, single)
    return _out(out, single)


def jacobian_dot(arm: PlanarArm, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
    """Time derivative of the Jacobian along ``qd``, shape (3, n) or (B, 3, n).

    So that the end-effector acceleration is ``J qdd + Jdot qd``.

    Examples
    --------
    Against a central difference of :func:`jacobian` along ``qd``:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd, h = np.array([0.3, -0.4, 0.8]), np.array([1.0, 0.5, -2.0]), 1e-6
    >>> fd = (planarm.jacobian(arm, q + h * qd) - planarm.jacobian(arm, q - h * qd)) / (2 * h)
    >>> bool(np.allclose(jacobian_dot(arm, q, qd), fd, atol=1e-7))
    True
    """
    v.check_arm(arm)
    first = v.states(arm, "q", q)
    QD = v.matching(arm, first, "qd", qd)
    out = np.empty((first[0].shape[0], 3, arm.n))
    kb.jacobian_dot(arm.params, first[0], QD, out)
    v.finite_result("jacobian_dot", out, {"q": first[0], "qd": QD}, first[1])
    return _out(out, first[1])


def com_jacobians(arm: PlanarArm, q: ArrayLike) -> NDArray[np.float64]:
    """Jacobians of each link's centre of mass (rows x, y and the link's angle).

    ``out[k, :2]`` is ``J_v`` and ``out[k, 2]`` the z row of ``J_omega`` of link k
    in the report's section 2.1.3.

    Returns
    -------
    ndarray, shape (n, 3, n) or (B, n, 3, n)

    Examples
    --------
    They assemble the mass matrix, ``M = sum_k m_k J_vk^T J_vk + I_k J_wk^T J_wk``:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q = np.array([0.3, -0.4, 0.8])
    >>> Jc = com_jacobians(arm, q)
    >>> M = sum(m * Jk[:2].T @ Jk[:2] + i * np.outer(Jk[2], Jk[2])
    ...         for m, i, Jk in zip(arm.masses, arm.inertia, Jc))
    >>> bool(np.allclose(M, planarm.mass_matrix(arm, q)))
    True
    """
    v.check_arm(arm)
    Q, single = v.states(arm, "q", q)
    out = np.empty((Q.shape[0], arm.n, 3, arm.n))
    kb.com_jacobians(arm.params, Q, out)
    v.finite_result("com_jacobians", out, {"q": Q}, single)
    return _out(out, single)


# -- inverse kinematics ------------------------------------------------------------
@overload
def _two_link(a1: float, a2: float, xw: float, yw: float, sign: float
              ) -> tuple[float, float, float]: ...
@overload
def _two_link(a1: float, a2: float, xw: NDArray[Any], yw: NDArray[Any], sign: _FloatOrArray
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
def _two_link(a1: float, a2: float, xw: Any, yw: Any, sign: Any) -> tuple[Any, Any, Any]:
    """Links 1-2 reaching the point ``(xw, yw)`` by the law of cosines, on floats or
    arrays: ``(q1, q2, c2)`` with ``q2 = sign * arccos(c2)`` (``sign`` +1: elbow down,
    -1: up) and ``c2`` the cosine before clipping to [-1, 1] (beyond, out of reach).

    The one Python copy of the two-link solution (:func:`ik`, and planarm.workspace's
    maps); the compiled reference in ``_kernels/sim.py`` has its own.
    """
    c2 = (xw * xw + yw * yw - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    q2 = sign * np.arccos(np.clip(c2, -1.0, 1.0))
    q1 = np.arctan2(yw, xw) - np.arctan2(a2 * np.sin(q2), a1 + a2 * np.cos(q2))
    return q1, q2, c2


@overload
def _wrist_centre_ik(arm: PlanarArm, x: float, y: float, phi: float, sign: float
                     ) -> tuple[float, float, float, float, float]: ...
@overload
def _wrist_centre_ik(arm: PlanarArm, x: NDArray[Any], y: NDArray[Any], phi: _FloatOrArray,
                     sign: _FloatOrArray) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                   NDArray[np.float64], NDArray[np.float64],
                                                   NDArray[np.float64]]: ...
def _wrist_centre_ik(arm: PlanarArm, x: Any, y: Any, phi: Any, sign: Any
                     ) -> tuple[Any, Any, Any, Any, Any]:
    """3 links: the wrist centre of the poses ``(x, y, phi)`` and links 1-2 reaching it,
    ``(xw, yw, q1, q2, c2)`` as :func:`_two_link`; floats or arrays."""
    a1, a2, a3 = arm.lengths
    xw = x - a3 * np.cos(phi)
    yw = y - a3 * np.sin(phi)
    return (xw, yw, *_two_link(a1, a2, xw, yw, sign))


def _fit_limits(arm: PlanarArm, q: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64] | None, _Violation | None]:
    """``q`` (n,) moved by whole turns into the arm's position limits: ``(q', None)``,
    or ``(None, (joint, value, side, limit))`` for the first joint no turn brings
    within ``[q_min, q_max]``. Joints whose value is inside stay as they are; others
    take the representative ``q + 2 pi k`` closest to ``q``."""
    if not arm.has_position_limits:
        return q, None
    out = np.array(q, dtype=np.float64)
    lo, hi = arm.q_min, arm.q_max
    for j in range(arm.n):
        if lo[j] <= out[j] <= hi[j]:
            continue
        k = np.ceil((lo[j] - out[j]) / (2.0 * np.pi)) if out[j] < lo[j] else \
            np.floor((hi[j] - out[j]) / (2.0 * np.pi))
        cand = out[j] + 2.0 * np.pi * k
        if lo[j] <= cand <= hi[j]:
            out[j] = cand
        else:
            side = "q_min" if out[j] < lo[j] else "q_max"
            return None, (j, float(q[j]), side, float(lo[j] if side == "q_min" else hi[j]))
    return out, None


def _within(arm: PlanarArm, q: NDArray[np.float64]) -> bool:
    """Whether ``q`` (n,), as it is, lies within the arm's position limits."""
    return bool(np.all(q >= arm.q_min) and np.all(q <= arm.q_max))


def _violation_text(viol: _Violation | None) -> str:
    assert viol is not None, "a failed fit names the joint it violates"
    j, value, side, limit = viol
    return (f"joint {j + 1} at {value:.6g} rad, {'below' if side == 'q_min' else 'above'} "
            f"its limit {side} = {limit:.6g} rad (no whole turn brings it within "
            f"[q_min, q_max])")


def ik(arm: PlanarArm, x: float, y: float, phi: float, elbow: Elbow = "down"
       ) -> NDArray[np.float64]:
    r"""Analytic inverse kinematics of a 3-link arm (report section 2.1.2).

    The wrist centre ``(x_w, y_w) = (x - a_3 cos phi, y - a_3 sin phi)`` reduces
    the problem to two links; then

    .. math:: q_2 = \pm\arccos\frac{x_w^2 + y_w^2 - a_1^2 - a_2^2}{2 a_1 a_2},\quad
              q_1 = \operatorname{atan2}(y_w, x_w)
                    - \operatorname{atan2}(a_2 \sin q_2, a_1 + a_2 \cos q_2),\quad
              q_3 = \phi - q_1 - q_2

    Parameters
    ----------
    x, y : float
        End-effector position [m].
    phi : float
        End-effector orientation [rad].
    elbow : {"down", "up", "auto"}
        ``"down"`` (default) takes ``q_2 = +arccos(...) >= 0``, the report's
        branch; ``"up"`` takes ``q_2 = -arccos(...) <= 0``. (For a wrist to the
        right of the base, ``q2 > 0`` puts the elbow below the base-wrist line.)
        ``"auto"`` takes elbow down if it lies within the arm's joint position
        limits, else elbow up (for an arm without limits, elbow down).

    Returns
    -------
    ndarray, shape (3,)
        Joint angles [rad], each wrapped to (-pi, pi]; for an arm with position
        limits, a joint outside them is moved by a whole turn into
        ``[q_min, q_max]`` when that is possible (so it may leave (-pi, pi]).

    Raises
    ------
    UnreachableError
        When the wrist centre lies outside ``[|a1 - a2|, a1 + a2]`` (targets on the
        boundary within a relative ``1e-9`` are accepted); or when the requested
        branch (for ``"auto"``, both) violates a joint position limit, naming the
        joint, its value and the limit.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed().replace(q_min=[-3.0, -2.5, -3.0], q_max=[3.0, 1.0, 3.0])
    >>> q_down = planarm.ik(planarm.PlanarArm.seed(), 1.5, 1.0, 0.3)
    >>> round(float(q_down[1]), 3)
    2.024
    >>> q = planarm.ik(arm, 1.5, 1.0, 0.3, elbow="auto")     # elbow down is beyond q_max[1]
    >>> round(float(q[1]), 3), np.allclose(planarm.fk(arm, q), [1.5, 1.0, 0.3])
    (-2.024, True)
    """
    v.check_arm(arm)
    if arm.n != 3:
        raise ConfigError(f"ik: the analytic solution is for 3 links, this arm has {arm.n}; "
                          f"use ik_numeric")
    v.choice("elbow", elbow, ("down", "up", "auto"))
    x = v.finite_scalar("x", x)
    y = v.finite_scalar("y", y)
    phi = v.finite_scalar("phi", phi)
    branches = ("down", "up") if elbow == "auto" else (elbow,)
    found = []
    for branch in branches:
        q, viol = _fit_limits(arm, _ik_branch(arm, x, y, phi, branch))
        if q is not None:
            return q
        found.append(f"elbow {branch} puts {_violation_text(viol)}")
    if elbow == "auto":
        raise UnreachableError(f"ik: target ({x:.6g}, {y:.6g}, {phi:.6g}) has no elbow branch "
                               f"within the joint limits: {'; '.join(found)}")
    other = "up" if elbow == "down" else "down"
    hint = (f"; elbow {other!r} (or 'auto') is within them"
            if _fit_limits(arm, _ik_branch(arm, x, y, phi, other))[0] is not None else
            f"; elbow {other!r} is not within them either")
    raise UnreachableError(f"ik: target ({x:.6g}, {y:.6g}, {phi:.6g}) outside the joint "
                           f"limits: {found[0]}{hint}")


def _ik_branch(arm: PlanarArm, x: float, y: float, phi: float, elbow: str
               ) -> NDArray[np.float64]:
    """One branch of :func:`ik` (validated floats), wrapped, before the joint limits."""
    with np.errstate(over="ignore", invalid="ignore"):   # a far target: c2 = inf, refused
        xw, yw, q1, q2, c2 = _wrist_centre_ik(arm, x, y, phi, 1.0 if elbow == "down" else -1.0)
    if not abs(c2) <= 1.0 + BOUNDARY_TOL:
        a1, a2 = arm.lengths[:2]
        r = float(np.hypot(xw, yw))
        lo, hi = float(abs(a1 - a2)), float(a1 + a2)
        d = 6   # digits enough to show that r lies outside [lo, hi] (2.0000001 is not 2)
        while d < 17 and (f"{r:.{d}g}" in (f"{lo:.{d}g}", f"{hi:.{d}g}")):
            d += 1
        raise UnreachableError(
            f"target unreachable: the wrist centre ({xw:.{d}g}, {yw:.{d}g}) is {r:.{d}g} m "
            f"from the base, outside the reachable annulus [{lo:.{d}g}, {hi:.{d}g}] m "
            f"of links 1-2")
    if abs(phi) > 2.0 * np.pi:   # phi - q1 - q2 would lose q1, q2 to phi's rounding
        phi = float(np.arctan2(np.sin(phi), np.cos(phi)))   # the angle the wrist used
    q3 = phi - q1 - q2
    return _wrap(np.array([q1, q2, q3]))


def ik_numeric(arm: PlanarArm, x: float, y: float, phi: float | None = None, *,
               q0: ArrayLike | None = None, damping: float = 1e-3,
               tol: float = 1e-12, max_iter: int = 500) -> NDArray[np.float64]:
    r"""Numerical inverse kinematics for any n by damped least squares.

    Iterates ``dq = J^T (J J^T + lambda^2 I)^{-1} e`` on the pose error ``e``
    (position only when ``phi`` is None), from ``q0`` (default 0.3 rad on every
    joint, a bend away from the straight singularity), adapting ``lambda``
    (Levenberg-Marquardt: larger when a step fails to reduce the error) and
    restarting from seeded random configurations when it stalls.

    For an arm with joint position limits, the starts lie within them (``q0``
    clipped into them) and every step is clipped to them (projected
    Levenberg-Marquardt), so the solution respects them.

    Parameters
    ----------
    x, y : float
        Target position [m].
    phi : float or None
        Target orientation [rad]; None leaves it free.
    q0 : array_like, shape (n,), optional
        Initial guess [rad].
    damping : float
        Smallest damping ``lambda``; larger is more robust near singularities, slower.
    tol : float
        Converged when the error norm is below this [m, rad].
    max_iter : int

    Returns
    -------
    ndarray, shape (n,)
        Joint angles [rad] wrapped to (-pi, pi] (with position limits: within
        them, moved by a whole turn where wrapping would leave them).

    Raises
    ------
    ConvergenceError
        With the residual error when it did not converge (target unreachable,
        unreachable within the joint limits, or a poor initial guess).

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0, 0.8, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0])
    >>> q = planarm.ik_numeric(arm, 1.2, 0.9, 0.5)
    >>> np.allclose(planarm.fk(arm, q), [1.2, 0.9, 0.5])
    True
    """
    v.check_arm(arm)
    x = v.finite_scalar("x", x)
    y = v.finite_scalar("y", y)
    target = np.array([x, y] if phi is None else [x, y, v.finite_scalar("phi", phi)])
    damping = v.finite_scalar("damping", damping, minimum=0.0)
    tol = v.finite_scalar("tol", tol, positive=True)
    max_iter = v.integer("max_iter", max_iter, minimum=1)
    rows = 2 if phi is None else 3
    if q0 is None:
        q = np.full(arm.n, 0.3)
    else:
        q = v.states(arm, "q0", q0)[0][0].copy()
    P = arm.params
    pose = np.empty((1, 3))
    J = np.empty((1, 3, arm.n))

    def norm(e: NDArray[np.float64]) -> float:
        # without overflow for far targets (1e300 m); NaN counts as infinite
        s = float(np.max(np.abs(e)))
        if not 0.0 < s < np.inf:
            return 0.0 if s == 0.0 else np.inf
        return s * float(np.sqrt(np.sum((e / s) ** 2)))

    def error(qq: NDArray[np.float64]) -> NDArray[np.float64]:
        kb.fk(P, qq.reshape(1, -1), pose)
        e = target - pose[0, :rows]
        if rows == 3:
            e[2] = float(_wrap(e[2]))
        return e

    # Levenberg-Marquardt: the damping grows when a step does not reduce the error and
    # shrinks when it does; a few deterministic restarts escape poor starting points.
    rng = np.random.default_rng(0)
    limited = arm.has_position_limits
    lo, hi = np.maximum(arm.q_min, -np.pi), np.minimum(arm.q_max, np.pi)
    if limited:   # starts within the limits: q0 clipped, the random ones drawn there
        q = np.clip(q, arm.q_min, arm.q_max)
        inside = lo < hi      # the limits overlap (-pi, pi]; else draw in one turn of them
        lo = np.where(inside, lo, np.maximum(arm.q_min, arm.q_max - 2.0 * np.pi))
        hi = np.where(inside, hi, np.minimum(arm.q_max, arm.q_min + 2.0 * np.pi))
    starts = [q] + [rng.uniform(lo, hi) for _ in range(7)]
    best = np.inf

    def done(qq: NDArray[np.float64]) -> NDArray[np.float64]:
        if not limited:
            return _wrap(qq)
        fitted = _fit_limits(arm, _wrap(qq))[0]
        return qq if fitted is None else fitted   # qq itself is within the limits
    per_start = max(1, int(max_iter) // len(starts))
    for q in starts:
        e = error(q)
        err = norm(e)
        lam2 = max(damping * damping, 1e-12)
        for _ in range(per_start):
            if err < tol:
                return done(q)
            kb.jacobian(P, q.reshape(1, -1), J)
            Jr = J[0, :rows]
            A = Jr @ Jr.T
            for _ in range(30):
                with np.errstate(over="ignore", invalid="ignore"):   # a NaN step is refused
                    dq = Jr.T @ np.linalg.solve(A + lam2 * np.eye(rows), e)
                if limited:   # the projected step
                    dq = np.clip(q + dq, arm.q_min, arm.q_max) - q
                e_new = error(q + dq)
                err_new = norm(e_new)
                if err_new < err:
                    q, e, err = q + dq, e_new, err_new
                    lam2 = max(lam2 * 0.3, damping * damping, 1e-12)
                    break
                lam2 *= 10.0
            else:
                break  # no descent: a local minimum of the error; try the next start
        best = min(best, err)
        if err < tol:
            return done(q)
    raise ConvergenceError(
        f"ik_numeric: did not converge in {max_iter} iterations; residual {best:.3g} "
        f"(target ({x:.6g}, {y:.6g}{'' if phi is None else f', {target[2]:.6g}'}), "
        f"reach {arm.reach:.6g} m): the target may be unreachable"
        f"{' within the joint limits' if limited else ''} "
        f"({len(starts)} starting points tried)")


def ik_path(arm: PlanarArm, x: ArrayLike, y: ArrayLike, phi: ArrayLike, *,
            elbow: Elbow = "down", q0: ArrayLike | None = None) -> NDArray[np.float64]:
    """Joint path following a Cartesian path without branch flips or ±pi jumps.

    For 3 links, each sample takes the analytic branch (elbow up or down)
    closest to the previous solution, starting from ``elbow`` (or the branch
    closest to ``q0`` when given). Other link counts use :func:`ik_numeric`
    warm-started from the previous sample. The result is unwrapped, so it is
    continuous in time (it may leave (-pi, pi]).

    With joint position limits, only branches whose (unwrapped) angles lie
    within them are taken; a sample where none does raises UnreachableError
    naming the sample, the joint and the limit.

    Parameters
    ----------
    x, y, phi : array_like, shape (N,)
        Path samples [m, m, rad]; ``phi`` may be a scalar.

    Returns
    -------
    ndarray, shape (N, n)

    Examples
    --------
    The report's circle, continuous in the joints and on the path:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> s = np.linspace(0.0, 2 * np.pi, 201)
    >>> x, y = 1.5 + 0.5 * np.cos(s), 0.5 * np.sin(s)
    >>> Q = ik_path(arm, x, y, 0.0)
    >>> bool(np.allclose(planarm.fk(arm, Q)[:, :2], np.column_stack([x, y])))
    True
    >>> bool(np.abs(np.diff(Q, axis=0)).max() < 0.1)        # no branch flip
    True
    """
    v.check_arm(arm)
    x = np.atleast_1d(v.numbers("ik_path: x", x, "numbers [m]"))
    y = np.atleast_1d(v.numbers("ik_path: y", y, "numbers [m]"))
    if x.ndim != 1 or y.shape != x.shape:
        raise ConfigError(f"ik_path: expected x and y of the same shape (N,), got {x.shape} "
                          f"and {y.shape}")
    phi = v.numbers("ik_path: phi", phi, "numbers [rad]")
    if phi.ndim > 1 or (phi.ndim == 1 and phi.shape != x.shape):
        raise ConfigError(f"ik_path: phi: expected a scalar or shape {x.shape} like x, "
                          f"got {phi.shape}")
    phi = np.broadcast_to(phi, x.shape)
    out = np.empty((x.shape[0], arm.n))
    prev = None if q0 is None else v.states(arm, "q0", q0)[0][0]
    for i in range(x.shape[0]):
        try:
            if arm.n == 3:
                if prev is None:
                    q = ik(arm, x[i], y[i], phi[i], elbow=elbow)
                else:
                    last: NDArray[np.float64] = prev   # not None, as the lambdas read it
                    xi, yi, pi_ = float(x[i]), float(y[i]), float(phi[i])
                    cands = [last + _wrap(_ik_branch(arm, xi, yi, pi_, b) - last)
                             for b in ("down", "up")]
                    fits = [c for c in cands if _within(arm, c)]
                    if not fits:
                        viol = _fit_limits(arm, min(
                            cands, key=lambda c: float(np.sum((c - last) ** 2))))[1]
                        raise UnreachableError(
                            f"no branch continuing the path lies within the joint limits: "
                            f"the closest puts {_violation_text(viol)}")
                    q = min(fits, key=lambda c: float(np.sum((c - last) ** 2)))
            else:
                q = ik_numeric(arm, x[i], y[i], phi[i], q0=prev)
            if prev is not None:
                q = prev + _wrap(q - prev)
                if not _within(arm, q):
                    j = int(np.argmax(np.maximum(arm.q_min - q, q - arm.q_max)))
                    side = "q_min" if q[j] < arm.q_min[j] else "q_max"
                    raise UnreachableError(
                        f"the path leaves the joint limits: joint {j + 1} at {q[j]:.6g} rad, "
                        f"{'below' if side == 'q_min' else 'above'} its limit {side} = "
                        f"{getattr(arm, side)[j]:.6g} rad")
        except (UnreachableError, ConvergenceError) as exc:
            raise type(exc)(f"ik_path: sample {i}: {exc}") from None
        out[i] = q
        prev = q
    return out


# -- singularity measures -----------------------------------------------------------
def _task_jacobian(arm: PlanarArm, q: ArrayLike, task: str) -> NDArray[np.float64]:
    v.choice("task", task, ("pose", "position"))
    J = jacobian(arm, q)
    return J[..., :2, :] if task == "position" else J


def manipulability(arm: PlanarArm, q: ArrayLike, task: Literal["pose", "position"] = "pose"
                   ) -> float | NDArray[np.float64]:
    """Yoshikawa manipulability ``sqrt(det(J J^T))``; float, or shape (B,) for a batch.

    ``task="position"`` uses only the x, y rows of the Jacobian.

    Examples
    --------
    Two links of 1 m: ``|a1 a2 sin q2|``, largest with the elbow at a right angle:

    >>> import numpy as np, planarm
    >>> two = planarm.PlanarArm([1.0, 1.0], [1.0, 1.0])
    >>> round(manipulability(two, [0.3, np.pi / 2], task="position"), 12)
    1.0
    >>> round(manipulability(two, [0.3, 0.0], task="position"), 12)      # stretched
    0.0
    """
    J = _task_jacobian(arm, q, task)
    s = np.linalg.svd(J, compute_uv=False)
    if s.shape[-1] < J.shape[-2]:  # fewer joints than task rows: rank deficient
        return 0.0 if J.ndim == 2 else np.zeros(J.shape[0])
    m = np.prod(s, axis=-1)
    return float(m) if J.ndim == 2 else m


def sigma_min(arm: PlanarArm, q: ArrayLike, task: Literal["pose", "position"] = "pose"
              ) -> float | NDArray[np.float64]:
    """Smallest singular value of the Jacobian (zero when fewer joints than task rows).

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q = np.array([0.3, 0.9, -0.5])
    >>> bool(np.isclose(sigma_min(arm, q), np.linalg.svd(planarm.jacobian(arm, q))[1][-1]))
    True
    >>> sigma_min(planarm.PlanarArm([1.0, 1.0], [1.0, 1.0]), [0.3, 0.5])   # 2 joints, 3 rows
    0.0
    """
    J = _task_jacobian(arm, q, task)
    # float64 singular values of a float64 matrix (numpy's stubs say floating)
    s = cast("NDArray[np.float64]", np.linalg.svd(J, compute_uv=False))
    m = s[..., -1] if s.shape[-1] == J.shape[-2] else np.zeros(s.shape[:-1])
    return float(m) if J.ndim == 2 else m


def is_singular(arm: PlanarArm, q: ArrayLike, tol: float = 1e-6,
                task: Literal["pose", "position"] = "pose") -> bool | NDArray[np.bool_]:
    """True where the Jacobian's smallest singular value is below ``tol``.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> is_singular(arm, [0.4, 0.0, 0.0], task="position")             # stretched out
    True
    >>> is_singular(arm, np.array([[0.4, 0.0, 0.0], [0.4, 0.9, 0.3]]), task="position").tolist()
    [True, False]
    """
    tol = v.finite_scalar("tol", tol, minimum=0.0)
    s = sigma_min(arm, q, task)
    return bool(s < tol) if np.ndim(s) == 0 else s < tol
