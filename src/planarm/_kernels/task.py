"""Compiled building blocks of the task-space laws (Cartesian impedance, OSC). Private.

The laws themselves sit beside their classes in :mod:`planarm.controllers.task`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import planar as k

#: called only from the compiled laws: no CPython wrapper (see sim._inner)
_step = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False, no_cpython_wrapper=True)


@_step
def _ee_state(P, q, qd, w, out):
    """End-effector pose, velocity and the velocity-product acceleration ``Jdot qd``
    into ``out`` (9,): x, y, phi, xd, yd, phid, (Jdot qd)_x, (Jdot qd)_y, 0.

    Leaves positions and velocities of ``q, qd`` in ``w``."""
    n = q.shape[0]
    k.positions(P, q, w)
    k.velocities(P, qd, w)
    out[0] = w[k.PX, n]
    out[1] = w[k.PY, n]
    out[2] = w[k.TH, n - 1]
    out[3] = w[k.VPX, n]
    out[4] = w[k.VPY, n]
    out[5] = w[k.OM, n - 1]
    # Jdot qd = sum_j qd_j z x (v_e - v_j)
    ax = 0.0
    ay = 0.0
    for j in range(n):
        ax -= qd[j] * (w[k.VPY, n] - w[k.VPY, j])
        ay += qd[j] * (w[k.VPX, n] - w[k.VPX, j])
    out[6] = ax
    out[7] = ay
    out[8] = 0.0


@_step
def _task_state(model, q, qd, qr, qdr, qddr, w, T):
    """The task errors ``e = x_d - x`` (T[2]), ``e'`` (T[3]), the desired task
    acceleration ``J(q_r) qdd_r + Jdot qd_r`` and the current ``Jdot qd`` (T[0, 6:9],
    T[1, 6:9]) and the Jacobian at ``q`` (T[5:8])."""
    n = q.shape[0]
    P = model.P
    ref = T[0, :9]
    cur = T[1, :9]
    e = T[2, :3]
    ed = T[3, :3]
    J = T[5:8, :n]
    _ee_state(P, qr, qdr, w, ref)
    # + J(q_r) qdd_r, for the desired task acceleration
    rx = w[k.PX, n]
    ry = w[k.PY, n]
    xdd = ref[6]
    ydd = ref[7]
    pdd = 0.0
    for j in range(n):
        xdd -= (ry - w[k.PY, j]) * qddr[j]
        ydd += (rx - w[k.PX, j]) * qddr[j]
        pdd += qddr[j]
    ref[6] = xdd
    ref[7] = ydd
    ref[8] = pdd
    _ee_state(P, q, qd, w, cur)
    ex = w[k.PX, n]
    ey = w[k.PY, n]
    for j in range(n):
        J[0, j] = -(ey - w[k.PY, j])
        J[1, j] = ex - w[k.PX, j]
        J[2, j] = 1.0
    for i in range(3):
        e[i] = ref[i] - cur[i]
        ed[i] = ref[3 + i] - cur[3 + i]
    e[2] = (e[2] + np.pi) % (2.0 * np.pi) - np.pi


@_step
def _solve_small(A, b, x, m):
    """Solve the m x m (m <= 3) system A x = b by Gaussian elimination (A destroyed)."""
    for c in range(m):
        p = c
        for r in range(c + 1, m):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if A[p, c] == 0.0:
            return False
        if p != c:
            for j in range(m):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, m):
            f = A[r, c] / A[c, c]
            for j in range(c, m):
                A[r, j] -= f * A[c, j]
            b[r] -= f * b[c]
    for i in range(m - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, m):
            s -= A[i, j] * x[j]
        x[i] = s / A[i, i]
    return True


@_step
def _null_damping(kn, J, qd, tau, T, m):
    """tau -= kn (I - J^+ J) qd with J^+ = J^T (J J^T)^-1, for a redundant task (m < n)."""
    n = qd.shape[0]
    A = T[11:14, :3]
    v = T[14, :3]
    y = T[16, :3]
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += J[r, j] * qd[j]
        v[r] = s
        for c in range(m):
            s2 = 0.0
            for j in range(n):
                s2 += J[r, j] * J[c, j]
            A[r, c] = s2
    if not _solve_small(A, v, y, m):
        return
    for j in range(n):
        nq = qd[j]
        for r in range(m):
            nq -= J[r, j] * y[r]
        tau[j] -= kn * nq


@_step
def _osc_finish(kn, lam, thr, model, q, qd, h, w, T, a, m, astar, J):
    """tau = J^T Lambda (a* + J M^-1 h) + N^T (-kn qd), written into ``h``.

    Lambda = (J M^-1 J^T + d I)^-1 with the damping d = lam^2 (1 - (w/thr)^2) when
    the manipulability w = sqrt(det J J^T) is below thr (Nakamura's schedule)."""
    n = q.shape[0]
    null = m < n and kn != 0.0
    # tau_0 = -kn qd into a (the zero acceleration rnea took), M^-1 tau_0 into a0
    a0 = T[16, :n]
    if null:
        for i in range(n):
            a[i] = -kn * qd[i]
    L = T[24:24 + n, :n]
    model.mass(model.P, q, L, w)
    if not k.cholesky_factor(L, n):
        return
    # M^-1 of J's rows (Y's rows: M^-1 J_r^T), of h (b) and of tau_0 (a0); one solve
    # in a loop, not inlined once per right-hand side
    Y = T[8:11, :n]
    b = T[17, :n]
    for r in range(m + 2 if null else m + 1):
        k.cholesky_factor_solve(L, J[r] if r < m else (h if r == m else a),
                                Y[r] if r < m else (b if r == m else a0))
    A = T[11:14, :3]
    rhs = T[14, :3]
    F = T[4, :3]
    for r in range(m):
        s = astar[r]
        for i in range(n):
            s += J[r, i] * b[i]
        rhs[r] = s
        for c in range(m):
            s2 = 0.0
            for i in range(n):
                s2 += J[r, i] * Y[c, i]
            A[r, c] = s2
    if lam > 0.0 and thr > 0.0:
        G3 = T[18:21, :3]
        for r in range(m):
            for c in range(m):
                s = 0.0
                for i in range(n):
                    s += J[r, i] * J[c, i]
                G3[r, c] = s
        if m == 2:
            det = G3[0, 0] * G3[1, 1] - G3[0, 1] * G3[1, 0]
        else:
            det = (G3[0, 0] * (G3[1, 1] * G3[2, 2] - G3[1, 2] * G3[2, 1])
                   - G3[0, 1] * (G3[1, 0] * G3[2, 2] - G3[1, 2] * G3[2, 0])
                   + G3[0, 2] * (G3[1, 0] * G3[2, 1] - G3[1, 1] * G3[2, 0]))
        wm = np.sqrt(max(0.0, det))
        if wm < thr:
            x = wm / thr
            dmp = lam * lam * (1.0 - x * x)
            for r in range(m):
                A[r, r] += dmp
    A2 = T[21:24, :3]
    for r in range(m):
        for c in range(m):
            A2[r, c] = A[r, c]
    if not _solve_small(A, rhs, F, m):
        return
    for j in range(n):
        t = 0.0
        for r in range(m):
            t += J[r, j] * F[r]
        h[j] = t
    if null:
        # N^T tau_0 = tau_0 - J^T Lambda J M^-1 tau_0
        for r in range(m):
            s = 0.0
            for i in range(n):
                s += J[r, i] * a0[i]
            rhs[r] = s
        if not _solve_small(A2, rhs, F, m):
            return
        for j in range(n):
            t = a[j]
            for r in range(m):
                t -= J[r, j] * F[r]
            h[j] += t
