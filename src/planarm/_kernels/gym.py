"""Compiled stepping of many Gymnasium environments in one call. Private.

One environment step is one control tick: the action (a torque, clipped to the
torque limits) is held while the plant advances ``substeps`` classical RK4 steps
of ``q, qd`` under it, with the plant's friction and disturbances
(:func:`planarm._kernels.sim.applied_torque`) and its joint stops
(:func:`planarm._kernels.sim.stop_torque`). For three links that is the
digital-control loop's own step (:func:`planarm._kernels.sim._rk4_step_3`, the
closed form on values): bit for bit ``planarm.simulate(method="rk4")``'s plant; for
other link counts, the general stages with the forward dynamics
(:func:`planarm._kernels.planar.forward_dynamics_cs`: the closed forms for 2-4
links), each stage's cosines and sines rotated from the step's
(:func:`planarm._kernels.sim._rotate_angles`), as in the digital-control loop.
It takes plain arrays (no first-class functions): a call from Python costs a few
microseconds, which is what a single environment's step is bound by; :func:`tick`
is a whole environment step (plant, rewards, observations) in one call. The public
side is :mod:`planarm.gym`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import planar as k
from . import sim as ks

__all__ = ["step_many", "tick", "work"]


def work(n: int):
    """Workspace of :func:`step_many` for n links: ws, kst, xs, cs, buf, tau, tstop."""
    return (np.empty((k.MROW + n, n + 1)), np.empty((4, 2 * n)), np.empty(2 * n),
            np.empty((4, n)), np.empty(n), np.empty(n), np.empty(n))


@nb.njit(cache=True, nogil=True, boundscheck=False)
def _rhs(P, g, U, uopt, dsin, t, xs, tau, out, ws, cs, buf):
    """Derivative ``out`` of ``xs = [q, qd]`` under ``tau``; ``cs`` (2, n) holds the
    cosines and sines of the absolute angles of ``xs``'s q."""
    n = tau.shape[0]
    qd = xs[n:2 * n]
    torque = tau
    if uopt[0] != 0.0:
        ks.applied_torque(U, uopt, dsin, t, qd, tau, buf)
        torque = buf
    for i in range(n):
        out[i] = qd[i]
    return k.forward_dynamics_cs(P, g, cs, qd, torque, out[n:2 * n], ws)


@nb.njit(cache=True, nogil=True, boundscheck=False)
def step_many(P, g, U, uopt, dsin, tlim, js, has_stops, X, A, t, h, substeps, ok, ws, kst, xs,
              cs, buf, tau, tstop):
    """Advance every row of ``X`` (B, 2n) = [q, qd] by one control tick under the
    torques ``A`` (B, n), clipped to ``tlim`` (written back into ``A``); ``t``
    (B,) the environments' times [s], ``h`` the RK4 step; ``js`` (4, n) the joint
    stops (:func:`planarm._kernels.sim.stop_torque`), applied when ``has_stops``:
    three links by the digital-control loop's step (module docstring), other counts
    with the stops' torques at each stage's state added to the action (then friction
    and disturbances: :func:`planarm._kernels.sim.plant_accel`'s sum, rounded in
    another order). ``ok[b]`` is False where the mass matrix became singular or the
    state stopped being finite."""
    B = X.shape[0]
    n = A.shape[1]
    m = 2 * n
    for b in range(B):
        for i in range(n):
            a = A[b, i]
            lim = tlim[i]
            if a > lim:
                a = lim
            elif a < -lim:
                a = -lim
            A[b, i] = a
            tau[i] = a
        x = X[b]
        good = True
        tb = t[b]
        if n == 3:   # the digital-control loop's own three-link step (on values)
            extra = uopt[0] != 0.0
            for _ in range(substeps):
                good &= ks._rk4_step_3(P, g, extra, has_stops, ks.applied_torque, U, uopt,
                                       dsin, ks.stop_torque, js, tb, h, x, tau, xs, cs, buf,
                                       False)
                tb += h
        else:   # the stages of q, qd in arrays, for any number of links
            for _ in range(substeps):
                ks.angles_cs(x, n, cs[0:2])
                for stage in range(4):
                    c = 0.0 if stage == 0 else (h if stage == 3 else 0.5 * h)
                    for j in range(m):
                        xs[j] = x[j] if stage == 0 else x[j] + c * kst[stage - 1, j]
                    if stage > 0:   # the stage's angles rotated from the step's, as sim does
                        ks._rotate_angles(n, cs[0:2], kst[stage - 1, :n], c, cs[2:4])
                    ts = tau
                    if has_stops:   # the stops' torques at the stage's state, added to tau
                        for j in range(n):
                            tstop[j] = tau[j]
                        ks.stop_torque(js, xs[:n], xs[n:], tstop)
                        ts = tstop
                    good &= _rhs(P, g, U, uopt, dsin, tb + c, xs, ts, kst[stage], ws,
                                 cs[0:2] if stage == 0 else cs[2:4], buf)
                for j in range(m):
                    x[j] += h / 6.0 * (kst[0, j] + 2.0 * kst[1, j] + 2.0 * kst[2, j] + kst[3, j])
                tb += h
        for j in range(m):
            if not np.isfinite(x[j]):
                good = False
        ok[b] = good


REACH, TRACK = 0, 1


@nb.njit(cache=True, nogil=True, boundscheck=False)
def _tip(L, q, n):
    th = 0.0
    px = 0.0
    py = 0.0
    for j in range(n):
        th += q[j]
        px += L[j] * np.cos(th)
        py += L[j] * np.sin(th)
    return px, py


@nb.njit(cache=True, nogil=True, boundscheck=False)
def observe_many(task, L, X, NQ, NQD, target, kk, qr, qdr, pr, rows, obs):
    """Observations ``obs[i]`` of the environments ``rows[i]`` (module doc of
    planarm.gym): the states X (B, 2n) with the noise NQ, NQD (B, n) added, at the
    step counts kk (B,) (clipped to the reference's table)."""
    n = NQ.shape[1]
    last = qr.shape[0] - 1
    for i in range(rows.shape[0]):
        b = rows[i]
        o = obs[i]
        for j in range(n):
            q = X[b, j] + NQ[b, j]
            qd = X[b, n + j] + NQD[b, j]
            o[j] = np.cos(q)
            o[n + j] = np.sin(q)
            o[2 * n + j] = qd
        th = 0.0
        px = 0.0
        py = 0.0
        for j in range(n):
            th += X[b, j] + NQ[b, j]
            px += L[j] * np.cos(th)
            py += L[j] * np.sin(th)
        if task == REACH:
            o[3 * n] = px - target[b, 0]
            o[3 * n + 1] = py - target[b, 1]
            o[3 * n + 2] = target[b, 0]
            o[3 * n + 3] = target[b, 1]
        else:
            r = min(kk[b], last)
            for j in range(n):
                o[3 * n + j] = qr[r, j] - (X[b, j] + NQ[b, j])
                o[4 * n + j] = qdr[r, j] - (X[b, n + j] + NQD[b, j])
            o[5 * n] = px - pr[r, 0]
            o[5 * n + 1] = py - pr[r, 1]


@nb.njit(cache=True, nogil=True, boundscheck=False)
def rewards(task, L, X, A, target, kk, pr, max_steps, ctrl_cost, ok, r, term, trunc, dist):
    """Reward, termination, truncation and distance to the goal of every
    environment after a step to the step counts kk."""
    B = X.shape[0]
    n = A.shape[1]
    last = pr.shape[0] - 1
    for b in range(B):
        px, py = _tip(L, X[b], n)
        if task == REACH:
            gx = target[b, 0]
            gy = target[b, 1]
        else:
            rr = min(kk[b], last)
            gx = pr[rr, 0]
            gy = pr[rr, 1]
        d = np.sqrt((px - gx) ** 2 + (py - gy) ** 2)
        e = 0.0
        v = 0.0
        for j in range(n):
            e += A[b, j] * A[b, j]
            v += X[b, n + j] * X[b, n + j]
        dist[b] = d
        term[b] = not ok[b]
        if task == REACH and d < 0.01 and np.sqrt(v) < 0.05:
            term[b] = True
        trunc[b] = kk[b] >= max_steps
        r[b] = -d - ctrl_cost * e if ok[b] else -10.0


@nb.njit(cache=True, nogil=True, boundscheck=False)
def _reward_observe(task, L, X, A, target, kk, qr, qdr, pr, max_steps, ctrl_cost, ok, r, term,
                    trunc, dist, obs):
    """:func:`rewards` and :func:`observe_many` (without noise) of every row in one
    pass: the absolute angles' cosines and sines computed once, for the tip and,
    by the angle-difference formulas, for the joint angles' cosines and sines."""
    B = X.shape[0]
    n = A.shape[1]
    last = pr.shape[0] - 1
    lastq = qr.shape[0] - 1
    for b in range(B):
        o = obs[b]
        th = 0.0
        px = 0.0
        py = 0.0
        cp = 1.0
        sp = 0.0
        e = 0.0
        v = 0.0
        for j in range(n):
            th += X[b, j]
            c = np.cos(th)
            s = np.sin(th)
            px += L[j] * c
            py += L[j] * s
            o[j] = c * cp + s * sp          # cos(th_j - th_{j-1}) = cos q_j
            o[n + j] = s * cp - c * sp      # sin q_j
            cp = c
            sp = s
            qd = X[b, n + j]
            o[2 * n + j] = qd
            e += A[b, j] * A[b, j]
            v += qd * qd
        if task == REACH:
            gx = target[b, 0]
            gy = target[b, 1]
            o[3 * n] = px - gx
            o[3 * n + 1] = py - gy
            o[3 * n + 2] = gx
            o[3 * n + 3] = gy
        else:
            rr = min(kk[b], last)
            gx = pr[rr, 0]
            gy = pr[rr, 1]
            rq = min(kk[b], lastq)
            for j in range(n):
                o[3 * n + j] = qr[rq, j] - X[b, j]
                o[4 * n + j] = qdr[rq, j] - X[b, n + j]
            o[5 * n] = px - gx
            o[5 * n + 1] = py - gy
        d = np.sqrt((px - gx) ** 2 + (py - gy) ** 2)
        dist[b] = d
        term[b] = not ok[b]
        if task == REACH and d < 0.01 and np.sqrt(v) < 0.05:
            term[b] = True
        trunc[b] = kk[b] >= max_steps
        r[b] = -d - ctrl_cost * e if ok[b] else -10.0
        if not ok[b]:
            for j in range(o.shape[0]):
                o[j] = 0.0


@nb.njit(cache=True, nogil=True, boundscheck=False)
def tick(P, g, U, uopt, dsin, tlim, js, has_stops, X, A, t, kk, dt, substeps, ok, ws, kst, xs,
         cs, buf, tau, tstop, task, L, target, qr, qdr, pr, max_steps, ctrl_cost, r, term, trunc,
         dist, obs):
    """One vector-environment step in one call: :func:`step_many` (h = dt /
    substeps), the step counts ``kk`` += 1 and times ``t = kk dt``, then the
    rewards and the observations without noise (:func:`_reward_observe`: equal to
    :func:`rewards` and :func:`observe_many` to rounding), a failed row's
    observation zeroed."""
    step_many(P, g, U, uopt, dsin, tlim, js, has_stops, X, A, t, dt / substeps, substeps, ok,
              ws, kst, xs, cs, buf, tau, tstop)
    for b in range(X.shape[0]):
        kk[b] += 1
        t[b] = kk[b] * dt
    _reward_observe(task, L, X, A, target, kk, qr, qdr, pr, max_steps, ctrl_cost, ok, r, term,
                    trunc, dist, obs)
