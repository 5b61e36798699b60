"""The simulator's kernels on values against the same kernels on arrays, bit for bit.

The digital-control loop runs the three-link plant's RK4 step on scalars kept in
registers (``closed.forward_dynamics_values_3``, ``sim._rk4_step_3``), takes the
plant's positions at an output sample from the cosines and sines the law already
had (``planar.positions_cs``), and evaluates a circle's reference in two passes.
Each is the same arithmetic as the array kernel it replaces, so the results must
be identical, not merely close (tests/test_kernels_rk4.py checks the step against
an independent RK4).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm._kernels import closed
from planarm._kernels import planar as k
from planarm._kernels import references as kr
from planarm._kernels import sim as ks

sys.path.insert(0, str(Path(__file__).resolve().parent))   # tests/_arms.py (importlib mode)
import _arms  # noqa: E402

_random_arm = _arms.random_arm


def _cs(q):
    th = np.cumsum(q)
    return np.ascontiguousarray(np.stack([np.cos(th), np.sin(th)]))


@pytest.mark.parametrize("n", closed.SIZES)
def test_forward_dynamics_on_values_is_the_array_kernel(n):
    rng = np.random.default_rng(300 + n)
    values = getattr(closed, f"forward_dynamics_values_{n}")
    arrays = getattr(closed, f"forward_dynamics_cs_{n}")
    w = np.zeros(k.work_shape(n))
    qdd = np.empty(n)
    for _ in range(200):
        P, g = _random_arm(rng, n)
        cs = _cs(rng.uniform(-7, 7, n))
        qd, tau = rng.normal(0, 3, n), rng.normal(0, 20, n)
        ok = arrays(P, g, cs, qd, tau, qdd, w)
        got = values(P, g, *cs.T.ravel(), *qd, *tau)
        assert got[0] is True and ok
        assert np.array_equal(np.array(got[1:]), qdd)


@pytest.mark.parametrize("n", closed.SIZES)
def test_forward_dynamics_on_values_refuses_what_the_array_kernel_refuses(n):
    # massless, inertialess links: M = 0 is not positive definite; both say so, qdd = 0
    P = np.zeros((4, n))
    P[0] = 0.5
    qdd = np.full(n, 7.0)
    cs = _cs(np.full(n, 0.3))
    ok = getattr(closed, f"forward_dynamics_cs_{n}")(P, 9.81, cs, np.ones(n), np.ones(n), qdd,
                                                    np.zeros(k.work_shape(n)))
    got = getattr(closed, f"forward_dynamics_values_{n}")(P, 9.81, *cs.T.ravel(),
                                                          *np.ones(n), *np.ones(n))
    assert not ok and got == (False,) + (0.0,) * n
    assert np.array_equal(qdd, np.zeros(n))


def _stages_on_arrays(P, g, h, x, tau, cs0, t=0.0, extras=None, js=None):
    """The previous three-link RK4 step: stage by stage on arrays (``_rotate_angles``
    and ``forward_dynamics_cs_3``, each stage's derivative stored in ``kst``; friction
    and disturbances by ``applied_torque``, joint stops by ``stop_torque``), in Python
    around the compiled pieces (float64 arithmetic, no fused multiply-add)."""
    n = 3
    kst = np.zeros((4, 2 * n))
    csk = np.empty((2, n))
    qds = np.empty(n)
    qs = np.empty(n)
    buf = np.empty(n)
    ws = np.zeros(k.work_shape(n))
    ok = True
    for stage in range(4):
        c = 0.0 if stage == 0 else (h if stage == 3 else 0.5 * h)
        if stage == 0:
            qds[:] = x[n:]
            qs[:] = x[:n]
            cst = cs0
        else:
            for j in range(n):
                qds[j] = x[n + j] + c * kst[stage - 1, n + j]
                qs[j] = x[j] + c * kst[stage - 1, j]
            ks._rotate_angles(n, cs0, np.ascontiguousarray(kst[stage - 1, :n]), c, csk)
            cst = csk
        torque = np.array(tau, dtype=float)
        if extras is not None:
            ks.applied_torque(*extras, t + c, qds, tau, buf)
            torque = buf.copy()
        if js is not None:
            buf[:] = torque
            ks.stop_torque(js, qs, qds, buf)
            torque = buf.copy()
        acc = np.empty(n)
        ok &= closed.forward_dynamics_cs_3(P, g, cst, qds, torque, acc, ws)
        kst[stage, n:] = acc
        kst[stage, :n] = qds
    out = x.copy()
    for j in range(2 * n):
        out[j] += h / 6.0 * (kst[0, j] + 2.0 * kst[1, j] + 2.0 * kst[2, j] + kst[3, j])
    return ok, out


def _step_on_values(arm, h, x, tau, t, variation, stops):
    """The simulator's step (``rk4_plant_step``: three links, no environment)."""
    from planarm._kernels import fn as kfn

    n = 3
    U, uopt, dsin = (variation.pack(n) if variation is not None
                     else (np.zeros((8, n)), np.zeros(12), np.zeros((1, 3, n))))
    ws, wc, vec, zb, kst, xx, xs, xn, cs, rb = ks.alloc(n)
    xx[:2 * n] = x
    dyn = kfn.dynamics(arm.params, arm.gravity)
    sim = ks.Sim(dyn, dyn, planarm.controllers.PD.kernel(), np.zeros((2, 3)), kr.SETPOINT,
                 np.zeros(n), np.zeros((1, 1)), False, np.full(n, np.inf), ks.NO_CONTACT,
                 ks.NO_EXTRAS if variation is None else ks.EXTRAS, np.ascontiguousarray(U),
                 np.ascontiguousarray(uopt), np.ascontiguousarray(dsin), np.zeros(3 * n),
                 stops=ks.NO_STOPS if stops is None else ks.STOPS,
                 js=np.zeros((4, n)) if stops is None else stops, has_stops=stops is not None)
    ok = ks.rk4_plant_step(sim, t, h, xx, np.asarray(tau, dtype=float), kst, xs, cs, ws,
                           vec[6], vec[7], False)
    return ok, xx[:2 * n].copy(), (U, uopt, dsin)


@pytest.mark.parametrize("h", [1e-3, 0.02, 0.3])   # 0.3 s: stage angles past ROT_MAX
@pytest.mark.parametrize("extras", [False, True])
@pytest.mark.parametrize("stopped", [False, True])
def test_rk4_step_on_values_is_the_step_on_arrays(h, extras, stopped):
    from planarm.uncertainty import Variation

    arm = planarm.PlanarArm.seed()
    P = np.ascontiguousarray(arm.params)
    var = Variation(viscous=0.4, coulomb=0.8, dist_constant=1.5, dist_amplitude=2.0,
                    dist_frequency=3.0) if extras else None
    # stops inside the sampled angles, so that some stages are beyond them
    js = np.array([[-0.5] * 3, [0.5] * 3, [1e4] * 3, [50.0] * 3]) if stopped else None
    rng = np.random.default_rng(41)
    for _ in range(50):
        x = np.concatenate([rng.uniform(-1, 1, 3), rng.normal(0, 3, 3)])
        tau = rng.normal(0, 10, 3)
        t = float(rng.uniform(0, 5))
        got_ok, got, packed = _step_on_values(arm, h, x, tau, t, var, js)
        want_ok, want = _stages_on_arrays(P, arm.gravity, h, x, tau, _cs(x[:3]), t,
                                          packed if extras else None, js)
        assert got_ok == want_ok
        assert np.array_equal(got, want)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_positions_from_cosines_and_sines_are_positions(n):
    rng = np.random.default_rng(n)
    P, _ = _random_arm(rng, n)
    q = rng.uniform(-7, 7, n)
    a, b = np.zeros(k.work_shape(n)), np.zeros(k.work_shape(n))
    k.positions(P, q, a)
    k.positions_cs(P, q, _cs(q), b)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("rp", [
    [0.5, 0.3, 0.2, 2.0, 0.0, 1.0, 0.0],      # the report's kind of circle
    [0.9, 0.0, 0.4, 3.0, 0.3, -1.0, 0.2],     # elbow down, a phase
    [0.0, 0.0, 1.5, 1.0, 0.3, -1.0, 0.2],     # partly out of reach
    [0.6, 0.2, 0.0, 1.0, 0.0, 1.0, 0.0],      # zero radius
])
@pytest.mark.parametrize("rows", [1, 64, 5000])
def test_circle_block_is_the_circle_at_each_time(rp, rows):
    arm = planarm.PlanarArm.seed()
    P = np.ascontiguousarray(arm.params)
    rp = np.array(rp)
    rt = np.zeros((1, 1))
    i0, dt = 3.0, 1e-3
    out = np.full((rows, 3, 3), 7.0)
    bad = kr.circle(rp, rt, P, i0, dt, out)
    want_bad = -1
    for i in range(rows):
        one = np.empty((3, 3))
        if not kr.circle_at(rp, rt, P, (i0 + i) * dt, one[0], one[1], one[2]):
            want_bad = i
            break
        assert np.array_equal(out[i], one), i
    assert bad == want_bad


def test_first_non_finite_entry():
    import numba

    @numba.njit
    def first(x, m):
        return ks._finite(x, m)

    x = np.array([1.0, -2.0, 1e308, 0.0, -0.0, 5.0])
    assert first(x, 6) == -1
    for bad in (np.nan, np.inf, -np.inf):
        for i in range(6):
            y = x.copy()
            y[i] = bad
            y[5] = np.nan                 # a later one does not count first
            assert first(y, 6) == i
            assert first(y, i) == -1      # nor one past m
