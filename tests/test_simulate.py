"""Tests of planarm.simulate (the compiled RK45/RK4 loops and the Python path).

Independent references used here:

* closed-form solutions of the linear error dynamics that computed torque and
  sliding mode impose with an exact model;
* conservation of total energy without torque, exact equilibrium under gravity
  compensation;
* SciPy ``solve_ivp`` (DOP853, tight tolerances) on a right-hand side built in this
  file from ``planarm.forward_dynamics``, the controller's ``torque`` and the
  reference, with the metrics recomputed here in numpy;
* a zero-order-hold reference (the torque held over each control tick, the plant
  integrated by DOP853) for the digital-control loop;
* a user-written Python controller against the built-in law it imitates.
"""

from __future__ import annotations

import json
import re

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

import planarm  # noqa: E402
from planarm import ConfigError, PlanarArm, SimulationError  # noqa: E402
from planarm import controllers as ctl  # noqa: E402
from planarm import experiments as E  # noqa: E402
from planarm import reference as ref  # noqa: E402
from planarm.uncertainty import Variation  # noqa: E402

PI = np.pi
SEED = PlanarArm.seed()
RNG_ARMS = [PlanarArm(np.random.default_rng(n).uniform(0.4, 1.4, n),
                      np.random.default_rng(10 + n).uniform(0.5, 3.0, n),
                      gravity=9.81, name=f"random {n}") for n in (2, 3, 4, 5)]


# -- (1) computed torque gives the designed linear error dynamics ----------------------


def second_order(kp, kv, e0, v0, t):
    """Closed-form e(t), e'(t) of e'' + kv e' + kp e = 0, e(0) = e0, e'(0) = v0."""
    disc = kv * kv - 4.0 * kp
    if abs(disc) < 1e-12:                               # critically damped, double root
        r = -kv / 2.0
        c = v0 - r * e0
        return (e0 + c * t) * np.exp(r * t), (r * e0 + c + r * c * t) * np.exp(r * t)
    if disc < 0:                                        # underdamped
        a, w = -kv / 2.0, np.sqrt(-disc) / 2.0
        b = (v0 - a * e0) / w
        ex = np.exp(a * t)
        e = ex * (e0 * np.cos(w * t) + b * np.sin(w * t))
        ed = a * e + ex * (-e0 * w * np.sin(w * t) + b * w * np.cos(w * t))
        return e, ed
    r1, r2 = (-kv + np.sqrt(disc)) / 2.0, (-kv - np.sqrt(disc)) / 2.0   # overdamped
    A = (v0 - r2 * e0) / (r1 - r2)
    B = e0 - A
    return (A * np.exp(r1 * t) + B * np.exp(r2 * t),
            A * r1 * np.exp(r1 * t) + B * r2 * np.exp(r2 * t))


def gains_for(n):
    """Per joint: critically damped, underdamped, overdamped, then repeat."""
    kinds = [(16.0, 8.0), (25.0, 3.0), (9.0, 10.0)]
    kp = np.array([kinds[i % 3][0] for i in range(n)])
    kv = np.array([kinds[i % 3][1] for i in range(n)])
    return kp, kv


CTC_CASES = [
    ("seed-setpoint", SEED, ref.Setpoint([0.5, -0.3, 0.8]), [0.6, -0.45, 0.7], [0.5, 1.0, -2.0]),
    ("n4-setpoint", RNG_ARMS[2], ref.Setpoint([0.2, 0.4, -0.6, 1.0]), [0.1, 0.5, -0.3, 1.2],
     [0.0, -1.0, 0.5, 0.3]),
    ("seed-circle", SEED, ref.Circle(), None, None),
]


@pytest.mark.parametrize("name,arm,r,q0,qd0", CTC_CASES, ids=[c[0] for c in CTC_CASES])
@pytest.mark.parametrize("law", ["ctc", "impedance"])
def test_computed_torque_error_dynamics_are_the_closed_form(name, arm, r, q0, qd0, law):
    kp, kv = gains_for(arm.n)
    c = (ctl.ComputedTorque(kp, kv) if law == "ctc" else ctl.JointImpedance(kp, kv))
    if q0 is None:  # start off the moving reference, with a velocity error too
        q0 = r.initial_state(arm) + np.array([0.05, -0.08, 0.1])
        qd0 = r.evaluate(arm, [0.0])[1][0] + np.array([0.3, 0.0, -0.4])
    res = planarm.simulate(arm, c, r, 3.0, q0=q0, qd0=qd0)
    e = res.q - res.q_ref
    ed = res.qd - res.qd_ref
    for i in range(arm.n):
        want, want_d = second_order(kp[i], kv[i], e[0, i], ed[0, i], res.t)
        np.testing.assert_allclose(e[:, i], want, atol=1e-6, err_msg=f"joint {i + 1}")
        np.testing.assert_allclose(ed[:, i], want_d, atol=1e-5, err_msg=f"joint {i + 1}")
    assert np.max(np.abs(e[0])) > 0.04  # the test starts with a real error


def test_closed_form_helper_is_right():
    """The three branches of the closed form solve the ODE (checked against solve_ivp)."""
    t = np.linspace(0, 2, 41)
    for kp, kv in [(16.0, 8.0), (25.0, 3.0), (9.0, 10.0)]:
        sol = solve_ivp(lambda _, y: [y[1], -kv * y[1] - kp * y[0]], (0, 2), [0.3, -1.0],
                        t_eval=t, rtol=1e-12, atol=1e-14)
        e, ed = second_order(kp, kv, 0.3, -1.0, t)
        np.testing.assert_allclose(e, sol.y[0], atol=1e-9)
        np.testing.assert_allclose(ed, sol.y[1], atol=1e-9)


# -- (2) sliding mode reaches the boundary layer when the theory says -------------------


def sliding_surface(res, lam):
    return (res.qd - res.qd_ref) + lam * (res.q - res.q_ref)


def smc_closed_form(s0, ks, eps, t):
    """s' = -ks sat(s / eps): linear to the layer, then exponential inside it."""
    sg = np.sign(s0)
    tr = max(0.0, (abs(s0) - eps) / ks)
    return np.where(t < tr, s0 - sg * ks * t,
                    sg * min(abs(s0), eps) * np.exp(-ks * np.maximum(t - tr, 0.0) / eps)), tr


@pytest.mark.parametrize("case", ["custom", "report-defaults"])
def test_sliding_mode_reaching_time(case):
    q_d = np.array([PI / 4, PI / 6, -PI / 6])
    if case == "custom":
        lam, ks, eps = np.array([10.0, 8.0, 6.0]), np.array([5.0, 4.0, 3.0]), 0.05
        q0 = q_d + np.array([0.1, -0.05, 0.08])
        qd0 = np.array([1.5, -1.0, 0.8])
        c = ctl.SlidingMode(lam, ks, eps=eps)
    else:
        c = ctl.make("smc", SEED)
        lam, ks, eps = np.full(3, 10.0), np.array([50.0, 40.0, 30.0]), 0.01
        q0, qd0 = np.array([0.1, 0.1, -0.1]), np.zeros(3)
    res = planarm.simulate(SEED, c, ref.Setpoint(q_d), 0.8, q0=q0, qd0=qd0, dt_out=0.001)
    s = sliding_surface(res, lam)
    s0 = s[0]
    assert np.all(np.abs(s0) > 20 * eps)  # starts far outside the layer
    for i in range(3):
        want, tr = smc_closed_form(s0[i], ks[i], eps, res.t)
        # 1e-6 relative to |s(0)|: the kink of sat at |s| = eps (where the rate changes
        # from -ks to -ks s / eps, up to 5000 1/s) is crossed by the adaptive integrator
        np.testing.assert_allclose(s[:, i], want, atol=1e-6 * max(1.0, abs(s0[i])),
                                   err_msg=f"joint {i + 1}")
        # first grid time inside the layer; the crossing refined by extrapolating the last
        # two samples outside it (the measured slope, not the theory's ks)
        k = int(np.argmax(np.abs(s[:, i]) <= eps))
        assert k > 1 and np.all(np.abs(s[k:, i]) <= eps + 1e-9)
        slope = (abs(s[k - 1, i]) - abs(s[k - 2, i])) / (res.t[k - 1] - res.t[k - 2])
        t_hit = res.t[k - 1] + (abs(s[k - 1, i]) - eps) / -slope
        assert res.t[k - 1] < t_hit <= res.t[k]
        assert abs(t_hit - tr) < 2e-5, f"joint {i + 1}: reached at {t_hit}, theory {tr}"
        assert abs(tr - (abs(s0[i]) - eps) / ks[i]) < 1e-15


# -- (3) gravity compensation holds, (4) open loop conserves energy ---------------------


@pytest.mark.parametrize("arm", [SEED] + RNG_ARMS, ids=["seed", "n2", "n3", "n4", "n5"])
@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_gravity_compensation_holds_random_poses(arm, method):
    rng = np.random.default_rng(arm.n)
    for _ in range(3):
        q0 = rng.uniform(-PI, PI, arm.n)
        res = planarm.simulate(arm, ctl.GravityCompensation(), ref.Hold(q0), 5.0, method=method)
        assert np.max(np.abs(res.q - q0)) < 1e-9
        assert np.max(np.abs(res.qd)) < 1e-9
        np.testing.assert_allclose(res.tau, np.tile(planarm.gravity_vector(arm, q0), (501, 1)),
                                   rtol=1e-12, atol=1e-12)
    # and it is not trivially still: open loop from the same pose moves
    moved = planarm.simulate(arm, ctl.OpenLoop(), ref.Hold(q0), 1.0)
    assert np.max(np.abs(moved.q - q0)) > 1e-2


@pytest.mark.parametrize("arm", [SEED] + RNG_ARMS, ids=["seed", "n2", "n3", "n4", "n5"])
def test_open_loop_conserves_energy(arm):
    rng = np.random.default_rng(100 + arm.n)
    q0 = rng.uniform(-PI, PI, arm.n)
    qd0 = rng.normal(0.0, 1.0, arm.n)
    res = planarm.simulate(arm, ctl.OpenLoop(), ref.Hold(q0), 5.0, qd0=qd0, rtol=1e-11,
                           atol=1e-13)
    energy = planarm.total_energy(arm, res.q, res.qd)
    ke = planarm.kinetic_energy(arm, res.q, res.qd)
    scale = max(np.max(ke), abs(energy[0]), 1.0)
    assert np.max(np.abs(energy - energy[0])) / scale < 1e-9
    assert np.ptp(ke) / scale > 0.1  # energy really flows between kinetic and potential
    np.testing.assert_array_equal(res.tau, 0.0)


def test_open_loop_without_gravity_conserves_kinetic_energy():
    arm = SEED.replace(gravity=0.0)
    res = planarm.simulate(arm, ctl.OpenLoop(), ref.Hold([0.3, 1.0, -0.5]), 3.0,
                           qd0=[1.0, -2.0, 3.0], rtol=1e-11, atol=1e-13)
    ke = planarm.kinetic_energy(arm, res.q, res.qd)
    assert np.max(np.abs(ke - ke[0])) / ke[0] < 1e-9
    # with no external torque the total angular momentum about the base is conserved too:
    # p = sum_j (M qd)_1 is d T / d qd_1 (q1 is cyclic)
    M = planarm.mass_matrix(arm, res.q)
    p1 = np.einsum("kj,kj->k", M[:, 0, :], res.qd)
    assert np.max(np.abs(p1 - p1[0])) < 1e-8 * max(1.0, abs(p1[0]))


# -- (5) against an independent integration ---------------------------------------------


def circle_reference(c, arm):
    """q_r, qd_r, qdd_r of a circle written out here: IK, J^-1 xd, J^-1 (xdd - Jdot qd_r)."""
    def at(t):
        a = c.omega * t + c.phase
        r, w = c.radius, c.omega
        q = planarm.ik(arm, c.center[0] + r * np.cos(a), c.center[1] + r * np.sin(a), c.phi,
                       elbow=c.elbow)
        J = planarm.jacobian(arm, q)
        qd = np.linalg.solve(J, [-r * w * np.sin(a), r * w * np.cos(a), 0.0])
        xdd = np.array([-r * w * w * np.cos(a), -r * w * w * np.sin(a), 0.0])
        qdd = np.linalg.solve(J, xdd - planarm.jacobian_dot(arm, q, qd) @ qd)
        return q, qd, qdd
    return at


def reference_run(arm, c, r, t_final, q0, qd0, dt_out=0.01):
    """DOP853 on qdd = forward_dynamics(q, qd, controller.torque(...)); metrics in numpy."""
    model = c.model_for(arm)
    n = arm.n
    if isinstance(r, ref.Circle):
        ref_at = circle_reference(r, model)
    else:
        def ref_at(t):
            q, qd, qdd = r.evaluate(model, t)
            return q[0], qd[0], qdd[0]

    def f(t, x):
        qr, qdr, qddr = ref_at(t)
        tau = c.torque(arm, t, x[:n], x[n:], qr, qdr, qddr)
        return np.concatenate([x[n:], planarm.forward_dynamics(arm, x[:n], x[n:], tau)])

    q0 = ref_at(0.0)[0] if q0 is None else np.asarray(q0, float)
    qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, float)
    t = np.arange(int(round(t_final / dt_out)) + 1) * dt_out
    t[-1] = t_final
    sol = solve_ivp(f, (0.0, t_final), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-10,
                    atol=1e-12, t_eval=t)
    assert sol.success
    q, qd = sol.y[:n].T, sol.y[n:].T
    refs = [ref_at(tk) for tk in t]
    q_r = np.array([a[0] for a in refs])
    tau = np.array([c.torque(arm, tk, q[k], qd[k], *refs[k]) for k, tk in enumerate(t)])
    xy = planarm.fk(arm, q)[:, :2]
    if isinstance(r, ref.Circle):
        a = r.omega * t + r.phase
        xy_r = np.column_stack([r.center[0] + r.radius * np.cos(a),
                                r.center[1] + r.radius * np.sin(a)])
    else:
        xy_r = planarm.fk(model, q_r)[:, :2]
    e = q - q_r
    exy = np.sum((xy - xy_r) ** 2, axis=1)
    tau2 = np.sum(tau**2, axis=1)
    return {
        "t": t, "q": q, "qd": qd, "q_ref": q_r, "tau": tau,
        "rms_joint": np.sqrt(np.mean(e**2, axis=0)),
        "rms_task": np.sqrt(np.mean(exy)),
        "max_joint": np.max(np.abs(e), axis=0),
        "effort": float(np.sum(0.5 * (tau2[1:] + tau2[:-1]) * np.diff(t))),
        "peak_torque": np.max(np.abs(tau), axis=0),
    }


INDEPENDENT = [("setpoint", "pd"), ("setpoint", "ctc"), ("setpoint", "pdg"), ("setpoint", "smc"),
               ("circle", "ctc")]


@pytest.mark.parametrize("exp_name,cname", INDEPENDENT, ids=[f"{a}-{b}" for a, b in INDEPENDENT])
def test_rk45_agrees_with_an_independent_integration(exp_name, cname):
    exp = E.get(exp_name)
    c = ctl.make(cname, SEED)
    res = exp.run(c)
    want = reference_run(SEED, c, exp.reference, exp.t_final, exp.q0, exp.qd0)
    np.testing.assert_array_equal(res.t, want["t"])
    np.testing.assert_allclose(res.q_ref, want["q_ref"], atol=1e-12)
    np.testing.assert_allclose(res.q, want["q"], atol=1e-7)
    m = res.metrics()
    for key in ("rms_joint", "rms_task", "max_joint", "effort", "peak_torque"):
        np.testing.assert_allclose(getattr(m, key), want[key], rtol=1e-6, atol=1e-10,
                                   err_msg=key)


# -- (6) digital control (rk4) against continuous (rk45) -------------------------------

SMOOTH = [(e, c) for e in ("setpoint", "circle") for c in ("pd", "ctc", "pdg", "impedance")]
# Measured: a 1 ms zero-order hold shifts these RMS values by more than 1e-3 relative.
# The shift is first order in control_dt (test below), i.e. the physics of sampling,
# not an integration error. Strict: they fail loudly if the behaviour changes.
ZOH_LARGER = {
    ("setpoint", "ctc"): "joint 1 RMS differs by 1.2e-3 relative",
    ("setpoint", "impedance"): "joint 1 RMS differs by 1.2e-3 relative",
    ("setpoint", "pdg"): "joint 3 RMS differs by 1.7e-3 relative",
    ("circle", "ctc"): "joint 2 RMS is 3e-13 continuous, 3e-5 sampled; joint 1 differs 5%",
    ("circle", "impedance"): "joint 2 RMS is 3e-13 continuous, 3e-5 sampled; joint 1 differs 5%",
    ("circle", "pdg"): "joint 2 RMS differs by 7e-3 relative",
}


def _rms_vector(m):
    return np.array(m.rms_joint + [m.rms_task])


@pytest.mark.parametrize("exp_name,cname", [
    pytest.param(e, c, marks=pytest.mark.xfail(strict=True, reason=ZOH_LARGER[(e, c)]))
    if (e, c) in ZOH_LARGER else (e, c) for e, c in SMOOTH], ids=[f"{e}-{c}" for e, c in SMOOTH])
def test_rk4_1ms_agrees_with_rk45_to_1e3_relative(exp_name, cname):
    exp = E.get(exp_name)
    a = _rms_vector(exp.run(cname).metrics())
    b = _rms_vector(exp.run(cname, method="rk4", control_dt=1e-3).metrics())
    np.testing.assert_allclose(b, a, rtol=1e-3, atol=0.0)


@pytest.mark.parametrize("exp_name,cname", SMOOTH, ids=[f"{e}-{c}" for e, c in SMOOTH])
def test_rk4_converges_to_rk45_at_first_order_in_the_control_period(exp_name, cname):
    exp = E.get(exp_name)
    a = _rms_vector(exp.run(cname).metrics())
    d1 = np.max(np.abs(_rms_vector(exp.run(cname, method="rk4", control_dt=1e-3).metrics()) - a))
    d2 = np.max(np.abs(_rms_vector(exp.run(cname, method="rk4", control_dt=1e-4).metrics()) - a))
    assert d1 < 1e-3 * np.max(a) * 60  # small at 1 ms (within 6 % of the largest RMS)
    assert 5.0 < d1 / d2 < 20.0, f"difference {d1:.3g} at 1 ms, {d2:.3g} at 0.1 ms"


def zoh_reference(arm, c, r, t_final, q0, qd0, control_dt):
    """The digital loop written out: sample, hold tau over the tick, integrate by DOP853."""
    n = arm.n
    x = np.concatenate([q0, qd0]).astype(float)
    ticks = int(round(t_final / control_dt))
    out = [x.copy()]
    for k in range(ticks):
        t = k * control_dt
        qr, qdr, qddr = (a[0] for a in r.evaluate(arm, t))
        tau = c.torque(arm, t, x[:n], x[n:], qr, qdr, qddr)
        sol = solve_ivp(lambda _, y: np.concatenate(
            [y[n:], planarm.forward_dynamics(arm, y[:n], y[n:], tau)]),
            (t, t + control_dt), x, method="DOP853", rtol=1e-12, atol=1e-13)
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


@pytest.mark.parametrize("cname", ["pd", "ctc", "smc"])
def test_rk4_is_sample_and_hold_of_the_continuous_plant(cname):
    """At a 5 ms control period (at 10 ms the PD loop of the light third link is close to
    its sampled stability limit and amplifies every difference)."""
    c = ctl.make(cname, SEED)
    r = ref.Setpoint([PI / 4, PI / 6, -PI / 6])
    q0, qd0 = np.array([0.1, 0.1, -0.1]), np.zeros(3)
    dt = 0.005
    want = zoh_reference(SEED, c, r, 1.0, q0, qd0, dt)[::2]  # the 10 ms output grid
    res = planarm.simulate(SEED, c, r, 1.0, q0=q0, qd0=qd0, method="rk4", control_dt=dt,
                           substeps=16)
    np.testing.assert_allclose(res.q, want[:, :3], atol=1e-11)
    np.testing.assert_allclose(res.qd, want[:, 3:], atol=1e-10)
    if cname == "smc":  # its 5 ms sampled loop chatters: no smooth convergence to show
        return
    # one and two RK4 steps per tick: the same solution to fourth order (2^4 = 16)
    err = []
    for substeps in (1, 2):
        r_s = planarm.simulate(SEED, c, r, 1.0, q0=q0, qd0=qd0, method="rk4", control_dt=dt,
                               substeps=substeps)
        err.append(np.max(np.abs(r_s.q - want[:, :3])))
    assert err[0] < 1e-6 and 10.0 < err[0] / err[1] < 25.0, err


def test_rk4_with_measurement_noise_is_the_digital_loop_on_noisy_samples():
    """The controller sees q + noise, the plant integrates from the true state.

    The noise is drawn as the compiled loop draws it (legacy Mersenne Twister seeded
    with the scenario's seed, q then qd per joint per tick), so the two loops see
    the same samples; the plant's first RK4 stage must not reuse the cosines of the
    noisy angles the law was given."""
    from planarm.uncertainty import Variation

    c = ctl.make("ctc", SEED)
    r = ref.Setpoint([PI / 4, PI / 6, -PI / 6])
    q0, qd0 = np.array([0.1, 0.1, -0.1]), np.zeros(3)
    var = Variation(noise_q=2e-3, noise_qd=1e-2, seed=3)
    U, uopt, _ = var.pack(3)
    rng = np.random.RandomState(int(uopt[3]))
    dt, n = 0.005, 3
    x = np.concatenate([q0, qd0])
    want = [x.copy()]
    for k in range(100):
        t = k * dt
        noise = rng.standard_normal((n, 2))   # per joint: q's draw, then qd's
        qm, qdm = x[:n] + U[6] * noise[:, 0], x[n:] + U[7] * noise[:, 1]
        qr, qdr, qddr = (a[0] for a in r.evaluate(SEED, t))
        tau = c.torque(SEED, t, qm, qdm, qr, qdr, qddr)
        sol = solve_ivp(lambda _, y: np.concatenate(
            [y[n:], planarm.forward_dynamics(SEED, y[:n], y[n:], tau)]),
            (t, t + dt), x, method="DOP853", rtol=1e-12, atol=1e-13)
        x = sol.y[:, -1]
        want.append(x.copy())
    want = np.array(want)[::2]   # the 10 ms output grid
    for substeps in (16, 1):
        res = planarm.simulate(SEED, c, r, 0.5, q0=q0, qd0=qd0, method="rk4",
                               control_dt=dt, substeps=substeps, variation=var)
        tol = 1e-10 if substeps == 16 else 1e-6   # one RK4 step per tick: its own error
        np.testing.assert_allclose(res.q, want[:, :n], atol=tol)
        np.testing.assert_allclose(res.qd, want[:, n:], atol=100 * tol)


# -- (7) a user's Python controller --------------------------------------------------


class MyPD(ctl.Controller):
    name = "my-pd"

    def __init__(self, kp, kd):
        super().__init__()
        self.kp, self.kd = np.asarray(kp, float), np.asarray(kd, float)

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        return self.kp * (q_ref - q) + self.kd * (qd_ref - qd)


@pytest.mark.parametrize("exp_name", ["setpoint", "circle"])
@pytest.mark.parametrize("method,tol", [("rk45", 1e-6), ("rk4", 1e-12)])
def test_python_controller_matches_the_builtin_pd(exp_name, method, tol):
    exp = E.get(exp_name)
    if exp_name == "circle":
        exp = exp.replace(t_final=5.0)
    builtin = ctl.make("pd", SEED)
    mine = MyPD(builtin.kp, builtin.kd)
    a = exp.run(builtin, method=method)
    b = exp.run(mine, method=method)
    np.testing.assert_array_equal(a.t, b.t)
    for key in ("q", "qd", "q_ref", "qd_ref", "x", "x_ref"):
        np.testing.assert_allclose(getattr(b, key), getattr(a, key), atol=tol, rtol=0,
                                   err_msg=key)
    scale = np.max(np.abs(a.tau))
    np.testing.assert_allclose(b.tau, a.tau, atol=tol * max(1.0, scale) * 300, rtol=0)
    np.testing.assert_array_equal(b.z, 0.0)
    assert b.controller == {"controller": "my-pd"}
    for key in ("rms_joint", "rms_task", "effort"):
        np.testing.assert_allclose(getattr(b.metrics(), key), getattr(a.metrics(), key),
                                   rtol=max(tol, 1e-9) * 100)


def test_python_controller_sees_the_reference_and_torque_limit_applies():
    seen = []

    class Probe(ctl.Controller):
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            seen.append((t, q_ref.copy(), qd_ref.copy(), qdd_ref.copy()))
            return np.array([100.0, -100.0, 0.5])

    c = ref.Circle()
    res = planarm.simulate(SEED, Probe(), c, 0.05, method="rk4", torque_limit=[10.0, 20.0, 30.0])
    np.testing.assert_array_equal(res.tau, np.tile([10.0, -20.0, 0.5], (6, 1)))
    t, qr, qdr, qddr = seen[7]
    want = c.evaluate(SEED, [t])
    np.testing.assert_allclose(qr, want[0][0], atol=1e-12)
    np.testing.assert_allclose(qdr, want[1][0], atol=1e-12)
    np.testing.assert_allclose(qddr, want[2][0], atol=1e-12)


def test_python_controller_returning_the_wrong_shape():
    class Bad(ctl.Controller):
        name = "bad"

        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            return np.zeros(2)

    with pytest.raises(ConfigError, match=re.escape("bad: compute() must return 3 torques, "
                                                    "got shape (2,)")):
        planarm.simulate(SEED, Bad(), ref.Setpoint([0.0, 0.0, 0.0]), 0.1)


# -- (8) divergence ----------------------------------------------------------------


class SignFault(ctl.Controller):
    """A PD whose feedback sign flips at t = 0.25 s (a wiring fault), with a huge gain:
    from then on it pushes the error up, and the state overflows within a few steps."""

    name = "sign-fault"
    t_fault = 0.25

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        e, ed = q_ref - q, qd_ref - qd
        if t < self.t_fault:
            return 200.0 * e + 40.0 * ed
        return -1e250 * (e - 1e-3) - 1e150 * ed


def check_divergence(info, t_final):
    exc = info.value
    msg = str(exc)
    m = re.search(r"(?:at|by) t = (\S+) s", msg)
    assert m, msg
    assert re.search(r"joint [123] \((angle|velocity|integral)\)", msg), msg
    assert isinstance(exc.t, float) and 0.0 < exc.t < t_final
    assert abs(float(m.group(1)) - exc.t) <= 1e-5 * max(1.0, exc.t)
    assert "partial result" in msg
    p = exc.partial
    assert isinstance(p, planarm.Result)
    assert p.t.shape[0] >= 1 and p.t[-1] <= exc.t + 1e-12
    for key in ("t", "q", "qd", "tau", "q_ref", "qd_ref", "x", "x_ref", "z"):
        arr = getattr(p, key)
        assert arr.shape[0] == p.t.shape[0]
        assert np.all(np.isfinite(arr)), key
    np.testing.assert_allclose(p.t, np.arange(p.t.shape[0]) * 0.01, atol=1e-12)
    return exc


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_python_controller_that_turns_unstable_raises_a_simulation_error(method):
    r = ref.Setpoint([0.5, 0.5, 0.5])
    with pytest.raises(SimulationError) as info:
        planarm.simulate(SEED, SignFault(), r, 2.0, q0=[0.51, 0.5, 0.5], method=method)
    exc = check_divergence(info, 2.0)
    assert isinstance(exc, RuntimeError) and isinstance(exc, planarm.PlanarmError)
    # it failed where the fault struck (the last output before it, at the latest)
    assert SignFault.t_fault - 0.01 - 1e-12 <= exc.t <= SignFault.t_fault + 0.05
    assert exc.partial.t[-1] >= SignFault.t_fault - 0.01 - 1e-12


def test_compiled_rk4_with_huge_gain_and_long_control_period_diverges():
    c = ctl.PD(kp=1e6, kd=0.0)
    with pytest.raises(SimulationError, match="the state stopped being finite") as info:
        planarm.simulate(SEED, c, ref.Setpoint([0.5, 0.5, 0.5]), 5.0, q0=[0.4, 0.5, 0.5],
                         method="rk4", control_dt=0.01)
    exc = check_divergence(info, 5.0)
    # the same loop at a short enough period is stable
    stable = planarm.simulate(SEED, ctl.PD(kp=1e2, kd=10.0), ref.Setpoint([0.5, 0.5, 0.5]), 1.0,
                              q0=[0.4, 0.5, 0.5], method="rk4", control_dt=0.01)
    assert np.all(np.isfinite(stable.q))
    assert exc.partial.controller["controller"] == "pd"


def test_max_steps_guard():
    with pytest.raises(SimulationError, match="more than the allowed number of steps") as info:
        E.get("setpoint").run("pd", max_steps=20)
    check_divergence(info, 5.0)


# -- (9) the Result ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def pd_run():
    return E.get("setpoint").run("pd")


def test_result_grid_and_shapes(pd_run):
    res = pd_run
    N = 501
    assert res.t.shape == (N,) and res.t[0] == 0.0 and res.t[-1] == 5.0
    np.testing.assert_allclose(np.diff(res.t), 0.01, atol=1e-12)
    for key in ("q", "qd", "tau", "q_ref", "qd_ref", "z"):
        assert getattr(res, key).shape == (N, 3), key
    assert res.x.shape == (N, 3) and res.x_ref.shape == (N, 3)
    assert res.n == 3 and res.arm == SEED and res.experiment == "setpoint"
    assert res.arm.name == SEED.name  # the plant as given: no variation was asked for
    np.testing.assert_array_equal(res.q[0], [0.1, 0.1, -0.1])
    np.testing.assert_array_equal(res.qd[0], 0.0)
    np.testing.assert_allclose(res.x, planarm.fk(SEED, res.q), atol=1e-14)
    np.testing.assert_allclose(res.x_ref, planarm.fk(SEED, res.q_ref), atol=1e-14)
    np.testing.assert_array_equal(res.q_ref, np.tile([PI / 4, PI / 6, -PI / 6], (N, 1)))
    np.testing.assert_array_equal(res.z, 0.0)
    # tau is the law at the recorded state
    c = ctl.make("pd", SEED)
    np.testing.assert_allclose(res.tau, c.kp * (res.q_ref - res.q) + c.kd * (res.qd_ref - res.qd),
                               atol=1e-10)
    assert res.method["method"] == "rk45" and res.method["steps"] > 0
    assert res.controller["controller"] == "pd" and res.reference["reference"] == "setpoint"


@pytest.mark.parametrize("t_final,dt_out", [(1.0, 0.05), (0.3, 0.1), (2.0, 0.25)])
@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_result_grid_is_inclusive(t_final, dt_out, method):
    res = planarm.simulate(SEED, ctl.GravityCompensation(), ref.Hold([0.1, 0.2, 0.3]), t_final,
                           dt_out=dt_out, method=method)
    N = int(round(t_final / dt_out)) + 1
    assert res.t.shape == (N,) and res.t[-1] == t_final
    np.testing.assert_allclose(res.t, np.linspace(0.0, t_final, N), atol=1e-12)


def test_q0_none_starts_on_the_reference_and_qd0_none_at_rest():
    c = ref.Circle(phase=0.4)
    res = planarm.simulate(SEED, ctl.make("ctc", SEED), c, 0.1)
    np.testing.assert_allclose(res.q[0], c.initial_state(SEED), atol=1e-15)
    np.testing.assert_array_equal(res.qd[0], 0.0)
    np.testing.assert_allclose(res.x[0, :2], c.task([0.0])[0][0], atol=1e-12)
    np.testing.assert_allclose(res.x_ref[:, :2], c.task(res.t)[0], atol=1e-15)
    q, qd, _ = c.evaluate(SEED, res.t)
    np.testing.assert_allclose(res.q_ref, q, atol=1e-12)
    np.testing.assert_allclose(res.qd_ref, qd, atol=1e-12)
    res2 = planarm.simulate(SEED, ctl.OpenLoop(), ref.Setpoint([0.3, 0.2, 0.1]), 0.1)
    np.testing.assert_array_equal(res2.q[0], [0.3, 0.2, 0.1])
    # a circle for the controller's model is solved on that model
    model = SEED.replace(lengths=[1.05, 0.95, 0.8], com=None, inertia=None)
    res3 = planarm.simulate(SEED, ctl.make("ctc", SEED, model=model), c, 0.1)
    np.testing.assert_allclose(res3.q[0], c.initial_state(model), atol=1e-15)


def test_result_exports(pd_run, tmp_path):
    res = pd_run
    names = (["t"] + [f"{k}{i}" for k in ("q", "qd", "tau", "q_ref", "qd_ref") for i in (1, 2, 3)]
             + ["x", "x_ref", "y", "y_ref", "phi", "phi_ref"])
    res.to_csv(tmp_path / "r.csv")
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[0] == ",".join(names)
    assert len(lines) == 502
    data = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], res.t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(data[:, 1:4], res.q, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(data[:, 7:10], res.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(data[:, 16], res.x[:, 0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(data[:, 19], res.x_ref[:, 1], rtol=1e-9, atol=1e-12)

    res.to_npz(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as z:
        assert {"t", "q", "qd", "tau", "q_ref", "qd_ref", "x", "x_ref", "z",
                "meta"} <= set(z.files)
        for key in ("t", "q", "qd", "tau", "q_ref", "qd_ref", "x", "x_ref", "z"):
            np.testing.assert_array_equal(z[key], getattr(res, key))
        meta = json.loads(str(z["meta"]))
    assert meta["controller"]["controller"] == "pd" and meta["experiment"] == "setpoint"
    assert meta["arm"] == SEED.to_dict()

    text = res.to_json(tmp_path / "r.json")
    assert (tmp_path / "r.json").read_text() == text
    d = json.loads(text)
    from planarm._json import strict

    assert d["metrics"] == strict(res.metrics().to_dict())   # NaN (never settled) is null
    assert "NaN" not in text and "Infinity" not in text
    assert set(d["series"]) == {"t", *names[1:]}
    np.testing.assert_array_equal(d["series"]["q2"], res.q[:, 1])
    assert "series" not in json.loads(res.to_json(series=False))
    assert not list(tmp_path.glob("*.tmp-*"))  # atomic writes leave nothing behind


def test_result_metrics_and_plot(pd_run):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    m = pd_run.metrics()
    assert isinstance(m, planarm.metrics.Metrics)
    e = pd_run.q - pd_run.q_ref
    np.testing.assert_allclose(m.rms_joint, np.sqrt(np.mean(e**2, axis=0)), rtol=1e-14)
    assert m.settling_time is not None and len(m.overshoot) == 3
    before = plt.get_fignums()
    fig = pd_run.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    assert plt.get_fignums() == before  # built without pyplot: nothing to show or close
    assert fig._suptitle.get_text() == "setpoint: pd"
    lines = fig.axes[0].get_lines()
    assert len(lines) == 6
    np.testing.assert_array_equal(lines[0].get_ydata(), pd_run.q[:, 0])
    fig.savefig(__import__("io").BytesIO(), format="png")


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_torque_limit_clips_tau(method):
    limit = np.array([30.0, 15.0, 2.0])
    exp = E.get("setpoint")
    c = ctl.make("ctc", SEED)
    res = exp.run(c, torque_limit=limit, method=method)
    assert np.all(np.abs(res.tau) <= limit)
    assert np.all(np.max(np.abs(res.tau), axis=0) == limit)  # every joint hits its limit
    raw = np.array([c.torque(SEED, t, q, qd, qr, qdr, np.zeros(3))
                    for t, q, qd, qr, qdr in zip(res.t, res.q, res.qd, res.q_ref, res.qd_ref)])
    np.testing.assert_allclose(res.tau, np.clip(raw, -limit, limit), atol=1e-9)
    free = exp.run(c, method=method)
    assert np.max(np.abs(free.tau[:, 0])) > 2 * limit[0]
    # a scalar limit applies to every joint
    res_s = exp.run(c, torque_limit=5.0, method=method)
    assert np.max(np.abs(res_s.tau)) == 5.0


# -- (10) input errors --------------------------------------------------------------


def sim(**kw):
    args = dict(arm=SEED, controller=ctl.OpenLoop(), reference=ref.Setpoint([0.0, 0.0, 0.0]),
                t_final=1.0)
    args.update(kw)
    return planarm.simulate(args.pop("arm"), args.pop("controller"), args.pop("reference"),
                            args.pop("t_final"), **args)


@pytest.mark.parametrize("kw,msg", [
    (dict(method="euler"), "method: expected one of 'rk45', 'rk4', got 'euler'"),
    (dict(t_final=1.005), "dt_out: expected t_final (1.005 s) to be a whole number of output "
                          "steps, got t_final / dt_out = 100.5"),
    (dict(t_final=0.5, dt_out=1.0), "dt_out: expected t_final (0.5 s) to be a whole number of "
                                    "output steps, got t_final / dt_out = 0.5"),
    (dict(t_final=-1.0), "t_final: expected a value > 0, got -1.0"),
    (dict(t_final=np.nan), "t_final: expected a finite number, got nan"),
    (dict(dt_out=0.0), "dt_out: expected a value > 0, got 0.0"),
    (dict(control_dt=1e-3), "control_dt: only used with method='rk4' (digital control); rk45 "
                            "evaluates the controller continuously"),
    (dict(method="rk4", control_dt=0.003), "control_dt: expected dt_out (0.01 s) to be a whole "
                                           "number of control periods, got dt_out / control_dt "
                                           "= 3.33333"),
    (dict(method="rk4", control_dt=0.02), "control_dt: expected dt_out (0.01 s) to be a whole "
                                          "number of control periods, got dt_out / control_dt "
                                          "= 0.5"),
    (dict(method="rk4", control_dt=-1e-3), "control_dt: expected a value > 0, got -0.001"),
    (dict(method="rk4", substeps=0), "substeps: expected an integer >= 1, got 0"),
    (dict(method="rk4", substeps=1.5), "substeps: expected an integer >= 1, got 1.5"),
    (dict(method="rk4", substeps=np.nan), "substeps: expected an integer >= 1, got nan"),
    (dict(method="rk4", substeps=np.inf), "substeps: expected an integer >= 1, got inf"),
    (dict(method="rk4", substeps=2 ** 70),
     "substeps: expected an integer from 1 to 2**53, got 1.18e+21"),
    (dict(max_steps=1e300), "max_steps: expected an integer from 1 to 2**53, got 1e+300"),
    (dict(max_steps=2 ** 53 + 1),
     "max_steps: expected an integer from 1 to 2**53, got 9007199254740993"),
    # an rk4 run's steps are known before it starts (were hours of running)
    (dict(method="rk4", substeps=10 ** 9),
     "max_steps: 1 s at control_dt = 0.001 s and substeps = 1000000000 is 1e+12 RK4 steps, "
     "more than max_steps = 5e+07; raise max_steps, or lengthen control_dt"),
    (dict(method="rk4", max_steps=10),
     "max_steps: 1 s at control_dt = 0.001 s and substeps = 1 is 1000 RK4 steps, more than "
     "max_steps = 10"),
    # a delay longer than the run (a sweep of 1e9 ticks was killed for memory)
    (dict(method="rk4", variation=Variation(delay=1001)),
     "variation: delay: expected at most the run's 1000 control periods, got 1001 (no "
     "computed torque would ever be applied)"),
    # t_final / control_dt rounds past int64 (was: an empty result, or a hang)
    (dict(method="rk4", control_dt=1e-300),
     "control_dt: 1 s at control_dt = 1e-300 s (substeps = 1) is 1e+300 RK4 steps, more "
     "than a run can take (2**53); lengthen control_dt or shorten t_final"),
    # both ratios pass their 1e-9 tolerance, but the periods round to one fewer than the
    # output grid needs (the loop's last sample would be missing)
    (dict(method="rk4", t_final=300 * (1 - 0.99e-9), dt_out=1.0,
          control_dt=1e-6 / (1 - 0.99e-9)),
     "control_dt: expected t_final (300 s) to be a whole number of control periods on the "
     "output grid, got t_final / control_dt = 299999999.406 for 300 output steps of 1000000 "
     "periods"),
    (dict(q0=[0.0, 0.0]), "q0: expected shape (3,) or (B, 3) for this 3-link arm, got (2,)"),
    (dict(q0=np.zeros((2, 3))), "q0: expected shape (3,), got (2, 3)"),
    (dict(q0=[0.0, np.inf, 0.0]), "q0: expected finite values, got inf at joint 2"),
    (dict(qd0=[0.0] * 4), "qd0: expected shape (3,) or (B, 3) for this 3-link arm, got (4,)"),
    (dict(qd0=np.zeros((2, 3))), "qd0: expected shape (3,), got (2, 3)"),
    (dict(torque_limit=0.0), "torque_limit: expected values > 0 N m, got 0.0 at joint 1"),
    (dict(torque_limit=[1.0, -2.0, 3.0]),
     "torque_limit: expected values > 0 N m, got -2.0 at joint 2"),
    (dict(torque_limit=[1.0, 2.0]),
     "torque_limit: expected one value or 3 (one per joint), got 2"),
    (dict(torque_limit=np.nan), "torque_limit: expected values > 0 N m, got nan at joint 1"),
    (dict(torque_limit=True),   # was taken as 1 N m
     "torque_limit: expected a number or one per joint [N m], got True (a bool)"),
    (dict(torque_limit=[None] * 3),   # was reported as nan
     "torque_limit: expected a number or one per joint [N m], got None at index [0]"),
    (dict(rtol=0.0), "rtol: expected a value > 0, got 0.0"),
    # said "the state stopped being finite at t = 0 s" (the error norm overflowed)
    (dict(atol=1e-300), "atol: expected a value >= 1e-150 (below it the error norm overflows "
                        "float64), got 1e-300"),
    # fixed steps: tolerances were taken and ignored (as rk45 refuses control_dt)
    (dict(method="rk4", rtol=1e-3),
     "rtol: only used with method='rk45' (adaptive steps); method='rk4' takes fixed steps "
     "of control_dt / substeps, got rtol=0.001"),
    (dict(method="rk4", atol=1e-6, control_dt=1e-3),
     "atol: only used with method='rk45' (adaptive steps); method='rk4' takes fixed steps "
     "of control_dt / substeps, got atol=1e-06"),
    (dict(method="rk4", engine="mujoco", rtol=1e-3), "rtol: only used with method='rk45'"),
    (dict(controller="pd"), "controller: expected a planarm.controllers.Controller, got str"),
    (dict(controller=ctl.PD), "controller: expected a planarm.controllers.Controller, got type"),
    (dict(reference=np.zeros(3)), "reference: expected a planarm.reference.Reference, got ndarray"),
    (dict(reference="circle"), "reference: expected a planarm.reference.Reference, got str"),
    (dict(arm="seed"), "arm: expected a planarm.PlanarArm, got str"),
    (dict(reference=ref.Setpoint([0.0, 0.0])),
     "Setpoint: q_d: expected 3 joint values for this 3-link arm, got 2"),
])
def test_input_errors(kw, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        sim(**kw)


@pytest.mark.parametrize("kw,start", [
    (dict(torque_limit="abc"), "torque_limit: expected"),
    (dict(method="rk4", substeps="abc"), "substeps: expected an integer >= 1, got 'abc'"),
    (dict(max_steps="abc"), "max_steps: expected"),
    (dict(q0="abc"), "q0: expected"),
    (dict(qd0=["a", "b", "c"]), "qd0: expected"),
])
def test_non_numeric_inputs_are_config_errors(kw, start):
    """A wrong type is a ConfigError naming the argument (as for a wrong value), not a
    bare ValueError from numpy or int()."""
    with pytest.raises(ConfigError, match="^" + re.escape(start)):
        sim(**kw)


@pytest.mark.parametrize("name, value, msg", [
    ("q0", "abc", "q0: expected numbers of shape (3,) or (2, 3), got 'abc'"),
    ("q0", ["a", "b", "c"], "q0: expected numbers of shape (3,) or (2, 3), got 'a' at index [0]"),
    ("qd0", [[0, 0, 0], [0, 0]], "qd0: expected numbers of shape (3,) or (2, 3), got nested "
                                 "sequences of unequal lengths: [[0, 0, 0], [0, 0]]"),
    ("q0", [1j, 0, 0], "q0: expected numbers of shape (3,) or (2, 3), got 1j (a complex "
                       "number) at index [0]"),
    ("qd0", {"a": 1}, "qd0: expected numbers of shape (3,) or (2, 3), got {'a': 1}"),
    ("q0", np.zeros((3, 3)), "q0: expected shape (3,) or (2, 3), got (3, 3)"),
    ("q0", [[0, 0, 0], [0, np.nan, 0]], "scenario 1: q0: expected finite values, got nan at "
                                        "joint 2"),
])
def test_batch_states_are_checked_as_simulate_checks_them(name, value, msg):
    # were a bare ValueError or TypeError from numpy for the wrong types
    pd = ctl.make("pd", SEED)
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        planarm.simulate_batch(SEED, [pd, pd], ref.Setpoint([0.3, 0.2, -0.1]), 0.05,
                               **{name: value})


@pytest.mark.parametrize("kw, msg", [
    ({"substeps": 10 ** 9}, "max_steps: 0.05 s at control_dt = 0.001 s and substeps = "
                            "1000000000 is 5e+10 RK4 steps a scenario, more than max_steps = "
                            "5e+07; raise max_steps, or lengthen control_dt"),
    ({"max_steps": 10}, "max_steps: 0.05 s at control_dt = 0.001 s and substeps = 1 is 50 RK4 "
                        "steps a scenario, more than max_steps = 10"),
    ({"max_steps": 0}, "max_steps: expected an integer from 1 to 2**53, got 0"),
])
def test_a_batch_of_more_steps_than_max_steps_is_refused_before_it_runs(kw, msg):
    # a sweep with substeps = 1e9 or control_dt = 1e-15 ran for hours
    pd = ctl.make("pd", SEED)
    with pytest.raises(ConfigError, match="^" + re.escape(msg)):
        planarm.simulate_batch(SEED, [pd, pd], ref.Setpoint([0.3, 0.2, -0.1]), 0.05, **kw)


@pytest.mark.parametrize("kw, msg", [
    ({"trajectories": "yes"}, "trajectories: expected True or False, got 'yes'"),
    ({"trajectories": 1}, "trajectories: expected True or False, got 1"),
    ({"parallel": "no"}, "parallel: expected True or False, got 'no'"),   # ran in parallel
])
def test_a_batchs_flags_are_bools(kw, msg):
    pd = ctl.make("pd", SEED)
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        planarm.simulate_batch(SEED, [pd, pd], ref.Setpoint([0.3, 0.2, -0.1]), 0.05, **kw)


@pytest.mark.parametrize("kw, msg", [
    # every scenario's: named without "scenario 0: "
    ({"max_output_bytes": 0}, "max_output_bytes: expected an integer >= 1, got 0"),
    ({"torque_limit": np.ones((2, 3))},   # was "got 6"
     "torque_limit: expected one value or 3 (one per joint), got shape (2, 3)"),
    ({"control_dt": 0.3}, "control_dt: expected dt_out (0.01 s) to be a whole number of "
                          "control periods, got dt_out / control_dt = 0.0333333"),
])
def test_a_batchs_shared_arguments_name_no_scenario(kw, msg):
    pd = ctl.make("pd", SEED)
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        planarm.simulate_batch(SEED, [pd, pd], ref.Setpoint([0.3, 0.2, -0.1]), 0.05, **kw)


def test_a_batchs_shared_arguments_name_no_scenario_whatever_the_scenarios():
    # they were told apart from scenario 0's own errors by the message's first word, only
    # when scenario 0 had no variation or environment: with one, "scenario 0: t_final: ..."
    from planarm.uncertainty import Variation

    pd = ctl.make("pd", SEED)
    hold = ref.Setpoint([0.3, 0.2, -0.1])
    wall = planarm.environment.Wall(point=(5.0, 0.0), normal=(-1.0, 0.0))
    for kw in ({"variations": [Variation(payload=1.0)] * 2}, {"environment": [wall, None]}):
        with pytest.raises(ConfigError, match=r"^t_final: expected a value > 0, got -1\.0$"):
            planarm.simulate_batch(SEED, [pd, pd], hold, -1.0, **kw)
        with pytest.raises(ConfigError, match=r"^substeps: expected an integer >= 1, got 0$"):
            planarm.simulate_batch(SEED, [pd, pd], hold, 0.05, substeps=0, **kw)
        with pytest.raises(ConfigError, match=r"^joint_stops: expected True, False or a "):
            planarm.simulate_batch(SEED, [pd, pd], hold, 0.05, joint_stops="yes", **kw)
    # a scenario's own error still names it
    with pytest.raises(ConfigError, match=r"^scenario 1: variation: expected a planarm"):
        planarm.simulate_batch(SEED, [pd, pd], hold, 0.05, variations=[None, "heavy"])


def test_a_batchs_trajectories_must_fit_in_memory_together():
    # 10**7 scenarios' trajectories were a raw MemoryError (max_output_bytes is per scenario)
    pd = ctl.make("pd", SEED)
    hold = ref.Setpoint([0.3, 0.2, -0.1])
    with pytest.raises(ConfigError, match="^" + re.escape(
            "trajectories: expected a request that fits in this machine's ")):
        planarm.simulate_batch(SEED, pd, hold, 20.0, variations=[None] * 10**7,
                               trajectories=True)
    br = planarm.simulate_batch(SEED, [pd, pd], hold, 0.05, trajectories=True)
    assert br.q.shape == (2, 6, 3)


def test_without_the_jit_a_run_is_the_compiled_run(tmp_path):
    """``NUMBA_DISABLE_JIT=1`` (numba's way to debug a law in Python): the loops run as
    Python, the laws and references passed as plain functions, with the compiled
    loops' numbers (rk45 and digital control)."""
    import os
    import subprocess
    import sys

    code = """
import json, planarm
arm = planarm.PlanarArm.seed()
from planarm.controllers import make
a = planarm.simulate(arm, make('pd', arm), planarm.reference.Setpoint([0.5, 0.2, -0.1]), 0.05)
b = planarm.simulate(arm, make('ctc', arm), planarm.reference.Circle(), 0.05, method='rk4',
                     control_dt=1e-3)
print(json.dumps([a.q.tolist(), a.tau.tolist(), b.q.tolist(), b.tau.tolist()]))
"""
    out = {}
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit, NUMBA_CACHE_DIR=str(tmp_path / "c"))
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        out[jit] = [np.asarray(v) for v in json.loads(p.stdout)]
    for compiled, python in zip(out["0"], out["1"]):
        np.testing.assert_allclose(python, compiled, rtol=1e-12, atol=1e-12)
