"""The compiled kernels rewritten for a shorter first-use compile, against independent
references: the Riccati RK4 integrator against the same RK4 written with numpy's
matrix products, and the adaptive law (closed-form regressor for n = 3, the recursion
for other n) against the Slotine-Li identity ``Y theta = M qdd_s + C qd_s + G``
evaluated with planarm's dynamics functions."""

from __future__ import annotations

import numpy as np
import pytest

import planarm
from planarm import controllers
from planarm.dynamics import coriolis_matrix, gravity_vector, mass_matrix
from planarm._kernels.riccati import riccati_rk4 as _riccati_rk4


def _rk4_numpy(A, S, Q, PT, h, m):
    """RK4 of ``-P' = A^T P + P A - P S P + Q`` backwards, as numpy matrix products."""
    def f(P, A, S):
        PA = P @ A
        return PA + PA.T - P @ S @ P + Q

    nst = (A.shape[0] - 1) // 2
    out = np.empty((nst // m + 1,) + PT.shape)
    X = PT.copy()
    out[-1] = X
    for i in range(nst - 1, -1, -1):
        k1 = f(X, A[2 * i + 2], S[2 * i + 2])
        k2 = f(X + 0.5 * h * k1, A[2 * i + 1], S[2 * i + 1])
        k3 = f(X + 0.5 * h * k2, A[2 * i + 1], S[2 * i + 1])
        k4 = f(X + h * k3, A[2 * i], S[2 * i])
        X = X + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        X = 0.5 * (X + X.T)
        if i % m == 0:
            out[i // m] = X
    return out


@pytest.mark.parametrize("nx, m, N", [(2, 1, 5), (6, 2, 8), (8, 3, 4)])
def test_riccati_rk4_equals_the_numpy_matrix_form(nx, m, N):
    rng = np.random.default_rng(nx + m)
    steps = 2 * m * N + 1
    A = rng.normal(size=(steps, nx, nx))
    B = rng.normal(size=(steps, nx, nx // 2))
    S = np.ascontiguousarray(B @ np.swapaxes(B, 1, 2))
    Q = np.diag(rng.uniform(0.5, 2.0, nx))
    PT = np.eye(nx) * 3.0
    h = 1e-2
    P = np.empty((N + 1, nx, nx))
    _riccati_rk4(A, S, Q, PT, h, m, P, np.empty((8, nx, nx)))
    ref = _rk4_numpy(A, S, Q, PT, h, m)
    np.testing.assert_allclose(P, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert np.array_equal(P, np.swapaxes(P, 1, 2))          # symmetrised every step
    assert not np.array_equal(P[0], P[-1])                   # it integrated something


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_adaptive_law_is_the_slotine_li_identity(n):
    """With theta_hat = the model's parameters, tau = M qdd_s + C(q, qd) qd_s + G - kd s."""
    rng = np.random.default_rng(n)
    arm = planarm.PlanarArm(lengths=rng.uniform(0.4, 1.2, n), masses=rng.uniform(0.5, 3.0, n))
    c = controllers.make("adaptive", arm)
    lam = np.broadcast_to(c.lam, (n,))
    kd = np.broadcast_to(c.kd, (n,))
    for _ in range(8):
        q, qd, qr, qdr, qddr = (rng.uniform(-2.0, 2.0, n) for _ in range(5))
        tau = c.torque(arm, 0.3, q, qd, qr, qdr, qddr)
        e, ed = q - qr, qd - qdr
        qs, qss, s = qdr - lam * e, qddr - lam * ed, ed + lam * e
        ref = (mass_matrix(arm, q) @ qss + coriolis_matrix(arm, q, qd) @ qs
               + gravity_vector(arm, q) - kd * s)
        scale = np.abs(mass_matrix(arm, q) @ qss).max() + np.abs(gravity_vector(arm, q)).max()
        np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-12 * scale)
