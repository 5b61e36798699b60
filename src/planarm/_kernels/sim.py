"""Compiled closed-loop simulation: references, control laws, integrators. Private.

The public side is :func:`planarm.simulate` (validation, packing, the Result);
the control laws are documented, as formulas, on the classes in
:mod:`planarm.controllers`, which name the integer codes used here.

Packed arguments (all float64 unless said):

* plant ``Pp (4, n), gp``; the controller's model ``Pm (4, n), gm``;
* controller ``code`` (int), gains ``K (K_ROWS, max(n, 3))`` with rows kp, kd,
  ki, lam, ks (per joint), then the task-space stiffness ``K[5:8, :3]`` and
  damping ``K[8:11, :3]`` (3 x 3), options ``opt (6,)``: eps, switching (0 sat,
  1 sign, 2 tanh), integral limit, task dimension (2: x, y; 3: x, y, phi),
  damped-least-squares lambda and its manipulability threshold;
* reference ``rcode`` (int), parameters ``rp (m,)``, table ``rt (r, c)``;
* torque limits ``tlim (n,)`` (``inf`` where none);
* plant extras (see :class:`planarm.uncertainty.Variation`): ``U (8, n)`` rows
  viscous, coulomb, smoothing width, constant, amplitude and phase of the
  sinusoidal disturbance, measurement-noise std of q and qd; ``uopt (4,)``
  active flag, sinusoid frequency [Hz], band-limited-noise flag, seed;
  ``dsin (S, 3, n)`` amplitude, frequency [Hz], phase of the noise sinusoids;
  ``uopt[4:12]`` the environment: kind (0 none, 1 wall, 2 round obstacle), then
  a wall's point and outward normal (px, py, nx, ny) or an obstacle's centre and
  radius (cx, cy, R), stiffness, damping, friction coefficient (uopt[9:12]).

The integrator state is ``x = [q, qd, z]``, ``z`` the PID integral (zero
derivative for the other controllers).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import closed
from . import planar as k
from . import regressor as kr
from .planar import _jit

#: per-step functions and the integrators allocate nothing and run without NRT
#: reference counting (see planar.py): with it, every array passed to or viewed in
#: them costs two atomic updates per call, more than the arithmetic. Their
#: workspace is allocated once by the caller (:func:`alloc`).
_step = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)
#: the same, inlined (numba IR) into the caller: for the innermost loops, so that a
#: caller specialised on the number of links gets them unrolled
_inline = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False, inline="always")

# controller codes
OPEN, PD, CTC, GRAVITY, IMPEDANCE, SMC, PDG, PID, CARTESIAN, OSC, ADAPTIVE = range(11)
K_ROWS = 14
# environment kinds
ENV_NONE, ENV_WALL, ENV_DISK = range(3)
#: smoothing speed of contact friction [m/s]
V_SLIP = 1e-3
# reference codes
SETPOINT, CIRCLE, SPLINE, TASKPOLY, LISSAJOUS = range(5)
# switching functions of sliding mode
SW_SAT, SW_SIGN, SW_TANH = range(3)
# status codes
OK, NONFINITE, STEP_COLLAPSE, SINGULAR, MAX_STEPS = range(5)


# -- references -----------------------------------------------------------------------
#: damped least squares near the 2-link singularity (|det Jw| < DLS_REL a1 a2)
DLS_REL = 0.02
DLS_LAMBDA = 0.05


@_step
def _solve_wrist(j11, j12, j21, j22, bx, by, det, a1a2, out):
    """Solve the wrist system Jw u = b (2x2) exactly, or by damped least squares
    ``u = Jw^T (Jw Jw^T + d I)^-1 b`` with ``d = lambda^2 (1 - (|det| / w0)^2)`` within
    ``w0 = DLS_REL a1 a2`` of the singularity. Returns False when d = 0 and det = 0."""
    w0 = DLS_REL * a1a2
    ad = abs(det)
    if ad >= w0:
        out[0] = (j22 * bx - j12 * by) / det
        out[1] = (-j21 * bx + j11 * by) / det
        return True
    d = DLS_LAMBDA * DLS_LAMBDA * (1.0 - (ad / w0) ** 2)
    a11 = j11 * j11 + j12 * j12 + d
    a12 = j11 * j21 + j12 * j22
    a22 = j21 * j21 + j22 * j22 + d
    dd = a11 * a22 - a12 * a12
    if dd == 0.0:
        return False
    y1 = (a22 * bx - a12 * by) / dd
    y2 = (-a12 * bx + a11 * by) / dd
    out[0] = j11 * y1 + j21 * y2
    out[1] = j12 * y1 + j22 * y2
    return True


@_step
def task3(P, x, y, phi, vx, vy, vphi, ax, ay, aphi, elbow, q, qd, qdd):
    """Joint position, velocity and acceleration of a 3-link arm whose end effector
    follows (x, y, phi) with the given first and second derivatives.

    The wrist centre ``w = p - a3 u(phi)`` moves with ``w' = p' - a3 phi' u_perp`` and
    ``w'' = p'' - a3 phi'' u_perp + a3 phi'^2 u``; the 2-link wrist Jacobian ``Jw``
    (det ``a1 a2 sin q2``) gives ``qd_12`` and ``qdd_12``, and
    ``q_3 = phi - q_1 - q_2`` (likewise for the rates). Equivalent to ``J^-1 xd`` and
    ``J^-1 (xdd - Jdot qd)`` with the full 3x3 Jacobian away from singularities;
    damped least squares near them (:func:`_solve_wrist`). False when unreachable.
    """
    a1 = P[0, 0]
    a2 = P[0, 1]
    a3 = P[0, 2]
    cp = np.cos(phi)
    sp = np.sin(phi)
    xw = x - a3 * cp
    yw = y - a3 * sp
    vwx = vx + a3 * vphi * sp
    vwy = vy - a3 * vphi * cp
    awx = ax + a3 * aphi * sp + a3 * vphi * vphi * cp
    awy = ay - a3 * aphi * cp + a3 * vphi * vphi * sp
    r2 = xw * xw + yw * yw
    c2 = (r2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    if abs(c2) > 1.0 + 1e-9 or r2 == 0.0:
        return False
    c2 = min(1.0, max(-1.0, c2))
    s2 = elbow * np.sqrt(max(0.0, 1.0 - c2 * c2))
    # q1 = atan2(yw, xw) - atan2(a2 s2, a1 + a2 c2), by the angle-difference identities
    u = a1 + a2 * c2
    w_ = a2 * s2
    c1 = (xw * u + yw * w_) / r2
    s1 = (yw * u - xw * w_) / r2
    q[0] = np.arctan2(s1, c1)
    q[1] = elbow * np.arccos(c2)
    q[2] = phi - q[0] - q[1]
    c12 = (xw - a1 * c1) / a2
    s12 = (yw - a1 * s1) / a2
    det = a1 * a2 * s2
    j11 = -a1 * s1 - a2 * s12
    j12 = -a2 * s12
    j21 = a1 * c1 + a2 * c12
    j22 = a2 * c12
    if not _solve_wrist(j11, j12, j21, j22, vwx, vwy, det, a1 * a2, qd):
        return False
    qd[2] = vphi - (qd[0] + qd[1])
    w1 = qd[0]
    w12 = qd[0] + qd[1]
    bx = awx + a1 * c1 * w1 * w1 + a2 * c12 * w12 * w12
    by = awy + a1 * s1 * w1 * w1 + a2 * s12 * w12 * w12
    if not _solve_wrist(j11, j12, j21, j22, bx, by, det, a1 * a2, qdd):
        return False
    qdd[2] = aphi - (qdd[0] + qdd[1])
    return True


@_step
def _ppoly(rt, D, t, m, val, d1, d2):
    """Evaluate m piecewise polynomials of D coefficients and their first two
    derivatives at t. ``rt`` rows: breaks in column 0; row i holds, for component j,
    the coefficients c_0..c_{D-1} of (t - t_i)^p in columns 1 + D j + p. Strictly
    outside the breaks the value is held and the derivatives are zero."""
    npc = rt.shape[0] - 1
    hold = False
    if t <= rt[0, 0]:
        i = 0
        s = 0.0
        hold = t < rt[0, 0]      # at the first break itself: the piece's own derivatives
    elif t >= rt[npc, 0]:
        i = npc - 1
        s = rt[npc, 0] - rt[npc - 1, 0]
        hold = t > rt[npc, 0]
    else:
        lo = 0
        hi = npc
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if rt[mid, 0] <= t:
                lo = mid
            else:
                hi = mid
        i = lo
        s = t - rt[i, 0]
    for j in range(m):
        base = 1 + D * j
        v = 0.0
        v1 = 0.0
        v2 = 0.0
        for p in range(D - 1, -1, -1):   # Horner for the value and both derivatives
            v2 = v2 * s + 2.0 * v1
            v1 = v1 * s + v
            v = v * s + rt[i, base + p]
        val[j] = v
        if hold:
            d1[j] = 0.0
            d2[j] = 0.0
        else:
            d1[j] = v1
            d2[j] = v2


@_step
def reference(rcode, rp, rt, P, t, qr, qdr, qddr):
    """Desired q, qd, qdd at time t into qr, qdr, qddr. Returns False if not defined.

    ``P`` is the arm the reference is solved for (the controller's model).
    """
    n = qr.shape[0]
    if rcode == SETPOINT:
        for i in range(n):
            qr[i] = rp[i]
            qdr[i] = 0.0
            qddr[i] = 0.0
        return True
    if rcode == CIRCLE:
        # rp: cx, cy, radius, omega, phi, elbow (+-1), phase
        r = rp[2]
        om = rp[3]
        ang = om * t + rp[6]
        ca = np.cos(ang)
        sa = np.sin(ang)
        return task3(P, rp[0] + r * ca, rp[1] + r * sa, rp[4], -r * om * sa, r * om * ca, 0.0,
                     -r * om * om * ca, -r * om * om * sa, 0.0, rp[5], qr, qdr, qddr)
    if rcode == SPLINE:
        # joint-space piecewise polynomials; rp[0] = coefficients per piece
        _ppoly(rt, int(rp[0]), t, n, qr, qdr, qddr)
        return True
    if rcode == TASKPOLY:
        # task-space piecewise polynomials of (x, y, phi); rp[0] = coefficients, rp[1] = elbow
        _ppoly(rt, int(rp[0]), t, 3, qr, qdr, qddr)   # use the outputs as scratch first
        x, y, ph = qr[0], qr[1], qr[2]
        vx, vy, vp = qdr[0], qdr[1], qdr[2]
        ax, ay, ap = qddr[0], qddr[1], qddr[2]
        return task3(P, x, y, ph, vx, vy, vp, ax, ay, ap, rp[1], qr, qdr, qddr)
    if rcode == LISSAJOUS:
        # rp: cx, cy, ax, ay, wx, wy, px, py, phi, elbow
        sx = np.sin(rp[4] * t + rp[6])
        cx_ = np.cos(rp[4] * t + rp[6])
        sy = np.sin(rp[5] * t + rp[7])
        cy_ = np.cos(rp[5] * t + rp[7])
        return task3(P, rp[0] + rp[2] * sx, rp[1] + rp[3] * sy, rp[8],
                     rp[2] * rp[4] * cx_, rp[3] * rp[5] * cy_, 0.0,
                     -rp[2] * rp[4] ** 2 * sx, -rp[3] * rp[5] ** 2 * sy, 0.0, rp[9],
                     qr, qdr, qddr)
    return False


# -- task-space control -------------------------------------------------------------------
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


def control_work_shape(n: int) -> tuple[int, int]:
    """Shape of the controller's workspace: the planar kernels' rows, then the
    task-space laws' scratch (:func:`task_control`)."""
    return (k.MROW + n + 24 + 2 * n, max(n + 1, 9, 3 * n))


@_step
def task_control(code, K, opt, Pm, gm, q, qd, qr, qdr, qddr, tau, w, a):
    """Cartesian impedance (Hogan) and operational-space (Khatib) laws.

    Task coordinates are (x, y, phi), the first ``m = opt[3]`` of them controlled;
    the desired motion is the forward kinematics of the joint reference. ``w`` has
    :func:`control_work_shape`; its rows from ``MROW + n`` on are this law's.
    """
    n = q.shape[0]
    m = int(opt[3])
    T = w[k.MROW + n:, :]
    ref = T[0, :9]
    cur = T[1, :9]
    e = T[2, :3]
    ed = T[3, :3]
    F = T[4, :3]
    J = T[5:8, :n]
    _ee_state(Pm, qr, qdr, w, ref)
    # J(q_r) qdd_r, for the desired task acceleration
    rx = w[k.PX, n]
    ry = w[k.PY, n]
    xdd = ref[6]
    ydd = ref[7]
    pdd = 0.0
    for j in range(n):
        xdd -= (ry - w[k.PY, j]) * qddr[j]
        ydd += (rx - w[k.PX, j]) * qddr[j]
        pdd += qddr[j]
    _ee_state(Pm, q, qd, w, cur)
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
    if code == CARTESIAN:
        # tau = J^T (Kx e + Dx ed) + G(q) - kn (I - J^+ J) qd
        for r in range(m):
            f = 0.0
            for c in range(m):
                f += K[5 + r, c] * e[c] + K[8 + r, c] * ed[c]
            F[r] = f
        k.gravity(Pm, gm, q, tau, w)
        for j in range(n):
            for r in range(m):
                tau[j] += J[r, j] * F[r]
        if m < n and K[1, 0] != 0.0:
            _null_damping(K[1, 0], J, qd, tau, T, m)
        return
    # OSC: a* = xdd_d + Dx ed + Kx e - Jdot qd;  tau = J^T Lambda (a* + J M^-1 h) + N^T tau_0
    astar = T[15, :3]
    des0 = xdd
    des1 = ydd
    for r in range(m):
        acc = (des0 if r == 0 else (des1 if r == 1 else pdd)) - cur[6 + r]
        for c in range(m):
            acc += K[5 + r, c] * e[c] + K[8 + r, c] * ed[c]
        astar[r] = acc
    for j in range(n):
        a[j] = 0.0
    k.rnea(Pm, gm, q, qd, a, tau, w)          # tau <- h = C qd + G
    _osc_finish(K[1, 0], opt[4], opt[5], Pm, q, qd, tau, w, T, a, m, astar, J)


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
def _osc_finish(kn, lam, thr, Pm, q, qd, h, w, T, a, m, astar, J):
    """tau = J^T Lambda (a* + J M^-1 h) + N^T (-kn qd), written into ``h``.

    Lambda = (J M^-1 J^T + d I)^-1 with the damping d = lam^2 (1 - (w/thr)^2) when
    the manipulability w = sqrt(det J J^T) is below thr (Nakamura's schedule)."""
    n = q.shape[0]
    L = T[24:24 + n, :n]
    k.mass_matrix(Pm, q, L, w)
    if not k.cholesky_factor(L, n):
        return
    Y = T[8:11, :n]              # row r: M^-1 J_r^T
    for r in range(m):
        k.cholesky_factor_solve(L, J[r], Y[r])
    b = T[17, :n]
    k.cholesky_factor_solve(L, h, b)         # M^-1 h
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
            dmp = lam * lam * (1.0 - (wm / thr) ** 2)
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
    if m < n and kn != 0.0:
        # N^T tau_0 = tau_0 - J^T Lambda J M^-1 tau_0 with tau_0 = -kn qd
        for i in range(n):
            a[i] = -kn * qd[i]
        k.cholesky_factor_solve(L, a, b)
        for r in range(m):
            s = 0.0
            for i in range(n):
                s += J[r, i] * b[i]
            rhs[r] = s
        if not _solve_small(A2, rhs, F, m):
            return
        for j in range(n):
            t = a[j]
            for r in range(m):
                t -= J[r, j] * F[r]
            h[j] += t


@_step
def adaptive(K, Pm, gm, q, qd, qr, qdr, qddr, z, tau, zd, w):
    """Slotine-Li adaptive computed torque. With e = q - q_r, lam = K[3], kd = K[1]:
    qd_s = qd_r - lam e, qdd_s = qdd_r - lam e', s = e' + lam e,
    tau = Y(q, qd, qd_s, qdd_s) theta_hat - kd s,  theta_hat' = -Gamma Y^T s,
    Gamma = diag(K[11:14]) per link and parameter; theta_hat = z[n:4n], its rate zd[n:4n]."""
    n = q.shape[0]
    T = w[k.MROW + n:, :]
    qs = T[0, :n]
    qss = T[1, :n]
    s = T[2, :n]
    Y = T[24 + n:24 + 2 * n, :3 * n]
    for i in range(n):
        e = q[i] - qr[i]
        ed = qd[i] - qdr[i]
        qs[i] = qdr[i] - K[3, i] * e
        qss[i] = qddr[i] - K[3, i] * ed
        s[i] = ed + K[3, i] * e
    kr.regressor(Pm[0], gm, q, qd, qs, qss, Y)
    for i in range(n):
        t = -K[1, i] * s[i]
        for p in range(3 * n):
            t += Y[i, p] * z[n + p]
        tau[i] = t
    for p in range(3 * n):
        acc = 0.0
        for i in range(n):
            acc += Y[i, p] * s[i]
        zd[n + p] = -K[11 + p % 3, p // 3] * acc


# -- control laws ------------------------------------------------------------------------
@_inline
def angles_cs(q, n, cs):
    """Cosines and sines of the absolute angles ``q_0 + ... + q_k`` into ``cs`` (2, n)."""
    th = 0.0
    for j in range(n):
        th += q[j]
        cs[0, j] = np.cos(th)
        cs[1, j] = np.sin(th)


@_inline
def uses_angles(code):
    """Whether the law of ``code`` reads ``cs`` (the model terms G, or C qd + G by RNEA)."""
    return code == GRAVITY or code == PDG or code == CTC or code == IMPEDANCE or code == SMC


@_step
def switch(kind, x):
    if kind == SW_SIGN:
        return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)
    if kind == SW_TANH:
        return np.tanh(x)
    return min(1.0, max(-1.0, x))


@_step
def control(code, K, opt, Pm, gm, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w, a):
    """Joint torques ``tau`` and the PID integral's derivative ``zd``.

    ``cs`` (2, n) holds the cosines and sines of the absolute angles of ``q``
    (:func:`angles_cs`; the caller shares them with the plant's step), read only by
    the laws for which :func:`uses_angles` is true. ``w`` is the
    controller's workspace, ``a`` (n,) scratch. The formulas are on the controller
    classes in :mod:`planarm.controllers`.
    """
    n = q.shape[0]
    for i in range(zd.shape[0]):
        zd[i] = 0.0
    if code == OPEN:
        for i in range(n):
            tau[i] = 0.0
    elif code == PD or code == PDG:
        for i in range(n):
            tau[i] = K[0, i] * (qr[i] - q[i]) + K[1, i] * (qdr[i] - qd[i])
        if code == PDG:
            k.gravity_cs(Pm, gm, cs, a, w)
            for i in range(n):
                tau[i] += a[i]
    elif code == PID:
        lim = opt[2]
        for i in range(n):
            e = qr[i] - q[i]
            tau[i] = K[0, i] * e + K[2, i] * z[i] + K[1, i] * (qdr[i] - qd[i])
            # anti-windup: integrate unless the integral is at its limit, or the torque
            # saturates, in the direction that would push it further
            grow = e * K[2, i]
            zd[i] = e
            if (z[i] >= lim and e > 0.0) or (z[i] <= -lim and e < 0.0):
                zd[i] = 0.0
            if (tau[i] > tlim[i] and grow > 0.0) or (tau[i] < -tlim[i] and grow < 0.0):
                zd[i] = 0.0
    elif code == GRAVITY:
        k.gravity_cs(Pm, gm, cs, tau, w)
    elif code == CTC or code == IMPEDANCE:
        # tau = M(q) (qdd_r + kd (qd_r - qd) + kp (q_r - q)) + C(q, qd) qd + G(q)
        for i in range(n):
            a[i] = qddr[i] + K[1, i] * (qdr[i] - qd[i]) + K[0, i] * (qr[i] - q[i])
        k.rnea_cs(Pm, gm, cs, qd, a, tau, w)
    elif code == SMC:
        # s = (qd - qd_r) + lam (q - q_r); tau = M (qdd_r - lam (qd - qd_r) - ks f(s/eps)) + C qd + G
        eps = opt[0]
        kind = int(opt[1])
        for i in range(n):
            ed = qd[i] - qdr[i]
            s = ed + K[3, i] * (q[i] - qr[i])
            a[i] = qddr[i] - K[3, i] * ed - K[4, i] * switch(kind, s / eps)
        k.rnea_cs(Pm, gm, cs, qd, a, tau, w)
    elif code == CARTESIAN or code == OSC:
        task_control(code, K, opt, Pm, gm, q, qd, qr, qdr, qddr, tau, w, a)
    elif code == ADAPTIVE:
        adaptive(K, Pm, gm, q, qd, qr, qdr, qddr, z, tau, zd, w)
    for i in range(n):
        if tau[i] > tlim[i]:
            tau[i] = tlim[i]
        elif tau[i] < -tlim[i]:
            tau[i] = -tlim[i]


# -- the closed loop ---------------------------------------------------------------------
@_jit
def alloc(n):
    """Workspace of one simulation: plant and controller kernels' ``ws, wc``, the
    vectors ``vec`` (qr, qdr, qddr, tau, -, a, qdd, tau + extras, measured q, qd),
    the controller-state derivative ``zb`` (4n), the stage derivatives ``kst``,
    three state buffers (sized for the largest state, 6n) and the cosines and
    sines of RK4's stage angles ``cs`` (4, n)."""
    ws = np.empty((k.MROW + n, n + 1))
    wc = np.zeros((k.MROW + n + 24 + 2 * n, max(n + 1, 9, 3 * n)))   # control_work_shape
    vec = np.zeros((12, n))
    zb = np.zeros(4 * n)
    kst = np.empty((7, 6 * n))
    x = np.empty(6 * n)
    xs = np.empty(6 * n)
    xn = np.empty(6 * n)
    cs = np.empty((4, n))
    return ws, wc, vec, zb, kst, x, xs, xn, cs


TWO_PI = 2.0 * np.pi


@_step
def contact_force(Pp, uopt, q, qd, ws, F):
    """Environment force on the end effector into ``F`` (2,) [N]; True when in contact.

    A wall (point p0, outward normal n) or a round obstacle (centre c, radius R) is
    a spring-damper along the normal where the end effector penetrates it,
    ``f_n = max(0, k delta - b v_n)``, with Coulomb friction ``mu f_n`` along the
    surface, smoothed by ``tanh(v_t / V_SLIP)``. Leaves positions and velocities of
    ``q, qd`` in ``ws``."""
    F[0] = 0.0
    F[1] = 0.0
    kind = uopt[4]
    if kind == ENV_NONE:
        return False
    n = q.shape[0]
    k.positions(Pp, q, ws)
    k.velocities(Pp, qd, ws)
    px = ws[k.PX, n]
    py = ws[k.PY, n]
    vx = ws[k.VPX, n]
    vy = ws[k.VPY, n]
    if kind == ENV_WALL:
        nx = uopt[7]
        ny = uopt[8]
        delta = (uopt[5] - px) * nx + (uopt[6] - py) * ny
    else:
        dx = px - uopt[5]
        dy = py - uopt[6]
        r = np.sqrt(dx * dx + dy * dy)
        if r == 0.0:
            return False
        nx = dx / r
        ny = dy / r
        delta = uopt[7] - r
    if delta <= 0.0:
        return False
    vn = vx * nx + vy * ny
    fn = uopt[9] * delta - uopt[10] * vn
    if fn <= 0.0:
        return False
    tx = -ny
    ty = nx
    ft = -uopt[11] * fn * np.tanh((vx * tx + vy * ty) / V_SLIP)
    F[0] = fn * nx + ft * tx
    F[1] = fn * ny + ft * ty
    return True


@_step
def applied_torque(U, uopt, dsin, t, qd, tau, buf):
    """``tau`` plus the plant's torque disturbances minus its friction, into ``buf``."""
    n = qd.shape[0]
    w0 = TWO_PI * uopt[1] * t
    for i in range(n):
        d = U[3, i] + U[4, i] * np.sin(w0 + U[5, i])
        if uopt[2] != 0.0:
            for j in range(dsin.shape[0]):
                d += dsin[j, 0, i] * np.sin(TWO_PI * dsin[j, 1, i] * t + dsin[j, 2, i])
        buf[i] = tau[i] + d - U[0, i] * qd[i] - U[1, i] * np.tanh(qd[i] / U[2, i])


@_step
def plant_accel(Pp, gp, U, uopt, dsin, t, q, qd, tau, qdd, ws, buf):
    """Plant accelerations under ``tau`` plus friction, disturbances and the
    environment's force ``J^T F`` (False if M singular). ``buf`` (n,) scratch."""
    n = q.shape[0]
    if uopt[0] == 0.0 and uopt[4] == ENV_NONE:
        return k.forward_dynamics(Pp, gp, q, qd, tau, qdd, ws)
    if uopt[0] != 0.0:
        applied_torque(U, uopt, dsin, t, qd, tau, buf)
    else:
        for i in range(n):
            buf[i] = tau[i]
    if uopt[4] != ENV_NONE:
        F = ws[k.RHS, :2]   # the workspace is n + 1 >= 2 wide
        if contact_force(Pp, uopt, q, qd, ws, F):
            fx = F[0]
            fy = F[1]
            ex = ws[k.PX, n]
            ey = ws[k.PY, n]
            for j in range(n):
                buf[j] += -(ey - ws[k.PY, j]) * fx + (ex - ws[k.PX, j]) * fy
    return k.forward_dynamics(Pp, gp, q, qd, buf, qdd, ws)


@_inline
def closed_rhs(x, t, xdot, Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, U, uopt, dsin,
               ws, wc, vec, zb, cs):
    """State derivative of the continuous closed loop (reference, controller, plant).

    ``vec[3]`` keeps the torque applied; ``cs`` (4, n) scratch. Returns a status code.
    Inlined into :func:`run_rk45`: numba links and optimises a callee's whole tree
    (here every control law) again into each caller's code, so a separately
    compiled ``closed_rhs`` cost seconds of first-run compilation.
    """
    n = Pp.shape[1]
    q = x[:n]
    qd = x[n:2 * n]
    if not reference(rcode, rp, rt, Pm, t, vec[0], vec[1], vec[2]):
        return SINGULAR
    csq = cs[0:2]
    if uses_angles(code):
        angles_cs(q, n, csq)
    control(code, K, opt, Pm, gm, q, qd, csq, vec[0], vec[1], vec[2], x[2 * n:], tlim,
            vec[3], zb, wc, vec[5])
    if not plant_accel(Pp, gp, U, uopt, dsin, t, q, qd, vec[3], vec[6], ws, vec[7]):
        return SINGULAR
    for i in range(n):
        xdot[i] = qd[i]
        xdot[n + i] = vec[6, i]
    for i in range(4 * n):   # the controller's own states (PID integral, estimates)
        xdot[2 * n + i] = zb[i]
    return OK


@_step
def plant_rhs(x, t, xdot, Pp, gp, U, uopt, dsin, tau, ws, qdd, buf):
    """Derivative of ``[q, qd]`` under the held torque ``tau`` (digital control)."""
    n = Pp.shape[1]
    if not plant_accel(Pp, gp, U, uopt, dsin, t, x[:n], x[n:2 * n], tau, qdd, ws, buf):
        return False
    for i in range(n):
        xdot[i] = x[n + i]
        xdot[n + i] = qdd[i]
    return True


#: |d| up to which a stage's angle increment d is rotated in by the Taylor polynomials
#: of sin d and cos d - 1 below (truncation < 2.4e-18 absolute there, < 1e-17
#: relative); libm beyond
ROT_MAX = 0.25


@_inline
def _rotate_angles(n, cs0, v, c, cs):
    """Cosines and sines of the absolute angles of ``q + c v`` into ``cs`` (2, n), from
    those of ``q`` in ``cs0``: with ``d_k = c (v_0 + ... + v_k)``,
    ``cos(th + d) = C + (C (cos d - 1) - S sin d)`` and
    ``sin(th + d) = S + (S (cos d - 1) + C sin d)``; to rounding the same as
    ``cos``/``sin`` of the sum, for a few multiply-adds instead of a ``sincos``.
    The polynomials hold for ``|d| <= ROT_MAX``; past it (a step of a quarter
    radian) the loop is redone with libm (kept out of the first loop, whose
    branch would cost as much as the polynomials)."""
    d = 0.0
    big = False
    for j in range(n):
        d += v[j]
        dj = c * d
        big |= abs(dj) > ROT_MAX
        x = dj * dj
        sn = dj * (1.0 + x * (-1.0 / 6.0 + x * (1.0 / 120.0 + x * (-1.0 / 5040.0 + x * (
            1.0 / 362880.0 + x * (-1.0 / 39916800.0))))))
        cm = x * (-0.5 + x * (1.0 / 24.0 + x * (-1.0 / 720.0 + x * (1.0 / 40320.0 + x * (
            -1.0 / 3628800.0 + x * (1.0 / 479001600.0))))))
        C = cs0[0, j]
        S = cs0[1, j]
        cs[0, j] = C + (C * cm - S * sn)
        cs[1, j] = S + (S * cm + C * sn)
    if big:
        d = 0.0
        for j in range(n):
            d += v[j]
            dj = c * d
            sn = np.sin(dj)
            cm = np.cos(dj) - 1.0
            C = cs0[0, j]
            S = cs0[1, j]
            cs[0, j] = C + (C * cm - S * sn)
            cs[1, j] = S + (S * cm + C * sn)


@_inline
def rk4_plant_step(Pp, gp, U, uopt, dsin, t, h, x, tau, kst, xs, cs, ws, qdd, buf, fresh):
    """One classical RK4 step of length ``h`` of the plant ``x[:2n] = [q, qd]`` under
    the held torque ``tau``, in place. False if M is singular at a stage. ``fresh``:
    ``cs[0:2]`` already holds the cosines and sines of x's absolute angles.

    Each stage is :func:`plant_rhs`, except for the three-link arm (the report's)
    without an environment, the hot loop of the digital-control and batch
    benchmarks: :func:`_rk4_stages_cs3`.
    """
    n = Pp.shape[1]
    if n == 3 and uopt[4] == ENV_NONE:
        return _rk4_stages_cs3(Pp, gp, U, uopt, dsin, t, h, x, tau, kst, xs, cs, ws, buf,
                               fresh)
    ok = True
    for stage in range(4):
        if stage == 0:
            for j in range(2 * n):
                xs[j] = x[j]
        else:
            c = h if stage == 3 else 0.5 * h
            for j in range(2 * n):
                xs[j] = x[j] + c * kst[stage - 1, j]
        ts = t + (0.0 if stage == 0 else (h if stage == 3 else 0.5 * h))
        ok &= plant_rhs(xs, ts, kst[stage], Pp, gp, U, uopt, dsin, tau, ws, qdd, buf)
    _rk4_combine(2 * n, h, x, kst)
    return ok


@_inline
def _rk4_combine(m, h, x, kst):
    for j in range(m):
        x[j] += h / 6.0 * (kst[0, j] + 2.0 * kst[1, j] + 2.0 * kst[2, j] + kst[3, j])


@_inline
def _rk4_stages_cs3(Pp, gp, U, uopt, dsin, t, h, x, tau, kst, xs, cs, ws, buf, fresh):
    """:func:`rk4_plant_step` of a three-link arm without an environment.

    The dynamics depend on q only through the cosines and sines of the absolute
    angles: they are computed once per step and rotated to each stage's angles
    (:func:`_rotate_angles`), and the stages call the closed form
    ``forward_dynamics_cs_3``. ``cs`` (4, n) holds the step's and the stage's.
    Inlined with n a constant, its loops unroll; together this halves the step's
    time. (Other sizes would need their own inlined copy, each adding seconds of
    first-call compilation; they take the general path.)
    """
    n = 3
    ok = True
    cs0 = cs[0:2]
    csk = cs[2:4]
    if not fresh:
        angles_cs(x, n, cs0)
    qds = xs[n:2 * n]
    extra = uopt[0] != 0.0
    for stage in range(4):
        if stage == 0:
            for j in range(n):
                qds[j] = x[n + j]
            cst = cs0
        else:
            c = h if stage == 3 else 0.5 * h
            for j in range(n):
                qds[j] = x[n + j] + c * kst[stage - 1, n + j]
            _rotate_angles(n, cs0, kst[stage - 1, :n], c, csk)
            cst = csk
        torque = tau
        if extra:
            ts = t + (0.0 if stage == 0 else (h if stage == 3 else 0.5 * h))
            applied_torque(U, uopt, dsin, ts, qds, tau, buf)
            torque = buf
        ok &= closed.forward_dynamics_cs_3(Pp, gp, cst, qds, torque, kst[stage, n:2 * n], ws)
        for j in range(n):
            kst[stage, j] = qds[j]
    _rk4_combine(2 * n, h, x, kst)
    return ok


@_step
def _record(i, t, x, n, vec, out_t, out_x, out_tau, out_ref, Pp, uopt, ws):
    """Output sample i: state, torque, reference and (columns 2n, 2n+1 of
    ``out_ref``) the environment's force at this state."""
    out_t[i] = t
    for j in range(out_x.shape[1]):
        out_x[i, j] = x[j]
    for j in range(n):
        out_tau[i, j] = vec[3, j]
        out_ref[i, j] = vec[0, j]
        out_ref[i, n + j] = vec[1, j]
    out_ref[i, 2 * n] = 0.0
    out_ref[i, 2 * n + 1] = 0.0
    if uopt[4] != ENV_NONE:
        F = ws[k.SCR, :2]
        contact_force(Pp, uopt, x[:n], x[n:2 * n], ws, F)
        out_ref[i, 2 * n] = F[0]
        out_ref[i, 2 * n + 1] = F[1]


@_step
def _finite(x, m):
    """Index of the first non-finite entry among x[:m], or -1 (the buffers are longer
    than the state; their tails are never written)."""
    for j in range(m):
        if not np.isfinite(x[j]):
            return j
    return -1


# metric accumulators, per scenario: index layout for an n-link arm
def acc_size(n: int) -> int:
    return 5 * n + 8


@_step
def _accumulate(i, t, x, vec, Pp, Pm, rcode, rp, ws, wc, acc, dt_out):
    """Add output sample i to the metric sums (same definitions as planarm.metrics).

    Layout: [0:n] sum e^2, [n:2n] max |e|, [2n:3n] final |e|, [3n:4n] peak |tau|,
    [4n:5n] previous tau, then sum e_xy^2, max e_xy, final e_xy, effort, total
    variation, previous sum tau^2, count, spare.
    """
    n = Pp.shape[1]
    b = 5 * n
    k.positions(Pp, x[:n], ws)
    ex = ws[k.PX, n]
    ey = ws[k.PY, n]
    if rcode == CIRCLE:
        ang = rp[3] * t + rp[6]
        dx = rp[0] + rp[2] * np.cos(ang)
        dy = rp[1] + rp[2] * np.sin(ang)
    else:
        k.positions(Pm, vec[0], wc)
        dx = wc[k.PX, n]
        dy = wc[k.PY, n]
    e2 = (ex - dx) ** 2 + (ey - dy) ** 2
    acc[b] += e2
    et = np.sqrt(e2)
    if et > acc[b + 1]:
        acc[b + 1] = et
    acc[b + 2] = et
    f = 0.0
    tv = 0.0
    for j in range(n):
        e = x[j] - vec[0, j]
        acc[j] += e * e
        ae = abs(e)
        if ae > acc[n + j]:
            acc[n + j] = ae
        acc[2 * n + j] = ae
        tj = vec[3, j]
        if abs(tj) > acc[3 * n + j]:
            acc[3 * n + j] = abs(tj)
        f += tj * tj
        if i > 0:
            tv += abs(tj - acc[4 * n + j])
        acc[4 * n + j] = tj
    if i > 0:
        acc[b + 3] += 0.5 * (f + acc[b + 5]) * dt_out
        acc[b + 4] += tv
    acc[b + 5] = f
    acc[b + 6] += 1.0


# Dormand-Prince 5(4) tableau (Dormand & Prince 1980), first same as last
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
# error estimate: 5th-order minus embedded 4th-order weights (7 stages)
_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@_step
def run_rk45(Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, U, uopt, dsin, x0, t_final,
             dt_out, rtol, atol, h_max, max_steps, out_t, out_x, out_tau, out_ref, info,
             ws, wc, vec, zb, kst, x, xs, xn, cs):
    """Adaptive Dormand-Prince 5(4); steps are shortened to land on each output time.

    The controller is evaluated at every stage (continuous time, as in Simulink).
    ``info`` (4,) receives: number of outputs written, failure time, failing
    state index, accepted steps. Returns a status code.
    """
    n = Pp.shape[1]
    m = x0.shape[0]
    for j in range(m):
        x[j] = x0[j]
    n_out = out_t.shape[0]
    t = 0.0
    st = closed_rhs(x, t, kst[0], Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, U, uopt,
                    dsin, ws, wc, vec, zb, cs)
    # the sample indices are typed int64 (np.int64): numba would compile _record again
    # for every integer literal it sees passed
    _record(np.int64(0), t, x, n, vec, out_t, out_x, out_tau, out_ref, Pp, uopt, ws)
    info[0] = 1.0
    if st != OK:
        info[1] = t
        return st
    # initial step (Hairer's heuristic, simplified)
    d0 = 0.0
    d1 = 0.0
    for j in range(m):
        sc = atol + rtol * abs(x[j])
        d0 += (x[j] / sc) ** 2
        d1 += (kst[0, j] / sc) ** 2
    d0 = np.sqrt(d0 / m)
    d1 = np.sqrt(d1 / m)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h = min(h, h_max, dt_out)
    steps = 0
    i_out = np.int64(1)
    while i_out < n_out:
        t_next = i_out * dt_out
        if t_next > t_final:
            t_next = t_final
        land = False
        if t + h >= t_next - 1e-12 * max(1.0, t_next):
            h = t_next - t
            land = True
        if h < 1e-13 * max(1.0, abs(t)) or steps >= max_steps:
            info[1] = t
            info[2] = -1.0
            return STEP_COLLAPSE if steps < max_steps else MAX_STEPS
        for s in range(1, 7):
            for j in range(m):
                acc = 0.0
                for r in range(s):
                    acc += _A[s, r] * kst[r, j]
                xs[j] = x[j] + h * acc
            if s == 6:
                for j in range(m):
                    xn[j] = xs[j]
            st = closed_rhs(xs, t + _C[s] * h, kst[s], Pp, gp, code, K, opt, Pm, gm, rcode, rp,
                            rt, tlim, U, uopt, dsin, ws, wc, vec, zb, cs)
            if st != OK:
                break
        err = 0.0
        if st == OK:
            for j in range(m):
                e = 0.0
                for r in range(7):
                    e += _E[r] * kst[r, j]
                sc = atol + rtol * max(abs(x[j]), abs(xn[j]))
                err += (h * e / sc) ** 2
            err = np.sqrt(err / m)
        if st != OK or not np.isfinite(err):
            bad = _finite(xs, m)
            if h < 1e-10 * max(1.0, abs(t)):
                info[1] = t
                info[2] = float(bad)
                return NONFINITE if bad >= 0 else st
            h *= 0.1
            continue
        if err <= 1.0:
            t = t_next if land else t + h
            for j in range(m):
                x[j] = xn[j]
                kst[0, j] = kst[6, j]
            steps += 1
            if land:
                # the controller output at the recorded state
                closed_rhs(x, t, kst[0], Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, U,
                           uopt, dsin, ws, wc, vec, zb, cs)
                _record(i_out, t, x, n, vec, out_t, out_x, out_tau, out_ref, Pp, uopt, ws)
                i_out += 1
                info[0] = float(i_out)
            fac = 5.0 if err == 0.0 else min(5.0, 0.9 * err ** -0.2)
        else:
            fac = max(0.2, 0.9 * err ** -0.2)
        h = min(h * fac, h_max)
    info[3] = float(steps)
    return OK


@_step
def rk4_scenario(Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, U, uopt, dsin, x0,
                 t_final, dt_out, control_dt, substeps, record, out_t, out_x, out_tau, out_ref,
                 acc, info, ws, wc, vec, zb, kst, x, xs, xn, cs):
    """Digital control: the controller runs every ``control_dt`` with zero-order hold
    on measured (possibly noisy) states; the plant is integrated by ``substeps``
    classical RK4 steps per tick.

    The PID integral is updated once per tick (forward Euler). ``dt_out`` must be
    a whole number of ticks. With ``record`` the outputs are written to the
    ``out_*`` arrays; the metric sums (:func:`_accumulate`) are always kept in
    ``acc``. Returns a status code; ``info`` as in :func:`run_rk45`.
    """
    n = Pp.shape[1]
    m = x0.shape[0]
    for j in range(m):
        x[j] = x0[j]
    for j in range(acc.shape[0]):
        acc[j] = 0.0
    noisy = False
    for j in range(n):
        if U[6, j] > 0.0 or U[7, j] > 0.0:
            noisy = True
    if noisy:
        np.random.seed(int(uopt[3]))
    ticks = int(round(t_final / control_dt))
    per_out = int(round(dt_out / control_dt))
    h = control_dt / substeps
    z = x[2 * n:m]
    qm = vec[8]
    qdm = vec[9]
    cs0 = cs[0:2]
    for tick in range(ticks + 1):
        t = tick * control_dt
        for j in range(n):
            qm[j] = x[j]
            qdm[j] = x[n + j]
        if noisy:
            for j in range(n):
                qm[j] += U[6, j] * np.random.standard_normal()
                qdm[j] += U[7, j] * np.random.standard_normal()
        if not reference(rcode, rp, rt, Pm, t, vec[0], vec[1], vec[2]):
            info[1] = t
            return SINGULAR
        angles_cs(qm, n, cs0)
        control(code, K, opt, Pm, gm, qm, qdm, cs0, vec[0], vec[1], vec[2], z, tlim, vec[3],
                zb, wc, vec[5])
        if tick % per_out == 0:
            i_out = tick // per_out
            _accumulate(i_out, t, x, vec, Pp, Pm, rcode, rp, ws, wc, acc, dt_out)
            if record:
                _record(i_out, t, x, n, vec, out_t, out_x, out_tau, out_ref, Pp, uopt, ws)
            info[0] = float(i_out + 1)
        if tick == ticks:
            break
        for j in range(m - 2 * n):
            z[j] += control_dt * zb[j]
        for sub in range(substeps):
            # cs0 holds the angles of the measured state: x's unless noisy, at the tick
            ok = rk4_plant_step(Pp, gp, U, uopt, dsin, t, h, x, vec[3], kst, xs, cs, ws, vec[6],
                                vec[7], sub == 0 and not noisy)
            t += h
            bad = _finite(x, m)
            if not ok or bad >= 0:
                info[1] = t
                info[2] = float(bad)
                return NONFINITE if bad >= 0 else SINGULAR
    info[3] = float(ticks * substeps)
    return OK


@nb.njit(cache=True, nogil=True, parallel=True)
def rk4_batch(Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, U, uopt, dsin, x0, t_final,
              dt_out, control_dt, substeps, record, out_t, out_x, out_tau, out_ref, acc, info,
              status):
    """:func:`rk4_scenario` for B scenarios in parallel (arrays stacked on axis 0).

    Each scenario seeds its own random state, so its numbers do not depend on
    the batch or the thread that runs it. With ``record`` False the ``out_*``
    arrays may have a leading dimension of 1 (unused).
    """
    B = x0.shape[0]
    rec = 1 if record else 0
    n = Pp.shape[2]
    for b in nb.prange(B):
        r = b * rec  # the row of the trajectory outputs (all 0 when not recording)
        ws, wc, vec, zb, kst, x, xs, xn, cs = alloc(n)
        status[b] = rk4_scenario(Pp[b], gp[b], code[b], K[b], opt[b], Pm[b], gm[b], rcode[b],
                                 rp[b], rt[b], tlim[b], U[b], uopt[b], dsin[b], x0[b], t_final,
                                 dt_out, control_dt, substeps, rec == 1, out_t[r], out_x[r],
                                 out_tau[r], out_ref[r], acc[b], info[b], ws, wc, vec, zb,
                                 kst, x, xs, xn, cs)
