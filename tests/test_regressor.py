"""planarm.regressor: Y theta against the compiled dynamics, SymPy, and itself.

The references are independent of the regressor code: ``planarm.mass_matrix``
(composite rigid bodies), ``coriolis_matrix`` (suffix sums of ``m Jv^T dJv/dt``),
``gravity_vector`` and ``inverse_dynamics`` (recursive Newton-Euler) from
:mod:`planarm._kernels.planar`, and :func:`planarm.symbolic.derive`. The three
implementations of ``Y`` (SymPy, generated closed forms for n = 1..4, the
hand-written recursion for any n) are compared with each other.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import planarm
from planarm import regressor as R
from planarm._kernels import _generate_regressor as gen
from planarm._kernels import regressor as kr
from planarm.errors import ConfigError
from planarm.symbolic import derive

RTOL = 1e-10
N_STATES = 64
ALL_N = range(1, 8)
GENERATED_N = gen.SIZES


# -- helpers -----------------------------------------------------------------------
def random_arm(n: int, rng: np.random.Generator) -> planarm.PlanarArm:
    lengths = rng.uniform(0.2, 2.0, n)
    return planarm.PlanarArm(lengths, rng.uniform(0.1, 5.0, n),
                             com=rng.uniform(0.0, 1.0, n) * lengths,
                             inertia=rng.uniform(0.0, 0.5, n), gravity=rng.uniform(0.5, 20.0))


def random_states(n: int, rng: np.random.Generator, b: int = N_STATES):
    """q, qd, qd_r, qdd_r, each (b, n)."""
    return (rng.uniform(-2 * np.pi, 2 * np.pi, (b, n)), rng.uniform(-4.0, 4.0, (b, n)),
            rng.uniform(-4.0, 4.0, (b, n)), rng.uniform(-10.0, 10.0, (b, n)))


def assert_rel(actual, expected, scale, what: str):
    """Per state: max |actual - expected| <= RTOL * scale (a per-state magnitude)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    b = expected.shape[0]
    err = np.abs(actual - expected).reshape(b, -1).max(axis=1)
    worst = int(np.argmax(err / scale))
    assert np.all(err <= RTOL * scale), (
        f"{what}: state {worst}: error {err[worst]:.3e} > {RTOL:g} * {scale[worst]:.3e}")


def slotine_li_reference(arm, q, qd, qdr, qddr):
    """M(q) qdd_r + C(q, qd) qd_r + G(q) from the compiled dynamics, and the size of the terms."""
    mq = np.einsum("bij,bj->bi", planarm.mass_matrix(arm, q), qddr)
    cq = np.einsum("bij,bj->bi", planarm.coriolis_matrix(arm, q, qd), qdr)
    g = planarm.gravity_vector(arm, q)
    scale = (np.abs(mq) + np.abs(cq) + np.abs(g)).max(axis=1)
    return mq + cq + g, scale


# -- the identity ---------------------------------------------------------------------
@pytest.mark.parametrize("n", ALL_N)
def test_regressor_times_theta_is_slotine_li_torque(n):
    rng = np.random.default_rng(100 + n)
    for _ in range(3):
        arm = random_arm(n, rng)
        q, qd, qdr, qddr = random_states(n, rng)
        Y = R.regressor(arm, q, qd, qdr, qddr)
        assert Y.shape == (N_STATES, n, 3 * n)
        tau, scale = slotine_li_reference(arm, q, qd, qdr, qddr)
        assert_rel(Y @ R.parameters(arm), tau, scale, f"n={n}: Y theta vs M qdd_r + C qd_r + G")


@pytest.mark.parametrize("n", ALL_N)
def test_reference_equal_to_state_is_inverse_dynamics(n):
    rng = np.random.default_rng(200 + n)
    arm = random_arm(n, rng)
    q, qd, _, qdd = random_states(n, rng)
    Y = R.regressor(arm, q, qd, qd, qdd)
    tau = planarm.inverse_dynamics(arm, q, qd, qdd)
    _, scale = slotine_li_reference(arm, q, qd, qd, qdd)
    assert_rel(Y @ R.parameters(arm), tau, scale, f"n={n}: Y theta vs inverse_dynamics")


@pytest.mark.parametrize("n", [1, 3, 6])
def test_gravity_and_bias_columns(n):
    """Y(q, 0, 0, 0) theta = G(q); Y(q, qd, qd, 0) theta = C qd + G; g = 0 removes G."""
    rng = np.random.default_rng(300 + n)
    arm = random_arm(n, rng)
    q, qd, _, _ = random_states(n, rng)
    z = np.zeros_like(q)
    theta = R.parameters(arm)
    _, scale = slotine_li_reference(arm, q, qd, qd, z)
    assert_rel(R.regressor(arm, q, z, z, z) @ theta, planarm.gravity_vector(arm, q),
               np.maximum(scale, 1.0), "G")
    assert_rel(R.regressor(arm, q, qd, qd, z) @ theta, planarm.bias(arm, q, qd), scale, "bias")
    assert_rel(R.regressor(arm, q, qd, qd, z, gravity=0.0) @ theta,
               planarm.coriolis_vector(arm, q, qd), scale, "C qd")


def test_lengths_instead_of_arm_and_gravity_default():
    rng = np.random.default_rng(7)
    arm = random_arm(3, rng)
    q, qd, qdr, qddr = random_states(3, rng, 8)
    by_arm = R.regressor(arm, q, qd, qdr, qddr)
    by_lengths = R.regressor(arm.lengths.tolist(), q, qd, qdr, qddr, gravity=arm.gravity)
    np.testing.assert_array_equal(by_arm, by_lengths)
    default_g = R.regressor(arm.lengths, q, qd, qdr, qddr)
    np.testing.assert_array_equal(default_g, R.regressor(arm, q, qd, qdr, qddr, gravity=9.81))


def test_single_state_layout_matches_batch():
    rng = np.random.default_rng(8)
    arm = random_arm(4, rng)
    q, qd, qdr, qddr = random_states(4, rng, 5)
    batch = R.regressor(arm, q, qd, qdr, qddr)
    for b in range(5):
        one = R.regressor(arm, q[b], qd[b], qdr[b], qddr[b])
        assert one.shape == (4, 12)
        np.testing.assert_array_equal(one, batch[b])
    assert R.regressor(arm, q[:0], qd[:0], qdr[:0], qddr[:0]).shape == (0, 4, 12)


@pytest.mark.parametrize("n", [1, 2, 5, 7])
def test_structure_zero_blocks_and_joint_inertia_column(n):
    """Y[i, 3k:3k+3] = 0 for i > k (link k does not load joints beyond it); the column of
    m_1 is zero; the column of J_k is the sum of qdd_r over joints 1..k."""
    rng = np.random.default_rng(400 + n)
    q, qd, qdr, qddr = random_states(n, rng, 16)
    Y = R.regressor(rng.uniform(0.2, 2.0, n), q, qd, qdr, qddr)
    for i in range(n):
        for k in range(i):
            assert np.all(Y[:, i, 3 * k:3 * k + 3] == 0.0), (i, k)
    assert np.all(Y[:, :, 0] == 0.0)
    for k in range(n):
        al = qddr[:, :k + 1].sum(axis=1)
        np.testing.assert_allclose(Y[:, :k + 1, 3 * k + 2], np.repeat(al[:, None], k + 1, 1),
                                   rtol=1e-13, atol=1e-13)


# -- the three implementations ------------------------------------------------------
@pytest.mark.parametrize("n", GENERATED_N)
def test_general_recursion_equals_generated_closed_form(n):
    rng = np.random.default_rng(500 + n)
    closed = getattr(kr, f"regressor_{n}")
    for _ in range(2):
        arm = random_arm(n, rng)
        L = np.array(arm.lengths)
        q, qd, qdr, qddr = random_states(n, rng)
        Yc = np.full((N_STATES, n, 3 * n), np.nan)
        Yg = np.full((N_STATES, n, 3 * n), np.nan)
        for b in range(N_STATES):
            closed(L, arm.gravity, q[b], qd[b], qdr[b], qddr[b], Yc[b])
            kr.regressor_general(L, arm.gravity, q[b], qd[b], qdr[b], qddr[b], Yg[b])
        scale = np.maximum(np.abs(Yc).reshape(N_STATES, -1).max(axis=1), 1.0)
        assert_rel(Yg, Yc, scale, f"n={n}: general vs generated")
        # the public entry point dispatches to the closed form
        np.testing.assert_array_equal(R.regressor(arm, q, qd, qdr, qddr), Yc)


def test_general_recursion_as_plain_python():
    """The generator's hand-written source, run uncompiled, equals the compiled copy."""
    rng = np.random.default_rng(9)
    arm = random_arm(5, rng)
    q, qd, qdr, qddr = random_states(5, rng, 4)
    for b in range(4):
        Yp = np.full((5, 15), np.nan)
        gen.regressor_general(arm.lengths, arm.gravity, q[b], qd[b], qdr[b], qddr[b], Yp)
        np.testing.assert_allclose(Yp, R.regressor(arm, q[b], qd[b], qdr[b], qddr[b]),
                                   rtol=1e-14, atol=1e-12)


@pytest.mark.parametrize("n", GENERATED_N)
def test_symbolic_equals_compiled(n):
    rng = np.random.default_rng(600 + n)
    arm = random_arm(n, rng)
    q, qd, qdr, qddr = random_states(n, rng)
    f = R.regressor_symbolic(n).numeric(arm)
    Ys = f(q, qd, qdr, qddr)
    Yc = R.regressor(arm, q, qd, qdr, qddr)
    scale = np.maximum(np.abs(Ys).reshape(N_STATES, -1).max(axis=1), 1.0)
    assert_rel(Yc, Ys, scale, f"n={n}: compiled vs SymPy")
    np.testing.assert_allclose(f(q[0], qd[0], qdr[0], qddr[0]), Ys[0], rtol=1e-15)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_symbolic_regressor_is_exact(n):
    """Y theta_physical - (M qddr + C qdr + G) of derive(n) is identically zero, and Y
    does not depend on theta; checked by rewriting in complex exponentials (not with the
    module's product-to-sum simplifier)."""
    s = R.regressor_symbolic(n)
    d = derive(n, simplify=False)
    tau = d.M * sp.Matrix(s.qddr) + d.C * sp.Matrix(s.qdr) + d.G
    diff = s.Y * sp.Matrix(s.theta_physical) - tau
    for e in diff:
        assert sp.expand(sp.expand(e).rewrite(sp.exp)) == 0
    assert not (s.Y.free_symbols & (set(s.theta) | set(d.m) | set(d.r) | set(d.I)))
    assert s.Y.shape == (n, 3 * n)
    assert [str(t) for t in s.theta[:3]] == ["m1", "h1", "J1"]


def test_symbolic_is_compact_and_printable():
    s = R.regressor_symbolic(3)
    assert sum(sp.count_ops(e) for e in s.Y) < 250
    assert str(s.Y[2, 7]) == ("a1*(qd1*qdr1*sin(q2 + q3) + qddr1*cos(q2 + q3)) + "
                              "a2*((qd1 + qd2)*(qdr1 + qdr2)*sin(q3) + (qddr1 + qddr2)*cos(q3)) "
                              "+ g*cos(q1 + q2 + q3)")
    text = s.pretty()
    assert text.splitlines()[0].startswith("Regressor of a 3-link planar arm")
    assert "Y3,J3 = qddr1 + qddr2 + qddr3" in text
    assert "Y3,m1" not in text  # zero entries are left out
    assert R.regressor_symbolic(3) is s  # cached


def test_generated_file_is_up_to_date():
    text = gen.render()
    on_disk = gen.TARGET.read_text()
    assert text == on_disk, ("src/planarm/_kernels/regressor.py is stale: run "
                             "python -m planarm._kernels._generate_regressor")
    assert text.splitlines()[2].startswith("GENERATED by ``python -m planarm._kernels.")
    assert "do not edit" in text[:400]
    assert gen.main(["--check"]) == 0


def test_generator_output_does_not_depend_on_hash_seed():
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    run = subprocess.run([sys.executable, "-m", "planarm._kernels._generate_regressor",
                          "--check"], env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr


def test_generator_check_reports_a_stale_file(tmp_path, monkeypatch, capsys):
    stale = tmp_path / "regressor.py"
    stale.write_text("# stale\n")
    monkeypatch.setattr(gen, "TARGET", stale)
    assert gen.main(["--check"]) == 1
    assert "is out of date" in capsys.readouterr().out
    assert stale.read_text() == "# stale\n"
    assert gen.main([]) == 0
    assert stale.read_text() == gen.render()


# -- parameters and their inverse -----------------------------------------------------
def test_parameters_of_an_arm():
    arm = planarm.PlanarArm([1.0, 0.5], [2.0, 3.0], com=[0.25, 0.5], inertia=[0.1, 0.0])
    np.testing.assert_allclose(R.parameters(arm),
                               [2.0, 0.5, 0.1 + 2.0 * 0.0625, 3.0, 1.5, 0.75], rtol=1e-15)
    with pytest.raises(ConfigError, match="arm: expected a planarm.PlanarArm, got list"):
        R.parameters([1.0])


@pytest.mark.parametrize("n", ALL_N)
def test_round_trip_random_arms(n):
    rng = np.random.default_rng(700 + n)
    arm = random_arm(n, rng)
    back = R.arm_from_parameters(arm.lengths, R.parameters(arm), arm.gravity)
    np.testing.assert_array_equal(back.lengths, arm.lengths)
    np.testing.assert_array_equal(back.masses, arm.masses)
    np.testing.assert_allclose(back.com, arm.com, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(back.inertia, arm.inertia, rtol=1e-12, atol=1e-14)
    assert back.gravity == arm.gravity
    np.testing.assert_allclose(R.parameters(back), R.parameters(arm), rtol=1e-14)


def test_round_trip_at_the_bounds():
    """r = 0, r = a and I = 0 survive the round trip despite rounding in h / m and J - m r^2."""
    lengths = np.array([0.7, 0.3, 1.1, 0.9])
    masses = np.array([3.0, 0.1, 7.3, 1.9])
    com = np.array([0.0, 0.3, 1.1, 0.45])
    arm = planarm.PlanarArm(lengths, masses, com=com, inertia=np.zeros(4), gravity=0.0)
    back = R.arm_from_parameters(lengths, R.parameters(arm), 0.0)
    assert np.all(back.com <= lengths) and np.all(back.com >= 0.0)
    np.testing.assert_allclose(back.com, com, rtol=1e-15)
    assert np.all(back.inertia >= 0.0)
    np.testing.assert_allclose(back.inertia, 0.0, atol=1e-14)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.05, 5.0), st.floats(1e-3, 50.0), st.floats(0.0, 1.0),
                          st.floats(0.0, 10.0)), min_size=1, max_size=6))
def test_round_trip_hypothesis(links):
    a, m, frac, inertia = (np.array(x) for x in zip(*links))
    arm = planarm.PlanarArm(a, m, com=frac * a, inertia=inertia)
    theta = R.parameters(arm)
    back = R.arm_from_parameters(a, theta)
    np.testing.assert_allclose(R.parameters(back), theta, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(back.com, arm.com, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("lengths, theta, message", [
    ([1.0, 1.0], [1.0, 0.5, 0.5], r"theta: expected shape \(6,\) \(3 parameters for each of "
                                  r"the 2 links\), got \(3,\)"),
    ([1.0], [[1.0, 0.5, 0.5]], r"theta: expected shape \(3,\) .*got \(1, 3\)"),
    ([1.0], ["a", 0.5, 0.5], r"theta: expected a sequence of numbers, got \['a', 0.5, 0.5\]"),
    ([1.0, 1.0], [1.0, 0.5, 0.5, 1.0, np.nan, 0.5],
     r"theta\[4\]: expected a finite value for link 2's m_k r_k \(first moment\), got nan"),
    ([1.0, 1.0], [1.0, 0.5, 0.5, 0.0, 0.0, 0.5],
     r"link 2: mass m_2 = theta\[3\] must be > 0 kg, got 0"),
    ([1.0], [-2.0, 0.5, 0.5], r"link 1: mass m_1 = theta\[0\] must be > 0 kg, got -2"),
    ([1.0, 0.5], [1.0, 0.5, 0.5, 2.0, 1.2, 1.0],
     r"link 2: com r_2 = theta\[4\] / theta\[3\] = 0.6 m must lie in \[0, 0.5\] m \(the "
     r"link's length\); got first moment 1.2 kg m for mass 2 kg"),
    ([1.0], [2.0, -0.2, 0.5], r"link 1: com r_1 = theta\[1\] / theta\[0\] = -0.1 m must lie in"),
    ([1.0, 1.0], [1.0, 0.5, 0.5, 2.0, 1.0, 0.4],
     r"link 2: inertia about the COM I_2 = theta\[5\] - m r\^2 = -0.1 kg m\^2 must be >= 0; "
     r"got inertia about joint 2 theta\[5\] = 0.4 kg m\^2, below m r\^2 = 0.5 kg m\^2"),
    ([1.0, -1.0], [1.0] * 6, r"link 2: length must be finite and > 0 m, got -1.0"),
    ([1.0, np.inf], [1.0] * 6, r"link 2: length must be finite and > 0 m, got inf"),
    ([], [], r"lengths: expected shape \(n,\) with n >= 1, got \(0,\)"),
    ([[1.0]], [1.0] * 3, r"lengths: expected shape \(n,\) with n >= 1, got \(1, 1\)"),
    ("ab", [1.0] * 3, r"lengths: expected a sequence of numbers, got 'ab'"),
])
def test_arm_from_parameters_errors(lengths, theta, message):
    with pytest.raises(ConfigError, match=message):
        R.arm_from_parameters(lengths, theta)


def test_arm_from_parameters_gravity_is_checked_by_the_model():
    with pytest.raises(ConfigError, match=r"gravity: expected a finite value >= 0 m/s\^2, got -1"):
        R.arm_from_parameters([1.0], [1.0, 0.5, 0.5], -1.0)
    assert R.arm_from_parameters([1.0], [1.0, 0.5, 0.5], 3.5).gravity == 3.5


# -- input errors ---------------------------------------------------------------------
def test_regressor_input_errors():
    arm = planarm.PlanarArm.seed()
    z = np.zeros(3)
    with pytest.raises(ConfigError, match=r"q: expected shape \(3,\) or \(B, 3\) for this "
                                          r"3-link arm, got \(2,\)"):
        R.regressor(arm, [0.0, 0.0], z, z, z)
    with pytest.raises(ConfigError, match=r"qd_r: expected shape \(3,\) to match the other "
                                          r"arguments, got \(1, 3\)"):
        R.regressor(arm, z, z, np.zeros((1, 3)), z)
    with pytest.raises(ConfigError, match=r"qdd_r: expected shape \(2, 3\) to match"):
        R.regressor(arm, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ConfigError, match=r"qd: expected finite values, got nan at joint 2"):
        R.regressor(arm, z, [0.0, np.nan, 0.0], z, z)
    with pytest.raises(ConfigError, match=r"gravity: expected a value >= 0.0, got -9.81"):
        R.regressor(arm, z, z, z, z, gravity=-9.81)
    with pytest.raises(ConfigError, match=r"gravity: expected a number, got 'g'"):
        R.regressor(arm, z, z, z, z, gravity="g")
    with pytest.raises(ConfigError, match=r"link 1: length must be finite and > 0 m, got 0.0"):
        R.regressor([0.0, 1.0, 1.0], z, z, z, z)
    with pytest.raises(TypeError):
        R.regressor(arm, z, z, z, z, g=9.81)
    with pytest.raises(TypeError):
        R.regressor(arm, z, z, z, z, 9.81)  # gravity is keyword-only


def test_symbolic_input_errors():
    for bad in (0, -1):
        with pytest.raises(ConfigError, match=f"n: expected an integer number of links >= 1, "
                                              f"got {bad}"):
            R.regressor_symbolic(bad)
    for bad in (2.0, True, "3"):
        with pytest.raises(ConfigError, match="n: expected an integer number of links >= 1"):
            R.regressor_symbolic(bad)
    with pytest.raises(ConfigError, match="arm: expected 2 links for this regressor, got 3"):
        R.regressor_symbolic(2).numeric(planarm.PlanarArm.seed())
    f = R.regressor_symbolic(2).numeric([1.0, 1.0])
    with pytest.raises(ConfigError, match=r"qdd_r: expected shape \(2,\) to match"):
        f(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros((4, 2)))
