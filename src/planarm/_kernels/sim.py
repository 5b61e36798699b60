"""Compiled closed-loop simulation: references, control laws, integrators. Private.

The public side is :func:`planarm.simulate` (validation, packing, the Result);
the control laws are documented, as formulas, on the classes in
:mod:`planarm.controllers`, which name the integer codes used here.

Packed arguments (all float64 unless said):

* plant ``Pp (4, n), gp``; the controller's model ``Pm (4, n), gm``;
* controller ``code`` (int), gains ``K (5, n)`` with rows kp, kd, ki, lam, ks,
  options ``opt (4,)``: eps, switching (0 sat, 1 sign, 2 tanh), integral limit;
* reference ``rcode`` (int), parameters ``rp (m,)``, table ``rt (r, c)``;
* torque limits ``tlim (n,)`` (``inf`` where none).

The integrator state is ``x = [q, qd, z]``, ``z`` the PID integral (zero
derivative for the other controllers).
"""

from __future__ import annotations

import numpy as np

from . import planar as k
from .planar import _jit

# controller codes
OPEN, PD, CTC, GRAVITY, IMPEDANCE, SMC, PDG, PID = range(8)
# reference codes
SETPOINT, CIRCLE, SPLINE = range(3)
# switching functions of sliding mode
SW_SAT, SW_SIGN, SW_TANH = range(3)
# status codes
OK, NONFINITE, STEP_COLLAPSE, SINGULAR, MAX_STEPS = range(5)


# -- references -----------------------------------------------------------------------
@_jit
def solve_general(A, b, x):
    """Solve A x = b (n, n) by Gaussian elimination with partial pivoting, in place.

    Returns False when A is singular."""
    n = b.shape[0]
    for i in range(n):
        x[i] = b[i]
    for c in range(n):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                p = r
        if big == 0.0:
            return False
        if p != c:
            for j in range(n):
                tmp = A[c, j]
                A[c, j] = A[p, j]
                A[p, j] = tmp
            tmp = x[c]
            x[c] = x[p]
            x[p] = tmp
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            if f != 0.0:
                for j in range(c, n):
                    A[r, j] -= f * A[c, j]
                x[r] -= f * x[c]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= A[i, j] * x[j]
        x[i] = s / A[i, i]
    return True


@_jit
def ik3(P, x, y, phi, elbow, q):
    """Analytic 3-link IK (wrist centre); ``elbow`` +1 gives q2 >= 0. False if unreachable."""
    a1 = P[0, 0]
    a2 = P[0, 1]
    a3 = P[0, 2]
    xw = x - a3 * np.cos(phi)
    yw = y - a3 * np.sin(phi)
    c2 = (xw * xw + yw * yw - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    if abs(c2) > 1.0 + 1e-9:
        return False
    c2 = min(1.0, max(-1.0, c2))
    q2 = elbow * np.arccos(c2)
    q1 = np.arctan2(yw, xw) - np.arctan2(a2 * np.sin(q2), a1 + a2 * np.cos(q2))
    q[0] = q1
    q[1] = q2
    q[2] = phi - q1 - q2
    return True


@_jit
def reference(rcode, rp, rt, P, t, qr, qdr, qddr, w, J, Jd, v):
    """Desired q, qd, qdd at time t into qr, qdr, qddr. Returns False if not defined.

    ``P`` is the arm the reference is solved for (the controller's model);
    ``J, Jd`` (3, 3) and ``v`` (3,) are scratch for the circle.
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
        cx = rp[0]
        cy = rp[1]
        r = rp[2]
        om = rp[3]
        phi = rp[4]
        ang = om * t + rp[6]
        ca = np.cos(ang)
        sa = np.sin(ang)
        if not ik3(P, cx + r * ca, cy + r * sa, phi, rp[5], qr):
            return False
        k.jacobian(P, qr, J, w)
        v[0] = -r * om * sa
        v[1] = r * om * ca
        v[2] = 0.0
        if not solve_general(J, v, qdr):
            return False
        k.jacobian(P, qr, J, w)
        k.jacobian_dot(P, qr, qdr, Jd, w)
        ax = -r * om * om * ca
        ay = -r * om * om * sa
        v[0] = ax - (Jd[0, 0] * qdr[0] + Jd[0, 1] * qdr[1] + Jd[0, 2] * qdr[2])
        v[1] = ay - (Jd[1, 0] * qdr[0] + Jd[1, 1] * qdr[1] + Jd[1, 2] * qdr[2])
        v[2] = 0.0
        return solve_general(J, v, qddr)
    if rcode == SPLINE:
        # rt rows: breaks t_0..t_m (column 0), then for each interval i and joint j the
        # cubic coefficients c0..c3 of (t - t_i) in rt[i, 1 + 4 j + p]; clamped outside.
        m = rt.shape[0] - 1
        if t <= rt[0, 0]:
            i = 0
            s = 0.0
            hold = True
        elif t >= rt[m, 0]:
            i = m - 1
            s = rt[m, 0] - rt[m - 1, 0]
            hold = True
        else:
            lo = 0
            hi = m
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if rt[mid, 0] <= t:
                    lo = mid
                else:
                    hi = mid
            i = lo
            s = t - rt[i, 0]
            hold = False
        for j in range(n):
            c0 = rt[i, 1 + 4 * j]
            c1 = rt[i, 2 + 4 * j]
            c2 = rt[i, 3 + 4 * j]
            c3 = rt[i, 4 + 4 * j]
            qr[j] = c0 + s * (c1 + s * (c2 + s * c3))
            if hold:
                qdr[j] = 0.0
                qddr[j] = 0.0
            else:
                qdr[j] = c1 + s * (2.0 * c2 + 3.0 * s * c3)
                qddr[j] = 2.0 * c2 + 6.0 * s * c3
        return True
    return False


# -- control laws ------------------------------------------------------------------------
@_jit
def switch(kind, x):
    if kind == SW_SIGN:
        return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)
    if kind == SW_TANH:
        return np.tanh(x)
    return min(1.0, max(-1.0, x))


@_jit
def control(code, K, opt, Pm, gm, q, qd, qr, qdr, qddr, z, tlim, tau, zd, w, a):
    """Joint torques ``tau`` and the PID integral's derivative ``zd``.

    ``w`` is the controller's workspace, ``a`` (n,) scratch. The formulas are
    on the controller classes in :mod:`planarm.controllers`.
    """
    n = q.shape[0]
    for i in range(n):
        zd[i] = 0.0
    if code == OPEN:
        for i in range(n):
            tau[i] = 0.0
    elif code == PD or code == PDG:
        for i in range(n):
            tau[i] = K[0, i] * (qr[i] - q[i]) + K[1, i] * (qdr[i] - qd[i])
        if code == PDG:
            k.gravity(Pm, gm, q, a, w)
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
        k.gravity(Pm, gm, q, tau, w)
    elif code == CTC or code == IMPEDANCE:
        # tau = M(q) (qdd_r + kd (qd_r - qd) + kp (q_r - q)) + C(q, qd) qd + G(q)
        for i in range(n):
            a[i] = qddr[i] + K[1, i] * (qdr[i] - qd[i]) + K[0, i] * (qr[i] - q[i])
        k.rnea(Pm, gm, q, qd, a, tau, w)
    elif code == SMC:
        # s = (qd - qd_r) + lam (q - q_r); tau = M (qdd_r - lam (qd - qd_r) - ks f(s/eps)) + C qd + G
        eps = opt[0]
        kind = int(opt[1])
        for i in range(n):
            ed = qd[i] - qdr[i]
            s = ed + K[3, i] * (q[i] - qr[i])
            a[i] = qddr[i] - K[3, i] * ed - K[4, i] * switch(kind, s / eps)
        k.rnea(Pm, gm, q, qd, a, tau, w)
    for i in range(n):
        if tau[i] > tlim[i]:
            tau[i] = tlim[i]
        elif tau[i] < -tlim[i]:
            tau[i] = -tlim[i]


# -- the closed loop ---------------------------------------------------------------------
@_jit
def _alloc(n):
    ws = np.empty((k.MROW + n, n + 1))   # plant
    wc = np.empty((k.MROW + n, n + 1))   # controller
    wr = np.empty((k.MROW + 3, 4))       # reference (3-link IK)
    vec = np.empty((12, n))              # qr, qdr, qddr, tau, zd, a, qdd, tmp...
    J = np.empty((3, 3))
    Jd = np.empty((3, 3))
    v3 = np.empty(3)
    return ws, wc, wr, vec, J, Jd, v3


@_jit
def rhs(x, t, xdot, Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim,
        ws, wc, wr, vec, J, Jd, v3, continuous):
    """State derivative of the closed loop; ``vec[3]`` keeps the torque applied.

    Returns a status code. ``continuous`` False means the torque in ``vec[3]``
    is held (digital control) and the controller is not evaluated here.
    """
    n = Pp.shape[1]
    q = x[:n]
    qd = x[n:2 * n]
    z = x[2 * n:]
    qr = vec[0]
    qdr = vec[1]
    qddr = vec[2]
    tau = vec[3]
    zd = vec[4]
    if continuous:
        if not reference(rcode, rp, rt, Pm, t, qr, qdr, qddr, wr, J, Jd, v3):
            return SINGULAR
        control(code, K, opt, Pm, gm, q, qd, qr, qdr, qddr, z, tlim, tau, zd, wc, vec[5])
    else:
        for i in range(n):
            zd[i] = 0.0
    qdd = vec[6]
    if not k.forward_dynamics(Pp, gp, q, qd, tau, qdd, ws):
        return SINGULAR
    for i in range(n):
        xdot[i] = qd[i]
        xdot[n + i] = qdd[i]
        xdot[2 * n + i] = zd[i]
    return OK


@_jit
def _record(i, t, x, n, vec, out_t, out_x, out_tau, out_ref):
    out_t[i] = t
    for j in range(3 * n):
        out_x[i, j] = x[j]
    for j in range(n):
        out_tau[i, j] = vec[3, j]
        out_ref[i, j] = vec[0, j]
        out_ref[i, n + j] = vec[1, j]


@_jit
def _finite(x):
    for j in range(x.shape[0]):
        if not np.isfinite(x[j]):
            return j
    return -1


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


@_jit
def run_rk45(Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, x0, t_final, dt_out,
             rtol, atol, h_max, max_steps, out_t, out_x, out_tau, out_ref, info):
    """Adaptive Dormand-Prince 5(4); steps are shortened to land on each output time.

    The controller is evaluated at every stage (continuous time, as in Simulink).
    ``info`` (4,) receives: number of outputs written, failure time, failing
    state index, accepted steps. Returns a status code.
    """
    n = Pp.shape[1]
    m = 3 * n
    ws, wc, wr, vec, J, Jd, v3 = _alloc(n)
    kst = np.empty((7, m))
    x = x0.copy()
    xs = np.empty(m)
    xn = np.empty(m)
    n_out = out_t.shape[0]
    t = 0.0
    st = rhs(x, t, kst[0], Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim,
             ws, wc, wr, vec, J, Jd, v3, True)
    _record(0, t, x, n, vec, out_t, out_x, out_tau, out_ref)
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
    i_out = 1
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
            st = rhs(xs, t + _C[s] * h, kst[s], Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt,
                     tlim, ws, wc, wr, vec, J, Jd, v3, True)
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
            bad = _finite(xs)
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
                rhs(x, t, kst[0], Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim,
                    ws, wc, wr, vec, J, Jd, v3, True)
                _record(i_out, t, x, n, vec, out_t, out_x, out_tau, out_ref)
                i_out += 1
                info[0] = float(i_out)
            fac = 5.0 if err == 0.0 else min(5.0, 0.9 * err ** -0.2)
        else:
            fac = max(0.2, 0.9 * err ** -0.2)
        h = min(h * fac, h_max)
    info[3] = float(steps)
    return OK


@_jit
def run_rk4(Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim, x0, t_final, dt_out,
            control_dt, substeps, out_t, out_x, out_tau, out_ref, info):
    """Digital control: the controller runs every ``control_dt`` with zero-order hold;
    the plant is integrated by ``substeps`` classical RK4 steps per tick.

    The PID integral is updated once per tick (forward Euler). ``dt_out`` must be a
    whole number of ticks. Returns a status code; ``info`` as in :func:`run_rk45`.
    """
    n = Pp.shape[1]
    m = 3 * n
    ws, wc, wr, vec, J, Jd, v3 = _alloc(n)
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    xs = np.empty(m)
    x = x0.copy()
    n_out = out_t.shape[0]
    ticks = int(round(t_final / control_dt))
    per_out = int(round(dt_out / control_dt))
    h = control_dt / substeps
    z = x[2 * n:]
    for tick in range(ticks + 1):
        t = tick * control_dt
        q = x[:n]
        qd = x[n:2 * n]
        if not reference(rcode, rp, rt, Pm, t, vec[0], vec[1], vec[2], wr, J, Jd, v3):
            info[1] = t
            return SINGULAR
        control(code, K, opt, Pm, gm, q, qd, vec[0], vec[1], vec[2], z, tlim, vec[3], vec[4],
                wc, vec[5])
        if tick % per_out == 0:
            i_out = tick // per_out
            if i_out < n_out:
                _record(i_out, t, x, n, vec, out_t, out_x, out_tau, out_ref)
                info[0] = float(i_out + 1)
        if tick == ticks:
            break
        for j in range(n):
            z[j] += control_dt * vec[4, j]
        for _ in range(substeps):
            st = rhs(x, t, k1, Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim,
                     ws, wc, wr, vec, J, Jd, v3, False)
            for j in range(m):
                xs[j] = x[j] + 0.5 * h * k1[j]
            st |= rhs(xs, t, k2, Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim,
                      ws, wc, wr, vec, J, Jd, v3, False)
            for j in range(m):
                xs[j] = x[j] + 0.5 * h * k2[j]
            st |= rhs(xs, t, k3, Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim,
                      ws, wc, wr, vec, J, Jd, v3, False)
            for j in range(m):
                xs[j] = x[j] + h * k3[j]
            st |= rhs(xs, t, k4, Pp, gp, code, K, opt, Pm, gm, rcode, rp, rt, tlim,
                      ws, wc, wr, vec, J, Jd, v3, False)
            for j in range(2 * n):
                x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            t += h
            bad = _finite(x)
            if st != OK or bad >= 0:
                info[1] = t
                info[2] = float(bad)
                return NONFINITE if bad >= 0 else st
    info[3] = float(ticks * substeps)
    return OK
