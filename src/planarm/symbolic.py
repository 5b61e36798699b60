r"""Symbolic equations of motion of an n-link planar arm (report section 2.1.3), with SymPy.

The derivation follows the report's Euler-Lagrange construction step by step,
for any number of links ``n``:

1. absolute angles :math:`\theta_k = q_1 + \dots + q_k` and the centre of mass
   of link k (a 3-vector, z = 0)

   .. math:: p_{c_k} = \sum_{l<k} a_l \begin{bmatrix}\cos\theta_l\\ \sin\theta_l\\ 0\end{bmatrix}
             + r_k \begin{bmatrix}\cos\theta_k\\ \sin\theta_k\\ 0\end{bmatrix};

2. the linear velocity Jacobian :math:`J_{v_k} = \partial p_{c_k} / \partial q`
   (3 x n) and the angular velocity Jacobian :math:`J_{\omega_k}` (3 x n, z row
   ``1`` for joints ``j <= k``, else ``0``);
3. the kinetic energy with :math:`D_k = \mathrm{diag}(0, 0, I_k)`

   .. math:: T = \sum_k \tfrac12 m_k \dot q^T J_{v_k}^T J_{v_k} \dot q
             + \tfrac12 \dot q^T J_{\omega_k}^T D_k J_{\omega_k} \dot q
             = \tfrac12 \dot q^T M(q) \dot q,\qquad
             M = \sum_k m_k J_{v_k}^T J_{v_k} + J_{\omega_k}^T D_k J_{\omega_k};

4. the potential energy :math:`V = \sum_k m_k g\, y_{c_k}` (gravity along -y)
   and the gravity torques :math:`G = \partial V / \partial q`;
5. the Coriolis/centrifugal matrix from the Christoffel symbols of ``M``

   .. math:: C_{ij} = \sum_k \tfrac12 \left(\frac{\partial M_{ij}}{\partial q_k}
             + \frac{\partial M_{ik}}{\partial q_j}
             - \frac{\partial M_{jk}}{\partial q_i}\right) \dot q_k ,

   so that :math:`M \ddot q + C \dot q + G = \tau` and :math:`\dot M - 2C` is
   skew-symmetric.

Symbols: ``q_k`` [rad], ``qd_k`` [rad/s], link length ``a_k`` [m], mass ``m_k``
[kg], centre-of-mass distance ``r_k`` from joint k along the link [m], inertia
``I_k`` about the centre of mass about z [kg m^2], gravity ``g`` [m/s^2].
``M`` is in kg m^2, ``C`` in kg m^2/s, ``C qd`` and ``G`` in N m.

Simplification
--------------
With ``simplify=True`` (the default for every ``n``) every entry is brought to
a canonical form: expanded, products of sines and cosines turned into sums by
the Fu et al. product-to-sum rule (SymPy's ``TR8``, one of the rules
``trigsimp(method="fu")`` applies), expanded again, and collected by link mass
and ``g``. The result is a linear combination of ``cos``/``sin`` of sums of joint
angles, e.g. ``cos(q2 + q3)``, which is as compact as the report's printed
``M`` and is zero exactly when the entry is identically zero. A general
``sympy.trigsimp`` gives the same forms for ``M`` but takes about 5 s for
the 3-link ``M`` alone and grows quickly with ``n``; the targeted rule keeps
``derive(5)`` at a few seconds, so ``simplify=True`` is the default for every
``n``. ``simplify=False`` returns the raw, unexpanded products of the
Jacobians (mathematically equal; useful to check the simplifier). Results are
cached per ``(n, simplify)``.

Examples
--------
>>> import numpy as np, planarm
>>> from planarm.symbolic import derive
>>> d = derive(2)
>>> d.M[0, 1]
I2 + m2*(a1*r2*cos(q2) + r2**2)
>>> d.G[0]
g*(m1*r1*cos(q1) + m2*(a1*cos(q1) + r2*cos(q1 + q2)))
>>> arm = planarm.PlanarArm([1.0, 0.5], [2.0, 1.0])
>>> f = d.numeric(arm)
>>> q, qd = np.array([0.3, -0.7]), np.array([1.0, 2.0])
>>> np.allclose(f.M(q), planarm.mass_matrix(arm, q))
True
>>> np.allclose(f.C(q, qd) @ qd + f.G(q), planarm.bias(arm, q, qd))
True
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np
import sympy as sp
from sympy.simplify.fu import TR8

from . import _validate as v
from .errors import ConfigError
from .model import PlanarArm

__all__ = ["Derivation", "NumericDynamics", "christoffel_matrix", "derive", "to_latex"]


# -- simplification ------------------------------------------------------------------
def _canonical(e: sp.Expr) -> sp.Expr:
    """Expanded sum of monomials times cos/sin of linear combinations of the q_k.

    ``TR8`` rewrites products of sines and cosines as sums (``sin a sin b ->
    (cos(a - b) - cos(a + b)) / 2``); SymPy normalises the arguments, so equal
    terms merge and identically zero expressions become ``0``.
    """
    return sp.expand(TR8(sp.expand(e)))


def _collected(e: sp.Expr, syms, func=lambda c: c) -> sp.Expr:
    """``sum_s s * func(coefficient of s) + rest`` for an expanded ``e`` (one level)."""
    parts = sp.collect(e, list(syms), evaluate=False)
    return sp.Add(*(k * (func(c) if k != 1 else c) for k, c in parts.items()))


def _by_trig(e: sp.Expr) -> sp.Expr:
    """Collect by the sines and cosines in ``e``, factoring each coefficient."""
    trig = sorted(e.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    return _collected(e, trig, sp.factor) if trig else sp.factor(e)


def _tidy(e: sp.Expr, m: tuple, g: sp.Symbol | None = None, *, velocity: bool = False
          ) -> sp.Expr:
    """Canonical form collected by ``g`` (outermost) and the link masses, for display.

    With ``velocity=True`` (``C``, ``C qd``) each mass's coefficient is further
    collected by trigonometric factor with factored velocity polynomials, e.g.
    ``-a1*r2*qd2*(2*qd1 + qd2)*sin(q2)``.
    """
    e = _canonical(e)

    def by_mass(c):
        return _collected(c, m, _by_trig if velocity else (lambda x: x))

    return _collected(e, [g], by_mass) if g is not None else by_mass(e)


# -- result types --------------------------------------------------------------------
class NumericDynamics(NamedTuple):
    """Callables evaluating a :class:`Derivation` with one arm's parameters.

    Each accepts a single state ``(n,)`` or a batch ``(B, n)`` (angles [rad],
    velocities [rad/s]) and returns the matching layout:

    * ``M(q)`` -> ``(n, n)`` or ``(B, n, n)`` [kg m^2]
    * ``C(q, qd)`` -> ``(n, n)`` or ``(B, n, n)`` [kg m^2/s]
    * ``C_qd(q, qd)`` -> ``(n,)`` or ``(B, n)`` [N m], ``C(q, qd) qd``
    * ``G(q)`` -> ``(n,)`` or ``(B, n)`` [N m]
    * ``T(q, qd)``, ``V(q)`` -> float or ``(B,)`` [J]

    Examples
    --------
    The symbolic model evaluated for an arm equals the compiled one:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0, 0.5], [1.0, 2.0])
    >>> num = planarm.symbolic.derive(2).numeric(arm)
    >>> q, qd = [0.3, 0.4], [1.0, -0.5]
    >>> bool(np.allclose(num.M(q), planarm.mass_matrix(arm, q)))
    True
    >>> bool(np.allclose(num.C_qd(q, qd), planarm.coriolis_vector(arm, q, qd)))
    True
    """

    M: Callable
    C: Callable
    C_qd: Callable
    G: Callable
    T: Callable
    V: Callable


@dataclass(frozen=True)
class Derivation:
    r"""The symbolic equations of motion :math:`M \ddot q + C \dot q + G = \tau` of an n-link arm.

    Attributes
    ----------
    n : int
        Number of links.
    q, qd : tuple of sympy.Symbol, length n
        Joint angles ``q1..qn`` [rad] and velocities ``qd1..qdn`` [rad/s].
    a, m, r, I : tuple of sympy.Symbol, length n
        Link lengths [m], masses [kg], centre-of-mass distances from joint k
        [m], inertias about the centre of mass [kg m^2].
    g : sympy.Symbol
        Gravitational acceleration [m/s^2] along -y.
    com : tuple of sympy.ImmutableMatrix, each 3 x 1
        Centre-of-mass positions ``p_ck`` [m].
    Jv, Jw : tuple of sympy.ImmutableMatrix, each 3 x n
        Linear and angular velocity Jacobians of each link.
    M : sympy.ImmutableMatrix, n x n
        Joint-space inertia matrix [kg m^2], symmetric.
    C : sympy.ImmutableMatrix, n x n
        Christoffel-symbol Coriolis/centrifugal matrix [kg m^2/s].
    C_qd : sympy.ImmutableMatrix, n x 1
        ``C qd`` [N m].
    G : sympy.ImmutableMatrix, n x 1
        Gravity torques ``dV/dq`` [N m].
    T, V : sympy.Expr
        Kinetic and potential energy [J].
    simplified : bool
        Whether the entries were brought to canonical form (see the module notes).

    Examples
    --------
    One link: a pendulum about its joint.

    >>> d = derive(1)
    >>> d.M, d.G
    (Matrix([[I1 + m1*r1**2]]), Matrix([[g*m1*r1*cos(q1)]]))
    >>> d.T
    I1*qd1**2/2 + m1*qd1**2*r1**2/2
    """

    n: int
    q: tuple
    qd: tuple
    a: tuple
    m: tuple
    r: tuple
    I: tuple  # noqa: E741 (the report's symbol)
    g: sp.Symbol
    com: tuple
    Jv: tuple
    Jw: tuple
    M: sp.ImmutableMatrix
    C: sp.ImmutableMatrix
    C_qd: sp.ImmutableMatrix
    G: sp.ImmutableMatrix
    T: sp.Expr
    V: sp.Expr
    simplified: bool
    _cache: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    @property
    def params(self) -> tuple:
        """All parameter symbols in the order ``a, m, r, I, g`` (flat)."""
        return (*self.a, *self.m, *self.r, *self.I, self.g)

    def pretty(self) -> str:
        """A plain-text listing of ``M_ij`` (i <= j), ``(C qd)_i`` and ``G_i``.

        Returns
        -------
        str
            One entry per line, SymPy's ``str`` syntax (``**`` powers).
        """
        n = self.n
        lines = [
            f"Equations of motion of a {n}-link planar arm (Euler-Lagrange, SymPy):",
            "  M(q) qdd + C(q, qd) qd + G(q) = tau",
            "  q_k, qd_k: joint angles [rad] and velocities [rad/s]; a_k link length [m], "
            "m_k mass [kg],",
            "  r_k COM distance from joint k [m], I_k inertia about the COM [kg m^2], "
            "g [m/s^2] along -y",
            "",
            "M(q) [kg m^2], symmetric (Mji = Mij):",
        ]
        lines += [f"  M{i + 1}{j + 1} = {self.M[i, j]}" for i in range(n) for j in range(i, n)]
        lines += ["", "C(q, qd) qd [N m] (C from the Christoffel symbols of M):"]
        lines += [f"  (C qd){i + 1} = {self.C_qd[i]}" for i in range(n)]
        lines += ["", "G(q) = dV/dq [N m]:"]
        lines += [f"  G{i + 1} = {self.G[i]}" for i in range(n)]
        return "\n".join(lines)

    def numeric(self, arm: PlanarArm) -> NumericDynamics:
        """Compile the expressions with NumPy (``sympy.lambdify``) for ``arm``'s parameters.

        Parameters
        ----------
        arm : PlanarArm
            An arm with ``arm.n == self.n``; its ``lengths``, ``masses``,
            ``com``, ``inertia`` and ``gravity`` replace ``a, m, r, I, g``.

        Returns
        -------
        NumericDynamics
            Callables ``M(q)``, ``C(q, qd)``, ``C_qd(q, qd)``, ``G(q)``,
            ``T(q, qd)``, ``V(q)``; see :class:`NumericDynamics` for shapes.

        Raises
        ------
        ConfigError
            If the arm has a different number of links, or a state has the
            wrong shape or is not finite.
        """
        v.check_arm(arm)
        if arm.n != self.n:
            raise ConfigError(f"arm: expected a {self.n}-link arm for this derivation, "
                              f"got {arm.n} links")
        funcs = self._lambdified()
        p = [*arm.lengths, *arm.masses, *arm.com, *arm.inertia, arm.gravity]
        n = self.n

        def evaluate(key, shape, *states):
            f = funcs[key]
            first = v.states(arm, "q", states[0])
            cols = list(first[0].T)
            if len(states) > 1:
                cols += list(v.matching(arm, first, "qd", states[1]).T)
            vals = f(*cols, *p)
            out = np.empty((first[0].shape[0], *shape))
            flat = out.reshape(out.shape[0], -1)
            for idx, val in enumerate(vals):
                flat[:, idx] = val  # constants broadcast over the batch
            return out[0] if first[1] else out

        def scalar(x):
            return float(x) if x.ndim == 0 else x

        return NumericDynamics(
            M=lambda q: evaluate("M", (n, n), q),
            C=lambda q, qd: evaluate("C", (n, n), q, qd),
            C_qd=lambda q, qd: evaluate("C_qd", (n,), q, qd),
            G=lambda q: evaluate("G", (n,), q),
            T=lambda q, qd: scalar(evaluate("T", (), q, qd)),
            V=lambda q: scalar(evaluate("V", (), q)),
        )

    def _lambdified(self) -> dict:
        if "funcs" not in self._cache:
            qargs = list(self.q)
            qqd = qargs + list(self.qd)
            par = list(self.params)

            def lam(args, exprs):
                return sp.lambdify(args + par, list(exprs), modules="numpy", cse=True)

            self._cache["funcs"] = {
                "M": lam(qargs, self.M), "C": lam(qqd, self.C), "C_qd": lam(qqd, self.C_qd),
                "G": lam(qargs, self.G), "T": lam(qqd, [self.T]), "V": lam(qargs, [self.V]),
            }
        return self._cache["funcs"]


# -- derivation ----------------------------------------------------------------------
def _symbols(n: int):
    q = sp.symbols(f"q1:{n + 1}", real=True)
    qd = sp.symbols(f"qd1:{n + 1}", real=True)
    a = sp.symbols(f"a1:{n + 1}", positive=True)
    m = sp.symbols(f"m1:{n + 1}", positive=True)
    r = sp.symbols(f"r1:{n + 1}", nonnegative=True)
    inertia = sp.symbols(f"I1:{n + 1}", nonnegative=True)
    g = sp.Symbol("g", nonnegative=True)
    return q, qd, a, m, r, inertia, g


def christoffel_matrix(M: sp.MatrixBase, q, qd) -> sp.Matrix:
    r"""Coriolis matrix :math:`C_{ij} = \sum_k \Gamma_{ijk} \dot q_k` from the Christoffel
    symbols :math:`\Gamma_{ijk} = \tfrac12 (\partial_k M_{ij} + \partial_j M_{ik} - \partial_i M_{jk})`.

    Parameters
    ----------
    M : sympy matrix, n x n
        Inertia matrix as a function of ``q``.
    q, qd : sequence of sympy.Symbol, length n

    Returns
    -------
    sympy.Matrix, n x n (unsimplified)

    Examples
    --------
    ``dM/dt - 2 C`` is skew-symmetric, for any inertia matrix of ``q``:

    >>> import sympy as sp
    >>> q1, q2, qd1, qd2 = sp.symbols("q1 q2 qd1 qd2")
    >>> M = sp.Matrix([[3 + 2 * sp.cos(q2), 1 + sp.cos(q2)], [1 + sp.cos(q2), 1]])
    >>> C = christoffel_matrix(M, (q1, q2), (qd1, qd2))
    >>> Md = sum((M.diff(qk) * vk for qk, vk in ((q1, qd1), (q2, qd2))), sp.zeros(2, 2))
    >>> N = Md - 2 * C
    >>> sp.simplify(N + N.T)
    Matrix([
    [0, 0],
    [0, 0]])
    """
    n = len(q)
    dM = [M.diff(qk) for qk in q]  # dM[k][i, j] = dM_ij / dq_k
    C = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = sum(sp.Rational(1, 2) * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * qd[k]
                          for k in range(n))
    return C


@functools.lru_cache(maxsize=32)
def _derive(n: int, simplify: bool) -> Derivation:
    q, qd, a, m, r, inertia, g = _symbols(n)
    qdv = sp.Matrix(qd)
    th = [sum(q[:k + 1]) for k in range(n)]  # absolute angles theta_k
    com, Jv, Jw = [], [], []
    M = sp.zeros(n, n)
    T = sp.Integer(0)
    V = sp.Integer(0)
    for k in range(n):
        pk = sp.Matrix([sum(a[l] * sp.cos(th[l]) for l in range(k)) + r[k] * sp.cos(th[k]),
                        sum(a[l] * sp.sin(th[l]) for l in range(k)) + r[k] * sp.sin(th[k]),
                        0])
        Jvk = pk.jacobian(q)
        Jwk = sp.Matrix(3, n, lambda i, j: 1 if (i == 2 and j <= k) else 0)
        Dk = sp.diag(0, 0, inertia[k])
        Mk = m[k] * Jvk.T * Jvk + Jwk.T * Dk * Jwk
        T += (sp.Rational(1, 2) * m[k] * (qdv.T * Jvk.T * Jvk * qdv)[0, 0]
              + sp.Rational(1, 2) * (qdv.T * Jwk.T * Dk * Jwk * qdv)[0, 0])
        V += m[k] * g * pk[1]
        M += Mk
        com.append(sp.ImmutableMatrix(pk))
        Jv.append(sp.ImmutableMatrix(Jvk))
        Jw.append(sp.ImmutableMatrix(Jwk))
    if simplify:
        M = M.applyfunc(_canonical)  # canonical before differentiating: compact C
        # T is identically qd^T M qd / 2 (the same sum of the same products);
        # expanding that is much cheaper than simplifying the raw energy
        T = sp.Rational(1, 2) * (qdv.T * M * qdv)[0, 0]
    G = sp.Matrix([V.diff(qk) for qk in q])
    C = christoffel_matrix(M, q, qd)
    C_qd = C * qdv
    if simplify:
        M = M.applyfunc(lambda e: _tidy(e, m))
        C = C.applyfunc(lambda e: _tidy(e, m, velocity=True))
        C_qd = C_qd.applyfunc(lambda e: _tidy(e, m, velocity=True))
        G = G.applyfunc(lambda e: _tidy(e, m, g))
        T = _tidy(T, m)
        V = _tidy(V, m, g)
    return Derivation(n=n, q=q, qd=qd, a=a, m=m, r=r, I=inertia, g=g,
                      com=tuple(com), Jv=tuple(Jv), Jw=tuple(Jw),
                      M=sp.ImmutableMatrix(M), C=sp.ImmutableMatrix(C),
                      C_qd=sp.ImmutableMatrix(C_qd), G=sp.ImmutableMatrix(G),
                      T=T, V=V, simplified=bool(simplify))


def derive(n: int, *, simplify: bool = True) -> Derivation:
    r"""Derive ``M(q)``, ``C(q, qd)`` and ``G(q)`` of an n-link planar arm symbolically.

    The Euler-Lagrange construction of the report's section 2.1.3 (see the
    module docstring): COM positions, Jacobians ``J_vk``, ``J_wk``,
    :math:`M = \sum_k m_k J_{v_k}^T J_{v_k} + J_{\omega_k}^T D_k J_{\omega_k}`,
    :math:`G = \partial V/\partial q`, ``C`` from the Christoffel symbols.

    Parameters
    ----------
    n : int
        Number of links, ``>= 1``.
    simplify : bool, optional
        Bring every entry to canonical trigonometric form and collect it by
        link mass (default). ``False`` keeps the raw Jacobian products.

    Returns
    -------
    Derivation
        Cached per ``(n, simplify)``; immutable.

    Raises
    ------
    ConfigError
        If ``n`` is not an integer ``>= 1``.

    Notes
    -----
    First-call times measured in a fresh process on a shared 2-core machine
    (simplify=True / False): n = 3 0.3-0.6 s / 0.1-0.4 s, n = 4 1-3 s /
    0.3-0.8 s, n = 5 4-7 s / 1-2 s; the simplified cost roughly triples per
    added link, so simplification stays on for every n <= 5. Later calls
    return the cached result.

    Examples
    --------
    >>> d = derive(2)
    >>> d.M[1, 1]
    I2 + m2*r2**2
    >>> d.C_qd[1]
    a1*m2*qd1**2*r2*sin(q2)
    """
    n = v.integer("n", n, minimum=1, what="an integer number of links")
    return _derive(n, bool(simplify))


# -- LaTeX ---------------------------------------------------------------------------
def to_latex(d: Derivation) -> str:
    r"""A LaTeX fragment (``align*`` environment, needs ``amsmath``) with ``M``, ``C qd`` and ``G``.

    ``M`` is shown as a ``bmatrix`` of named entries followed by each
    ``M_{ij}`` (``i <= j``); ``C(q, \dot q)\dot q`` and ``G(q)`` entry by entry.
    Velocities print as ``\dot{q}_{k}``.

    Parameters
    ----------
    d : Derivation

    Returns
    -------
    str

    Examples
    --------
    >>> print(to_latex(derive(1)))  # doctest: +NORMALIZE_WHITESPACE
    % Equations of motion of a 1-link planar arm, M(q) qdd + C(q, qd) qd + G(q) = tau
    \begin{align*}
    M(q) &= \begin{bmatrix} M_{11} \end{bmatrix} \\
    M_{11} &= I_{1} + m_{1} r_{1}^{2} \\
    \left(C(q, \dot{q})\,\dot{q}\right)_{1} &= 0 \\
    G_{1} &= g m_{1} r_{1} \cos{\left(q_{1} \right)}
    \end{align*}
    """
    n = d.n
    names = {s: rf"\dot{{q}}_{{{k + 1}}}" for k, s in enumerate(d.qd)}

    def tex(e):
        return sp.latex(e, symbol_names=names)

    def sym(i, j):
        i, j = min(i, j), max(i, j)
        return f"M_{{{i + 1}{j + 1}}}"

    rows = r" \\ ".join(" & ".join(sym(i, j) for j in range(n)) for i in range(n))
    lines = [f"% Equations of motion of a {n}-link planar arm, "
             "M(q) qdd + C(q, qd) qd + G(q) = tau",
             r"\begin{align*}",
             rf"M(q) &= \begin{{bmatrix}} {rows} \end{{bmatrix}}"]
    lines += [rf"{sym(i, j)} &= {tex(d.M[i, j])}" for i in range(n) for j in range(i, n)]
    lines += [rf"\left(C(q, \dot{{q}})\,\dot{{q}}\right)_{{{i + 1}}} &= {tex(d.C_qd[i])}"
              for i in range(n)]
    lines += [rf"G_{{{i + 1}}} &= {tex(d.G[i])}" for i in range(n)]
    body = " \\\\\n".join(lines[2:])
    return "\n".join(lines[:2]) + "\n" + body + "\n" + r"\end{align*}"
