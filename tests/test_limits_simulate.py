"""Joint stops in simulate: a stiff unilateral spring-damper at the arm's position
limits, in the rk45 and rk4 loops and in simulate_batch; at rest on a stop the joint
penetrates by the closed form k delta = load; without stops a run is bit-for-bit the
run of the arm without limits; Result.limit_events says when and for how long."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

import planarm
from planarm import ConfigError, PlanarArm
from planarm.controllers import OpenLoop
from planarm.environment import ContactStiffnessWarning
from planarm.limits import DEFAULT_DAMPING, DEFAULT_STIFFNESS, JointStops, LimitEvent
from planarm.reference import Hold
from planarm.uncertainty import Variation

# one link, horizontal at rest, falls under gravity onto its lower stop at -0.5 rad
ONE = PlanarArm([1.0], [2.0], q_min=[-0.5])


def _rest_angle(arm, k):
    """The angle at rest on the lower stop: k delta = m g c cos(q_min - delta)."""
    m, c, g, lo = arm.masses[0], arm.com[0], arm.gravity, arm.q_min[0]
    delta = brentq(lambda d: k * d - m * g * c * math.cos(lo - d), 0.0, 0.5)
    return lo - delta


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_a_link_falling_onto_its_stop_rests_at_the_spring_balance(method):
    res = planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 3.0, method=method)
    assert res.q[-1, 0] == pytest.approx(_rest_angle(ONE, DEFAULT_STIFFNESS), abs=1e-8)
    assert abs(res.qd[-1, 0]) < 1e-6
    assert res.q[-1, 0] < ONE.q_min[0]                     # it penetrates the stop ...
    assert ONE.q_min[0] - res.q.min() < 0.05               # ... by little
    assert res.method["joint_stops"] == {"stiffness": DEFAULT_STIFFNESS,
                                         "damping": DEFAULT_DAMPING}
    events = res.limit_events
    assert all(isinstance(e, LimitEvent) and e.joint == 1 and e.which == "q_min"
               for e in events)
    first, last = events[0], events[-1]
    # free fall from rest to the stop: the pendulum's time to swing 0.5 rad, from its ODE
    from scipy.integrate import solve_ivp
    I = ONE.inertia[0] + ONE.masses[0] * ONE.com[0] ** 2
    hit = solve_ivp(lambda t, x: [x[1], -ONE.masses[0] * 9.81 * ONE.com[0] * math.cos(x[0]) / I],
                    (0, 1), [0.0, 0.0], events=lambda t, x: x[0] + 0.5, rtol=1e-11,
                    atol=1e-12).t_events[0][0]
    assert first.t_start == pytest.approx(hit, abs=1e-3)   # interpolated: < dt_out / 10
    assert last.t_end == res.t[-1]                         # still on the stop at the end
    assert res.limit_time[0] == pytest.approx(sum(e.duration for e in events))
    assert res.limit_time[0] > 2.0


def test_a_stiffer_stop_penetrates_less_by_the_closed_form():
    stops = JointStops(stiffness=4e4, damping=100.0)
    res = planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 3.0, joint_stops=stops)
    assert res.q[-1, 0] == pytest.approx(_rest_angle(ONE, 4e4), abs=1e-8)
    assert res.method["joint_stops"] == {"stiffness": 4e4, "damping": 100.0}


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_the_seed_arm_rests_on_three_stops_where_k_delta_balances_gravity(method):
    from scipy.optimize import fsolve

    arm = PlanarArm.seed().replace(q_min=[-0.2, -0.3, -0.4])
    res = planarm.simulate(arm, OpenLoop(), Hold([0.0, 0.0, 0.0]), 5.0, method=method)
    # at rest every joint presses its lower stop: k (q_min - q) = G(q)
    q_rest = fsolve(lambda q: DEFAULT_STIFFNESS * (arm.q_min - q)
                    - planarm.gravity_vector(arm, q), arm.q_min, xtol=1e-12)
    np.testing.assert_allclose(res.q[-1], q_rest, atol=1e-6)
    assert np.abs(res.qd[-1]).max() < 1e-4
    assert np.all(res.q[-1] < arm.q_min)
    assert {e.joint for e in res.limit_events} == {1, 2, 3}


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_without_stops_a_run_is_bit_for_bit_the_run_without_limits(method):
    arm = PlanarArm.seed()
    limited = arm.replace(q_min=-3.0, q_max=3.0)         # never reached by the circle
    exp = planarm.experiments.get("circle")
    ctrl = planarm.controllers.make("ctc", arm)
    kw = dict(method=method, dt_out=0.01)
    base = planarm.simulate(arm, ctrl, exp.reference, 1.0, **kw)
    off = planarm.simulate(limited, ctrl, exp.reference, 1.0, joint_stops=False, **kw)
    on = planarm.simulate(limited, ctrl, exp.reference, 1.0, **kw)   # stops, never touched
    for r in (off, on):
        np.testing.assert_array_equal(r.q, base.q)
        np.testing.assert_array_equal(r.qd, base.qd)
        np.testing.assert_array_equal(r.tau, base.tau)
    assert "joint_stops" not in off.method and "joint_stops" in on.method
    assert on.limit_events == [] and on.limit_time.tolist() == [0.0, 0.0, 0.0]


def test_the_arms_torque_limits_are_the_default_torque_limit():
    arm = PlanarArm.seed()
    ctrl = planarm.controllers.make("pd", arm)
    ref = Hold([0.5, 0.3, -0.2])
    given = planarm.simulate(arm, ctrl, ref, 0.5, q0=[0.0, 0.0, 0.0], torque_limit=[5.0, 4.0, 3.0])
    from_arm = planarm.simulate(arm.replace(tau_max=[5.0, 4.0, 3.0]), ctrl, ref, 0.5,
                                q0=[0.0, 0.0, 0.0])
    np.testing.assert_array_equal(from_arm.tau, given.tau)
    peak = np.abs(given.tau).max(axis=0)
    assert peak[:2].tolist() == [5.0, 4.0] and peak[2] <= 3.0   # joints 1, 2 saturate
    wins = planarm.simulate(arm.replace(tau_max=1.0), ctrl, ref, 0.5, q0=[0.0, 0.0, 0.0],
                            torque_limit=[5.0, 4.0, 3.0])   # a given torque_limit wins
    np.testing.assert_array_equal(wins.tau, given.tau)


def test_speed_limit_events_are_reported():
    arm = ONE.replace(q_min=None, qd_max=2.0)
    res = planarm.simulate(arm, OpenLoop(), Hold([0.0]), 1.0)
    ev = [e for e in res.limit_events if e.which == "qd_max"]
    assert ev and ev[0].joint == 1
    k = np.searchsorted(res.t, ev[0].t_start)
    assert abs(res.qd[k, 0]) > 2.0 and abs(res.qd[k - 1, 0]) <= 2.0
    assert res.limit_time.tolist() == [0.0]               # speed is not a stop


def test_simulate_batch_models_the_stops_in_every_scenario():
    stops = [JointStops(stiffness=k) for k in (1e4, 2e4)]
    br = planarm.simulate_batch(ONE, [OpenLoop(), OpenLoop()], Hold([0.0]), 3.0,
                                trajectories=True)
    assert br.status.tolist() == [0, 0]
    for b in range(2):
        assert br.q[b, -1, 0] == pytest.approx(_rest_angle(ONE, DEFAULT_STIFFNESS), abs=1e-8)
    single = planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 3.0, method="rk4")
    np.testing.assert_array_equal(br.q[0], single.q)
    plant = Variation(mass_scale=1.5)
    br = planarm.simulate_batch(ONE, OpenLoop(), Hold([0.0]), 3.0, variations=[plant, None],
                                trajectories=True)
    heavy = ONE.replace(masses=[3.0], inertia=ONE.inertia * 1.5)
    assert br.q[0, -1, 0] == pytest.approx(_rest_angle(heavy, DEFAULT_STIFFNESS), abs=1e-8)
    off = planarm.simulate_batch(ONE, [OpenLoop()] * 2, Hold([0.0]), 1.0, joint_stops=False,
                                 trajectories=True)
    assert off.q[0, -1, 0] < -1.0                          # it falls through
    del stops


def test_a_stop_too_stiff_for_the_rk4_step_warns_with_the_stable_substeps():
    stops = JointStops(stiffness=1e7, damping=50.0)
    with pytest.warns(ContactStiffnessWarning, match=r"^rk4: the step h = control_dt / "
                                                     r"substeps = 0\.001 s is too long for "
                                                     r"joint 1's stop \(stiffness 1e\+07 N "
                                                     r"m/rad, damping 50 N m s/rad\): "
                                                     r"pressed into it, h\*lambda reaches .*"
                                                     r"substeps = 2 would be stable"):
        bad = planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 1.0, method="rk4",
                               joint_stops=stops)
    assert bad.q.max() > 1.0          # unstable: the stop threw the link above its start
    with warnings.catch_warnings():   # the suggested substeps: no warning
        warnings.simplefilter("error")
        planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 0.1, method="rk4", joint_stops=stops,
                         substeps=2)
        # linearly stable there, but entering and leaving the stop within a step costs
        # accuracy: with a step well inside the region no energy is gained
        res = planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 1.0, method="rk4",
                               joint_stops=stops, substeps=16)
    assert res.q.max() <= 1e-9        # it never bounces above where it fell from
    assert res.q.min() > ONE.q_min[0] - 0.01
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 1.0, method="rk4")   # the default


def test_starting_inside_a_stop_is_refused():
    with pytest.raises(ConfigError, match="^" + re.escape(
            "q0: joint 1 starts at -0.6 rad, below its limit q_min = -0.5 rad, inside the "
            "joint stop; start within the limits (or pass joint_stops=False)") + "$"):
        planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 1.0, q0=[-0.6])
    planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 0.1, q0=[-0.6], joint_stops=False)


@pytest.mark.parametrize("value, msg", [
    ("yes", "joint_stops: expected True, False or a planarm.limits.JointStops, got 'yes'"),
    (1, "joint_stops: expected True, False or a planarm.limits.JointStops, got 1"),
])
def test_bad_joint_stops_argument(value, msg):
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        planarm.simulate(ONE, OpenLoop(), Hold([0.0]), 0.1, joint_stops=value)


@pytest.mark.parametrize("kw, msg", [
    (dict(stiffness=0.0), "joint_stops: stiffness: expected a value > 0, got 0.0"),
    (dict(stiffness=math.inf), "joint_stops: stiffness: expected a finite number, got inf"),
    (dict(damping=-1.0), "joint_stops: damping: expected a value >= 0.0, got -1.0"),
])
def test_bad_joint_stops_parameters(kw, msg):
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        JointStops(**kw)


def test_a_python_controller_with_stops_is_refused():
    class Zero(planarm.controllers.Controller):
        name = "zero"

        def compute(self, t, q, qd, qr, qdr, qddr):
            return np.zeros_like(q)

    with pytest.raises(ConfigError, match=r"^joint_stops: joint stops need a compiled "
                                          r"controller .* pass joint_stops=False"):
        planarm.simulate(ONE, Zero(), Hold([0.0]), 0.1)


def _numpy_rk4_with_stops(arm, x, tau, h, stops, variation=None):
    """One classical RK4 step of the plant with the stop torque, in NumPy."""
    from planarm import dynamics

    n = arm.n
    U, uopt, dsin = variation.pack(n) if variation is not None else (None, [0.0], None)

    def f(y):
        q, qd = y[:n], y[n:]
        eff = np.array(tau, dtype=float)
        if uopt[0]:
            eff = eff + U[3] + U[4] * np.sin(U[5]) - U[0] * qd - U[1] * np.tanh(qd / U[2])
        over, under = q - arm.q_max, arm.q_min - q
        up = np.where(over > 0, np.maximum(0.0, stops.stiffness * over + stops.damping * qd), 0)
        lo = np.where(under > 0, np.maximum(0.0, stops.stiffness * under - stops.damping * qd),
                      0)
        return np.concatenate([qd, dynamics.forward_dynamics(arm, q, qd, eff - up + lo)])

    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("n", [2, 3])                   # 3: the three-link fast path
@pytest.mark.parametrize("friction", [False, True])
def test_the_compiled_rk4_step_adds_the_stop_torque(n, friction):
    from planarm._kernels import fn as kfn
    from planarm._kernels import references as kr
    from planarm._kernels import sim as ks

    arm = PlanarArm([1.0, 0.8, 0.6][:n], [2.0, 1.5, 1.0][:n], q_min=[-0.3] * n,
                    q_max=[0.2] * n)
    stops = JointStops(stiffness=2e3, damping=20.0)
    variation = Variation(viscous=0.3, coulomb=0.2) if friction else None
    U, uopt, dsin = (variation.pack(n) if friction
                     else (np.zeros((8, n)), np.zeros(12), np.zeros((1, 3, n))))
    # joint 1 beyond its lower stop and moving in, joint 2 beyond its upper one moving out
    x = np.r_[[-0.31, 0.21, 0.0][:n], [-0.5, 0.4, 0.1][:n]]
    tau = np.array([1.0, -0.5, 0.2][:n])
    ws, wc, vec, zb, kst, xx, xs, xn, cs, rb = ks.alloc(n)
    xx[:2 * n] = x
    dyn = kfn.dynamics(arm.params, arm.gravity)
    sim = ks.Sim(dyn, dyn, planarm.controllers.PD.kernel(), np.zeros((2, 3)), kr.SETPOINT,
                 np.zeros(n), np.zeros((1, 1)), False, np.full(n, np.inf), ks.NO_CONTACT,
                 ks.EXTRAS if friction else ks.NO_EXTRAS, np.ascontiguousarray(U),
                 np.ascontiguousarray(uopt), np.ascontiguousarray(dsin), np.zeros(3 * n),
                 stops=ks.STOPS, js=np.ascontiguousarray(stops.pack(arm)), has_stops=True)
    h = 1e-3
    assert ks.rk4_plant_step(sim, 0.0, h, xx, tau, kst, xs, cs, ws, vec[6], vec[7], False)
    want = _numpy_rk4_with_stops(arm, x, tau, h, stops, variation)
    np.testing.assert_allclose(xx[:2 * n], want, rtol=1e-12, atol=1e-14)
    free = _numpy_rk4_with_stops(arm.without_limits(), x, tau, h, stops, variation)
    assert np.abs(free - want).max() > 1e-4                # the stops did act
