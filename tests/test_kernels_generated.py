"""The generated closed-form kernels (planarm._kernels.closed) against the recursive ones.

* ``closed.py`` must be what ``python -m planarm._kernels._generate`` writes today;
* for each specialised n, at 10,000 random states spread over random arms, the
  closed forms agree with the recursive ``planar.*_general`` kernels to 1e-12
  relative (M, G, the bias C qd + G with and without gravity, inverse and
  forward dynamics), and ``planar``'s kernels dispatch to them.

"Relative" is relative to the size of the quantity's terms, so that a torque that
is small because its terms cancel is not held to more digits than exist:
``max|M|`` for M, ``g sum(m) reach`` for G, ``max|M| (sum|qd|)^2`` for the
velocity terms (plus ``max|M| sum|qdd|`` for inverse dynamics); forward dynamics
is compared where it is defined, in torque (a backward-stable solve leaves a
residual of order eps (|b| + |M| |qdd|), whatever the conditioning of M):
``|M (qdd_closed - qdd_general)|`` against ``|tau| + |bias| + max|M| |qdd|``.
"""

from __future__ import annotations

import difflib
import re

import sys
from pathlib import Path

import numpy as np
import pytest

sympy = pytest.importorskip("sympy")

from planarm._kernels import _generate, closed  # noqa: E402
from planarm._kernels import planar as k  # noqa: E402

RTOL = 1e-12
ARMS = 20
STATES_PER_ARM = 500  # 10,000 states per n


def test_closed_module_is_what_the_generator_writes():
    text = _generate.render()
    old = _generate.TARGET.read_text()
    if text == old:
        return
    recorded = re.search(r"with SymPy (\S+):", old)
    if recorded and recorded.group(1) != sympy.__version__:
        pytest.skip(f"closed.py was generated with SymPy {recorded.group(1)}, this is "
                    f"{sympy.__version__}; regenerate to compare")
    diff = "".join(list(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                             "closed.py (committed)",
                                             "closed.py (generated)"))[:60])
    pytest.fail("src/planarm/_kernels/closed.py is out of date with _generate.py; run "
                "`python -m planarm._kernels._generate`:\n" + diff)


def test_generator_check_mode_reports_up_to_date():
    assert _generate.main(["--check"]) == 0

sys.path.insert(0, str(Path(__file__).resolve().parent))   # tests/_arms.py (importlib mode)
import _arms  # noqa: E402

_random_arm = _arms.random_arm


def _kernels(n):
    return {name: getattr(closed, f"{name}_{n}") for name in _generate.KINDS}


@pytest.mark.parametrize("n", closed.SIZES)
def test_closed_forms_match_the_recursive_kernels(n):
    rng = np.random.default_rng(1000 + n)
    c = _kernels(n)
    w = np.zeros(k.work_shape(n))
    Mc, Mg = np.empty((n, n)), np.empty((n, n))
    x, y = np.empty(n), np.empty(n)
    zero = np.zeros(n)
    worst = dict.fromkeys(("M", "G", "bias g=0", "bias", "rnea", "fd"), 0.0)
    for _ in range(ARMS):
        P, g = _random_arm(rng, n)
        weight = g * P[1].sum() * P[0].sum()
        for _ in range(STATES_PER_ARM):
            q = rng.uniform(-2 * np.pi, 2 * np.pi, n)
            qd = rng.normal(0.0, 2.0, n)
            qdd = rng.normal(0.0, 5.0, n)
            tau = rng.normal(0.0, 20.0, n)

            c["mass_matrix"](P, q, Mc, w)
            k.mass_matrix_general(P, q, Mg, w)
            sM = np.abs(Mg).max()
            worst["M"] = max(worst["M"], np.abs(Mc - Mg).max() / sM)

            c["gravity"](P, g, q, x, w)
            k.gravity_general(P, g, q, y, w)
            worst["G"] = max(worst["G"], np.abs(x - y).max() / max(weight, 1e-300))

            sv = sM * np.abs(qd).sum() ** 2
            c["rnea"](P, 0.0, q, qd, zero, x, w)
            k.rnea_general(P, 0.0, q, qd, zero, y, w)
            worst["bias g=0"] = max(worst["bias g=0"], np.abs(x - y).max() / sv)

            c["rnea"](P, g, q, qd, zero, x, w)
            k.rnea_general(P, g, q, qd, zero, y, w)
            worst["bias"] = max(worst["bias"], np.abs(x - y).max() / (sv + weight))
            bias = y.copy()

            c["rnea"](P, g, q, qd, qdd, x, w)
            k.rnea_general(P, g, q, qd, qdd, y, w)
            s = sv + weight + sM * np.abs(qdd).sum()
            worst["rnea"] = max(worst["rnea"], np.abs(x - y).max() / s)

            assert c["forward_dynamics"](P, g, q, qd, tau, x, w)
            assert k.forward_dynamics_general(P, g, q, qd, tau, y, w)
            st = np.abs(tau).max() + np.abs(bias).max() + sM * np.abs(y).max()
            worst["fd"] = max(worst["fd"], np.abs(Mg @ (x - y)).max() / st)
    print(f"n = {n}: worst relative differences", {key: f"{v:.1e}" for key, v in worst.items()})
    bad = {key: v for key, v in worst.items() if not v <= RTOL}
    assert not bad, f"n = {n}: closed forms differ from the recursive kernels by {bad} (> {RTOL})"


@pytest.mark.parametrize("n", closed.SIZES)
def test_planar_kernels_dispatch_to_the_closed_forms(n):
    rng = np.random.default_rng(2000 + n)
    c = _kernels(n)
    P, g = _random_arm(rng, n)
    w = np.zeros(k.work_shape(n))
    q, qd, qdd, tau = (rng.normal(size=n) for _ in range(4))
    A, B = np.empty((n, n)), np.empty((n, n))
    c["mass_matrix"](P, q, A, w)
    k.mass_matrix(P, q, B, w)
    assert np.array_equal(A, B)
    x, y = np.empty(n), np.empty(n)
    c["gravity"](P, g, q, x, w)
    k.gravity(P, g, q, y, w)
    assert np.array_equal(x, y)
    c["rnea"](P, g, q, qd, qdd, x, w)
    k.rnea(P, g, q, qd, qdd, y, w)
    assert np.array_equal(x, y)
    assert c["forward_dynamics"](P, g, q, qd, tau, x, w)
    assert k.forward_dynamics(P, g, q, qd, tau, y, w)
    assert np.array_equal(x, y)


@pytest.mark.parametrize("n", sorted(set(range(1, 8)) | set(closed.SIZES)))
def test_not_positive_definite_mass_matrix_returns_false_and_zeros(n):
    # massless, inertialess links: M = 0, which both paths must refuse
    P = np.zeros((4, n))
    P[0] = 1.0
    w = np.zeros(k.work_shape(n))
    q = np.linspace(0.1, 0.7, n)
    for fd in (k.forward_dynamics, k.forward_dynamics_general):
        qdd = np.full(n, 7.0)
        assert not fd(P, 9.81, q, np.ones(n), np.ones(n), qdd, w)
        assert np.array_equal(qdd, np.zeros(n))


@pytest.mark.parametrize("n", range(1, 8))
def test_dispatching_kernels_agree_with_the_general_path_for_every_n(n):
    # for n outside closed.SIZES the dispatchers are the general path itself; inside,
    # this repeats the comparison above on a few states through planar's entry points
    rng = np.random.default_rng(3000 + n)
    P, g = _random_arm(rng, n)
    w = np.zeros(k.work_shape(n))
    for _ in range(50):
        q, qd, qdd, tau = (rng.normal(size=n) * 2 for _ in range(4))
        A, B = np.empty((n, n)), np.empty((n, n))
        k.mass_matrix(P, q, A, w)
        k.mass_matrix_general(P, q, B, w)
        np.testing.assert_allclose(A, B, rtol=0, atol=RTOL * np.abs(B).max())
        x, y = np.empty(n), np.empty(n)
        k.rnea(P, g, q, qd, qdd, x, w)
        k.rnea_general(P, g, q, qd, qdd, y, w)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-11 * (np.abs(y).max() + 1.0))
        k.gravity(P, g, q, x, w)
        k.gravity_general(P, g, q, y, w)
        np.testing.assert_allclose(x, y, rtol=0, atol=RTOL * g * P[1].sum() * P[0].sum())
        assert k.forward_dynamics(P, g, q, qd, tau, x, w)
        assert k.forward_dynamics_general(P, g, q, qd, tau, y, w)
        scale = np.abs(tau).max() + np.abs(tau - B @ y).max() + np.abs(B).max() * np.abs(y).max()
        np.testing.assert_allclose(B @ x, B @ y, rtol=0, atol=RTOL * scale)


def _cs(q):
    th = np.cumsum(q)
    return np.ascontiguousarray(np.stack([np.cos(th), np.sin(th)]))


@pytest.mark.parametrize("n", range(1, 8))
def test_dynamics_from_the_angles_cosines_are_the_dynamics(n):
    # the cs variants (forward dynamics, rnea, gravity) read cos/sin of the absolute angles
    # instead of computing them
    # from q, the same way the q variants do: the results are identical
    rng = np.random.default_rng(4000 + n)
    P, g = _random_arm(rng, n)
    w = np.zeros(k.work_shape(n))
    x, y = np.empty(n), np.empty(n)
    for _ in range(200):
        q, qd, tau = (rng.normal(size=n) * 2 for _ in range(3))
        assert k.forward_dynamics_cs(P, g, _cs(q), qd, tau, x, w)
        assert k.forward_dynamics(P, g, q, qd, tau, y, w)
        assert np.array_equal(x, y), (n, q)
        if n in closed.SIZES:
            assert getattr(closed, f"forward_dynamics_cs_{n}")(P, g, _cs(q), qd, tau, x, w)
            assert np.array_equal(x, y)
        qdd = rng.normal(size=n)
        k.rnea_cs(P, g, _cs(q), qd, qdd, x, w)
        k.rnea(P, g, q, qd, qdd, y, w)
        assert np.array_equal(x, y)
        k.gravity_cs(P, g, _cs(q), x, w)
        k.gravity(P, g, q, y, w)
        assert np.array_equal(x, y)
    P[1:] = 0.0   # massless, inertialess: M = 0 is refused
    x[:] = 7.0
    assert not k.forward_dynamics_cs(P, g, _cs(q), qd, tau, x, w)
    assert np.array_equal(x, np.zeros(n))
