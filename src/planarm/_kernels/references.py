"""Compiled references: the desired joint motion q_r, qd_r, qdd_r at time t. Private.

One kernel per kind of reference: ``kind_at(rp, rt, P, t, qr, qdr, qddr) -> bool``
at one time (False where it is undefined: a target out of reach), and ``kind``, the
first-class function of the signature :data:`.fn.REF`,
``ref(rp, rt, P, i0, dt, out) -> int``, the same at the times ``(i0 + i) dt`` into
``out[i] = (q_r, qd_r, qdd_r)`` (k, 3, n), returning the first undefined ``i`` or
-1 (one time: ``i0 = t``, ``dt = 1``). ``P`` is the arm the reference is solved for (the
controller's model); ``rp`` the reference's parameters, ``rt`` its table. The
classes in :mod:`planarm.reference` and :mod:`planarm.trajectories` pack them and
name their kernel.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .fn import REF, Fn

_step = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)
_inline = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False, inline="always")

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
    follows (x, y, phi) with the given first and second derivatives (:func:`_task3`
    with the lengths of ``P`` and the cosine and sine of ``phi``)."""
    return _task3(P[0, 0], P[0, 1], P[0, 2], np.cos(phi), np.sin(phi), x, y, phi, vx, vy,
                  vphi, ax, ay, aphi, elbow, q, qd, qdd)


@_inline
def _task3(a1, a2, a3, cp, sp, x, y, phi, vx, vy, vphi, ax, ay, aphi, elbow, q, qd, qdd):
    """:func:`task3` of the arm of link lengths ``a1, a2, a3``, given ``cp, sp`` the
    cosine and sine of ``phi`` (inlined: a circle's block evaluates them once).

    The wrist centre ``w = p - a3 u(phi)`` moves with ``w' = p' - a3 phi' u_perp`` and
    ``w'' = p'' - a3 phi'' u_perp + a3 phi'^2 u``; the 2-link wrist Jacobian ``Jw``
    (det ``a1 a2 sin q2``) gives ``qd_12`` and ``qdd_12``, and
    ``q_3 = phi - q_1 - q_2`` (likewise for the rates). Equivalent to ``J^-1 xd`` and
    ``J^-1 (xdd - Jdot qd)`` with the full 3x3 Jacobian away from singularities;
    damped least squares near them (:func:`_solve_wrist`). False when unreachable.
    """
    ok, s1, c1, c2 = _task3_rates(a1, a2, a3, cp, sp, x, y, vx, vy, vphi, ax, ay, aphi, elbow,
                                  qd, qdd)
    if ok != UNREACHABLE:
        _task3_angles(s1, c1, c2, phi, elbow, q)
    return ok == SOLVED


# what _task3_rates found
UNREACHABLE, SINGULAR, SOLVED = range(3)


@_inline
def _task3_rates(a1, a2, a3, cp, sp, x, y, vx, vy, vphi, ax, ay, aphi, elbow, qd, qdd):
    """:func:`_task3` but the angles: ``(status, s1, c1, c2)``, the cosine and sine of
    ``q_1`` and the cosine of ``q_2`` (for :func:`_task3_angles`), and ``qd, qdd``
    written where the status is ``SOLVED`` (``UNREACHABLE``: the point is out of reach;
    ``SINGULAR``: a wrist system has no solution)."""
    xw = x - a3 * cp
    yw = y - a3 * sp
    vwx = vx + a3 * vphi * sp
    vwy = vy - a3 * vphi * cp
    awx = ax + a3 * aphi * sp + a3 * vphi * vphi * cp
    awy = ay - a3 * aphi * cp + a3 * vphi * vphi * sp
    r2 = xw * xw + yw * yw
    c2 = (r2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    if abs(c2) > 1.0 + 1e-9 or r2 == 0.0:
        return UNREACHABLE, 0.0, 0.0, 0.0
    c2 = min(1.0, max(-1.0, c2))
    s2 = elbow * np.sqrt(max(0.0, 1.0 - c2 * c2))
    # q1 = atan2(yw, xw) - atan2(a2 s2, a1 + a2 c2), by the angle-difference identities
    u = a1 + a2 * c2
    w_ = a2 * s2
    c1 = (xw * u + yw * w_) / r2
    s1 = (yw * u - xw * w_) / r2
    c12 = (xw - a1 * c1) / a2
    s12 = (yw - a1 * s1) / a2
    det = a1 * a2 * s2
    j11 = -a1 * s1 - a2 * s12
    j12 = -a2 * s12
    j21 = a1 * c1 + a2 * c12
    j22 = a2 * c12
    if not _solve_wrist(j11, j12, j21, j22, vwx, vwy, det, a1 * a2, qd):
        return SINGULAR, s1, c1, c2
    qd[2] = vphi - (qd[0] + qd[1])
    w1 = qd[0]
    w12 = qd[0] + qd[1]
    bx = awx + a1 * c1 * w1 * w1 + a2 * c12 * w12 * w12
    by = awy + a1 * s1 * w1 * w1 + a2 * s12 * w12 * w12
    if not _solve_wrist(j11, j12, j21, j22, bx, by, det, a1 * a2, qdd):
        return SINGULAR, s1, c1, c2
    qdd[2] = aphi - (qdd[0] + qdd[1])
    return SOLVED, s1, c1, c2


@_inline
def _task3_angles(s1, c1, c2, phi, elbow, q):
    """The joint angles ``q`` of :func:`_task3` from :func:`_task3_rates`'s values."""
    q[0] = np.arctan2(s1, c1)
    q[1] = elbow * np.arccos(c2)
    q[2] = phi - q[0] - q[1]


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


@_inline
def setpoint_at(rp, rt, P, t, qr, qdr, qddr):
    """A constant joint set point ``rp`` (n,)."""
    n = qr.shape[0]
    for i in range(n):
        qr[i] = rp[i]
        qdr[i] = 0.0
        qddr[i] = 0.0
    return True


@_inline
def circle_at(rp, rt, P, t, qr, qdr, qddr):
    """A circle of the end effector at constant orientation, solved by :func:`task3`.
    ``rp``: cx, cy, radius, omega, phi, elbow (+-1), phase."""
    r = rp[2]
    om = rp[3]
    ang = om * t + rp[6]
    ca = np.cos(ang)
    sa = np.sin(ang)
    return task3(P, rp[0] + r * ca, rp[1] + r * sa, rp[4], -r * om * sa, r * om * ca, 0.0,
                 -r * om * om * ca, -r * om * om * sa, 0.0, rp[5], qr, qdr, qddr)


@_inline
def spline_at(rp, rt, P, t, qr, qdr, qddr):
    """Joint-space piecewise polynomials (table ``rt``); ``rp[0]`` coefficients per piece."""
    _ppoly(rt, int(rp[0]), t, qr.shape[0], qr, qdr, qddr)
    return True


@_inline
def task_poly_at(rp, rt, P, t, qr, qdr, qddr):
    """Task-space piecewise polynomials of (x, y, phi) solved by :func:`task3`;
    ``rp[0]`` coefficients per piece, ``rp[1]`` the elbow."""
    _ppoly(rt, int(rp[0]), t, 3, qr, qdr, qddr)   # use the outputs as scratch first
    x, y, ph = qr[0], qr[1], qr[2]
    vx, vy, vp = qdr[0], qdr[1], qdr[2]
    ax, ay, ap = qddr[0], qddr[1], qddr[2]
    return task3(P, x, y, ph, vx, vy, vp, ax, ay, ap, rp[1], qr, qdr, qddr)


@_inline
def lissajous_at(rp, rt, P, t, qr, qdr, qddr):
    """A Lissajous figure of the end effector solved by :func:`task3`.
    ``rp``: cx, cy, ax, ay, wx, wy, px, py, phi, elbow."""
    sx = np.sin(rp[4] * t + rp[6])
    cx_ = np.cos(rp[4] * t + rp[6])
    sy = np.sin(rp[5] * t + rp[7])
    cy_ = np.cos(rp[5] * t + rp[7])
    return task3(P, rp[0] + rp[2] * sx, rp[1] + rp[3] * sy, rp[8],
                 rp[2] * rp[4] * cx_, rp[3] * rp[5] * cy_, 0.0,
                 -rp[2] * rp[4] ** 2 * sx, -rp[3] * rp[5] ** 2 * sy, 0.0, rp[9],
                 qr, qdr, qddr)



# -- the first-class kernels: a block of times per call ------------------------------------
# (one call per block: a call by address costs as much as a circle's evaluation, and the
# digital-control loop asks for the reference at every tick of a known grid)
@_step
def setpoint(rp, rt, P, i0, dt, out):
    """:func:`setpoint_at` at the times ``(i0 + i) dt`` into ``out[i]`` (k, 3, n)."""
    for i in range(out.shape[0]):
        setpoint_at(rp, rt, P, (i0 + i) * dt, out[i, 0], out[i, 1], out[i, 2])
    return -1


@_step
def circle(rp, rt, P, i0, dt, out):
    """:func:`circle_at` at the times ``(i0 + i) dt``; the first undefined ``i`` or -1.

    The same arithmetic, with what is constant along the circle (its parameters, the
    arm's lengths, the orientation's cosine and sine) read and evaluated once per
    block: a third of the reference's cost per tick. In two passes, the rates of
    every time (their values for the angles held in ``out[i, 0]``), then the angles
    (``atan2``, ``acos``): each pass's times are independent and short enough for the
    processor to overlap, a tenth less time per tick than one pass."""
    cx = rp[0]
    cy = rp[1]
    r = rp[2]
    om = rp[3]
    phi = rp[4]
    elbow = rp[5]
    phase = rp[6]
    a1 = P[0, 0]
    a2 = P[0, 1]
    a3 = P[0, 2]
    cp = np.cos(phi)
    sp = np.sin(phi)
    done = out.shape[0]
    bad = -1
    for i in range(done):
        ang = om * ((i0 + i) * dt) + phase
        ca = np.cos(ang)
        sa = np.sin(ang)
        ok, s1, c1, c2 = _task3_rates(a1, a2, a3, cp, sp, cx + r * ca, cy + r * sa,
                                      -r * om * sa, r * om * ca, 0.0, -r * om * om * ca,
                                      -r * om * om * sa, 0.0, elbow, out[i, 1], out[i, 2])
        if ok != SOLVED:   # as _task3 leaves it
            if ok == SINGULAR:
                _task3_angles(s1, c1, c2, phi, elbow, out[i, 0])
            bad = i
            done = i
            break
        q = out[i, 0]
        q[0] = s1
        q[1] = c1
        q[2] = c2
    for i in range(done):
        q = out[i, 0]
        _task3_angles(q[0], q[1], q[2], phi, elbow, q)
    return bad


@_step
def spline(rp, rt, P, i0, dt, out):
    """:func:`spline_at` at the times ``(i0 + i) dt``."""
    for i in range(out.shape[0]):
        spline_at(rp, rt, P, (i0 + i) * dt, out[i, 0], out[i, 1], out[i, 2])
    return -1


@_step
def task_poly(rp, rt, P, i0, dt, out):
    """:func:`task_poly_at` at the times ``(i0 + i) dt``; the first undefined ``i`` or -1."""
    for i in range(out.shape[0]):
        if not task_poly_at(rp, rt, P, (i0 + i) * dt, out[i, 0], out[i, 1], out[i, 2]):
            return i
    return -1


@_step
def lissajous(rp, rt, P, i0, dt, out):
    """:func:`lissajous_at` at the times ``(i0 + i) dt``; the first undefined ``i`` or -1."""
    for i in range(out.shape[0]):
        if not lissajous_at(rp, rt, P, (i0 + i) * dt, out[i, 0], out[i, 1], out[i, 2]):
            return i
    return -1


@nb.njit(cache=True, nogil=True, boundscheck=False)
def evaluate(ref, rp, rt, P, t, out):
    """The reference ``ref`` (a first-class REF function) at the times ``t`` (N,) into
    ``out`` (N, 3, n). Returns the index of the first time where it is undefined, or -1."""
    for i in range(t.shape[0]):
        if ref(rp, rt, P, t[i], 1.0, out[i:i + 1]) >= 0:
            return i
    return -1


#: the kernels as first-class functions (what the Reference classes name)
SETPOINT = Fn(setpoint, REF, "the set-point reference")
CIRCLE = Fn(circle, REF, "the circle reference")
SPLINE = Fn(spline, REF, "the joint-spline reference")
TASK_POLY = Fn(task_poly, REF, "the task-space path reference")
LISSAJOUS = Fn(lissajous, REF, "the figure-eight reference")
