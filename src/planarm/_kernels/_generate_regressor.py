"""Generator of :mod:`planarm._kernels.regressor`, the compiled regressor ``Y(q, qd, qdr, qddr)``.

Run ``python -m planarm._kernels._generate_regressor`` to rewrite ``regressor.py`` after a
change here or in :func:`planarm.regressor.regressor_symbolic`, or with ``--check`` to
exit with status 1 when the committed file is stale (``tests/test_regressor.py`` makes
the same comparison).

What is generated, for n in :data:`SIZES`:

1. ``Y = regressor_symbolic(n).Y``: SymPy's Euler-Lagrange ``M qddr + C qdr + G``
   differentiated with respect to ``theta`` and simplified (cosines and sines of
   sums of joint angles; velocities as absolute link rates ``qd_1 + ... + qd_k``).
2. Each ``cos``/``sin`` of ``q_f + ... + q_b`` becomes a symbol: ``Cb``/``Sb`` for
   the absolute angles ``th_b = q_1 + ... + q_b`` (one ``np.cos``/``np.sin`` pair,
   which LLVM fuses into one ``sincos``, per link) and ``cfb``/``sfb`` (``c23`` for
   ``q_2 + q_3``) for the others, from the angle-difference identities
   ``cos(th_b - th_p) = Cb Cp + Sb Sp``, ``sin(th_b - th_p) = Sb Cp - Cb Sp``.
3. SymPy's common-subexpression elimination over all entries, printed as
   straight-line numba code that writes every entry of ``Y`` (zeros included).

The general-n kernel is not generated: :func:`regressor_general` below is written
by hand (a forward recursion, linear in the parameters) and copied verbatim into
the generated module. As a plain Python function here it also runs without numba.
Names in the generated code are 1-based like :mod:`planarm.symbolic` (``q1 = q[0]``).
"""

from __future__ import annotations

import inspect
import re
import sys
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.printing.precedence import PRECEDENCE
from sympy.printing.str import StrPrinter

#: chain lengths that get generated closed forms; others use regressor_general
SIZES = (1, 2, 3, 4)
TARGET = Path(__file__).with_name("regressor.py")
SIGNATURE = "L, g, q, qd, qdr, qddr, Y"


# --------------------------------------------------------------------------- by hand
def regressor_general(L, g, q, qd, qdr, qddr, Y):
    """Regressor of an n-link arm for any n, by a forward recursion (see planarm.regressor).

    Link k (0-based here) has direction ``e = (c, s)`` at the absolute angle
    ``th``, joint point ``p = (px, py)``, and absolute rates ``om``, ``omr``,
    ``al`` (sums of ``qd``, ``qdr``, ``qddr`` up to k). With ``b = al e^perp -
    om omr e`` and ``A`` the reference acceleration of ``p`` plus ``(0, g)``,
    for the rows ``i <= k``: ``Y[i, 3k] = (p - p_i) x A``, ``Y[i, 3k+1] = (p -
    p_i) x b + e x A``, ``Y[i, 3k+2] = al``; then ``A += a_k b``, ``p += a_k e``.
    Allocates nothing: ``p_i`` waits in ``Y[i, 0:2]``, entries that are zero in
    every regressor (row i > 0 has zeros in its first 3i columns), cleared at the end.
    """
    n = q.shape[0]
    th = 0.0
    om = 0.0
    omr = 0.0
    al = 0.0
    px = 0.0
    py = 0.0
    ax = 0.0
    ay = g
    for k in range(n):
        th += q[k]
        om += qd[k]
        omr += qdr[k]
        al += qddr[k]
        c = np.cos(th)
        s = np.sin(th)
        if k > 0:
            Y[k, 0] = px
            Y[k, 1] = py
            for j in range(2, 3 * k):
                Y[k, j] = 0.0
        w = om * omr
        bx = -al * s - w * c
        by = al * c - w * s
        exa = c * ay - s * ax
        for i in range(k + 1):
            if i == 0:
                dx = px
                dy = py
            else:
                dx = px - Y[i, 0]
                dy = py - Y[i, 1]
            Y[i, 3 * k] = dx * ay - dy * ax
            Y[i, 3 * k + 1] = dx * by - dy * bx + exa
            Y[i, 3 * k + 2] = al
        a = L[k]
        ax += a * bx
        ay += a * by
        px += a * c
        py += a * s
    for i in range(1, n):
        Y[i, 0] = 0.0
        Y[i, 1] = 0.0


# --------------------------------------------------------------------------- printing
class _Printer(StrPrinter):
    """Python source for numba: squares as products, rationals as floats."""

    def _print_Pow(self, expr):
        b, e = expr.as_base_exp()
        base = self.parenthesize(b, PRECEDENCE["Mul"], strict=True)
        if e == 2:
            return f"{base}*{base}"
        if e == 3:
            return f"{base}*{base}*{base}"
        raise AssertionError(f"unexpected power {expr}")

    def _print_Rational(self, expr):
        return repr(float(expr))


_printer = _Printer({"order": "none"})


def _code(expr) -> str:
    return _printer.doprint(expr)


# --------------------------------------------------------------------------- emission
def _span(arg, q) -> tuple[int, int]:
    """(first, last), 1-based, of an angle ``q_first + ... + q_last``."""
    idx = sorted(q.index(s) + 1 for s in sp.Add.make_args(arg))
    if idx != list(range(idx[0], idx[-1] + 1)):
        raise AssertionError(f"not a sum of consecutive joint angles: {arg}")
    return idx[0], idx[-1]


def _trig_name(kind: str, first: int, last: int) -> str:
    if first == 1:
        return f"{kind.upper()}{last}"
    return kind + "".join(str(i) for i in range(first, last + 1))


def _kernel_source(n: int) -> str:
    from planarm.regressor import regressor_symbolic

    s = regressor_symbolic(n)
    q = list(s.q)
    entries = [s.Y[i, j] for i in range(n) for j in range(3 * n)]
    trig = {}
    for e in entries:
        for f in e.atoms(sp.sin, sp.cos):
            kind = "s" if isinstance(f, sp.sin) else "c"
            trig[f] = (kind, *_span(f.args[0], q))
    rep = {f: sp.Symbol(_trig_name(*t), real=True) for f, t in trig.items()}
    entries = [e.xreplace(rep) for e in entries]
    nonzero = [k for k, e in enumerate(entries) if e != 0]
    reps, reduced = sp.cse([entries[k] for k in nonzero],
                           symbols=sp.numbered_symbols("x"), order="canonical")
    body = [f"{_code(x)} = {_code(e)}" for x, e in reps]
    value = dict(zip(nonzero, reduced))
    stores = [f"Y[{k // (3 * n)}, {k % (3 * n)}] = {_code(value[k]) if k in value else '0.0'}"
              for k in range(len(entries))]
    # absolute angles needed: those used directly and the ends of every relative sum
    used = set(trig.values())
    # absolute cosines/sines needed: those used directly, both at the ends of every other sum
    need = {(kind, last) for kind, first, last in used if first == 1}
    need |= {(kind, b) for _, first, last in used if first > 1
             for b in (first - 1, last) for kind in "cs"}
    angles = ["# absolute angles th_b = q_1 + ... + q_b, their cosines Cb and sines Sb"]
    for b in range(1, max((b for _, b in need), default=0) + 1):
        angles.append("th1 = q1" if b == 1 else f"th{b} = th{b - 1} + q{b}")
        angles += [f"{kind.upper()}{b} = np.{fn}(th{b})" for kind, fn in (("c", "cos"), ("s", "sin"))
                   if (kind, b) in need]
    relative = sorted((t for t in used if t[1] > 1), key=lambda t: (t[1], t[2], t[0]))
    if relative:
        angles.append("# sums q_f + ... + q_b = th_b - th_(f-1), by the angle-difference identities")
    for kind, first, last in relative:
        p = first - 1
        rhs = f"C{last} * C{p} + S{last} * S{p}" if kind == "c" else f"S{last} * C{p} - C{last} * S{p}"
        angles.append(f"{_trig_name(kind, first, last)} = {rhs}")
    words = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", "\n".join(angles + body + stores)))
    loads = ["# inputs"]
    for arr, name in (("L", "a"), ("q", "q"), ("qd", "qd"), ("qdr", "qdr"), ("qddr", "qddr")):
        ks = [k for k in range(1, n + 1) if f"{name}{k}" in words]
        if ks:
            loads.append(", ".join(f"{name}{k}" for k in ks) + " = "
                         + ", ".join(f"{arr}[{k - 1}]" for k in ks))
    lines = ["@_inline",
             f"def regressor_{n}({SIGNATURE}):",
             f'    """Regressor Y (n, 3n) of a {n}-link arm, as regressor_general (generated)."""']
    lines += ["    " + x for x in loads + angles]
    if body:
        lines.append("    # common subexpressions")
    lines += ["    " + x for x in body]
    lines.append("    # Y, row-major")
    lines += ["    " + x for x in stores]
    return "\n".join(lines) + "\n"


HEADER = '''\
"""Compiled linear-in-parameters regressor of planar arms (private).

GENERATED by ``python -m planarm._kernels._generate_regressor``
(src/planarm/_kernels/_generate_regressor.py): do not edit; change the generator
and regenerate. ``regressor_general`` is copied from the generator, where it is
written by hand; ``regressor_{sizes_dash}`` are generated from
:func:`planarm.regressor.regressor_symbolic` with common-subexpression elimination.

Every kernel takes float64 arrays and writes all of ``Y``; none allocates:

* ``L``  link lengths, shape (n,); ``g`` gravity [m/s^2] along -y;
* ``q, qd, qdr, qddr`` angles, velocities, reference velocities and
  accelerations, shape (n,);
* ``Y``  the regressor, shape (n, 3n), columns ``(m_k, m_k r_k, I_k + m_k r_k^2)``
  link by link, so that ``Y theta = M(q) qddr + C(q, qd) qdr + G(q)``.

``regressor`` dispatches on n (closed forms for n in SIZES, else the recursion)
and is compiled with ``inline="always"`` so that it can be inlined into a
simulation loop; ``regressor_batch`` loops over (B, n) states. Public callers go
through :func:`planarm.regressor.regressor`, which validates input.

Notation in the closed forms: ``a1..`` lengths, ``Cb, Sb`` cosine and sine of the
absolute angle ``th_b = q_1 + ... + q_b``, ``c23, s23`` those of ``q_2 + q_3``
(and so on), ``x*`` common subexpressions; 1-based like :mod:`planarm.symbolic`.
"""

import numba as nb
import numpy as np

#: per-state kernels: inlined (numba IR) into their callers, and compiled with the
#: caller's options. A caller compiled with reference counting (numba's default)
#: pays for it here: the branches of the dispatch on n keep numba from pruning the
#: incref/decref pairs of the array arguments, 50-70 ns a call (planar._kernel has
#: the details); inline into a loop compiled with ``_nrt=False``, or call the
#: branch-free ``regressor_<n>``, to pay only for the arithmetic
_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
#: the batch loop allocates nothing, so it is compiled without reference counting
_jit = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)

SIZES = {sizes_tuple}
'''

DISPATCH = '''

@_inline
def regressor({signature}):
    """Regressor Y (n, 3n): closed form for n in SIZES, else regressor_general."""
    n = q.shape[0]
{branches}    else:
        regressor_general({signature})


@_jit
def regressor_batch(L, g, Q, QD, QDR, QDDR, Y):
    """``regressor`` for each row of (B, n) states into ``Y`` (B, n, 3n)."""
    for b in range(Q.shape[0]):
        regressor(L, g, Q[b], QD[b], QDR[b], QDDR[b], Y[b])
'''


def render() -> str:
    """The full text of ``regressor.py``."""
    parts = [HEADER.format(sizes_dash=f"{SIZES[0]}..{SIZES[-1]}", sizes_tuple=repr(SIZES))]
    parts.append("\n\n# " + "-" * 70 + " any n, by hand\n\n\n")
    parts.append("@_inline\n" + inspect.getsource(regressor_general))
    for n in SIZES:
        parts.append(f"\n\n# {'-' * 73} n = {n}\n\n\n")
        parts.append(_kernel_source(n))
    branches = "".join(f"    {'if' if i == 0 else 'elif'} n == {n}:\n"
                       f"        regressor_{n}({SIGNATURE})\n" for i, n in enumerate(SIZES))
    parts.append("\n\n# " + "-" * 70 + " entry points\n")
    parts.append(DISPATCH.format(signature=SIGNATURE, branches=branches))
    return "".join(parts)


def main(argv=None) -> int:
    from ._generate import write_generated

    return write_generated(TARGET, render(), "planarm._kernels._generate_regressor", argv)


if __name__ == "__main__":
    sys.exit(main())
