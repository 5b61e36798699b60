r"""The linear-in-parameters regressor of a planar arm, for adaptive (Slotine-Li) control.

The equations of motion are linear in the inertial parameters of the links.
With, per link k (lengths known),

.. math:: \theta_k = (m_k,\; m_k r_k,\; I_k + m_k r_k^2)

(mass [kg], first moment about joint k [kg m], inertia about joint k
[kg m^2]), stacked link by link into :math:`\theta \in \mathbb{R}^{3n}`,

.. math:: M(q)\,\ddot q_r + C(q, \dot q)\,\dot q_r + G(q)
          = Y(q, \dot q, \dot q_r, \ddot q_r)\,\theta ,

with ``C`` the Christoffel-symbol Coriolis matrix (the one of
:func:`planarm.coriolis_matrix`, for which :math:`\dot M - 2C` is
skew-symmetric) and ``Y`` the ``n x 3n`` regressor. With ``qd_r = qd`` and
``qdd_r = qdd`` it is the inverse dynamics, ``Y theta = tau``; with Slotine and
Li's reference velocity :math:`\dot q_r = \dot q_d - \Lambda \tilde q` it is the
model term of the adaptive computed-torque law.

Structure (derived in ``docs/adaptive.md``): with ``p_k`` the position of
joint k, ``e_k = (cos th_k, sin th_k)`` the direction of link k (``th_k = q_1 +
... + q_k``), ``w_k, wr_k, al_k`` the sums of ``qd, qd_r, qdd_r`` over joints
``1..k``, ``u x v = u_x v_y - u_y v_x`` and ``e^perp = (-sin th, cos th)``,

.. math::

   b_k &= \alpha_k e_k^\perp - \omega_k \omega_{r,k} e_k, \qquad
   A_1 = (0, g), \quad A_{k+1} = A_k + a_k b_k, \\
   Y_{i, 3k} &= (p_k - p_i) \times A_k, \quad
   Y_{i, 3k+1} = (p_k - p_i) \times b_k + e_k \times A_k, \quad
   Y_{i, 3k+2} = \alpha_k \qquad (i \le k),

and ``Y_{i, 3k+j} = 0`` for ``i > k``. ``A_k`` is the reference acceleration of
joint k plus gravity as a base acceleration. The column of ``m_1`` is
identically zero (the first joint does not move), so ``theta`` is not fully
identifiable from torques; adaptive laws converge in the tracking error, not
necessarily in ``theta``.

Functions
---------
``parameters(arm)``                 theta of an arm, shape (3n,)
``arm_from_parameters(L, theta)``   the inverse map, validated
``regressor(arm, q, qd, qd_r, qdd_r)``  Y, shape (n, 3n) or (B, n, 3n), compiled
``regressor_symbolic(n)``           Y with SymPy, from :func:`planarm.symbolic.derive`

The compiled kernel (:mod:`planarm._kernels.regressor`) uses closed forms
generated from :func:`regressor_symbolic` for n = 1..4 and the recursion above
for any n.

Examples
--------
>>> import numpy as np, planarm
>>> from planarm.regressor import parameters, regressor
>>> arm = planarm.PlanarArm.seed()
>>> q, qd, qdd = np.array([0.3, -0.5, 0.9]), np.array([1.0, -2.0, 0.5]), np.array([0.2, 0.1, -1.0])
>>> Y = regressor(arm, q, qd, qd, qdd)
>>> Y.shape
(3, 9)
>>> np.allclose(Y @ parameters(arm), planarm.inverse_dynamics(arm, q, qd, qdd))
True
"""

from __future__ import annotations

import functools
from collections import namedtuple
from dataclasses import dataclass, field
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:   # SymPy is imported by the symbolic functions only (about 0.5 s)
    import sympy as sp

from . import _validate as v
from .errors import ConfigError
from .model import PlanarArm

__all__ = [
    "parameters",
    "arm_from_parameters",
    "regressor",
    "regressor_symbolic",
    "SymbolicRegressor",
]

#: what each of the three entries of theta_k is, for messages
_PARAM = ("m_k (mass)", "m_k r_k (first moment)", "I_k + m_k r_k^2 (inertia about joint k)")
#: relative round-off accepted (and clipped) at the bounds of r and I in arm_from_parameters
_ROUNDOFF = 1e-12

_Links = namedtuple("_Links", "n")  # what planarm._validate needs of an arm: its size


# -- parameters ----------------------------------------------------------------------
def parameters(arm: PlanarArm) -> NDArray[np.float64]:
    r"""The inertial parameters ``theta`` of an arm, link by link.

    .. math:: \theta_{3k..3k+2} = (m_k,\; m_k r_k,\; I_k + m_k r_k^2)

    Parameters
    ----------
    arm : PlanarArm

    Returns
    -------
    ndarray, shape (3n,)
        ``[m_1, m_1 r_1, I_1 + m_1 r_1^2, m_2, ...]`` in kg, kg m, kg m^2; the
        column order of :func:`regressor`.

    Raises
    ------
    ConfigError
        If ``arm`` is not a :class:`~planarm.PlanarArm`.

    Examples
    --------
    >>> import planarm
    >>> arm = planarm.PlanarArm([1.0], [2.0], com=[0.5], inertia=[0.1])
    >>> parameters(arm).tolist()
    [2.0, 1.0, 0.6]
    """
    v.check_arm(arm)
    m, r, inertia = arm.masses, arm.com, arm.inertia
    theta = np.empty(3 * arm.n)
    theta[0::3] = m
    theta[1::3] = m * r
    theta[2::3] = inertia + m * r * r
    return theta


def _lengths(value: ArrayLike) -> NDArray[np.float64]:
    """Link lengths as a fresh float64 (n,) array, each finite and > 0 (PlanarArm's rules)."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"lengths: expected a sequence of numbers, got {value!r}") from None
    if a.ndim != 1 or a.shape[0] < 1:
        raise ConfigError(f"lengths: expected shape (n,) with n >= 1, got {a.shape}")
    for k, x in enumerate(a):
        if not np.isfinite(x) or x <= 0:
            raise ConfigError(f"link {k + 1}: length must be finite and > 0 m, got {x}")
    return a


def arm_from_parameters(lengths: ArrayLike, theta: ArrayLike,
                        gravity: float = 9.81) -> PlanarArm:
    r"""The arm with link lengths ``lengths`` and inertial parameters ``theta`` (inverse of
    :func:`parameters`).

    Per link, :math:`m_k = \theta_{3k}`, :math:`r_k = \theta_{3k+1} / m_k`,
    :math:`I_k = \theta_{3k+2} - m_k r_k^2`. Not every ``theta`` is an arm
    (an adaptive estimate can leave the physical set); this checks
    ``m_k > 0``, ``0 <= r_k <= a_k`` and ``I_k >= 0``. Values outside ``[0,
    a_k]`` or below 0 by a relative round-off of at most 1e-12 are clipped, so
    that arms with ``r_k = a_k`` or ``I_k = 0`` survive the round trip.

    Parameters
    ----------
    lengths : array_like, shape (n,)
        Link lengths ``a_k`` [m], > 0.
    theta : array_like, shape (3n,)
        ``(m_k, m_k r_k, I_k + m_k r_k^2)`` for each link, as from :func:`parameters`.
    gravity : float, optional
        Gravitational acceleration [m/s^2] along -y, >= 0. Default 9.81.

    Returns
    -------
    PlanarArm

    Raises
    ------
    ConfigError
        Wrong shapes, non-finite values, or a ``theta`` that is not physical;
        the message names the link and the entry of ``theta``.

    Examples
    --------
    >>> arm = arm_from_parameters([1.0], [2.0, 1.0, 0.6])
    >>> arm.masses.tolist(), arm.com.tolist(), round(float(arm.inertia[0]), 12)
    ([2.0], [0.5], 0.1)
    >>> arm_from_parameters([1.0], [2.0, 4.0, 9.0])
    Traceback (most recent call last):
    ...
    planarm.errors.ConfigError: link 1: com r_1 = theta[1] / theta[0] = 2 m must lie in [0, 1] m (the link's length); got first moment 4 kg m for mass 2 kg
    """  # noqa: E501 (a doctest's output line)
    a = _lengths(lengths)
    n = a.shape[0]
    try:
        th = np.array(theta, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"theta: expected a sequence of numbers, got {theta!r}") from None
    if th.shape != (3 * n,):
        raise ConfigError(f"theta: expected shape ({3 * n},) (3 parameters for each of the "
                          f"{n} links), got {th.shape}")
    for j, x in enumerate(th):
        if not np.isfinite(x):
            raise ConfigError(f"theta[{j}]: expected a finite value for link {j // 3 + 1}'s "
                              f"{_PARAM[j % 3]}, got {x}")
    masses, com, inertia = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        m, h, J = th[3 * k:3 * k + 3]
        j0 = 3 * k
        if not m > 0:
            raise ConfigError(f"link {k + 1}: mass m_{k + 1} = theta[{j0}] must be > 0 kg, "
                              f"got {m:g}")
        r = h / m
        if -_ROUNDOFF * a[k] <= r < 0.0:
            r = 0.0
        elif a[k] < r <= a[k] * (1.0 + _ROUNDOFF):
            r = a[k]
        if not 0.0 <= r <= a[k]:
            raise ConfigError(
                f"link {k + 1}: com r_{k + 1} = theta[{j0 + 1}] / theta[{j0}] = {r:g} m must lie "
                f"in [0, {a[k]:g}] m (the link's length); got first moment {h:g} kg m for "
                f"mass {m:g} kg")
        i_com = J - m * r * r
        if -_ROUNDOFF * abs(J) <= i_com < 0.0:
            i_com = 0.0
        if not i_com >= 0.0:
            raise ConfigError(
                f"link {k + 1}: inertia about the COM I_{k + 1} = theta[{j0 + 2}] - m r^2 = "
                f"{i_com:g} kg m^2 must be >= 0; got inertia about joint {k + 1} theta[{j0 + 2}] "
                f"= {J:g} kg m^2, below m r^2 = {m * r * r:g} kg m^2")
        masses[k], com[k], inertia[k] = m, r, i_com
    return PlanarArm(a, masses, com=com, inertia=inertia, gravity=gravity)


# -- compiled regressor ----------------------------------------------------------------
@functools.cache
def _kernels() -> Any:
    # imported on first use: the generator of this module's kernels imports
    # planarm.regressor (for regressor_symbolic) and must work while they are stale
    from ._kernels import regressor as kr

    return kr


def _geometry(arm_or_lengths: PlanarArm | ArrayLike,
              gravity: float | None) -> tuple[NDArray[np.float64], float]:
    if isinstance(arm_or_lengths, PlanarArm):
        lengths = np.array(arm_or_lengths.lengths)  # writable: one compiled signature
        g = arm_or_lengths.gravity if gravity is None else gravity
    else:
        lengths = _lengths(arm_or_lengths)
        g = 9.81 if gravity is None else gravity
    return lengths, v.finite_scalar("gravity", g, minimum=0.0)


def regressor(arm: PlanarArm | ArrayLike, q: ArrayLike, qd: ArrayLike, qd_r: ArrayLike,
              qdd_r: ArrayLike, *, gravity: float | None = None) -> NDArray[np.float64]:
    r"""The regressor ``Y`` with ``Y theta = M(q) qdd_r + C(q, qd) qd_r + G(q)``, compiled.

    Parameters
    ----------
    arm : PlanarArm or array_like, shape (n,)
        An arm (only its lengths and gravity are used) or the link lengths [m].
    q, qd : array_like, shape (n,) or (B, n)
        Joint angles [rad] and velocities [rad/s].
    qd_r, qdd_r : array_like, same shape as ``q``
        Reference velocity [rad/s] and acceleration [rad/s^2]; ``qd_r = qd``,
        ``qdd_r = qdd`` gives the inverse dynamics.
    gravity : float, optional
        Gravitational acceleration [m/s^2] along -y, >= 0. Default the arm's,
        or 9.81 when ``arm`` is a sequence of lengths.

    Returns
    -------
    ndarray, shape (n, 3n) or (B, n, 3n)
        Columns in the order of :func:`parameters`; units N m per unit of
        the parameter (m^2/s^2, m/s^2, 1/s^2 for m_k, h_k, J_k).

    Raises
    ------
    ConfigError
        Bad lengths, gravity, or state shapes (``expected (n,) or (B, n)``) or
        non-finite states.

    Examples
    --------
    >>> import numpy as np
    >>> Y = regressor([1.0], [0.0], [0.0], [0.0], [2.0], gravity=10.0)
    >>> Y.tolist()  # theta = (m, m r, I + m r^2): tau = 10 m r + 2 (I + m r^2)
    [[0.0, 10.0, 2.0]]
    """
    L, g = _geometry(arm, gravity)
    n = L.shape[0]
    links = _Links(n)
    first = v.states(links, "q", q)
    QD = v.matching(links, first, "qd", qd)
    QDR = v.matching(links, first, "qd_r", qd_r)
    QDDR = v.matching(links, first, "qdd_r", qdd_r)
    Q, single = first
    Y = np.empty((Q.shape[0], n, 3 * n))
    batch = _kernels().regressor_batch
    if batch.signatures:   # compiled or loaded in this process
        batch(L, g, Q, QD, QDR, QDDR, Y)
    else:   # a first use: a compile of more than a second says so (about 4 s cold)
        from ._kernels import fn as kfn

        with kfn.compiling("the regressor"):
            batch(L, g, Q, QD, QDR, QDDR, Y)
    return Y[0] if single else Y


# -- symbolic regressor ----------------------------------------------------------------
@dataclass(frozen=True)
class SymbolicRegressor:
    r"""The regressor of an n-link arm as SymPy expressions,
    :math:`Y \theta = M \ddot q_r + C \dot q_r + G`.

    Attributes
    ----------
    n : int
        Number of links.
    Y : sympy.ImmutableMatrix, n x 3n
        The regressor, in ``q, qd, qdr, qddr, a, g``; entries simplified (see
        :func:`regressor_symbolic`).
    theta : tuple of sympy.Symbol, length 3n
        ``m1, h1, J1, m2, ...``: mass, first moment ``h_k = m_k r_k`` and
        inertia about joint k ``J_k = I_k + m_k r_k^2``.
    theta_physical : tuple of sympy.Expr, length 3n
        The same in the symbols of :func:`planarm.symbolic.derive`:
        ``m1, m1*r1, I1 + m1*r1**2, ...``.
    q, qd, qdr, qddr, a : tuple of sympy.Symbol, length n
        Angles [rad], velocities [rad/s], reference velocities [rad/s] and
        accelerations [rad/s^2], link lengths [m] (``q, qd, a`` are those of
        ``derive(n)``).
    g : sympy.Symbol
        Gravitational acceleration [m/s^2] along -y.

    Examples
    --------
    One link: ``tau = J1 qdd + h1 g cos(q1)``, and the column of ``m1`` is zero
    (the first joint does not move, so its mass never acts):

    >>> r = regressor_symbolic(1)
    >>> r.theta, r.Y
    ((m1, h1, J1), Matrix([[0, g*cos(q1), qddr1]]))
    """

    n: int
    Y: sp.ImmutableMatrix
    theta: tuple[sp.Symbol, ...]
    theta_physical: tuple[sp.Expr, ...]
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    qdr: tuple[sp.Symbol, ...]
    qddr: tuple[sp.Symbol, ...]
    a: tuple[sp.Symbol, ...]
    g: sp.Symbol
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, hash=False, repr=False)

    def pretty(self) -> str:
        """The non-zero entries ``Y[i, j]`` (1-based), one a line, SymPy ``str`` syntax."""
        lines = [f"Regressor of a {self.n}-link planar arm, Y theta = M qdd_r + C qd_r + G, "
                 f"theta = ({', '.join(map(str, self.theta))}):"]
        for i in range(self.n):
            for j in range(3 * self.n):
                if self.Y[i, j] != 0:
                    lines.append(f"  Y{i + 1},{self.theta[j]} = {self.Y[i, j]}")
        return "\n".join(lines)

    def numeric(self, arm: PlanarArm | ArrayLike, *, gravity: float | None = None
                ) -> Callable[[ArrayLike, ArrayLike, ArrayLike, ArrayLike], NDArray[np.float64]]:
        """``Y(q, qd, qd_r, qdd_r)`` evaluated with NumPy (``sympy.lambdify``) for one geometry.

        Parameters
        ----------
        arm : PlanarArm or array_like, shape (n,)
            An arm or its link lengths [m].
        gravity : float, optional
            As in :func:`regressor`.

        Returns
        -------
        callable
            ``f(q, qd, qd_r, qdd_r)`` taking ``(n,)`` or ``(B, n)`` states and
            returning ``(n, 3n)`` or ``(B, n, 3n)``.
        """
        L, g = _geometry(arm, gravity)
        if L.shape[0] != self.n:
            raise ConfigError(f"arm: expected {self.n} links for this regressor, "
                              f"got {L.shape[0]}")
        if "f" not in self._cache:
            import sympy as sp

            args = [*self.q, *self.qd, *self.qdr, *self.qddr, *self.a, self.g]
            self._cache["f"] = sp.lambdify(args, list(self.Y), modules="numpy", cse=True)
        f = self._cache["f"]
        links = _Links(self.n)
        n = self.n

        def evaluate(q: ArrayLike, qd: ArrayLike, qd_r: ArrayLike,
                     qdd_r: ArrayLike) -> NDArray[np.float64]:
            first = v.states(links, "q", q)
            cols = list(first[0].T)
            for name, x in (("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r)):
                cols += list(v.matching(links, first, name, x).T)
            flat = np.empty((first[0].shape[0], n * 3 * n))
            for j, val in enumerate(f(*cols, *L, g)):
                flat[:, j] = val  # constants broadcast over the batch
            out = flat.reshape(-1, n, 3 * n)
            return out[0] if first[1] else out

        return evaluate


def _compact(e: sp.Expr, a: tuple[sp.Symbol, ...], g: sp.Symbol,
             absolute: dict[str, Any]) -> sp.Expr:
    """Canonical (product-to-sum) form, collected by ``g``, then by products of lengths,
    then by sine/cosine, each coefficient in absolute angular velocities (see ``_absolute``)."""
    import sympy as sp
    from sympy.simplify.fu import TR8

    e = sp.expand(TR8(sp.expand(e)))
    if e == 0:
        return e

    def by_trig(c: sp.Expr) -> sp.Expr:
        trig = sorted(c.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
        parts = sp.collect(c, trig, evaluate=False) if trig else {sp.S.One: c}
        return sp.Add(*(k * _absolute(v_, absolute) for k, v_ in parts.items()))

    def by_length(c: sp.Expr) -> sp.Expr:
        poly = sp.Poly(c, *a)
        return sp.Add(*(sp.Mul(*(s**p for s, p in zip(a, mono))) * by_trig(coef)
                        for mono, coef in poly.terms()))

    parts = sp.collect(e, [g], evaluate=False)
    return sp.Add(*((k * by_length(c)) if k != 1 else by_length(c) for k, c in parts.items()))


def _absolute_velocities(qd: tuple[sp.Symbol, ...], qdr: tuple[sp.Symbol, ...],
                         qddr: tuple[sp.Symbol, ...]) -> dict[str, Any]:
    """Substitutions to sums over joints 1..k (absolute angular velocities and
    accelerations of the links), and back: ``{"to": {qd_k: W_k - W_(k-1), ...},
    "back": {W_k: qd_1 + ... + qd_k, ...}, "pairs": [(W_k, Wr_k), ...]}``."""
    import sympy as sp

    n = len(qd)
    W, Wr, Al = (sp.symbols(f"{s}1:{n + 1}", cls=sp.Dummy) for s in ("W", "Wr", "Al"))
    to, back = {}, {}
    for x, X in ((qd, W), (qdr, Wr), (qddr, Al)):
        for k in range(n):
            to[x[k]] = X[k] - (X[k - 1] if k else 0)
            back[X[k]] = sp.Add(*x[:k + 1])
    return {"to": to, "back": back, "pairs": list(zip(W, Wr)), "acc": list(Al)}


def _absolute(c: sp.Expr, absolute: dict[str, Any]) -> sp.Expr:
    """A velocity/acceleration polynomial as ``sum n_k w_k wr_k + (linear in qddr)``, with
    ``w_k = qd_1 + ... + qd_k`` and ``wr_k`` likewise: the form the recursion gives
    (``-qd1*qdr2 - qd2*qdr1 - qd2*qdr2`` is ``qd1*qdr1 - (qd1 + qd2)*(qdr1 + qdr2)``).
    Falls back to ``sp.factor`` for a polynomial not of that form."""
    import sympy as sp

    cw = sp.expand(c.xreplace(absolute["to"]))
    terms = []
    rest = cw
    for w, wr in absolute["pairs"]:
        k = cw.coeff(w).coeff(wr)
        if k != 0:
            terms.append(k * sp.Mul(absolute["back"][w], absolute["back"][wr], evaluate=False))
            rest -= k * w * wr
    rest = sp.expand(rest)
    if not rest.free_symbols <= set(absolute["acc"]):  # cross terms w_k wr_l, k != l
        return sp.factor(c)
    return sp.Add(*terms, sp.expand(rest.xreplace(absolute["back"])))


@functools.lru_cache(maxsize=16)
def _regressor_symbolic(n: int) -> SymbolicRegressor:
    import sympy as sp

    from .symbolic import derive

    d = derive(n)
    qdr = sp.symbols(f"qdr1:{n + 1}", real=True)
    qddr = sp.symbols(f"qddr1:{n + 1}", real=True)
    h = sp.symbols(f"h1:{n + 1}", nonnegative=True)
    J = sp.symbols(f"J1:{n + 1}", nonnegative=True)
    theta = tuple(s for k in range(n) for s in (d.m[k], h[k], J[k]))
    physical = tuple(e for k in range(n)
                     for e in (d.m[k], d.m[k] * d.r[k], d.I[k] + d.m[k] * d.r[k] ** 2))
    # tau in (m, r, I), rewritten in theta: I = J - m r^2, then r = h / m; the result is
    # linear in theta (the m r^2 terms of M cancel against those of I), Y its Jacobian
    tau = d.M * sp.Matrix(qddr) + d.C * sp.Matrix(qdr) + d.G
    tau = tau.xreplace({d.I[k]: J[k] - d.m[k] * d.r[k] ** 2 for k in range(n)})
    tau = tau.applyfunc(sp.expand).xreplace({d.r[k]: h[k] / d.m[k] for k in range(n)})
    tau = tau.applyfunc(sp.expand)
    Y = tau.jacobian(theta)
    if Y.free_symbols & set(theta):
        raise AssertionError("the dynamics are not linear in theta")  # pragma: no cover
    if (tau - Y * sp.Matrix(theta)).applyfunc(sp.expand) != sp.zeros(n, 1):
        raise AssertionError("Y theta != tau")  # pragma: no cover
    absolute = _absolute_velocities(d.qd, qdr, qddr)
    Y = Y.applyfunc(lambda e: _compact(e, d.a, d.g, absolute))
    return SymbolicRegressor(n=n, Y=sp.ImmutableMatrix(Y), theta=theta,
                             theta_physical=physical, q=d.q, qd=d.qd, qdr=qdr, qddr=qddr,
                             a=d.a, g=d.g)


def regressor_symbolic(n: int) -> SymbolicRegressor:
    r"""Derive the regressor ``Y`` of an n-link arm with SymPy.

    From :func:`planarm.symbolic.derive`'s ``M``, ``C`` (Christoffel) and ``G``:
    ``tau = M qddr + C qdr + G`` is rewritten in ``theta`` (``I_k = J_k - m_k
    r_k^2``, then ``r_k = h_k / m_k``), checked to be linear in it, and ``Y =
    d tau / d theta``. Each entry is then brought to the canonical
    product-to-sum form of :mod:`planarm.symbolic` and collected by ``g``, by
    products of link lengths and by sine/cosine, with factored velocity
    polynomials. No entry of ``Y`` depends on ``theta``.

    Parameters
    ----------
    n : int
        Number of links, >= 1.

    Returns
    -------
    SymbolicRegressor
        Cached per ``n``.

    Raises
    ------
    ConfigError
        If ``n`` is not an integer >= 1.

    Notes
    -----
    First calls in a fresh process (2-core machine), including ``derive(n)``:
    n = 3 about 1 s, n = 4 about 4 s; the cost roughly triples per link.

    Examples
    --------
    >>> s = regressor_symbolic(2)
    >>> s.theta
    (m1, h1, J1, m2, h2, J2)
    >>> s.Y[1, 4]
    a1*(qd1*qdr1*sin(q2) + qddr1*cos(q2)) + g*cos(q1 + q2)
    """
    n = v.integer("n", n, minimum=1, what="an integer number of links")
    return _regressor_symbolic(n)
