"""Tests of planarm.controllers: every law against its documented formula.

The reference for each law is the formula of its docstring written out here with
the public dynamics functions of the *controller's model*
(``planarm.mass_matrix``, ``coriolis_vector``, ``gravity_vector``), on random arms
of 2..5 links whose model differs from the plant. Anti-windup of the PID is
checked through the simulator (the only place the integral evolves), the
defaults of ``controllers.make`` against ``design.max_inertia_gains`` and the
straight-arm inertia, and every error path with its message.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planarm
from planarm import ConfigError, PlanarArm, controllers as ctl, design
from planarm import reference as ref

PI = np.pi
SEED = PlanarArm.seed()


# -- strategies ---------------------------------------------------------------------


@st.composite
def plant_model_state(draw, min_n=2, max_n=5):
    """A random plant, a model of it with other masses/com/inertia/gravity, a state,
    a reference and per-joint gains."""
    n = draw(st.integers(min_n, max_n))
    fl = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=n, max_size=n)  # noqa: E731
    lengths = np.array(draw(fl(0.2, 2.0)))
    plant = PlanarArm(lengths, draw(fl(0.1, 5.0)), com=np.array(draw(fl(0.0, 1.0))) * lengths,
                      inertia=draw(fl(1e-3, 1.0)), gravity=draw(st.floats(0.0, 20.0)))
    model = PlanarArm(lengths * np.array(draw(fl(0.8, 1.2))), draw(fl(0.1, 5.0)),
                      inertia=draw(fl(1e-3, 1.0)), gravity=draw(st.floats(0.0, 20.0)))
    vec = lambda lo, hi: np.array(draw(fl(lo, hi)))  # noqa: E731
    state = dict(t=draw(st.floats(0.0, 10.0)), q=vec(-PI, PI), qd=vec(-3.0, 3.0),
                 q_ref=vec(-PI, PI), qd_ref=vec(-3.0, 3.0), qdd_ref=vec(-5.0, 5.0))
    gains = {k: vec(0.0, 300.0) for k in ("kp", "kd", "ki")}
    gains["lam"] = vec(0.1, 20.0)
    gains["ks"] = vec(0.0, 60.0)
    gains["z"] = vec(-1.0, 1.0)
    return plant, model, state, gains


def M_C_G(model, q, qd):
    return (planarm.mass_matrix(model, q), planarm.coriolis_vector(model, q, qd),
            planarm.gravity_vector(model, q))


def tau_of(c, plant, s, **kw):
    return c.torque(plant, s["t"], s["q"], s["qd"], s["q_ref"], s["qd_ref"], s["qdd_ref"], **kw)


def close(a, b, scale=1.0):
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * max(1.0, scale))


# -- each law against its formula ---------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(plant_model_state())
def test_open_loop_is_zero(case):
    plant, model, s, _ = case
    np.testing.assert_array_equal(tau_of(ctl.OpenLoop(model=model), plant, s), 0.0)


@settings(max_examples=40, deadline=None)
@given(plant_model_state())
def test_pd_formula(case):
    plant, model, s, g = case
    e, ed = s["q_ref"] - s["q"], s["qd_ref"] - s["qd"]
    want = g["kp"] * e + g["kd"] * ed
    close(tau_of(ctl.PD(g["kp"], g["kd"], model=model), plant, s), want, np.abs(want).max())
    # a scalar gain applies to every joint
    close(tau_of(ctl.PD(7.0, 3.0), plant, s), 7.0 * e + 3.0 * ed)


@settings(max_examples=40, deadline=None)
@given(plant_model_state())
def test_pd_gravity_formula_uses_the_model(case):
    plant, model, s, g = case
    _, _, G = M_C_G(model, s["q"], s["qd"])
    want = g["kp"] * (s["q_ref"] - s["q"]) + g["kd"] * (s["qd_ref"] - s["qd"]) + G
    close(tau_of(ctl.PDGravity(g["kp"], g["kd"], model=model), plant, s), want,
          np.abs(want).max())
    # without model= the plant's own G is used
    want_p = want - G + planarm.gravity_vector(plant, s["q"])
    close(tau_of(ctl.PDGravity(g["kp"], g["kd"]), plant, s), want_p, np.abs(want_p).max())


@settings(max_examples=40, deadline=None)
@given(plant_model_state())
def test_pid_formula(case):
    plant, model, s, g = case
    want = (g["kp"] * (s["q_ref"] - s["q"]) + g["ki"] * g["z"]
            + g["kd"] * (s["qd_ref"] - s["qd"]))
    c = ctl.PID(g["kp"], g["ki"], g["kd"], model=model)
    close(tau_of(c, plant, s, z=g["z"]), want, np.abs(want).max())
    # z defaults to zero
    close(tau_of(c, plant, s), want - g["ki"] * g["z"], np.abs(want).max())


@settings(max_examples=40, deadline=None)
@given(plant_model_state())
def test_gravity_compensation_formula(case):
    plant, model, s, _ = case
    close(tau_of(ctl.GravityCompensation(model=model), plant, s),
          planarm.gravity_vector(model, s["q"]))
    close(tau_of(ctl.GravityCompensation(), plant, s), planarm.gravity_vector(plant, s["q"]))


@settings(max_examples=40, deadline=None)
@given(plant_model_state())
def test_computed_torque_formula(case):
    plant, model, s, g = case
    M, Cqd, G = M_C_G(model, s["q"], s["qd"])
    a = s["qdd_ref"] + g["kd"] * (s["qd_ref"] - s["qd"]) + g["kp"] * (s["q_ref"] - s["q"])
    want = M @ a + Cqd + G
    got = tau_of(ctl.ComputedTorque(kp=g["kp"], kd=g["kd"], model=model), plant, s)
    close(got, want, np.abs(want).max())


@settings(max_examples=40, deadline=None)
@given(plant_model_state())
def test_joint_impedance_formula_and_equals_computed_torque(case):
    plant, model, s, g = case
    M, Cqd, G = M_C_G(model, s["q"], s["qd"])
    a = s["qdd_ref"] - g["kd"] * (s["qd"] - s["qd_ref"]) - g["kp"] * (s["q"] - s["q_ref"])
    want = M @ a + Cqd + G
    imp = tau_of(ctl.JointImpedance(kp=g["kp"], kd=g["kd"], model=model), plant, s)
    close(imp, want, np.abs(want).max())
    ctc = tau_of(ctl.ComputedTorque(kp=g["kp"], kd=g["kd"], model=model), plant, s)
    np.testing.assert_array_equal(imp, ctc)


def smc_reference(model, s, lam, ks, eps, f):
    M, Cqd, G = M_C_G(model, s["q"], s["qd"])
    ed = s["qd"] - s["qd_ref"]
    sv = ed + lam * (s["q"] - s["q_ref"])
    return M @ (s["qdd_ref"] - lam * ed - ks * f(sv / eps)) + Cqd + G


SWITCH = {"sat": lambda x: np.clip(x, -1.0, 1.0), "sign": np.sign, "tanh": np.tanh}


@pytest.mark.parametrize("switching", ["sat", "sign", "tanh"])
@settings(max_examples=30, deadline=None)
@given(case=plant_model_state(), eps=st.floats(1e-3, 5.0))
def test_sliding_mode_formula(switching, case, eps):
    plant, model, s, g = case
    c = ctl.SlidingMode(g["lam"], g["ks"], eps=eps, switching=switching, model=model)
    want = smc_reference(model, s, g["lam"], g["ks"], eps, SWITCH[switching])
    close(tau_of(c, plant, s), want, np.abs(want).max())


def test_sliding_mode_switching_functions_at_chosen_surface_values():
    """States built so that s / eps takes chosen values inside and outside the layer;
    the three switching functions must then differ exactly as sat, sign and tanh."""
    arm = SEED
    model = SEED.replace(masses=[1.7, 1.2, 0.9], com=None, inertia=None)
    lam, ks, eps = np.array([10.0, 8.0, 6.0]), np.array([50.0, 40.0, 30.0]), 0.02
    q = np.array([0.3, -0.4, 0.2])
    q_ref = np.array([0.25, -0.3, 0.1])
    qd_ref = np.array([0.5, -0.2, 0.1])
    qdd_ref = np.array([1.0, 0.0, -1.0])
    M, _, _ = M_C_G(model, q, qd_ref)
    for ratio in ([-3.0, 0.5, 0.0], [0.25, -0.999, 2.0], [1.0, -1.0, 0.0]):
        ratio = np.array(ratio)
        qd = qd_ref + ratio * eps - lam * (q - q_ref)  # so that s = ratio * eps
        s = dict(t=0.0, q=q, qd=qd, q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref)
        taus = {sw: tau_of(ctl.SlidingMode(lam, ks, eps=eps, switching=sw, model=model), arm, s)
                for sw in SWITCH}
        for sw, f in SWITCH.items():
            close(taus[sw], smc_reference(model, s, lam, ks, eps, f), 100.0)
        # differences between laws are M ks (f1 - f2) exactly
        M = planarm.mass_matrix(model, q)
        close(taus["sat"] - taus["sign"],
              M @ (-ks * (np.clip(ratio, -1, 1) - np.sign(ratio))), 100.0)
        close(taus["sat"] - taus["tanh"],
              M @ (-ks * (np.clip(ratio, -1, 1) - np.tanh(ratio))), 100.0)
    # sign(0) is 0: on the surface the switching term vanishes for every function
    qd = qd_ref - lam * (q - q_ref)
    s = dict(t=0.0, q=q, qd=qd, q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref)
    t_sign = tau_of(ctl.SlidingMode(lam, ks, eps=eps, switching="sign", model=model), arm, s)
    t_zero = tau_of(ctl.SlidingMode(lam, 0.0, eps=eps, switching="sign", model=model), arm, s)
    close(t_sign, t_zero, 100.0)


def test_torque_limit_in_torque_clips_symmetrically():
    s = dict(t=0.0, q=np.zeros(3), qd=np.zeros(3), q_ref=np.array([1.0, -1.0, 0.01]),
             qd_ref=np.zeros(3), qdd_ref=np.zeros(3))
    c = ctl.PD(kp=100.0, kd=0.0)
    np.testing.assert_allclose(tau_of(c, SEED, s), [100.0, -100.0, 1.0])
    np.testing.assert_allclose(tau_of(c, SEED, s, torque_limit=5.0), [5.0, -5.0, 1.0])
    np.testing.assert_allclose(tau_of(c, SEED, s, torque_limit=[50.0, 20.0, 0.5]),
                               [50.0, -20.0, 0.5])


def test_user_controller_torque_calls_compute():
    class Mine(ctl.Controller):
        name = "mine"

        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            return [t, q[0], qdd_ref[2]]

    c = Mine()
    assert not c.compiled and ctl.PD(1, 1).compiled
    s = dict(t=0.5, q=np.array([1.0, 2.0, 3.0]), qd=np.zeros(3), q_ref=np.zeros(3),
             qd_ref=np.zeros(3), qdd_ref=np.array([0.0, 0.0, 9.0]))
    out = tau_of(c, SEED, s)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [0.5, 1.0, 9.0])


# -- PID anti-windup, through the simulator -------------------------------------------


def _pid_run(**kw):
    c = ctl.PID(kp=[200.0, 60.0, 10.0], ki=[150.0, 50.0, 8.0], kd=[60.0, 15.0, 2.0],
                **kw.pop("pid", {}))
    r = ref.Setpoint([1.2, -0.6, 0.4])
    return planarm.simulate(SEED, c, r, 3.0, q0=np.zeros(3), **kw), c


def test_pid_integral_is_the_integral_of_the_error_without_saturation():
    res, _ = _pid_run()
    e = res.q_ref - res.q
    # z(t) = int_0^t e dt; trapezoid on the 10 ms grid is accurate to ~1e-5 here
    want = np.concatenate([np.zeros((1, 3)),
                           np.cumsum(0.5 * (e[1:] + e[:-1]) * np.diff(res.t)[:, None], axis=0)])
    np.testing.assert_allclose(res.z, want, atol=2e-4)
    assert np.max(np.abs(res.z)) > 0.05  # the integral is not trivially small


def test_pid_anti_windup_stops_integration_while_saturated_in_the_pushing_direction():
    limit = np.array([40.0, 12.0, 2.0])
    res, c = _pid_run(torque_limit=limit)
    free, _ = _pid_run()
    e = res.q_ref - res.q
    # the torque the law asks for (before the limit), at every output state
    raw = np.array([c.torque(SEED, t, q, qd, qr, qdr, np.zeros(3), z=z)
                    for t, q, qd, qr, qdr, z in zip(res.t, res.q, res.qd, res.q_ref,
                                                    res.qd_ref, res.z)])
    assert np.all(np.abs(res.tau) <= limit + 1e-12)
    pushing = (np.abs(raw) > limit) & (np.sign(raw) == np.sign(e * c.ki))
    both = pushing[1:] & pushing[:-1]  # consecutive samples inside a saturated stretch
    for i in range(3):
        assert both[:, i].sum() >= 10, f"joint {i + 1} never saturates: test does not test"
        dz = np.diff(res.z[:, i])[both[:, i]]
        # without anti-windup z would change by ~ e dt per step (>= 1e-3 here)
        assert np.max(np.abs(dz)) < 1e-9, f"joint {i + 1}: z kept integrating while saturated"
        de = np.abs(e[:-1, i][both[:, i]]) * 0.01
        assert np.max(de) > 1e-3
    # the integral of the saturated run stays well below the free integral of its error
    assert np.max(np.abs(res.z[:, 0])) < np.max(np.abs(np.cumsum(e[:, 0]) * 0.01))
    assert not np.allclose(res.z, free.z)


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_pid_anti_windup_integral_limit(method):
    lim = 0.05
    res, _ = _pid_run(pid={"integral_limit": lim}, method=method)
    free, _ = _pid_run(method=method)
    assert np.max(np.abs(free.z)) > 4 * lim  # the bound is active
    # conditional integration: z stops at the bound (to within one control tick or a step
    # of the adaptive integrator across the switch)
    slack = 1e-3 if method == "rk4" else 1e-6
    assert np.max(np.abs(res.z)) <= lim + slack
    assert np.max(np.abs(res.z)) >= lim - 1e-9  # it reaches the bound
    at = np.abs(res.z[:, 0]) >= lim - 1e-9
    # once at the bound with an error that keeps pushing, z does not move
    e = res.q_ref - res.q
    push = at[:-1] & at[1:] & (np.sign(e[:-1, 0]) == np.sign(res.z[:-1, 0]))
    assert push.sum() > 5
    assert np.max(np.abs(np.diff(res.z[:, 0])[push])) <= slack


# -- make(): defaults -----------------------------------------------------------------


def straight_arm_inertia(arm):
    """For links with the centre of mass on the link the diagonal of M is largest for
    the straight arm q = 0 (every distance from joint i to a later centre of mass is
    largest); checked below against random configurations."""
    return np.diag(planarm.mass_matrix(arm, np.zeros(arm.n)))


@pytest.mark.parametrize("arm", [SEED, PlanarArm([0.7, 1.1, 0.4, 0.9], [1.0, 2.0, 0.5, 1.5]),
                                 PlanarArm([0.5, 1.5], [3.0, 1.0])], ids=["seed", "n4", "n2"])
def test_max_inertia_is_the_straight_arm(arm):
    m = straight_arm_inertia(arm)
    d = design.max_inertia_gains(arm)
    np.testing.assert_allclose(d.m_max, m, rtol=1e-12)
    Q = np.random.default_rng(0).uniform(-PI, PI, (2000, arm.n))
    assert np.all(np.diagonal(planarm.mass_matrix(arm, Q), axis1=1, axis2=2) <= m + 1e-12)


@pytest.mark.parametrize("name,damping", [("pd", "kd"), ("pdg", "kd"), ("ctc", "kd"),
                                          ("impedance", "kd")])
@pytest.mark.parametrize("zeta,wn", [(None, None), (0.7, 3.0)])
def test_make_default_gains_are_the_max_inertia_design(name, damping, zeta, wn):
    kw = {} if zeta is None else {"zeta": zeta, "wn": wn}
    z, w = (1.0, 5.0) if zeta is None else (zeta, wn)
    c = ctl.make(name, SEED, **kw)
    assert type(c) is ctl.CONTROLLERS[name]
    d = design.max_inertia_gains(SEED, zeta=z, wn=w)
    np.testing.assert_allclose(c.kp, d.kp, rtol=1e-12)
    np.testing.assert_allclose(getattr(c, damping), d.kd, rtol=1e-12)
    M = straight_arm_inertia(SEED)
    np.testing.assert_allclose(c.kp, w**2 * M, rtol=1e-12)
    np.testing.assert_allclose(getattr(c, damping), 2.0 * z * w * M, rtol=1e-12)


def test_make_designs_on_the_model_and_passes_it_on():
    model = SEED.replace(masses=[3.0, 1.0, 2.0], inertia=None)
    c = ctl.make("ctc", SEED, model=model)
    assert c.model is model
    np.testing.assert_allclose(c.kp, 25.0 * straight_arm_inertia(model), rtol=1e-12)
    assert not np.allclose(c.kp, 25.0 * straight_arm_inertia(SEED))


def test_make_explicit_gains_override_the_design():
    c = ctl.make("pd", SEED, kp=[1.0, 2.0, 3.0])
    np.testing.assert_array_equal(c.kp, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(c.kd, design.max_inertia_gains(SEED).kd)


def test_make_smc_defaults_are_table_8():
    c = ctl.make("smc", SEED)
    assert isinstance(c, ctl.SlidingMode)
    np.testing.assert_array_equal(np.broadcast_to(c.lam, (3,)), 10.0)
    np.testing.assert_array_equal(c.ks, [50.0, 40.0, 30.0])
    assert c.eps == 0.01 and c.switching == "sat"
    c2 = ctl.make("smc", SEED, zeta=0.5, wn=4.0, eps=0.1, switching="tanh")
    np.testing.assert_array_equal(np.broadcast_to(c2.lam, (3,)), 4.0)
    assert c2.eps == 0.1 and c2.switching == "tanh"
    c3 = ctl.make("smc", PlanarArm([1.0] * 4, [1.0] * 4), ks=[1, 2, 3, 4], lam=3)
    np.testing.assert_array_equal(c3.ks, [1, 2, 3, 4])


@pytest.mark.parametrize("wn", [5.0, 2.0])
def test_make_pid_places_a_triple_pole_at_minus_wn(wn):
    c = ctl.make("pid", SEED, wn=wn)
    M = straight_arm_inertia(SEED)
    for i in range(3):
        # M s^3 + kd s^2 + kp s + ki = 0 for the joint on its largest inertia
        roots = np.roots([M[i], c.kd[i], c.kp[i], c.ki[i]])
        np.testing.assert_allclose(roots.real, -wn, atol=1e-3 * wn)
        np.testing.assert_allclose(roots.imag, 0.0, atol=1e-3 * wn)
    assert c.integral_limit == np.inf


@pytest.mark.parametrize("name,cls", [("open", ctl.OpenLoop), ("gravity", ctl.GravityCompensation)])
def test_make_model_free_laws(name, cls):
    model = SEED.replace(masses=[1.0, 1.0, 1.0], inertia=None)
    c = ctl.make(name, SEED, model=model)
    assert type(c) is cls and c.model is model


def test_parameters_lists_what_make_accepts():
    for name in ctl.CONTROLLERS:
        p = ctl.parameters(name)
        assert isinstance(p, dict)
        p["__mutated__"] = 1
        assert "__mutated__" not in ctl.parameters(name)  # a copy


def test_describe_and_repr():
    c = ctl.PD(kp=[1, 2, 3], kd=0.5)
    assert c.describe() == {"controller": "pd", "kp": [1.0, 2.0, 3.0], "kd": 0.5}
    assert repr(c) == "PD(kp=[1.0, 2.0, 3.0], kd=0.5)"
    model = SEED.replace(masses=[1, 1, 1], inertia=None)
    assert ctl.GravityCompensation(model=model).describe()["model"] == model.to_dict()


# -- error paths ---------------------------------------------------------------------


def raises(match, fn, *a, **kw):
    with pytest.raises(ConfigError, match=match) as info:
        fn(*a, **kw)
    return info.value


@pytest.mark.parametrize("kw,msg", [
    ({"kp": -1.0, "kd": 1.0}, "pd: kp: expected values >= 0.0, got -1.0 at value"),
    ({"kp": [1.0, -2.0, 3.0], "kd": 1.0}, "pd: kp: expected values >= 0.0, got -2.0 at joint 2"),
    ({"kp": 1.0, "kd": [1.0, np.nan]}, "pd: kd: expected finite values, got nan at joint 2"),
    ({"kp": 1.0, "kd": np.inf}, "pd: kd: expected finite values, got inf at value"),
    ({"kp": "stiff", "kd": 1.0}, "pd: kp: expected a number or one number per joint, got 'stiff'"),
    ({"kp": [[1.0, 2.0]], "kd": 1.0}, r"pd: kp: expected one number per joint, got shape \(1, 2\)"),
])
def test_bad_gain(kw, msg):
    raises(re.escape(msg) if "\\(" not in msg else msg, ctl.PD, **kw)


def test_bad_gains_of_other_laws():
    raises(re.escape("smc: lam: expected values > 0, got 0.0 at value"), ctl.SlidingMode, 0.0, 1.0)
    raises(re.escape("smc: ks: expected values >= 0.0, got -1.0 at joint 3"),
           ctl.SlidingMode, 1.0, [1.0, 1.0, -1.0])
    raises(re.escape("ctc: kd: expected values >= 0.0, got -3.0 at value"),
           ctl.ComputedTorque, 1.0, -3.0)
    raises(re.escape("impedance: kp: expected finite values, got nan at value"),
           ctl.JointImpedance, np.nan, 1.0)
    raises(re.escape("pid: ki: expected values >= 0.0, got -1.0 at value"), ctl.PID, 1.0, -1.0, 1.0)
    raises(re.escape("pdg: kd: expected values >= 0.0, got -1.0 at value"), ctl.PDGravity,
           1.0, -1.0)


@pytest.mark.parametrize("lim", [0.0, -1.0, np.nan])
def test_bad_integral_limit(lim):
    raises(re.escape(f"pid: integral_limit: expected a value > 0, got {float(lim)}"),
           ctl.PID, 1.0, 1.0, 1.0, integral_limit=lim)


@pytest.mark.parametrize("eps", [0.0, -0.1, np.nan, np.inf])
def test_bad_eps(eps):
    raises(re.escape(f"smc: eps: expected a finite value > 0, got {float(eps)}"),
           ctl.SlidingMode, 10.0, 50.0, eps=eps)


def test_bad_switching():
    raises(re.escape("smc: switching: expected one of 'sat', 'sign', 'tanh', got 'relay'"),
           ctl.SlidingMode, 10.0, 50.0, switching="relay")


@pytest.mark.parametrize("c,msg", [
    (ctl.PD(kp=[1.0, 2.0], kd=1.0), "pd: kp: expected 3 values (one per joint), got 2"),
    (ctl.ComputedTorque(kp=1.0, kd=[1.0, 2.0, 3.0, 4.0]),
     "ctc: kd: expected 3 values (one per joint), got 4"),
    (ctl.SlidingMode([1.0, 2.0], 5.0), "smc: lam: expected 3 values (one per joint), got 2"),
    (ctl.PID(1.0, [1.0], 1.0), "pid: ki: expected 3 values (one per joint), got 1"),
])
def test_wrong_length_gain_at_simulate_time(c, msg):
    raises(re.escape(msg), planarm.simulate, SEED, c, ref.Setpoint([0.0, 0.0, 0.0]), 0.1)
    raises(re.escape(msg), c.torque, SEED, 0.0, *([np.zeros(3)] * 5))


def test_unknown_controller_name():
    msg = ("unknown controller 'hinf'; expected one of "
           + ", ".join(ctl.CONTROLLERS))
    raises(re.escape(msg), ctl.make, "hinf", SEED)
    raises(re.escape(msg), ctl.parameters, "hinf")
    assert {"open", "pd", "ctc", "gravity", "impedance", "smc", "pdg", "pid"} <= set(
        ctl.CONTROLLERS)


@pytest.mark.parametrize("name,bad,accepted", [
    ("pd", "kv", "kp, kd, zeta, wn"),
    ("ctc", "ki", "kp, kd, zeta, wn"),
    ("smc", "kp", "lam, ks, eps, switching, zeta, wn"),
    ("open", "kp", "none"),
])
def test_unknown_parameter(name, bad, accepted):
    raises(re.escape(f"controller {name!r}: unknown parameter {bad!r}; accepted: {accepted}"),
           ctl.make, name, SEED, **{bad: 1.0})


@pytest.mark.parametrize("name,gain,rule", [
    ("pd", "kp", "wn^2 M_ii,max"),
    ("pid", "kp", "3 wn^2 M_ii,max"),
    ("osc", "kp", "wn^2"),
    ("lqr", "wq", "(wn^2 M_ii,max)^2"),
])
def test_a_design_rule_past_float64_is_a_config_error(name, gain, rule):
    # a natural frequency of 1e200 rad/s: wn^2 overflows (was Python's OverflowError)
    raises("^" + re.escape(f"controller {name!r}: {gain} = {rule} with zeta = 1, wn = 1e+200 "
                           f"rad/s is not a finite number; expected a smaller zeta or wn, or "
                           f"give {gain}") + "$", ctl.make, name, SEED, wn=1e200)
    assert np.all(np.isfinite(getattr(ctl.make(name, SEED, wn=1e50), gain)))   # still finite


def test_gains_designed_past_float64_are_a_config_error():
    from planarm.design import max_inertia_gains

    raises("^" + re.escape("zeta, wn: kp = wn^2 M_ii,max and kd = 2 zeta wn M_ii,max with "
                           "zeta = 1e+300, wn = 1e+10 rad/s are not finite numbers; expected a "
                           "smaller zeta or wn") + "$", max_inertia_gains, SEED, zeta=1e300,
           wn=1e10)
    raises("^zeta, wn: ", ctl.make, "impedance", SEED, zeta=1e300, wn=1e10)


@pytest.mark.parametrize("name", ["open", "gravity", "smc", "osc", "cartesian"])
def test_make_checks_the_arm_and_the_model(name):
    raises("^" + re.escape("arm: expected a planarm.PlanarArm, got str") + "$", ctl.make,
           name, "x")
    raises("^" + re.escape("model: expected a planarm.PlanarArm, got int") + "$", ctl.make,
           name, SEED, model=3)


def test_smc_without_ks_on_a_four_link_arm():
    arm4 = PlanarArm([1.0, 1.0, 0.5, 0.5], [1.0, 1.0, 1.0, 1.0])
    raises(re.escape("controller 'smc': ks has no default for a 4-link arm (Table 8's values "
                     "are for 3 links); give ks"), ctl.make, "smc", arm4)


def test_model_errors():
    raises(re.escape("pd: model: expected a planarm.PlanarArm, got str"),
           ctl.PD, 1.0, 1.0, model="arm")
    c = ctl.GravityCompensation(model=PlanarArm([1.0, 1.0], [1.0, 1.0]))
    raises(re.escape("gravity: model has 2 links but the plant has 3"),
           planarm.simulate, SEED, c, ref.Setpoint([0.0, 0.0, 0.0]), 0.1)


def test_make_bad_design_values():
    raises(re.escape("wn: expected a value > 0, got 0.0"), ctl.make, "pd", SEED, wn=0.0)
    raises(re.escape("zeta: expected a value > 0, got -1.0"), ctl.make, "ctc", SEED, zeta=-1.0)


def test_ctc_kv_is_a_deprecated_name_of_kd():
    with pytest.warns(DeprecationWarning, match="'kv' is deprecated, use 'kd'"):
        c = ctl.ComputedTorque(kp=1.0, kv=2.0)
    assert float(c.kd) == 2.0
    with pytest.warns(DeprecationWarning, match="kv is deprecated"):
        assert float(c.kv) == 2.0
    with pytest.warns(DeprecationWarning):
        assert float(ctl.make("ctc", SEED, kv=3.0).kd) == 3.0
    raises("give 'kd' or its old name 'kv', not both", ctl.ComputedTorque, kp=1.0, kd=1.0,
           kv=2.0)
