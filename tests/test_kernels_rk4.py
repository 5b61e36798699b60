"""The compiled plant RK4 step (planarm._kernels.sim.rk4_plant_step) against an
independent RK4 written here with the public dynamics.

For the three-link arm without an environment the step computes the cosines and
sines of the absolute angles once and rotates them to each stage's angles by
Taylor polynomials (``_rotate_angles``); every other case takes the stage-by-stage
path. Both must be the classical RK4 step of ``qdd = M^-1 (tau + d(t) - f(qd) - C qd - G)``
to rounding, with the disturbance ``d`` and friction ``f`` evaluated at each
stage's time and velocity.
"""

from __future__ import annotations

import numpy as np
import pytest

import planarm
from planarm import dynamics
from planarm._kernels import fn as kfn
from planarm._kernels import references as kr
from planarm._kernels import sim as ks
from planarm.environment import Wall
from planarm.uncertainty import Variation

EPS = np.finfo(float).eps


def test_rotated_cosines_and_sines_are_those_of_the_sum():
    # against the exact rotation (mpmath, 40 digits) of the kernel's starting cos/sin by
    # the increment d as the kernel forms it: within the rounding of the rotation's
    # four operations (the polynomials' truncation, < 2.4e-18, is far below)
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 40
    rng = np.random.default_rng(7)
    worst = 0.0
    for n in (1, 3, 6):
        for scale in (1e-6, 1e-3, 0.05, 0.2, ks.ROT_MAX, 2.0):   # 2: past ROT_MAX, libm
            for _ in range(20):
                th = rng.uniform(-7, 7, n)
                v = rng.normal(0.0, 1.0, n)
                c = scale / np.abs(np.cumsum(v)).max()
                cs0 = np.stack([np.cos(th), np.sin(th)])
                cs = np.zeros((2, n))
                ks._rotate_angles(n, cs0, v, c, cs)
                d = 0.0
                for j in range(n):
                    d += v[j]
                    dj = c * d   # float64, as in the kernel
                    # exact from the *rounded* cos/sin of th the kernel starts from
                    C, S = mpmath.mpf(cs0[0, j]), mpmath.mpf(cs0[1, j])
                    cd, sd = mpmath.cos(dj), mpmath.sin(dj)
                    ec, es = C * cd - S * sd, S * cd + C * sd
                    worst = max(worst, abs(float(cs[0, j] - ec)), abs(float(cs[1, j] - es)))
    assert worst <= 1.5 * EPS, worst / EPS


def _reference_step(arm, x, tau, t, h, variation=None, wall=None):
    """One RK4 step in numpy from planarm.dynamics (plus the variation's torques)."""
    n = arm.n
    U, uopt, dsin = (variation.pack(n) if variation is not None
                     else (np.zeros((8, n)), np.zeros(12), np.zeros((1, 3, n))))

    def f(ts, y):
        q, qd = y[:n], y[n:]
        eff = np.array(tau, dtype=float)
        if uopt[0]:
            eff = eff + U[3] + U[4] * np.sin(2 * np.pi * uopt[1] * ts + U[5]) - U[0] * qd \
                - U[1] * np.tanh(qd / U[2])
            for j in range(dsin.shape[0]):
                eff = eff + dsin[j, 0] * np.sin(2 * np.pi * dsin[j, 1] * ts + dsin[j, 2])
        if wall is not None:
            p = planarm.fk(arm, q)[:2]
            J = planarm.jacobian(arm, q)[:2]
            nrm = np.array(wall.normal)
            delta = (np.array(wall.point) - p) @ nrm
            if delta > 0:
                v = J @ qd
                fn = wall.stiffness * delta - wall.damping * (v @ nrm)
                if fn > 0:
                    tvec = np.array([-nrm[1], nrm[0]])
                    F = fn * nrm - wall.friction * fn * np.tanh((v @ tvec) / ks.V_SLIP) * tvec
                    eff = eff + J.T @ F
        return np.concatenate([qd, dynamics.forward_dynamics(arm, q, qd, eff)])

    k1 = f(t, x)
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _kernel_step(arm, x, tau, t, h, variation=None, wall=None, fresh=False):
    n = arm.n
    U, uopt, dsin = (variation.pack(n) if variation is not None
                     else (np.zeros((8, n)), np.zeros(12), np.zeros((1, 3, n))))
    if wall is not None:
        uopt[4:12] = wall.pack()
    ws, wc, vec, zb, kst, xx, xs, xn, cs, rb = ks.alloc(n)
    xx[:2 * n] = x
    cs[:] = np.nan
    if fresh:   # the caller already computed the angles' cosines and sines
        th = np.cumsum(x[:n])
        cs[0], cs[1] = np.cos(th), np.sin(th)
    dyn = kfn.dynamics(arm.params, arm.gravity)
    law = planarm.controllers.PD.kernel()
    sim = ks.Sim(dyn, dyn, law, np.zeros((2, 3)), kr.SETPOINT, np.zeros(n), np.zeros((1, 1)),
                 False, np.full(n, np.inf), ks.NO_CONTACT if wall is None else ks.CONTACT,
                 ks.NO_EXTRAS if variation is None else ks.EXTRAS,
                 np.ascontiguousarray(U), np.ascontiguousarray(uopt),
                 np.ascontiguousarray(dsin), np.zeros(3 * n))
    ok = ks.rk4_plant_step(sim, t, h, xx, np.asarray(tau, dtype=float), kst, xs, cs, ws,
                           vec[6], vec[7], fresh)
    assert ok
    return xx[:2 * n].copy()


def _arm(n):
    if n == 3:
        return planarm.PlanarArm.seed()
    return planarm.PlanarArm(lengths=[0.6] * n, masses=[1.0 + 0.3 * i for i in range(n)],
                             com=[0.3] * n, inertia=[0.03 + 0.01 * i for i in range(n)])


@pytest.mark.parametrize("n", [2, 3, 4, 5])
@pytest.mark.parametrize("h", [1e-3, 0.02, 0.3])   # 0.3 s: stage angles past ROT_MAX
@pytest.mark.parametrize("extras", [False, True])
@pytest.mark.parametrize("fresh", [False, True])
def test_rk4_plant_step_is_the_classical_rk4_step(n, h, extras, fresh):
    arm = _arm(n)
    rng = np.random.default_rng(n)
    var = Variation(viscous=0.4, coulomb=0.8, dist_constant=1.5, dist_amplitude=2.0,
                    dist_frequency=3.0, dist_noise=0.5, seed=11) if extras else None
    for _ in range(20):
        x = np.concatenate([rng.uniform(-3, 3, n), rng.normal(0, 3, n)])
        tau = rng.normal(0, 10, n)
        t = float(rng.uniform(0, 5))
        got = _kernel_step(arm, x, tau, t, h, var, fresh=fresh)
        want = _reference_step(arm, x, tau, t, h, var)
        scale = np.abs(x).max() + np.abs(want - x).max()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)


def test_rk4_plant_step_with_a_wall_takes_the_contact_force():
    arm = planarm.PlanarArm.seed()
    wall = Wall(point=(1.9, 0.0), normal=(-1.0, 0.0), stiffness=2e3, damping=20.0,
                friction=0.3)
    q = planarm.ik(arm, 1.92, 0.1, 0.0)   # 2 cm into the wall
    x = np.concatenate([q, [0.2, -0.1, 0.3]])
    tau = np.array([5.0, -2.0, 1.0])
    got = _kernel_step(arm, x, tau, 0.0, 1e-3, wall=wall)
    want = _reference_step(arm, x, tau, 0.0, 1e-3, wall=wall)
    free = _reference_step(arm, x, tau, 0.0, 1e-3)
    assert np.abs(want - free).max() > 1e-6   # the wall pushes
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(x).max())


def test_a_batch_takes_each_scenarios_step_and_equals_each_run_alone():
    """The rk4 loop takes the plant's step by address (``rk4_steps``): the three-link
    step, the one with friction and disturbances, or the general one (here for
    armature), each scenario by the same tests as when it runs alone; a batch that
    mixes them gives each scenario's run alone, bit for bit, and passes a stand-in
    for a step no scenario takes."""
    from planarm.simulate import _stack, plan

    arm = planarm.PlanarArm.seed()
    ctc = planarm.controllers.make("ctc", arm)
    circle = planarm.experiments.get("circle").reference
    variations = [Variation(payload=0.3), Variation(viscous=0.4, coulomb=0.2),
                  Variation(gear_ratio=50.0, rotor_inertia=2e-5), None]
    opts = dict(method="rk4", control_dt=1e-3)
    batch = planarm.simulate_batch(arm, [ctc] * 4, circle, 0.5, variations=variations,
                                   trajectories=True, parallel=False, **opts)
    for b, v in enumerate(variations):
        alone = planarm.simulate(arm, ctc, circle, 0.5, variation=v, **opts)
        np.testing.assert_array_equal(batch.q[b], alone.q, err_msg=f"scenario {b}")
        np.testing.assert_array_equal(batch.tau[b], alone.tau, err_msg=f"scenario {b}")

    def steps(*vs):
        plans = [plan(arm, ctc, circle, 0.1, variation=v, **opts) for v in vs]
        return [f.dispatcher for f in ks.rk4_steps(_stack(plans, plans[0].sim.x0.shape[0]))]

    assert steps(None, Variation(viscous=0.4)) == [ks.rk4_step_3, ks.rk4_step_3_extras,
                                                   ks.no_step]
    assert steps(Variation(payload=0.2)) == [ks.rk4_step_3, ks.no_step_3_extras, ks.no_step]
    assert steps(Variation(gear_ratio=50.0, rotor_inertia=2e-5)) == [
        ks.no_step_3, ks.no_step_3_extras, ks.rk4_general_step]
