"""The Riccati differential equation of the time-varying LQR, integrated backwards by
RK4 (:func:`planarm.linear.tvlqr`). Private.

The kernels allocate nothing (their work arrays come from the caller) and use no array
expressions and no ``@``, so numba compiles plain loops only, not the BLAS wrappers and
the formatting of the shape errors of broadcasting (seconds of a first use).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

_loops = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)


@_loops
def riccati_rk4(A: NDArray[np.float64], S: NDArray[np.float64], Q: NDArray[np.float64],
                 PT: NDArray[np.float64], h: float, m: int, P: NDArray[np.float64],
                 W: NDArray[np.float64]) -> None:
    """Integrate ``-P' = A^T P + P A - P S P + Q`` backwards by RK4 with step ``h``,
    from ``P(t_N) = PT``; ``A, S`` (2 m N + 1, nx, nx) at the half steps
    ``t_0, t_0 + h/2, ..., t_N``; ``P`` (N / m + 1, nx, nx) written every m steps;
    ``W`` (8, nx, nx) work arrays.

    Each step: ``k1 = f(X)``, ``k2 = f(X + h/2 k1)``, ``k3 = f(X + h/2 k2)``,
    ``k4 = f(X + h k3)``, ``X <- X + h/6 (k1 + 2 k2 + 2 k3 + k4)``, then
    ``X <- (X + X^T) / 2``."""
    nst = (A.shape[0] - 1) // 2
    nx = PT.shape[0]
    X = W[0]
    Xs = W[1]            # the stage's argument
    k1 = W[2]
    k2 = W[3]
    k3 = W[4]
    k4 = W[5]
    for r in range(nx):
        for c in range(nx):
            X[r, c] = PT[r, c]
            P[P.shape[0] - 1, r, c] = PT[r, c]
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(nst - 1, -1, -1):
        riccati_rhs(X, A[2 * i + 2], S[2 * i + 2], Q, W, k1)
        for r in range(nx):
            for c in range(nx):
                Xs[r, c] = X[r, c] + hh * k1[r, c]
        riccati_rhs(Xs, A[2 * i + 1], S[2 * i + 1], Q, W, k2)
        for r in range(nx):
            for c in range(nx):
                Xs[r, c] = X[r, c] + hh * k2[r, c]
        riccati_rhs(Xs, A[2 * i + 1], S[2 * i + 1], Q, W, k3)
        for r in range(nx):
            for c in range(nx):
                Xs[r, c] = X[r, c] + h * k3[r, c]
        riccati_rhs(Xs, A[2 * i], S[2 * i], Q, W, k4)
        for r in range(nx):
            for c in range(nx):
                X[r, c] = X[r, c] + h6 * (k1[r, c] + 2.0 * k2[r, c] + 2.0 * k3[r, c]
                                          + k4[r, c])
        for r in range(nx):             # X <- (X + X^T) / 2, both halves from the old X
            for c in range(r + 1, nx):
                s = 0.5 * (X[r, c] + X[c, r])
                X[r, c] = s
                X[c, r] = s
        if i % m == 0:
            for r in range(nx):
                for c in range(nx):
                    P[i // m, r, c] = X[r, c]


@_loops
def riccati_rhs(P: NDArray[np.float64], A: NDArray[np.float64], S: NDArray[np.float64],
                 Q: NDArray[np.float64], W: NDArray[np.float64],
                 out: NDArray[np.float64]) -> None:
    """``out = P A + (P A)^T - P S P + Q`` (nx, nx); ``P A`` and ``P S`` in ``W[6], W[7]``."""
    nx = P.shape[0]
    PA = W[6]
    PS = W[7]
    for r in range(nx):
        for c in range(nx):
            a = 0.0
            s = 0.0
            for j in range(nx):
                a += P[r, j] * A[j, c]
                s += P[r, j] * S[j, c]
            PA[r, c] = a
            PS[r, c] = s
    for r in range(nx):
        for c in range(nx):
            psp = 0.0
            for j in range(nx):
                psp += PS[r, j] * P[j, c]
            out[r, c] = PA[r, c] + PA[c, r] - psp + Q[r, c]
