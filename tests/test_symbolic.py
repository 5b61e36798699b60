"""planarm.symbolic: the Euler-Lagrange derivation against the compiled dynamics and itself.

Numerical checks compare the lambdified SymPy expressions with the compiled
kernels (composite rigid bodies, recursive Newton-Euler, the suffix-sum Coriolis
matrix), which are written independently of the symbolic code. Symbolic checks
are identities of Lagrangian mechanics (symmetry of M, skew-symmetry of
dM/dt - 2C, G = grad V, the Euler-Lagrange equations themselves), simplified
by rewriting sines and cosines as complex exponentials rather than with the
module's own (product-to-sum) simplifier.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import planarm
from planarm import symbolic
from planarm.errors import ConfigError

RTOL = 1e-10
N_STATES = 64


# -- helpers -----------------------------------------------------------------------
def random_arm(n: int, rng: np.random.Generator) -> planarm.PlanarArm:
    lengths = rng.uniform(0.2, 2.0, n)
    return planarm.PlanarArm(
        lengths=lengths,
        masses=rng.uniform(0.1, 5.0, n),
        com=rng.uniform(0.0, 1.0, n) * lengths,
        inertia=rng.uniform(0.0, 0.5, n),
        gravity=rng.uniform(0.5, 20.0),
    )


def random_states(n: int, rng: np.random.Generator, b: int = N_STATES):
    q = rng.uniform(-2 * np.pi, 2 * np.pi, (b, n))
    qd = rng.uniform(-4.0, 4.0, (b, n))
    return q, qd


def assert_rel(actual, expected, what: str):
    """Per state: max |actual - expected| <= RTOL * max(|expected|, 1) over the state's entries."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    b = expected.shape[0]
    err = np.abs(actual - expected).reshape(b, -1).max(axis=1)
    scale = np.maximum(np.abs(expected).reshape(b, -1).max(axis=1), 1.0)
    worst = int(np.argmax(err / scale))
    assert np.all(err <= RTOL * scale), (
        f"{what}: relative error {err[worst] / scale[worst]:.3e} > {RTOL:g} at state {worst}")


def is_zero(expr) -> bool:
    """Exact zero test, independent of planarm's simplifier: with every sin/cos written as
    complex exponentials and expanded, an identity in the real q_k cancels term by term."""
    return sp.expand(sp.sympify(expr).rewrite(sp.exp)) == 0


def mdot(d: symbolic.Derivation) -> sp.Matrix:
    """dM/dt = sum_k dM/dq_k qd_k."""
    return sum((d.M.diff(qk) * qdk for qk, qdk in zip(d.q, d.qd)), sp.zeros(d.n, d.n))


def homogeneous(d: symbolic.Derivation) -> dict:
    """The report's assumption r_k = a_k / 2 as a substitution."""
    return {r: a / 2 for r, a in zip(d.r, d.a)}


# -- numerical agreement with the compiled dynamics -----------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("seed", [0, 1])
def test_numeric_matches_compiled(n, seed):
    rng = np.random.default_rng(1000 * n + seed)
    arm = random_arm(n, rng)
    q, qd = random_states(n, rng)
    f = symbolic.derive(n).numeric(arm)
    assert_rel(f.M(q), planarm.mass_matrix(arm, q), "M")
    assert_rel(f.C(q, qd), planarm.coriolis_matrix(arm, q, qd), "C (full matrix)")
    assert_rel(f.C_qd(q, qd), planarm.coriolis_vector(arm, q, qd), "C qd")
    assert_rel(np.einsum("bij,bj->bi", f.C(q, qd), qd), planarm.coriolis_vector(arm, q, qd),
               "C(q, qd) @ qd vs RNEA")
    assert_rel(f.G(q), planarm.gravity_vector(arm, q), "G")
    assert_rel(f.T(q, qd), planarm.kinetic_energy(arm, q, qd), "T")
    assert_rel(f.V(q), planarm.potential_energy(arm, q), "V")


EDGE_ARMS = {
    "report arm": planarm.PlanarArm.seed(),
    "com at the joints, no inertia, no gravity": planarm.PlanarArm(
        [1.0, 0.7, 0.4, 1.3], [1.0, 2.0, 0.5, 3.0], com=[0.0, 0.7, 0.0, 1.3],
        inertia=[0.0, 0.0, 0.1, 0.0], gravity=0.0),
    "one link, point mass at the tip": planarm.PlanarArm([0.8], [2.0], com=[0.8],
                                                         inertia=[0.0]),
}


@pytest.mark.parametrize("name", list(EDGE_ARMS))
def test_numeric_matches_compiled_on_edge_arms(name):
    arm = EDGE_ARMS[name]
    rng = np.random.default_rng(5)
    q, qd = random_states(arm.n, rng)
    f = symbolic.derive(arm.n).numeric(arm)
    assert_rel(f.M(q), planarm.mass_matrix(arm, q), "M")
    assert_rel(f.C(q, qd), planarm.coriolis_matrix(arm, q, qd), "C (full matrix)")
    assert_rel(f.C_qd(q, qd), planarm.coriolis_vector(arm, q, qd), "C qd")
    assert_rel(f.G(q), planarm.gravity_vector(arm, q), "G")


@pytest.mark.parametrize("n", [1, 3, 5])
def test_inverse_and_forward_dynamics_match_the_symbolic_equations(n):
    """tau = M qdd + C qd + G from the symbolic pieces vs the compiled RNEA and solver."""
    rng = np.random.default_rng(90 + n)
    arm = random_arm(n, rng)
    q, qd = random_states(n, rng)
    qdd = rng.uniform(-5.0, 5.0, q.shape)
    f = symbolic.derive(n).numeric(arm)
    M = f.M(q)
    tau = np.einsum("bij,bj->bi", M, qdd) + f.C_qd(q, qd) + f.G(q)
    assert_rel(planarm.inverse_dynamics(arm, q, qd, qdd), tau, "inverse dynamics")
    assert_rel(planarm.bias(arm, q, qd), f.C_qd(q, qd) + f.G(q), "bias")
    # forward dynamics inverts it (looser: the solve loses digits with cond(M))
    np.testing.assert_allclose(planarm.forward_dynamics(arm, q, qd, tau), qdd,
                               rtol=1e-8, atol=1e-8 * np.abs(qdd).max())


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_unsimplified_derivation_evaluates_the_same(n):
    """The simplifier changes the form of the expressions, never their value."""
    rng = np.random.default_rng(7 + n)
    arm = random_arm(n, rng)
    q, qd = random_states(n, rng)
    f = symbolic.derive(n).numeric(arm)
    raw = symbolic.derive(n, simplify=False).numeric(arm)
    assert not symbolic.derive(n, simplify=False).simplified
    for name in ("M", "G", "V"):
        assert_rel(getattr(raw, name)(q), getattr(f, name)(q), name)
    for name in ("C", "C_qd", "T"):
        assert_rel(getattr(raw, name)(q, qd), getattr(f, name)(q, qd), name)
    assert_rel(raw.M(q), planarm.mass_matrix(arm, q), "raw M vs compiled")


@pytest.mark.parametrize("n", [1, 3, 5])
def test_jacobians_match_compiled(n):
    rng = np.random.default_rng(40 + n)
    arm = random_arm(n, rng)
    d = symbolic.derive(n)
    subs_p = dict(zip(d.params, [*arm.lengths, *arm.masses, *arm.com, *arm.inertia,
                                 arm.gravity]))
    for q in random_states(n, rng, b=5)[0]:
        subs = subs_p | dict(zip(d.q, q))
        ref = planarm.com_jacobians(arm, q)  # (n, 3, n): rows x, y, link angle
        for k in range(n):
            jv = np.array(d.Jv[k].subs(subs), dtype=float)
            jw = np.array(d.Jw[k], dtype=float)
            np.testing.assert_allclose(jv[:2], ref[k, :2], rtol=RTOL, atol=RTOL)
            assert np.all(jv[2] == 0) and np.all(jw[:2] == 0)
            np.testing.assert_array_equal(jw[2], ref[k, 2])


def test_single_state_and_batch_layouts():
    arm = planarm.PlanarArm.seed()
    f = symbolic.derive(3).numeric(arm)
    q, qd = np.array([0.1, 0.2, 0.3]), np.array([1.0, -1.0, 0.5])
    assert f.M(q).shape == (3, 3) and f.C(q, qd).shape == (3, 3)
    assert f.G(q).shape == (3,) and f.C_qd(q, qd).shape == (3,)
    assert isinstance(f.T(q, qd), float) and isinstance(f.V(q), float)
    Q, QD = np.stack([q, 2 * q]), np.stack([qd, -qd])
    assert f.M(Q).shape == (2, 3, 3) and f.G(Q).shape == (2, 3) and f.T(Q, QD).shape == (2,)
    np.testing.assert_array_equal(f.M(Q)[0], f.M(q))
    # constant entries (M33) broadcast over the batch
    np.testing.assert_array_equal(f.M(Q)[:, 2, 2], [f.M(q)[2, 2]] * 2)


# -- symbolic identities ------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_mass_matrix_is_symmetric(n):
    d = symbolic.derive(n)
    assert d.M.shape == (n, n) and d.C.shape == (n, n) and d.G.shape == (n, 1)
    assert (d.M - d.M.T).is_zero_matrix


@pytest.mark.parametrize("n", [2, 3])
def test_mdot_minus_2c_is_skew_symmetric(n):
    d = symbolic.derive(n)
    S = mdot(d) - 2 * d.C
    assert all(is_zero(e) for e in S + S.T)
    assert not all(is_zero(e) for e in S)  # the identity is not met trivially


@pytest.mark.parametrize("n", [2, 3])
def test_euler_lagrange_equations(n):
    """d/dt dL/dqd - dL/dq == M qdd + C qd + G, with L built from the raw energies."""
    raw = symbolic.derive(n, simplify=False)
    d = symbolic.derive(n)
    qdd = sp.symbols(f"qdd1:{n + 1}", real=True)
    L = raw.T - raw.V

    def ddt(e):
        return sum(e.diff(x) * xd for x, xd in zip((*raw.q, *raw.qd), (*raw.qd, *qdd)))

    lhs = sp.Matrix([ddt(L.diff(raw.qd[i])) - L.diff(raw.q[i]) for i in range(n)])
    rhs = d.M * sp.Matrix(qdd) + d.C_qd + d.G
    assert all(is_zero(e) for e in lhs - rhs)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_mass_matrix_is_the_hessian_of_the_kinetic_energy(n):
    raw = symbolic.derive(n, simplify=False)  # T summed from m v.v / 2 + I w^2 / 2
    d = symbolic.derive(n)
    H = sp.hessian(raw.T, raw.qd)
    assert all(is_zero(e) for e in H - d.M)
    assert is_zero(d.T - (sp.Matrix(d.qd).T * d.M * sp.Matrix(d.qd))[0, 0] / 2)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_gravity_is_the_gradient_of_an_independent_potential(n):
    d = symbolic.derive(n)
    th = [sum(d.q[:k + 1]) for k in range(n)]
    V = sum(d.m[k] * d.g * (sum(d.a[l] * sp.sin(th[l]) for l in range(k))
                            + d.r[k] * sp.sin(th[k])) for k in range(n))
    assert all(is_zero(d.G[i] - V.diff(d.q[i])) for i in range(n))
    assert is_zero(d.V - V)
    assert all(is_zero(d.G[i] - d.V.diff(d.q[i])) for i in range(n))


def test_c_qd_equals_c_times_qd():
    d = symbolic.derive(3)
    assert all(is_zero(e) for e in d.C * sp.Matrix(d.qd) - d.C_qd)


def test_three_link_forms_are_compact():
    """Simplified entries use cos/sin of joint-angle sums, no products of trig functions."""
    d = symbolic.derive(3)
    q1, q2, q3 = d.q
    assert sp.cos(q2 + q3) in d.M[0, 0].atoms(sp.cos)
    assert d.M[0, 0].atoms(sp.cos) == {sp.cos(q2), sp.cos(q3), sp.cos(q2 + q3)}
    assert d.M[2, 2] == d.I[2] + d.m[2] * d.r[2] ** 2
    for e in (*d.M, *d.C_qd, *d.G):
        for term in sp.Add.make_args(sp.expand(e)):
            trig = [f for f in sp.Mul.make_args(term) if isinstance(f, (sp.sin, sp.cos))
                    or (f.is_Pow and isinstance(f.base, (sp.sin, sp.cos)))]
            assert len(trig) <= 1, f"product of trig functions in {term}"


# -- the report's printed formulas (section 2.1.3) ------------------------------------
def report_formulas(d):
    """The report's printed V, G and C qd for three links, typed as printed (a_k/2 = COM)."""
    q1, q2, q3 = d.q
    qd1, qd2, _ = d.qd
    a1, a2, a3 = d.a
    m1, m2, m3 = d.m
    g = d.g
    V = (m1 * g * a1 / 2 * sp.sin(q1)
         + m2 * g * (a1 * sp.sin(q1) + a2 / 2 * sp.sin(q1 + q2))
         + m3 * g * (a1 * sp.sin(q1) + a2 * sp.sin(q1 + q2) + a3 / 2 * sp.sin(q1 + q2 + q3)))
    G = [(m1 * a1 / 2 + m2 * a1 + m2 * a2 / 2 * sp.cos(q2) + m3 * a1 + m3 * a2 * sp.cos(q2)
          + m3 * a3 / 2 * sp.cos(q2 + q3)) * g * sp.cos(q1),
         (m2 * a2 / 2 + m3 * a2 + m3 * a3 / 2 * sp.cos(q3)) * g * sp.cos(q1 + q2),
         m3 * a3 / 2 * g * sp.cos(q1 + q2 + q3)]
    s2 = sp.sin(q2)
    Cqd = [-m2 * a1 * a2 * s2 * qd2 ** 2 - m2 * a1 * a2 * s2 * qd1 * qd2,
           m2 * a1 * a2 * s2 * qd1 ** 2,
           sp.Integer(0)]
    return V, G, Cqd


def test_our_gravity_is_the_gradient_of_the_reports_potential():
    d = symbolic.derive(3)
    V, _, _ = report_formulas(d)
    G = d.G.subs(homogeneous(d))
    assert all(is_zero(G[i] - V.diff(d.q[i])) for i in range(3))


def test_our_g1_uses_cos_q1_plus_q2_where_the_report_prints_cos_q1_cos_q2():
    d = symbolic.derive(3)
    q1, q2, q3 = d.q
    G1 = d.G[0]
    assert {sp.cos(q1 + q2), sp.cos(q1 + q2 + q3)} <= G1.atoms(sp.cos)
    assert not any(isinstance(t, sp.Mul) and {sp.cos(q1), sp.cos(q2)} <= set(t.args)
                   for t in sp.preorder_traversal(sp.expand(G1)))
    _, G_rep, _ = report_formulas(d)
    G = d.G.subs(homogeneous(d))
    state = {q1: 0.4, q2: 0.9, q3: -0.6, **{s: 1.0 for s in (*d.a, *d.m)}, d.g: 9.81}
    for i in (0, 1):  # the report's G1 and G2 differ from ours at a generic state
        assert abs(float((G[i] - G_rep[i]).subs(state))) > 0.1
    assert is_zero(G[2] - G_rep[2])  # its G3 is right
    # the difference is exactly the dropped -sin(q1) sin(q2 ...) half of cos(q1 + q2 ...)
    a1, a2, a3 = d.a
    m1, m2, m3 = d.m
    dropped = -d.g * sp.sin(q1) * (m2 * a2 / 2 * sp.sin(q2) + m3 * a2 * sp.sin(q2)
                                   + m3 * a3 / 2 * sp.sin(q2 + q3))
    assert is_zero(G[0] - G_rep[0] - dropped)


def test_our_c_qd_has_the_m3_and_qd3_terms_the_report_drops():
    d = symbolic.derive(3)
    m3, qd3 = d.m[2], d.qd[2]
    assert all(d.C_qd[i].has(m3) for i in range(3))
    assert all(not is_zero(d.C_qd[i].diff(qd3)) for i in (0, 1))
    assert not is_zero(d.C_qd[2])  # the report prints 0


def test_reports_c_qd_is_not_even_the_two_link_one():
    """With m3 = 0 (its only terms are m2 terms) the printed vector still differs from ours."""
    d = symbolic.derive(3)
    _, _, Cqd_rep = report_formulas(d)
    ours = d.C_qd.subs(homogeneous(d)).subs(d.m[2], 0)
    state = {d.q[1]: 0.7, d.qd[0]: 1.0, d.qd[1]: 2.0, d.qd[2]: 0.0,
             **{s: 1.0 for s in (*d.a, *d.m)}}
    assert any(abs(float((ours[i] - Cqd_rep[i]).subs(state))) > 0.1 for i in range(2))


def test_reports_printed_mass_matrix_agrees_with_ours():
    d = symbolic.derive(3)
    q1, q2, q3 = d.q
    l1, l2, _ = d.a
    r1, r2, r3 = d.r
    m1, m2, m3 = d.m
    I1, I2, I3 = d.I
    c2, c3, c23 = sp.cos(q2), sp.cos(q3), sp.cos(q2 + q3)
    M11 = (I1 + I2 + I3 + m1 * r1**2 + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * c2)
           + m3 * (l1**2 + l2**2 + r3**2 + 2 * l1 * l2 * c2 + 2 * l1 * r3 * c23
                   + 2 * l2 * r3 * c3))
    M12 = (I2 + I3 + m2 * (r2**2 + l1 * r2 * c2)
           + m3 * (l2**2 + r3**2 + l1 * l2 * c2 + l1 * r3 * c23 + 2 * l2 * r3 * c3))
    M13 = I3 + m3 * (r3**2 + l1 * r3 * c23 + l2 * r3 * c3)
    M22 = I2 + I3 + m2 * r2**2 + m3 * (l2**2 + r3**2 + 2 * l2 * r3 * c3)
    M23 = I3 + m3 * (r3**2 + l2 * r3 * c3)
    M33 = I3 + m3 * r3**2
    rep = sp.Matrix([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])
    assert all(is_zero(e) for e in rep - d.M)


# -- API: caching, immutability, errors, text output ---------------------------------
def test_derivations_are_cached_and_immutable():
    d = symbolic.derive(2)
    assert symbolic.derive(2) is d and symbolic.derive(2, simplify=True) is d
    assert symbolic.derive(2, simplify=False) is not d
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.M = None
    with pytest.raises(TypeError):
        d.M[0, 0] = 0


@pytest.mark.parametrize("bad, shown", [(0, "got 0"), (-3, "got -3"), (2.5, "got 2.5"),
                                        (True, "got True"), ("3", "got '3'")])
def test_derive_rejects_bad_link_counts(bad, shown):
    with pytest.raises(ConfigError, match=f"n: expected an integer number of links >= 1, {shown}"):
        symbolic.derive(bad)


def test_numeric_rejects_a_mismatched_arm_and_states():
    f2 = symbolic.derive(2)
    with pytest.raises(ConfigError, match="arm: expected a 2-link arm for this derivation, "
                                          "got 3 links"):
        f2.numeric(planarm.PlanarArm.seed())
    with pytest.raises(ConfigError, match="expected a planarm.PlanarArm, got list"):
        f2.numeric([1.0, 1.0])
    f = symbolic.derive(3).numeric(planarm.PlanarArm.seed())
    with pytest.raises(ConfigError, match=r"q: expected shape \(3,\) or \(B, 3\) for this "
                                          r"3-link arm, got \(2,\)"):
        f.M([0.0, 0.0])
    with pytest.raises(ConfigError, match=r"qd: expected shape \(3,\) to match"):
        f.C(np.zeros(3), np.zeros((2, 3)))
    with pytest.raises(ConfigError, match="q: expected finite values, got nan at joint 2"):
        f.G([0.0, np.nan, 0.0])


def parse(text: str, d: symbolic.Derivation):
    names = {str(s): s for s in (*d.q, *d.qd, *d.params)}
    return sp.sympify(text, locals=names)


def pretty_entries(text: str) -> dict:
    out = {}
    for line in text.splitlines():
        if " = " in line and line.startswith("  ") and not line.startswith("  M(q)"):
            k, v = line.strip().split(" = ", 1)
            out[k] = v
    return out


def test_pretty_lists_upper_m_c_qd_and_g():
    d = symbolic.derive(3)
    entries = pretty_entries(d.pretty())
    expected = {"M11", "M12", "M13", "M22", "M23", "M33",
                "(C qd)1", "(C qd)2", "(C qd)3", "G1", "G2", "G3"}
    assert set(entries) == expected
    for i in range(3):
        for j in range(i, 3):
            assert parse(entries[f"M{i + 1}{j + 1}"], d) == d.M[i, j]
        assert parse(entries[f"(C qd){i + 1}"], d) == d.C_qd[i]
        assert parse(entries[f"G{i + 1}"], d) == d.G[i]


def test_to_latex_structure():
    tex = symbolic.to_latex(symbolic.derive(3))
    assert tex.count(r"\begin{align*}") == 1 and tex.rstrip().endswith(r"\end{align*}")
    assert (r"\begin{bmatrix} M_{11} & M_{12} & M_{13} \\ M_{12} & M_{22} & M_{23} \\ "
            r"M_{13} & M_{23} & M_{33} \end{bmatrix}") in tex
    for name in ("M_{11} &=", "M_{23} &=", "M_{33} &=", r"\right)_{3} &=", "G_{3} &="):
        assert name in tex
    body = tex.split(r"\begin{align*}", 1)[1]
    assert "M_{21} &=" not in body and r"\dot{q}_{3}" in body and "qd" not in body


# -- the command line -----------------------------------------------------------------
PYTHON = sys.executable


def planarm_exe() -> str:
    exe = Path(sys.executable).with_name("planarm")
    found = str(exe) if exe.exists() else shutil.which("planarm")
    assert found, "the planarm console script is not installed next to this Python"
    return found


def run(*cmd, timeout=300):
    return subprocess.run(list(cmd), capture_output=True, text=True, timeout=timeout,
                          cwd=Path(__file__).resolve().parent)


def test_cli_derive_latex_two_links():
    p = run(PYTHON, "-m", "planarm.cli", "derive", "--links", "2", "--latex")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert r"\begin{align*}" in out and r"\end{align*}" in out
    assert r"\begin{bmatrix} M_{11} & M_{12} \\ M_{12} & M_{22} \end{bmatrix}" in out
    for name in ("M_{11} &=", "M_{12} &=", "M_{22} &=", r"\right)_{1} &=",
                 r"\right)_{2} &=", "G_{1} &=", "G_{2} &="):
        assert name in out
    assert "G_{3}" not in out and r"\cos{\left(q_{1} + q_{2} \right)}" in out


def test_cli_derive_three_links_plain():
    p = run(planarm_exe(), "derive", "--links", "3")
    assert p.returncode == 0, p.stderr
    d = symbolic.derive(3)
    entries = pretty_entries(p.stdout)
    assert {"M11", "M12", "M13", "M22", "M23", "M33", "G1", "G2", "G3"} <= set(entries)
    for i in range(3):
        for j in range(i, 3):
            assert parse(entries[f"M{i + 1}{j + 1}"], d) == d.M[i, j]
        assert parse(entries[f"(C qd){i + 1}"], d) == d.C_qd[i]
        assert parse(entries[f"G{i + 1}"], d) == d.G[i]


def test_cli_derive_three_links_json():
    p = run(planarm_exe(), "derive", "--links", "3", "--json")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data["links"] == 3
    d = symbolic.derive(3)
    M = sp.Matrix([[parse(e, d) for e in row] for row in data["M"]])
    C = sp.Matrix([[parse(e, d) for e in row] for row in data["C"]])
    G = sp.Matrix([parse(e, d) for e in data["G"]])
    assert M.shape == (3, 3) and C.shape == (3, 3) and G.shape == (3, 1)
    assert M == M.T and M == d.M and C == d.C and G == d.G


@pytest.mark.parametrize("value", ["0", "-1", "x"])
def test_cli_derive_rejects_bad_link_counts(value):
    p = run(planarm_exe(), "derive", "--links", value)
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planarm")
    assert "error" in lines[0] and "--links" in lines[0]
    assert "Traceback" not in p.stderr
