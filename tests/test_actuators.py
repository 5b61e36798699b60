"""Actuators and sensors as plant options (planarm.uncertainty.Variation): each option
against a closed form, an independent integration or an identity, the ideal options
bit for bit the run without them, and every bad value refused with its message."""

from __future__ import annotations

import collections
import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk

import planarm
from planarm.controllers import PD, OpenLoop
from planarm.dynamics import bias, forward_dynamics, mass_matrix
from planarm.errors import ConfigError
from planarm.reference import Setpoint
from planarm.uncertainty import Variation

SEED = planarm.PlanarArm.seed()
#: a single pendulum: 1 m link of 2 kg, centre of mass at 0.5 m, I_c = 1/12 m L^2
PENDULUM = planarm.PlanarArm([1.0], [2.0])
CIRCLE = planarm.experiments.get("circle")


def _rk4(arm, ctrl, ref, T, variation=None, **kw):
    return planarm.simulate(arm, ctrl, ref, T, method="rk4", control_dt=1e-3, dt_out=1e-3,
                            variation=variation, **kw)


def _same(a, b):
    for f in ("t", "q", "qd", "tau"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


# -- the ideal options are the run without them ----------------------------------------------
@pytest.mark.parametrize("method", ["rk4", "rk45"])
def test_ideal_actuator_options_equal_the_run_without_them_bit_for_bit(method):
    ctc = planarm.controllers.make("ctc", SEED)
    opts = {"method": method} | ({"control_dt": 1e-3} if method == "rk4" else {})
    base = planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, **opts)
    ideal = dict(gear_ratio=1.0, rotor_inertia=0.0, torque_constant=1.0, current_limit=None,
                 motor_viscous=0.0, motor_coulomb=0.0)
    if method == "rk4":
        ideal |= dict(encoder_counts=None, delay=0, velocity_cutoff=None)
    v = Variation(**ideal)
    assert v.actuator_options == [] and v.digital_options == []
    _same(planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, variation=v, **opts), base)
    # a gear without a rotor or motor friction, and limits or cut-offs of inf, change nothing
    inert = dict(gear_ratio=[50.0, 80.0, 100.0], current_limit=np.inf, torque_constant=0.2)
    if method == "rk4":
        inert |= dict(velocity_cutoff=np.inf)
    _same(planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, variation=Variation(**inert),
                           **opts), base)


# -- armature --------------------------------------------------------------------------------
def _pendulum_J():
    m, c, ic = PENDULUM.masses[0], PENDULUM.com[0], PENDULUM.inertia[0]
    return m, c, ic + m * c * c


@pytest.mark.parametrize("N, Jm", [(1.0, 0.0), (10.0, 5e-3), (100.0, 2e-4)])
def test_armature_on_a_pendulum_gives_the_period_and_energy_of_J_plus_N2_Jm(N, Jm):
    """A swinging pendulum (zero torque) of joint inertia J + N^2 J_m: its energy
    0.5 (J + a) qd^2 + m g c sin q is conserved and its period is the exact pendulum
    period 4 sqrt((J + a) / (m g c)) K(sin^2(theta0 / 2))."""
    m, c, J = _pendulum_J()
    a = N * N * Jm
    g = PENDULUM.gravity
    theta0 = 0.6                                   # swing amplitude about hanging down
    q0 = [-np.pi / 2 + theta0]
    res = planarm.simulate(PENDULUM, OpenLoop(), Setpoint(q0), 6.0, q0=q0, dt_out=1e-3,
                           variation=Variation(gear_ratio=N, rotor_inertia=Jm),
                           rtol=1e-11, atol=1e-13)
    q, qd = res.q[:, 0], res.qd[:, 0]
    E = 0.5 * (J + a) * qd ** 2 + m * g * c * np.sin(q)
    assert np.max(np.abs(E - E[0])) < 1e-8 * m * g * c
    # period from the upward zero crossings of the swing angle (linear interpolation)
    th = q + np.pi / 2
    i = np.nonzero((th[:-1] < 0) & (th[1:] >= 0))[0]
    tc = res.t[i] - th[i] * (res.t[i + 1] - res.t[i]) / (th[i + 1] - th[i])
    period = 4.0 * np.sqrt((J + a) / (m * g * c)) * ellipk(np.sin(theta0 / 2) ** 2)
    assert len(tc) >= 2
    np.testing.assert_allclose(np.diff(tc), period, rtol=2e-6)


def test_armature_on_three_links_equals_an_independent_integration():
    """The seed arm swinging under zero torque with armature a: planarm's rk45 against
    scipy's solve_ivp of (M(q) + diag(a)) qdd = -(C qd + G) (public mass_matrix, bias)."""
    N = np.array([30.0, 50.0, 80.0])
    Jm = np.array([1e-4, 5e-5, 1e-5])
    a = N * N * Jm
    q0 = np.array([0.3, -0.4, 0.5])
    res = planarm.simulate(SEED, OpenLoop(), Setpoint(q0), 1.0, q0=q0,
                           variation=Variation(gear_ratio=N, rotor_inertia=Jm))

    def f(t, x):
        qq, vv = x[:3], x[3:]
        return np.concatenate([vv, np.linalg.solve(mass_matrix(SEED, qq) + np.diag(a),
                                                   -bias(SEED, qq, vv))])

    ref = solve_ivp(f, (0, 1.0), np.concatenate([q0, np.zeros(3)]), t_eval=res.t,
                    rtol=1e-11, atol=1e-13, method="DOP853")
    np.testing.assert_allclose(res.q, ref.y[:3].T, atol=1e-8)
    # and it is not the arm without armature
    free = planarm.simulate(SEED, OpenLoop(), Setpoint(q0), 1.0, q0=q0)
    assert np.max(np.abs(free.q - res.q)) > 1e-2


def test_armature_in_the_rk4_loop_equals_rk45_to_rk4_accuracy():
    """Under zero torque the digital loop's hold does not matter: its RK4 path with
    armature (the general one, not the three-link fast path) integrates the same
    plant as rk45."""
    v = Variation(gear_ratio=[30.0, 50.0, 80.0], rotor_inertia=[1e-4, 5e-5, 1e-5])
    q0 = np.array([0.3, -0.4, 0.5])
    r4 = planarm.simulate(SEED, OpenLoop(), Setpoint(q0), 1.0, q0=q0, method="rk4",
                          control_dt=1e-3, substeps=4, variation=v)
    r45 = planarm.simulate(SEED, OpenLoop(), Setpoint(q0), 1.0, q0=q0, variation=v)
    np.testing.assert_allclose(r4.q, r45.q, atol=1e-8)


# -- current limit and motor friction --------------------------------------------------------
@pytest.mark.parametrize("method", ["rk4", "rk45"])
def test_a_current_limit_is_a_torque_limit_of_N_Kt_Imax(method):
    N, Kt, Imax = np.array([50.0, 80.0, 100.0]), np.array([0.05, 0.04, 0.02]), 2.0
    pd = planarm.controllers.make("pd", SEED)
    opts = {"method": method} | ({"control_dt": 1e-3} if method == "rk4" else {})
    got = planarm.simulate(SEED, pd, CIRCLE.reference, 1.0, **opts,
                           variation=Variation(gear_ratio=N, torque_constant=Kt,
                                               current_limit=Imax))
    want = planarm.simulate(SEED, pd, CIRCLE.reference, 1.0, torque_limit=N * Kt * Imax,
                            **opts)
    _same(got, want)
    assert np.all(np.max(np.abs(got.tau), axis=0) <= N * Kt * Imax)
    assert np.any(np.isclose(np.max(np.abs(got.tau), axis=0), N * Kt * Imax))  # it saturates
    # with a torque limit too, the smaller wins
    both = planarm.simulate(SEED, pd, CIRCLE.reference, 1.0, torque_limit=[3.0, 100.0, 1.0],
                            **opts, variation=Variation(gear_ratio=N, torque_constant=Kt,
                                                        current_limit=Imax))
    _same(both, planarm.simulate(SEED, pd, CIRCLE.reference, 1.0,
                                 torque_limit=np.minimum([3.0, 100.0, 1.0], N * Kt * Imax),
                                 **opts))


@pytest.mark.parametrize("method", ["rk4", "rk45"])
def test_motor_friction_is_joint_friction_reflected_through_the_gear(method):
    N = np.array([50.0, 80.0, 100.0])
    bm, fm = np.array([1e-4, 2e-4, 1e-4]), np.array([0.01, 0.005, 0.002])
    ctc = planarm.controllers.make("ctc", SEED)
    opts = {"method": method} | ({"control_dt": 1e-3} if method == "rk4" else {})
    got = planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, **opts,
                           variation=Variation(gear_ratio=N, motor_viscous=bm,
                                               motor_coulomb=fm))
    want = planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, **opts,
                            variation=Variation(viscous=N * N * bm, coulomb=N * fm))
    np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.tau, want.tau, rtol=0, atol=1e-9)
    free = planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, **opts)
    assert np.max(np.abs(free.q - got.q)) > 1e-4


# -- the digital controller's sensors and timing ---------------------------------------------
def _reference_loop(arm, kp, kd, q_r, q0, T, dt, *, delay=0, step=0.0, alpha=0.0):
    """A digital PD loop written out in Python: the encoder rounds q to the nearest
    multiple of ``step``, the filter is y_k = y_{k-1} + alpha (qd_k - y_{k-1}), the
    torque goes through a FIFO of ``delay`` ticks (zeros first), and the plant is
    integrated by one classical RK4 step per tick with planarm.dynamics.forward_dynamics."""
    n = arm.n
    x = np.concatenate([q0, np.zeros(n)])
    fifo = collections.deque([np.zeros(n)] * delay)
    y = None
    qs, taus = [], []

    def f(x, tau):
        return np.concatenate([x[n:], forward_dynamics(arm, x[:n], x[n:], tau)])

    for k in range(int(round(T / dt)) + 1):
        qm, qdm = x[:n].copy(), x[n:].copy()
        if step:
            qm = step * np.floor(qm / step + 0.5)
        if alpha:
            y = qdm if k == 0 else y + alpha * (qdm - y)
            qdm = y
        tau = kp * (q_r - qm) + kd * (0.0 - qdm)
        if delay:
            fifo.append(tau)
            tau = fifo.popleft()
        qs.append(x[:n].copy())
        taus.append(tau)
        k1 = f(x, tau)
        k2 = f(x + 0.5 * dt * k1, tau)
        k3 = f(x + 0.5 * dt * k2, tau)
        k4 = f(x + dt * k3, tau)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(qs), np.array(taus)


CASES = {
    "delay 1": dict(delay=1),
    "delay 4": dict(delay=4),
    "encoder 2048": dict(encoder_counts=2048),
    "filter 20 Hz": dict(velocity_cutoff=20.0),
    "all three, geared": dict(gear_ratio=3.0, encoder_counts=512, delay=2,
                              velocity_cutoff=40.0),
}


@pytest.mark.parametrize("arm", [PENDULUM, SEED], ids=["n=1", "n=3"])
@pytest.mark.parametrize("case", list(CASES))
def test_encoder_delay_and_filter_equal_the_digital_loop_written_out(arm, case):
    """The encoder (nearest count at the joint step 2 pi / (N counts)), the delay line
    (the torque of tick k applied at k + d) and the velocity filter
    (alpha = 1 - exp(-2 pi f_c dt)) against the same PD loop written in Python."""
    opts = CASES[case]
    n, dt, T = arm.n, 1e-3, 0.3
    kp, kd = np.full(n, 40.0), np.full(n, 4.0)
    q_r = np.full(n, 0.2)
    q0 = np.full(n, -0.3) if n == 1 else np.array([0.1, 0.3, -0.2])
    v = Variation(**opts)
    res = _rk4(arm, PD(kp=kp, kd=kd), Setpoint(q_r), T, v, q0=q0)
    N = opts.get("gear_ratio", 1.0)
    step = 2 * np.pi / (N * opts["encoder_counts"]) if "encoder_counts" in opts else 0.0
    alpha = (1 - np.exp(-2 * np.pi * opts["velocity_cutoff"] * dt)
             if "velocity_cutoff" in opts else 0.0)
    qs, taus = _reference_loop(arm, kp, kd, q_r, q0, T, dt, delay=opts.get("delay", 0),
                               step=step, alpha=alpha)
    np.testing.assert_allclose(res.q, qs, rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.tau, taus, rtol=0, atol=1e-8)
    plain = _rk4(arm, PD(kp=kp, kd=kd), Setpoint(q_r), T, None, q0=q0)
    assert np.max(np.abs(plain.tau - res.tau)) > 1e-6   # the option did something


@pytest.mark.parametrize("counts, N", [(1000, 1.0), (4096, 1.0), (500, 7.0)])
def test_the_measured_angle_lies_on_the_encoder_grid(counts, N):
    """With kd = 0 the torque of a PD set point is kp (q_r - q_m): the measured angle
    recovered from it is a whole number of steps 2 pi / (N counts), within half a step
    of the true angle."""
    kp = np.array([50.0, 30.0, 20.0])
    q_r = np.array([0.2, 0.1, -0.1])
    res = _rk4(SEED, PD(kp=kp, kd=np.zeros(3)), Setpoint(q_r), 0.3,
               Variation(encoder_counts=counts, gear_ratio=N), q0=np.array([0.0, 0.3, 0.1]))
    step = 2 * np.pi / (N * counts)
    qm = q_r - res.tau / kp
    c = qm / step
    np.testing.assert_allclose(c, np.round(c), rtol=0, atol=1e-6)
    assert np.all(np.abs(qm - res.q) <= step / 2 * (1 + 1e-9))
    assert np.max(np.abs(qm - res.q)) > step / 10   # not the true angle


def test_the_velocity_filter_is_the_discrete_first_order_low_pass():
    """kp = 0: tau = -kd y, y the filtered velocity; y follows
    y_k = y_{k-1} + (1 - exp(-2 pi f_c dt)) (qd_k - y_{k-1}) of the recorded qd."""
    kd = np.array([3.0, 2.0, 1.0])
    fc, dt = 15.0, 1e-3
    res = _rk4(SEED, PD(kp=np.zeros(3), kd=kd), Setpoint(np.zeros(3)), 0.5,
               Variation(velocity_cutoff=fc), q0=np.array([0.2, 0.3, -0.4]))
    y_meas = -res.tau / kd
    alpha = 1 - np.exp(-2 * np.pi * fc * dt)
    y = np.empty_like(res.qd)
    y[0] = res.qd[0]
    for k in range(1, len(y)):
        y[k] = y[k - 1] + alpha * (res.qd[k] - y[k - 1])
    np.testing.assert_allclose(y_meas, y, rtol=0, atol=1e-12)
    # a step's response of this filter is 1 - exp(-2 pi f_c t), the continuous one's
    u = np.ones(50)
    s = np.zeros(50)
    for k in range(1, 50):
        s[k] = s[k - 1] + alpha * (u[k] - s[k - 1])
    np.testing.assert_allclose(s[1:], 1 - np.exp(-2 * np.pi * fc * dt * np.arange(1, 50)),
                               rtol=1e-12)


def test_a_delay_applies_the_torque_computed_d_ticks_before():
    d = 5
    kp, kd = np.array([80.0, 50.0, 20.0]), np.array([8.0, 5.0, 2.0])
    q_r = np.array([0.3, 0.2, -0.1])
    res = _rk4(SEED, PD(kp=kp, kd=kd), Setpoint(q_r), 0.2, Variation(delay=d),
               q0=np.zeros(3))
    computed = kp * (q_r - res.q) - kd * res.qd    # what the law computes at each tick
    np.testing.assert_array_equal(res.tau[:d], 0.0)
    np.testing.assert_allclose(res.tau[d:], computed[:-d], rtol=0, atol=1e-12)


# -- batches and sweeps ----------------------------------------------------------------------
def test_simulate_batch_with_mixed_options_equals_simulate():
    ctc = planarm.controllers.make("ctc", SEED)
    vs = [Variation(delay=3), Variation(), Variation(gear_ratio=50.0, rotor_inertia=2e-5),
          Variation(encoder_counts=1024, velocity_cutoff=30.0, delay=1),
          Variation(gear_ratio=50.0, torque_constant=0.05, current_limit=1.0,
                    motor_coulomb=0.01)]
    br = planarm.simulate_batch(SEED, ctc, CIRCLE.reference, 1.0, variations=vs,
                                trajectories=True)
    for b, v in enumerate(vs):
        one = planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, method="rk4",
                               control_dt=1e-3, variation=v)
        np.testing.assert_array_equal(br.q[b], one.q, err_msg=str(v.actuator_options))
        np.testing.assert_array_equal(br.tau[b], one.tau)
        assert br.metrics["rms_task"][b] == pytest.approx(one.metrics().rms_task, rel=1e-12)


def test_a_sweep_of_actuator_options_equals_simulate(tmp_path):
    from planarm.sweep import load_sweep, run_sweep
    from planarm.sweep.db import read_results

    path = tmp_path / "act.toml"
    path.write_text(textwrap.dedent('''
        [sweep]
        name = "actuators"
        experiment = "circle"
        [experiment]
        t_final = 1.0
        [controllers.ctc]
        [parameters]
        gear_ratio = 50.0
        [parameters.delay]
        values = [0, 3]
        [parameters.rotor_inertia]
        values = [0.0, 2e-5]
    '''))
    run_sweep(load_sweep(str(path)), str(tmp_path / "a.sqlite"), progress=False)
    rows = read_results(str(tmp_path / "a.sqlite")).to_dict("records")
    assert len(rows) == 4
    ctc = planarm.controllers.make("ctc", SEED)
    seen = set()
    for row in rows:
        v = Variation(gear_ratio=50.0, delay=int(row["delay"]),
                      rotor_inertia=row["rotor_inertia"])
        one = planarm.simulate(SEED, ctc, CIRCLE.reference, 1.0, method="rk4",
                               control_dt=1e-3, variation=v)
        assert row["rms_task"] == pytest.approx(one.metrics().rms_task, rel=1e-9)
        seen.add(round(row["rms_task"], 12))
    assert len(seen) == 4     # every option changed the result


def test_a_sweep_refuses_a_fractional_or_drawn_integer_option(tmp_path):
    from planarm.sweep import parse_sweep

    def spec(**params):
        return {"sweep": {"name": "x", "experiment": "circle"}, "controllers": {"ctc": {}},
                "parameters": params}

    with pytest.raises(ConfigError) as e:
        parse_sweep(spec(delay={"values": [0, 1.5]}), source="s.toml")
    assert str(e.value) == ("s.toml: parameters.delay.values[1]: expected delay a whole "
                            "number of ticks, got 1.5")
    with pytest.raises(ConfigError) as e:
        parse_sweep(spec(encoder_counts={"distribution": "uniform", "low": 100, "high": 200}),
                    source="s.toml")
    assert str(e.value) == ("s.toml: parameters.encoder_counts: encoder_counts takes whole "
                            "numbers; give them as values = [...], not as a distribution")
    with pytest.raises(ConfigError) as e:
        parse_sweep(spec(encoder_counts={"values": [0, 100]}), source="s.toml")
    assert str(e.value) == ("s.toml: parameters.encoder_counts.values[0]: expected "
                            "encoder_counts >= 1 counts/rev, got 0")


# -- errors ----------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, message", [
    ({"gear_ratio": -2.0}, "variation: gear_ratio: expected values > 0, got -2.0"),
    ({"gear_ratio": 0.0}, "variation: gear_ratio: expected values > 0, got 0.0"),
    ({"rotor_inertia": [1e-5, -1e-5, 0.0]},
     "variation: rotor_inertia: expected values >= 0 kg m^2, got [1e-05, -1e-05, 0.0]"),
    ({"torque_constant": 0.0}, "variation: torque_constant: expected values > 0 N m/A, "
                               "got 0.0"),
    ({"current_limit": 0.0}, "variation: current_limit: expected values > 0 A, got 0.0"),
    ({"current_limit": float("nan")},
     "variation: current_limit: expected finite numbers, got nan"),
    ({"motor_viscous": -1.0}, "variation: motor_viscous: expected values >= 0 N m s/rad, "
                              "got -1.0"),
    ({"motor_coulomb": float("inf")},
     "variation: motor_coulomb: expected finite numbers, got inf"),
    ({"encoder_counts": 0}, "variation: encoder_counts: expected values >= 1 counts/rev, "
                            "got 0.0"),
    ({"encoder_counts": -1024}, "variation: encoder_counts: expected values >= 1 counts/rev, "
                                "got -1024.0"),
    ({"encoder_counts": 1024.5}, "variation: encoder_counts: expected whole numbers of "
                                 "counts per motor revolution, got 1024.5"),
    ({"encoder_counts": "1024"}, "variation: encoder_counts: expected a number or one number "
                                 "per joint (or None), got '1024'"),
    ({"delay": 1.5}, "variation: delay: expected a whole number of control ticks >= 0, "
                     "got 1.5"),
    ({"delay": -1}, "variation: delay: expected a whole number of control ticks >= 0, "
                    "got -1"),
    ({"delay": True}, "variation: delay: expected a whole number of control ticks >= 0, "
                      "got True"),
    ({"velocity_cutoff": 0.0}, "variation: velocity_cutoff: expected values > 0 Hz, "
                               "got 0.0"),
    ({"velocity_cutoff": -5.0}, "variation: velocity_cutoff: expected values > 0 Hz, "
                                "got -5.0"),
])
def test_bad_actuator_values_are_refused_with_their_message(kwargs, message):
    with pytest.raises(ConfigError) as e:
        Variation(**kwargs)
    assert str(e.value) == message


def test_per_joint_options_of_the_wrong_length_are_refused():
    ctc = planarm.controllers.make("ctc", SEED)
    with pytest.raises(ConfigError) as e:
        planarm.simulate(SEED, ctc, CIRCLE.reference, 0.1, method="rk4",
                         variation=Variation(gear_ratio=[50.0, 80.0]))
    assert str(e.value) == ("variation: gear_ratio: expected one value or 3 (one per link), "
                            "got 2")


@pytest.mark.parametrize("kwargs, names", [({"delay": 1}, "delay"),
                                           ({"encoder_counts": 1024}, "encoder_counts"),
                                           ({"velocity_cutoff": 50.0, "delay": 2},
                                            "delay, velocity_cutoff")])
def test_rk45_refuses_the_digital_controller_options(kwargs, names):
    ctc = planarm.controllers.make("ctc", SEED)
    with pytest.raises(ConfigError) as e:
        planarm.simulate(SEED, ctc, CIRCLE.reference, 0.1, variation=Variation(**kwargs))
    assert str(e.value) == (f"variation: {names} model a digital controller's sensors and "
                            f"timing and need method='rk4' (rk45 evaluates the controller "
                            f"continuously)")


def test_a_python_controller_refuses_actuator_options():
    class Zero(planarm.controllers.Controller):
        name = "zero"

        def compute(self, t, q, qd, q_r, qd_r, qdd_r):
            return np.zeros_like(q)

    with pytest.raises(ConfigError, match="actuators, sensors and contact need a compiled "
                                          "controller"):
        planarm.simulate(SEED, Zero(), Setpoint(np.zeros(3)), 0.1, q0=np.zeros(3),
                         variation=Variation(gear_ratio=10.0, rotor_inertia=1e-4))


# -- the Gym environments --------------------------------------------------------------------
def test_gym_environments_take_the_gear_current_limit_and_motor_friction():
    pg = pytest.importorskip("planarm.gym")
    v = Variation(gear_ratio=50.0, torque_constant=0.05, current_limit=2.0,
                  motor_viscous=1e-4, motor_coulomb=0.01)
    env = pg.ReachEnv(variation=v)
    np.testing.assert_array_equal(env._plant.tlim, np.full(3, 50.0 * 0.05 * 2.0))
    obs, _ = env.reset(seed=5)
    q0 = env._b.X[0, :3].copy()
    qs = []
    for _ in range(200):
        env.step(np.zeros(3))
        qs.append(env._b.X[0, :3].copy())
    ref = planarm.simulate(SEED, OpenLoop(), Setpoint(q0), 0.2, q0=q0, method="rk4",
                           control_dt=1e-3, dt_out=1e-3, variation=v)
    np.testing.assert_allclose(np.array(qs), ref.q[1:], rtol=0, atol=1e-9)


@pytest.mark.parametrize("kwargs, names", [({"rotor_inertia": 1e-4}, "rotor_inertia"),
                                           ({"delay": 2, "encoder_counts": 512},
                                            "encoder_counts, delay")])
def test_gym_environments_refuse_what_their_plant_does_not_model(kwargs, names):
    pg = pytest.importorskip("planarm.gym")
    with pytest.raises(ConfigError) as e:
        pg.ReachEnv(variation=Variation(**kwargs))
    assert str(e.value) == (f"variation: {names}: not modelled by the Gym environments (gear "
                            f"ratio, current limit and motor friction are); simulate the arm "
                            f"with planarm.simulate instead")


def test_inf_on_one_joint_leaves_that_joint_ideal():
    kp = np.array([50.0, 30.0, 20.0])
    q_r = np.array([0.2, 0.1, -0.1])
    v = Variation(encoder_counts=[1000, np.inf, 1000], current_limit=[np.inf, 100.0, 100.0],
                  velocity_cutoff=[np.inf, np.inf, np.inf])
    res = _rk4(SEED, PD(kp=kp, kd=np.zeros(3)), Setpoint(q_r), 0.2, v,
               q0=np.array([0.0, 0.3, 0.1]))
    qm = q_r - res.tau / kp
    np.testing.assert_allclose(qm[:, 1], res.q[:, 1], rtol=0, atol=1e-12)   # exact angle
    assert np.max(np.abs(qm[:, 0] - res.q[:, 0])) > 1e-4                     # quantised
    np.testing.assert_array_equal(v.current_torque_limit(3), [np.inf, 100.0, 100.0])
    from planarm._kernels import sim as ks

    act, aopt = v.pack_actuators(3, 1e-3)
    assert aopt[ks.AOPT_FILTERED] == 0.0 and np.all(act[ks.ACT_ALPHA] == 0.0)   # no filter


def test_a_result_with_inf_options_writes_strict_json(tmp_path):
    """``inf`` (no limit on that joint) in the run's description is ``null`` in its JSON
    and NPZ metadata, never the non-standard ``Infinity``."""
    import json

    v = Variation(current_limit=[np.inf, 100.0, 100.0], torque_constant=0.1)
    res = _rk4(SEED, PD(kp=[50.0, 30.0, 20.0], kd=0.0), Setpoint([0.2, 0.1, -0.1]), 0.05, v,
               q0=np.array([0.0, 0.3, 0.1]))
    assert "Infinity" in json.dumps(res.describe())          # what plain json.dumps wrote
    text = res.to_json(series=False)
    assert "Infinity" not in text and "NaN" not in text
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    res.to_npz(tmp_path / "r.npz")
    meta = str(np.load(tmp_path / "r.npz")["meta"])
    json.loads(meta, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
