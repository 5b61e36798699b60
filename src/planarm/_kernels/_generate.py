"""Generator of :mod:`planarm._kernels.closed`, the closed-form dynamics of short chains.

Run ``python -m planarm._kernels._generate`` to rewrite ``closed.py`` after a change
here, or with ``--check`` to exit with status 1 when the committed file is stale
(``tests/test_kernels_generated.py`` does the same comparison).

The derivation is independent of the recursive kernels in :mod:`.planar` (and of
:mod:`planarm.symbolic`), so the two cross-check each other:

1. For an n-link chain with relative joint angles ``q_k``, absolute angles
   ``th_k = q_0 + ... + q_k``, lengths ``a_k``, masses ``m_k``, COM distances ``r_k``
   and inertias about the COM ``J_k``, build the COM positions with SymPy, their
   velocities by differentiation, the Lagrangian ``T - V`` with
   ``T = sum (m_k |v_ck|^2 + J_k om_k^2) / 2`` and ``V = g sum m_k y_ck``.
2. Turn the products of sines and cosines in ``T`` into sums (``fu.TR8``): the
   terms in ``th_l + th_m`` cancel, leaving cosines of the angle differences
   ``th_l - th_m = q_{m+1} + ... + q_l`` (the arm can be rotated as a whole).
3. ``M = d2T/dqd2``, ``G = dV/dq / g`` and the velocity terms
   ``h_i = sum_k d(dT/dqd_i)/dq_k qd_k - dT/dq_i`` (Lagrange's equations at
   ``qdd = 0``), rewritten in the absolute angular velocities
   ``om_k = qd_0 + ... + qd_k``, in which ``h`` is a sum of ``om_l^2`` terms.
4. Split every entry into parameter combinations (factored, shared by SymPy's
   common-subexpression elimination; read from ``P`` at run time, so any arm of
   that size works) times state monomials, collected by trigonometric atom.
5. Emit straight-line numba code: one ``sin``/``cos`` pair (one ``sincos``
   call) per angle of a basis, the absolute angles when gravity is involved,
   else the joint angles ``q_1 .. q_{n-1}`` on which ``M`` depends; every other
   angle sum by the angle-sum identities; for the forward dynamics a
   closed-form symmetric solve: adjugate over determinant for n <= 3 (Sylvester's
   criterion standing in for the Cholesky pivot test), unrolled LDL^T for n = 4
   (the expanded 4x4 adjugate loses digits to cancellation).
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.str import StrPrinter
from sympy.simplify.fu import TR8

#: chain lengths that get closed forms; others use the recursive kernels
SIZES = (2, 3, 4)
TARGET = Path(__file__).with_name("closed.py")
KINDS = ("mass_matrix", "gravity", "rnea", "forward_dynamics", "gravity_cs", "rnea_cs",
         "forward_dynamics_cs", "forward_dynamics_values")


# --------------------------------------------------------------------------- derivation

@dataclass(frozen=True)
class Dynamics:
    """Closed-form dynamics of an n-link chain as SymPy expressions.

    ``M`` and ``G`` are in ``q``; ``h`` (velocity terms) in ``q`` and ``om``;
    gravity torques are ``g * G``.
    """

    n: int
    q: tuple
    qd: tuple
    om: tuple
    a: tuple
    m: tuple
    r: tuple
    J: tuple
    M: sp.Matrix
    G: tuple
    h: tuple


def derive(n: int) -> Dynamics:
    """Lagrangian dynamics of an n-link planar chain (see the module docstring)."""
    q = sp.symbols(f"q0:{n}", real=True)
    qd = sp.symbols(f"qd0:{n}", real=True)
    om = sp.symbols(f"om0:{n}", real=True)
    a = sp.symbols(f"a0:{n}", positive=True)
    m = sp.symbols(f"m0:{n}", positive=True)
    r = sp.symbols(f"r0:{n}", real=True)
    J = sp.symbols(f"J0:{n}", positive=True)
    th = [sum(q[:k + 1]) for k in range(n)]
    T = sp.S.Zero
    V = sp.S.Zero
    for k in range(n):
        x = sum(a[l] * sp.cos(th[l]) for l in range(k)) + r[k] * sp.cos(th[k])
        y = sum(a[l] * sp.sin(th[l]) for l in range(k)) + r[k] * sp.sin(th[k])
        vx = sum(sp.diff(x, q[i]) * qd[i] for i in range(n))
        vy = sum(sp.diff(y, q[i]) * qd[i] for i in range(n))
        T += m[k] * (vx**2 + vy**2) / 2 + J[k] * sum(qd[:k + 1])**2 / 2
        V += m[k] * y
    T = sp.expand(TR8(sp.expand(T)))
    M = sp.Matrix(n, n, lambda i, j: sp.expand(sp.diff(T, qd[i], qd[j])))
    G = tuple(sp.expand(sp.diff(V, q[i])) for i in range(n))
    to_om = {qd[0]: om[0], **{qd[k]: om[k] - om[k - 1] for k in range(1, n)}}
    h = []
    for i in range(n):
        dT = sp.diff(T, qd[i])
        hi = sum(sp.diff(dT, q[k]) * qd[k] for k in range(n)) - sp.diff(T, q[i])
        h.append(sp.expand(sp.expand(hi).subs(to_om)))
    return Dynamics(n, q, qd, om, a, m, r, J, M, G, tuple(h))


# --------------------------------------------------------------------------- atoms

def _span(arg, q) -> tuple[int, int]:
    """(first, last) joint of an angle ``q_first + ... + q_last``."""
    idx = sorted(q.index(s) for s in sp.Add.make_args(arg))
    if idx != list(range(idx[0], idx[-1] + 1)):
        raise AssertionError(f"not a sum of consecutive joint angles: {arg}")
    return idx[0], idx[-1]


def _atom_name(kind: str, first: int, last: int) -> str:
    """``C2``/``S2`` for the absolute angle th_2 = q0 + q1 + q2, ``c12``/``s12`` for q1 + q2."""
    if first == 0:
        return f"{kind.upper()}{last}"
    return kind + "".join(str(i) for i in range(first, last + 1))


def _atomize(expr, q):
    """Replace sin/cos of joint-angle sums by symbols; returns (expr, {symbol: (kind, first, last)})."""
    rep = {}
    info = {}
    for f in expr.atoms(sp.sin, sp.cos):
        kind = "s" if isinstance(f, sp.sin) else "c"
        first, last = _span(f.args[0], q)
        sym = sp.Symbol(_atom_name(kind, first, last), real=True)
        rep[f] = sym
        info[sym] = (kind, first, last)
    return expr.xreplace(rep), info


# --------------------------------------------------------------------------- printing

class _Printer(StrPrinter):
    """Python source for numba: squares as products, rationals as float literals."""

    def _print_Pow(self, expr):
        b, e = expr.as_base_exp()
        base = self.parenthesize(b, sp.printing.precedence.PRECEDENCE["Mul"], strict=True)
        if e == 2:
            return f"{base}*{base}"
        if e == -1:
            return f"1.0/{base}"
        raise AssertionError(f"unexpected power {expr}")

    def _print_Rational(self, expr):
        return repr(float(expr))


_printer = _Printer({"order": "none"})


def _code(expr) -> str:
    return _printer.doprint(expr)


class _Consts:
    """Parameter combinations: factored, deduplicated up to sign, named k0, k1, ..."""

    def __init__(self):
        self.exprs: list = []
        self.syms: list = []
        self._index: dict = {}

    def ref(self, coeff):
        """``coeff`` as a number times a named combination (or a lone parameter)."""
        coeff = sp.factor(coeff)
        number, rest = coeff.as_coeff_Mul()
        if coeff.is_Number or rest.is_Symbol:
            return coeff
        if rest not in self._index:
            sym = sp.Symbol(f"k{len(self.syms)}", real=True)
            self._index[rest] = sym
            self.syms.append(sym)
            self.exprs.append(rest)
        return number * self._index[rest]

    def lines(self) -> list[str]:
        if not self.exprs:
            return []
        reps, reduced = sp.cse(self.exprs, symbols=sp.numbered_symbols("p"), order="none")
        out = [f"{_code(s)} = {_code(e)}" for s, e in reps]
        out += [f"{_code(s)} = {_code(e)}" for s, e in zip(self.syms, reduced)]
        return out


def _collect(expr, state, consts: _Consts):
    """``expr`` (linear in ``state``) as sums ``k * (x - y + ...)`` over named parameter combinations."""
    poly = sp.Poly(expr, *state)
    by_const: dict = {}
    for monom, coeff in poly.terms():
        if sum(monom) != 1:
            raise AssertionError(f"expected a linear form in {state}, got {expr}")
        mono = state[monom.index(1)]
        k = consts.ref(coeff)
        c, ksym = k.as_coeff_Mul()
        by_const.setdefault(ksym, []).append((c, mono))
    terms = []
    for ksym in sorted(by_const, key=sp.default_sort_key):
        inner = by_const[ksym]
        lead = inner[0][0]
        s = sp.Add(*[(c / lead) * mono for c, mono in inner])
        terms.append(sp.Mul(lead * ksym, s, evaluate=False) if s.is_Add else lead * ksym * s)
    return sp.Add(*terms, evaluate=False) if len(terms) > 1 else terms[0]


def _collect_by_atoms(expr, atoms, rest, consts: _Consts):
    """Group ``expr`` by trigonometric atom, each factor a combination over ``rest``."""
    if expr == 0:
        return sp.S.Zero
    if not atoms:
        return _collect(expr, rest, consts) if rest else consts.ref(expr)
    poly = sp.Poly(expr, *atoms)
    parts = []
    for monom, coeff in sorted(poly.terms(), key=lambda t: t[0], reverse=True):
        atom = sp.Mul(*[s**e for s, e in zip(atoms, monom)])
        inner = _collect(sp.expand(coeff), rest, consts) if rest else consts.ref(coeff)
        if atom == 1:
            parts.append(inner)
        elif inner.is_Add:
            parts.append(sp.Mul(atom, inner, evaluate=False))
        else:
            parts.append(inner * atom)
    return sp.Add(*parts, evaluate=False) if len(parts) > 1 else parts[0]


# --------------------------------------------------------------------------- emission

SIGNATURES = {
    "mass_matrix": "P, q, M, w",
    "gravity": "P, g, q, G, w",
    "rnea": "P, g, q, qd, qdd, tau, w",
    "forward_dynamics": "P, g, q, qd, tau, qdd, w",
    "gravity_cs": "P, g, cs, G, w",
    "rnea_cs": "P, g, cs, qd, qdd, tau, w",
    "forward_dynamics_cs": "P, g, cs, qd, tau, qdd, w",
    # scalars in and out (n-dependent: see _Kernel.signature)
    "forward_dynamics_values": "P, g, {cs}, {qd}, {tau}",
}
DOCS = {
    "mass_matrix": "Joint-space inertia matrix M(q) of a {n}-link arm, as planar.mass_matrix.",
    "gravity": "Gravity torques G(q) of a {n}-link arm, as planar.gravity.",
    "rnea": "Inverse dynamics tau = M qdd + C qd + G of a {n}-link arm, as planar.rnea.",
    "forward_dynamics": ("qdd = M^-1 (tau - C qd - G) of a {n}-link arm, as planar.forward_dynamics.\n\n"
                         "    Returns False, with qdd = 0, when M is not numerically positive definite.\n"
                         "    "),
    "gravity_cs": ("``gravity_{n}`` given ``cs`` (2, n), the cosines and sines of the absolute\n"
                   "    angles, instead of q (as planar.gravity_cs)."),
    "rnea_cs": ("``rnea_{n}`` given ``cs`` (2, n), the cosines and sines of the absolute\n"
                "    angles, instead of q (as planar.rnea_cs)."),
    "forward_dynamics_cs": ("``forward_dynamics_{n}`` given ``cs`` (2, n), the cosines and sines of the\n"
                            "    absolute angles, instead of q (as planar.forward_dynamics_cs).\n\n"
                            "    Returns False, with qdd = 0, when M is not numerically positive definite.\n"
                            "    "),
    "forward_dynamics_values": (
        "``forward_dynamics_cs_{n}`` on values instead of arrays: the cosines ``Ck`` and\n"
        "    sines ``Sk`` of the absolute angles, ``qd`` and ``tau`` in, ``(ok, qdd_0, ...)``\n"
        "    out, the same arithmetic. Inlined into a caller that keeps its state in\n"
        "    registers (the simulator's RK4 step), it is evaluated without a store or a\n"
        "    load between stages, and ``P``'s combinations once for all of them.\n\n"
        "    ``ok`` is False, with qdd = 0, when M is not numerically positive definite.\n"
        "    "),
}


def _trig_lines(used: set, from_cs: bool = False) -> list[str]:
    """Sines and cosines of the angle sums in ``used`` ((kind, first, last) triples).

    One ``np.sin``/``np.cos`` pair per angle of a basis (numba/LLVM fuse the pair
    into one ``sincos`` call), everything else by the angle-sum identities: the
    absolute angles ``th_k`` when gravity needs them, else the joint angles
    (the mass matrix depends on ``q_1 .. q_{n-1}`` only). With ``from_cs`` the
    absolute angles' cosines and sines are read from the argument ``cs``.
    """
    absolute = any(first == 0 for _, first, _ in used)
    need: set = set()

    def add(kind, first, last):
        if (kind, first, last) in need:
            return
        need.add((kind, first, last))
        if absolute and first > 0:
            for kd in "cs":
                add(kd, 0, last)
                add(kd, 0, first - 1)
        elif not absolute and last > first:
            for kd in "cs":
                add(kd, first, last - 1)
                add(kd, last, last)

    for t in sorted(used):
        add(*t)
    out = []
    if absolute:
        out.append("# absolute angles th_k = q_0 + ... + q_k, their cosines Ck and sines Sk")
        top = max(last for _, first, last in need if first == 0)
        for b in range(top + 1):
            if not from_cs:
                out.append("th0 = q0" if b == 0 else f"th{b} = th{b - 1} + q{b}")
            for row, (kd, fn) in enumerate((("c", "cos"), ("s", "sin"))):
                if (kd, 0, b) in need:
                    value = f"cs[{row}, {b}]" if from_cs else f"np.{fn}(th{b})"
                    out.append(f"{_atom_name(kd, 0, b)} = {value}")
        rest = sorted((t for t in need if t[1] > 0), key=lambda t: (t[1], t[2], t[0]))
        if rest:
            out.append("# relative angle sums by the angle-difference identities")
        for kd, first, last in rest:
            b, p = last, first - 1
            expr = (f"C{b} * C{p} + S{b} * S{p}" if kd == "c" else f"S{b} * C{p} - C{b} * S{p}")
            angle = " + ".join(f"q{i}" for i in range(first, last + 1))
            out.append(f"{_atom_name(kd, first, last)} = {expr}  # {'cos' if kd == 'c' else 'sin'}({angle})")
    else:
        out.append("# joint angles and their sums by the angle-sum identities")
        for kd, first, last in sorted(need, key=lambda t: (t[2] - t[1], t[1], t[0])):
            name = _atom_name(kd, first, last)
            if first == last:
                out.append(f"{name} = np.{'cos' if kd == 'c' else 'sin'}(q{first})")
                continue
            a = _atom_name("c", first, last - 1), _atom_name("s", first, last - 1)
            b = _atom_name("c", last, last), _atom_name("s", last, last)
            expr = (f"{a[0]} * {b[0]} - {a[1]} * {b[1]}" if kd == "c" else f"{a[1]} * {b[0]} + {a[0]} * {b[1]}")
            angle = " + ".join(f"q{i}" for i in range(first, last + 1))
            out.append(f"{name} = {expr}  # {'cos' if kd == 'c' else 'sin'}({angle})")
    return out


def _adjugate_solve_lines(n: int) -> list[str]:
    """x = adj(M) b / det M, ok by Sylvester's criterion (leading minors > 0); n <= 3."""
    S = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"M{min(i, j)}{max(i, j)}", real=True))
    adj = S.adjugate(method="berkowitz")
    names, exprs = [], []
    for i in range(n):
        for j in range(i, n):
            names.append(f"A{i}{j}")
            exprs.append(sp.expand(adj[i, j]))
    lead = "M00, A11 = M00 M11 - M01^2 and det" if n == 3 else "M00 and det"
    out = ["# solve M x = b: adjugate A over the determinant; M is positive definite",
           f"# iff its leading minors ({lead}) are > 0 (Sylvester)"]
    out += [f"{nm} = {_code(e)}" for nm, e in zip(names, exprs)]
    out.append("det = " + " + ".join(f"M0{j} * A{min(0, j)}{max(0, j)}" for j in range(n)))
    minors = ["M00 > 0.0"] + ([f"A{n - 1}{n - 1} > 0.0"] if n == 3 else []) + ["det > 0.0"]
    out.append(f"if not ({' and '.join(minors)}):")
    out.append("    return _not_positive_definite(qdd)")
    out.append("inv = 1.0 / det")
    for i in range(n):
        terms = " + ".join(f"A{min(i, j)}{max(i, j)} * b{j}" for j in range(n))
        out.append(f"x{i} = ({terms}) * inv")
    return out


def _ldl_solve_lines(n: int) -> list[str]:
    """x = M^-1 b by an unrolled LDL^T factorisation (Cholesky without square roots).

    As stable as :func:`.planar.cholesky_solve`; expanded 4x4 adjugates lose
    digits to cancellation, so this is the solve for n = 4. A pivot that is not
    > 0 means M is not numerically positive definite.
    """
    A = {(i, j): f"M{i}{j}" for i in range(n) for j in range(i, n)}
    b = [f"b{i}" for i in range(n)]
    out = ["# solve M x = b by LDL^T (unrolled Gaussian elimination of the symmetric M)"]
    for k in range(n):
        out.append(f"if not {A[k, k]} > 0.0:")
        out.append("    return _not_positive_definite(qdd)")
        out.append(f"i{k} = 1.0 / {A[k, k]}")
        for i in range(k + 1, n):
            out.append(f"l{i}{k} = {A[k, i]} * i{k}")
        for i in range(k + 1, n):
            for j in range(i, n):
                new = f"M{i}{j}_{k + 1}"
                out.append(f"{new} = {A[i, j]} - l{i}{k} * {A[k, j]}")
                A[i, j] = new
        for i in range(k + 1, n):
            new = f"b{i}_{k + 1}"
            out.append(f"{new} = {b[i]} - l{i}{k} * {b[k]}")
            b[i] = new
    for i in range(n - 1, -1, -1):
        terms = "".join(f" - l{j}{i} * x{j}" for j in range(i + 1, n))
        out.append(f"x{i} = {b[i]} * i{i}{terms}")
    return out


class _Kernel:
    """Source of one kernel: loads, trigonometry, parameter combinations, body, outputs."""

    def __init__(self, d: Dynamics, kind: str):
        self.d = d
        self.kind = kind
        #: scalar arguments and results (the ``*_values`` kinds)
        self.values = kind.endswith("_values")
        self.consts = _Consts()
        self.atom_info: dict = {}

    def _atoms(self, expr):
        e, info = _atomize(expr, list(self.d.q))
        self.atom_info.update(info)
        return e, sorted(info, key=sp.default_sort_key)

    def mass_entries(self) -> dict:
        out = {}
        for i in range(self.d.n):
            for j in range(i, self.d.n):
                e, atoms = self._atoms(self.d.M[i, j])
                out[i, j] = _collect_by_atoms(e, atoms, [], self.consts)
        return out

    def gravity_entries(self) -> list:
        out = []
        for i in range(self.d.n):
            e, atoms = self._atoms(self.d.G[i])
            out.append(_collect_by_atoms(e, atoms, [], self.consts))
        return out

    def velocity_entries(self) -> list:
        sq = [sp.Symbol(f"{o.name}sq", real=True) for o in self.d.om]
        out = []
        for i in range(self.d.n):
            e, atoms = self._atoms(self.d.h[i])
            e = e.subs({o**2: s for o, s in zip(self.d.om, sq)})
            if e.free_symbols & set(self.d.om):
                raise AssertionError(f"velocity terms not in squares of om: {e}")
            out.append(_collect_by_atoms(e, atoms, sq, self.consts))
        return out

    def body(self) -> tuple[list[str], list[str]]:
        """(computation, output stores)."""
        n, kind = self.d.n, self.kind.removesuffix("_values").removesuffix("_cs")
        body: list[str] = []
        mass = lambda M: ["# mass matrix M (upper triangle)"] + [f"M{i}{j} = {_code(e)}" for (i, j), e in M.items()]
        sym = lambda i, j: f"M{min(i, j)}{max(i, j)}"
        if kind == "mass_matrix":
            body += mass(self.mass_entries())
            return body, [f"M[{i}, {j}] = {sym(i, j)}" for i in range(n) for j in range(n)]
        if kind == "gravity":
            G = self.gravity_entries()
            return body, [f"G[{i}] = g * ({_code(G[i])})" for i in range(n)]
        M, h, G = self.mass_entries(), self.velocity_entries(), self.gravity_entries()
        body += mass(M)
        body.append("# absolute angular velocities om_k = qd_0 + ... + qd_k")
        body += ["om0 = qd0"] + [f"om{k} = om{k - 1} + qd{k}" for k in range(1, n)]
        body += [f"om{k}sq = om{k} * om{k}" for k in range(n)]
        body.append("# velocity terms h = C(q, qd) qd, gravity terms G(q) / g")
        body += [f"h{i} = {_code(h[i])}" for i in range(n)]
        body += [f"G{i} = {_code(G[i])}" for i in range(n)]
        if kind == "rnea":
            stores = []
            for i in range(n):
                mq = " + ".join(f"{sym(i, j)} * qdd{j}" for j in range(n))
                stores.append(f"tau[{i}] = {mq} + h{i} + g * G{i}")
            return body, stores
        body.append("# right-hand side b = tau - h - g G")
        body += [f"b{i} = tau{i} - h{i} - g * G{i}" for i in range(n)]
        body += _adjugate_solve_lines(n) if n <= 3 else _ldl_solve_lines(n)
        if self.values:
            fail = "return " + ", ".join(["False"] + ["0.0"] * n)
            body = [b.replace("return _not_positive_definite(qdd)", fail) for b in body]
            return body, ["return " + ", ".join(["True"] + [f"x{i}" for i in range(n)])]
        return body, [f"qdd[{i}] = x{i}" for i in range(n)] + ["return True"]

    def source(self) -> str:
        n, kind = self.d.n, self.kind
        body, stores = self.body()
        consts = self.consts.lines()
        text = "\n".join(consts + body + stores)
        used = {info for sym, info in self.atom_info.items() if _word_in(sym.name, text)}
        from_cs = kind.endswith("_cs") or self.values
        trig = _trig_lines(used, from_cs=from_cs)
        if self.values:   # the absolute angles' cosines and sines are arguments
            trig = [t for t in trig if not re.match(r"[CS]\d+ = cs\[", t)
                    and not t.startswith("# absolute angles")]
        if from_cs and not any(first == 0 for _, first, _ in used):
            raise AssertionError("a _cs kernel reads the absolute angles' cosines and sines")
        text = "\n".join(trig) + "\n" + text
        text = re.sub(r"#.*", "", text)   # what the code reads, not what the comments name
        loads = ["# arm parameters (rows of P: lengths, masses, COM distances, inertias)"]
        for row, name in enumerate("amrJ"):
            ks = [k for k in range(n) if _word_in(f"{name}{k}", text)]
            if ks:
                loads.append(", ".join(f"{name}{k}" for k in ks) + " = "
                             + ", ".join(f"P[{row}, {k}]" for k in ks))
        if not self.values:
            loads.append("# state")
        for arr in ("q", "qd", "qdd", "tau"):
            ks = [k for k in range(n) if _word_in(f"{arr}{k}", text)]
            if ks and not self.values:
                loads.append(", ".join(f"{arr}{k}" for k in ks) + " = "
                             + ", ".join(f"{arr}[{k}]" for k in ks))
        args = SIGNATURES[kind].format(
            cs=", ".join(f"C{k}, S{k}" for k in range(n)),
            qd=", ".join(f"qd{k}" for k in range(n)), tau=", ".join(f"tau{k}" for k in range(n)))
        head = f"def {kind}_{n}({args}):"
        if len(head) > 99:   # the values of qd and tau on a second line
            at = args.index(", qd0") + 2
            head = f"def {kind}_{n}({args[:at - 1]}\n{' ' * len(f'def {kind}_{n}(')}{args[at:]}):"
        lines = ["@_jit", head, f'    """{DOCS[kind].format(n=n)}"""']
        sections = loads + trig
        if consts:
            sections += ["# parameter combinations"] + consts
        sections += body + ["# outputs"] + stores
        lines += ["    " + s for s in sections]
        return "\n".join(lines) + "\n"


def _word_in(word: str, text: str) -> bool:
    return re.search(rf"\b{re.escape(word)}\b", text) is not None


HEADER = '''\
"""Closed-form dynamics of planar chains of {sizes} links.

GENERATED by ``python -m planarm._kernels._generate`` (src/planarm/_kernels/_generate.py)
with SymPy {sympy}: do not edit; change the generator and regenerate.

Private, like :mod:`.planar`, whose ``mass_matrix``, ``gravity``, ``rnea`` and
``forward_dynamics`` (and the ``*_cs`` variants, which read the cosines and sines
of the absolute angles from ``cs`` instead of q) dispatch here for these sizes (the
recursive ``*_general`` kernels stay the path for any other n and the cross-check in
``tests/test_kernels_generated.py``). Signatures and results are those of the
planar kernel of the same name; ``P`` is read at run time, so any arm of the
size works; the workspace ``w`` is accepted and not used.

Notation: ``a, m, r, J`` lengths, masses, COM distances, inertias about the COM;
``Ck, Sk`` cosine and sine of the absolute angle ``th_k = q_0 + ... + q_k``;
``c12, s12`` those of ``q_1 + q_2`` (and so on); ``om_k`` absolute angular
velocities, ``omksq`` their squares; ``k*``, ``p*`` parameter combinations;
``Mij`` the upper triangle of the mass matrix; ``h`` the velocity and ``G`` the
gravity torques per unit g.
"""

import numba as nb
import numpy as np

# inlined (numba IR) into the dispatching kernels of planar, and compiled like
# them without reference counting (see planar._kernel)
_jit = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always", _nrt=False)

SIZES = {sizes_tuple}


@_jit
def _not_positive_definite(qdd):
    # what planar.forward_dynamics_general leaves when its Cholesky pivot test fails
    for i in range(qdd.shape[0]):
        qdd[i] = 0.0
    return False
'''


def render() -> str:
    """The full text of ``closed.py``."""
    parts = [HEADER.format(sizes=", ".join(map(str, SIZES)), sympy=sp.__version__,
                           sizes_tuple=repr(SIZES))]
    for n in SIZES:
        d = derive(n)
        parts.append(f"\n# {'-' * 73} n = {n}\n")
        for kind in KINDS:
            parts.append("\n\n" + _Kernel(d, kind).source())
    return "".join(parts)


def write_generated(target: Path, text: str, module: str, argv=None) -> int:
    """The command line of a generator: write ``text`` to ``target`` when it changed, or
    with ``--check`` exit 1 when the committed file is stale. ``module`` is the
    generator's ``python -m`` name, for the message."""
    ap = argparse.ArgumentParser(description=f"write {target.name} (generated)")
    ap.add_argument("--check", action="store_true",
                    help=f"exit 1 if {target.name} is out of date")
    args = ap.parse_args(argv)
    old = target.read_text() if target.exists() else ""
    if args.check:
        if old != text:
            print(f"{target} is out of date; run python -m {module}")
            return 1
        return 0
    if old != text:
        target.write_text(text)
        # numba's on-disk cache does not notice that a callee in another file changed
        for f in target.parent.joinpath("__pycache__").glob("*.nb[ic]"):
            f.unlink()
        print(f"wrote {target}")
    return 0


def main(argv=None) -> int:
    return write_generated(TARGET, render(), "planarm._kernels._generate", argv)


if __name__ == "__main__":
    sys.exit(main())
