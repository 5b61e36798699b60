"""``planarm.simulate(..., engine="mujoco")``: planarm's controllers, references and
metrics on MuJoCo's model of the arm (``planarm.io.to_mjcf``), compared with planarm's
own digital-control loop.

Tolerances. Both engines integrate the same equations by classical RK4 at the same
step (``control_dt / substeps``) with the torque held over the control period, so on
the ideal arm they differ by rounding only (measured: 1e-15 rad). The tolerance
``TOL_Q = 1e-13`` rad is below RK4's own truncation error at the 1 ms step, 2e-12 to
2e-11 rad on the report's experiments (measured as the change from halving the step,
:func:`test_the_engines_agree_far_within_rk4s_error`): the engines agree to better than
either integrates. Where a closed loop amplifies rounding (the sliding-mode law chatters
in its boundary layer at 1 kHz, ``h Ks / eps = 5``) the agreement is looser and stated
where it is tested.

The actuator, sensor and disturbance options are the same numbers on both engines (the
encoder and the velocity filter run planarm's compiled ``_sensors``, the disturbances
its ``applied_torque`` at the RK4 stage times, the delay line and the current limit are
planarm's), so they agree to the same rounding-level tolerances (measured: 1e-16 to
2e-14 rad). One caveat, with an encoder: a difference between the engines smaller than a
count is invisible to the controller, so it is not corrected by feedback and grows at the
arm's open-loop rate (doubling about every 0.5 s on the circle under computed torque)
until it flips a count; on the 1 to 2 s runs here it stays at rounding (2e-14 rad), on the
20 s circle it reaches a tenth of a count
(:func:`test_with_an_encoder_a_long_run_agrees_to_within_a_count`).
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

import planarm
from planarm import ConfigError, PlanarArm, SimulationError
from planarm import experiments as ex
from planarm.controllers import Controller, make
from planarm.environment import Wall
from planarm.io import to_mjcf
from planarm.uncertainty import Variation

ARM = PlanarArm.seed()
DT = 1e-3
#: rounding-level agreement of the two engines on a stable closed loop [rad, rad/s, N m]
TOL_Q, TOL_QD, TOL_TAU = 1e-13, 1e-12, 1e-10
#: relative agreement of the RMS metrics
TOL_RMS = 1e-10


def both(experiment, law, **options):
    """The experiment under ``law`` on planarm's rk4 loop and on MuJoCo (1 kHz)."""
    opts = {"method": "rk4", "control_dt": DT} | options
    return (experiment.run(law, ARM, **opts),
            experiment.run(law, ARM, engine="mujoco", **opts))


def assert_agree(a, b, tol_q=TOL_Q, tol_qd=TOL_QD, tol_tau=TOL_TAU, tol_rms=TOL_RMS):
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=tol_q)
    np.testing.assert_allclose(b.qd, a.qd, rtol=0, atol=tol_qd)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=tol_tau)
    np.testing.assert_allclose(b.q_ref, a.q_ref, rtol=0, atol=0)   # the same kernel
    # the plant's end effector: MuJoCo's site 'tip' against planarm's fk
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=10 * tol_q)
    # the RMS metrics relative to their size; the peaks within the trajectories' gap
    ma, mb = a.metrics(), b.metrics()
    for key, rtol, atol in (("rms_joint", tol_rms, 1e-13), ("rms_task", tol_rms, 1e-13),
                            ("max_joint", 0.0, tol_q), ("peak_torque", 0.0, tol_tau)):
        np.testing.assert_allclose(getattr(mb, key), getattr(ma, key), rtol=rtol, atol=atol,
                                   err_msg=key)


# -- the ideal arm: the report's experiments ----------------------------------------------
@pytest.mark.parametrize("experiment", ["setpoint", "hold", "circle"])
@pytest.mark.parametrize("law", ["pd", "ctc"])
def test_on_the_ideal_arm_the_engines_agree_to_rounding(experiment, law):
    a, b = both(ex.get(experiment), law)
    assert b.method["engine"] == "mujoco" and "engine" not in a.method
    assert b.method["steps"] == a.method["steps"]
    assert_agree(a, b)


def test_the_engines_agree_far_within_rk4s_error():
    """RK4's truncation error at 1 ms (the change from halving the step) is 1.7e-11 rad
    on the set point under computed torque; the engines differ by rounding, 1e-15 rad,
    and by less than TOL_Q, which is below that error."""
    e = ex.get("setpoint")
    a, b = both(e, "ctc")
    fine = e.run("ctc", ARM, method="rk4", control_dt=DT, substeps=2)
    rk4_error = np.abs(fine.q - a.q).max()
    assert rk4_error > 10 * TOL_Q
    assert np.abs(b.q - a.q).max() < 1e-3 * rk4_error


def test_sliding_mode_at_1khz_agrees_to_its_chattering():
    """At 1 kHz the sliding-mode law's discrete boundary layer is unstable (h Ks / eps = 5):
    it amplifies the engines' rounding differences, to at most 1e-5 rad here (measured
    1e-6 on the set point, 2e-7 on the 20 s circle); the RMS errors agree to 1e-5
    of themselves."""
    for name in ("setpoint", "circle"):
        a, b = both(ex.get(name), "smc")
        assert_agree(a, b, tol_q=1e-5, tol_qd=1e-2, tol_tau=10.0, tol_rms=1e-5)


def test_sliding_mode_with_a_stable_boundary_layer_agrees_to_rounding():
    """At control_dt = 0.2 ms (h Ks / eps = 1) nothing amplifies rounding: the hold, the
    set point and the start of the circle agree as the other laws do."""
    for name in ("hold", "setpoint", "circle"):
        a, b = both(ex.get(name).replace(t_final=1.0), "smc", control_dt=2e-4)
        assert_agree(a, b)


def test_the_sliding_mode_hold_at_1khz_is_planarms_exact_equilibrium_only():
    """Holding exactly on its pose, planarm's sliding-mode law sees zero error and stays
    (RMS 0); MuJoCo's rounding-level residual in the same pose, or planarm started 1e-15
    rad off it, grows into the same 1 kHz chattering limit cycle (RMS ~1e-3 rad). The
    difference is the law's, not the engine's."""
    e = ex.get("hold")
    a, b = both(e, "smc")
    assert max(a.metrics().rms_joint) < 1e-12
    off = planarm.simulate(ARM, make("smc", ARM), e.reference, e.t_final,
                           q0=np.array(e.q0) + 1e-15, method="rk4", control_dt=DT)
    for res in (b, off):
        rms = np.array(res.metrics().rms_joint)
        assert 1e-5 < rms[0] < 1e-2 and rms.max() < 1e-2
    ratio = np.array(b.metrics().rms_joint) / np.array(off.metrics().rms_joint)
    assert np.all((ratio > 0.1) & (ratio < 10.0))


# -- the plant's options ----------------------------------------------------------------
def test_viscous_friction_parameter_changes_and_noise_agree():
    """Variation's viscous friction is MuJoCo's joint damping; its parameter changes and
    payload change the exported plant; its measurement noise is drawn as the compiled
    loop draws it: the engines still agree to rounding."""
    e = ex.get("circle").replace(t_final=3.0)
    var = Variation(viscous=[0.5, 0.3, 0.1], mass_scale=[1.0, 1.0, 1.2], payload=0.3,
                    noise_q=1e-3, noise_qd=1e-2, seed=5)
    for law in ("pd", "ctc"):
        a, b = both(e, law, variation=var)
        assert_agree(a, b)
        assert b.method["variation"] == var.to_dict()
    nominal = e.run("ctc", ARM, method="rk4", control_dt=DT)
    assert np.abs(b.q - nominal.q).max() > 1e-3   # the variation did change the run


@dataclasses.dataclass(frozen=True)
class WithArmature(Variation):
    """A Variation with a rotor inertia per joint, as the engine reads it
    (``getattr(variation, "armature")``)."""

    armature: object = 0.0


def test_armature_on_the_first_joint_is_the_first_links_inertia():
    """Armature adds to the diagonal of M(q); on joint 1 only that is link 1's inertia
    about its joint: MuJoCo with armature (a, 0, 0) runs as planarm's arm with I1 + a."""
    a_rot = 0.05
    heavier = ARM.replace(inertia=ARM.inertia + np.array([a_rot, 0.0, 0.0]))
    e = ex.get("setpoint")
    ctc = make("ctc", ARM, model=ARM)   # designed on the nominal arm in both runs
    ref = planarm.simulate(heavier, ctc, e.reference, e.t_final, q0=e.q0, method="rk4",
                           control_dt=DT)
    if "rotor_inertia" in {f.name for f in dataclasses.fields(Variation)}:
        var = Variation(rotor_inertia=[a_rot, 0.0, 0.0])   # gear ratio 1: N^2 J_m = J_m
        ours = planarm.simulate(ARM, ctc, e.reference, e.t_final, q0=e.q0, method="rk4",
                                control_dt=DT, variation=var)
        assert_agree(ref, ours, tol_q=1e-10, tol_qd=1e-9, tol_tau=1e-7, tol_rms=1e-8)
    else:   # before Variation has actuators: the attribute the engine reads
        var = WithArmature(armature=[a_rot, 0.0, 0.0])
    res = planarm.simulate(ARM, ctc, e.reference, e.t_final, q0=e.q0, method="rk4",
                           control_dt=DT, engine="mujoco", variation=var)
    assert_agree(ref, res)


def test_armature_in_the_mjcf_adds_to_the_mass_matrix_diagonal():
    armature = np.array([0.05, 0.02, 0.01])
    model = mujoco.MjModel.from_xml_string(to_mjcf(ARM, armature=armature))
    data = mujoco.MjData(model)
    M = np.zeros((3, 3))
    for q in np.random.default_rng(1).uniform(-3, 3, (10, 3)):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        np.testing.assert_allclose(M, planarm.mass_matrix(ARM, q) + np.diag(armature),
                                   rtol=0, atol=1e-14)


def test_coulomb_friction_differs_by_the_friction_model_only():
    """planarm smooths Coulomb friction, ``-f_c tanh(qd / w)``; MuJoCo's frictionloss is
    a constraint (the unsmoothed law). The engines then differ, and the gap closes as
    planarm's smoothing width w shrinks towards the unsmoothed law (measured under
    computed torque: 0.14, 0.011, 0.002 rad at w = 0.1, 0.01, 0.001 rad/s), to well under
    1 % of what the friction itself changes in the run."""
    e = ex.get("circle").replace(t_final=3.0)
    gaps = []
    for w in (0.1, 0.01, 0.001):
        a, b = both(e, "ctc", variation=Variation(coulomb=[0.5, 0.3, 0.2], coulomb_width=w))
        gaps.append(np.abs(b.q - a.q).max())
    nominal = e.run("ctc", ARM, method="rk4", control_dt=DT)
    effect = np.abs(a.q - nominal.q).max()
    assert gaps[0] > gaps[1] > gaps[2] > 1e-9
    assert effect > 0.1 and gaps[2] < 1e-2 * effect


def test_a_python_controller_runs_on_mujoco():
    class MyPD(Controller):
        name = "my-pd"

        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            return 50.0 * (q_ref - q) + 10.0 * (qd_ref - qd)

    a, b = both(ex.get("setpoint").replace(t_final=1.0), MyPD())
    assert_agree(a, b)


@pytest.mark.parametrize("law", ["pid", "adaptive", "lqr", "osc"])
def test_laws_with_their_own_state_or_designed_gains_agree(law):
    """The PID integral and the adaptive law's estimates advance once per tick as in
    planarm's loop; LQR's gains are designed on the model and the reference; the
    operational-space law works in task space (the circle)."""
    name = "circle" if law == "osc" else "setpoint"
    a, b = both(ex.get(name).replace(t_final=1.0), law)
    assert_agree(a, b, tol_q=1e-11, tol_qd=1e-10, tol_tau=1e-8)
    np.testing.assert_allclose(b.z, a.z, rtol=0, atol=1e-12)
    if law == "adaptive":
        np.testing.assert_allclose(b.theta, a.theta, rtol=0, atol=1e-11)


def test_substeps_are_mujoco_steps():
    a, b = both(ex.get("setpoint").replace(t_final=1.0), "ctc", substeps=3)
    assert b.method["steps"] == a.method["steps"] == 3000
    assert_agree(a, b)


def test_a_torque_limit_clips_as_planarm_does():
    a, b = both(ex.get("setpoint").replace(t_final=1.0), "ctc", torque_limit=20.0)
    assert np.abs(a.tau).max() == 20.0
    assert_agree(a, b)


# -- actuators, sensors, delay and disturbances ---------------------------------------------
GEAR = [50.0, 30.0, 20.0]
#: each option alone, as in docs/actuators.md: what it is
OPTIONS = {
    "encoder": Variation(encoder_counts=[1024, 2048, 4096]),   # gear 1: a coarse grid
    "encoder-geared": Variation(encoder_counts=512, gear_ratio=GEAR),
    "delay": Variation(delay=2),
    "velocity-filter": Variation(velocity_cutoff=[40.0, 60.0, np.inf]),
    "current-limit": Variation(gear_ratio=GEAR, torque_constant=0.05,
                               current_limit=[20.0, 10.0, np.inf]),
    "motor-viscous": Variation(gear_ratio=GEAR, motor_viscous=[2e-4, 2e-4, 1e-4]),
    "disturbances": Variation(dist_constant=[1.0, -0.5, 0.2], dist_amplitude=[2.0, 1.0, 0.5],
                              dist_frequency=20.0, dist_noise=[1.0, 0.5, 0.2],
                              dist_bandwidth=50.0, seed=4),
}


def test_encoder_delay_filter_and_current_limit_are_planarms_on_mujoco():
    """Each option alone, under PD and computed torque on the set point: the engines agree
    to rounding, and the option did change the run (by 1e-6 rad or more, seven orders
    above the tolerance). (Computed torque under this current limit diverges on both
    engines: its own limit is tested below.)"""
    e = SETPOINT.replace(t_final=1.0)
    nominal = {law: e.run(law, ARM, method="rk4", control_dt=DT) for law in ("pd", "ctc")}
    for name, var in OPTIONS.items():
        for law in ("pd",) if name == "current-limit" else ("pd", "ctc"):
            a, b = both(e, law, variation=var)
            assert_agree(a, b)
            effect = np.abs(a.q - nominal[law].q).max()
            assert effect > 1e-6, (name, law, effect)


def test_the_delay_applies_zero_torque_until_the_first_computed_one_arrives():
    """Recorded every tick: zero for the first 3 ticks, then the torque computed at tick 0
    (from the initial state, as an undelayed run's first torque)."""
    a, b = both(SETPOINT.replace(t_final=0.2), "pd", variation=Variation(delay=3), dt_out=DT)
    undelayed = SETPOINT.run("pd", ARM, method="rk4", control_dt=DT, dt_out=DT)
    for res in (a, b):
        np.testing.assert_array_equal(res.tau[:3], 0.0)
        np.testing.assert_array_equal(res.tau[3], undelayed.tau[0])
    assert_agree(a, b)


@pytest.mark.parametrize("law, current", [("pd", [20.0, 10.0, np.inf]),
                                           ("ctc", [400.0, 400.0, np.inf])])
def test_the_current_limit_is_the_torque_limit_n_kt_imax_on_both_engines(law, current):
    var = dataclasses.replace(OPTIONS["current-limit"], current_limit=current)
    a, b = both(SETPOINT.replace(t_final=1.0), law, variation=var)
    assert_agree(a, b)
    limit = np.array(GEAR) * 0.05 * np.array(current)   # pd: 50, 15 N m; ctc: 1000, 600
    for res in (a, b):
        np.testing.assert_array_equal(np.abs(res.tau[:, :2]).max(axis=0), limit[:2])


def test_a_python_controller_on_mujoco_sees_the_encoders_grid():
    """A Python compute() measures through the same sensors on MuJoCo (planarm's own loop
    runs these options with compiled laws only)."""
    seen = []

    class MyPD(Controller):
        name = "my-pd"

        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            seen.append(q.copy())
            return 50.0 * (q_ref - q) + 10.0 * (qd_ref - qd)

    counts = np.array([1024.0, 2048.0, 4096.0])
    planarm.simulate(ARM, MyPD(), SETPOINT.reference, 0.1, q0=SETPOINT.q0, method="rk4",
                     engine="mujoco", variation=Variation(encoder_counts=counts))
    step = 2.0 * np.pi / counts
    k = np.array(seen) / step
    np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-9)
    assert len(np.unique(np.array(seen)[:, 0])) > 1   # the arm moved across counts


def test_disturbances_are_evaluated_at_mujocos_rk4_stage_times(monkeypatch):
    """The disturbance at 20 Hz with 50 Hz band-limited noise changes within a step:
    evaluated at MuJoCo's stage times (its control callback, restored after the run) with
    the same seeded phases and frequencies it agrees with planarm to rounding; held at
    each step's start instead (the same callback fed the step's start time), it misses by
    far more than the tolerance."""
    import planarm._mujoco as pm

    var = OPTIONS["disturbances"]
    e = SETPOINT.replace(t_final=1.0)
    before = mujoco.get_mjcb_control()
    for law in ("pd", "ctc"):
        a, b = both(e, law, variation=var)
        assert_agree(a, b)
    assert mujoco.get_mjcb_control() is before
    other_seed = e.run("ctc", ARM, method="rk4", control_dt=DT,
                       variation=dataclasses.replace(var, seed=5))
    assert np.abs(other_seed.q - b.q).max() > 1e-4   # the seed's draws matter

    staged_disturbance = pm._disturbance

    def held(s, n):   # the disturbance at the step's start, for all four stages
        staged = staged_disturbance(s, n)
        calls = [0, 0.0]

        def callback(model, data):
            if calls[0] % 4 == 0:
                calls[1] = data.time
            calls[0] += 1
            t = data.time
            data.time = calls[1]
            staged(model, data)
            data.time = t

        return callback

    monkeypatch.setattr(pm, "_disturbance", held)
    c = e.run("ctc", ARM, method="rk4", control_dt=DT, engine="mujoco", variation=var)
    assert np.abs(c.q - a.q).max() > 1e-5   # measured 6e-4 rad


def test_motor_friction_is_reflected_into_the_mjcf():
    """Motor-side friction reaches MuJoCo as joint damping N^2 b_m (added to viscous) and
    frictionloss N f_m (added to coulomb), Variation.pack's numbers."""
    from planarm._mujoco import plant_mjcf

    var = Variation(gear_ratio=GEAR, motor_viscous=[1e-4, 2e-4, 3e-4], viscous=0.1,
                    motor_coulomb=[0.01, 0.02, 0.0], coulomb=0.05)
    model = mujoco.MjModel.from_xml_string(plant_mjcf(ARM, var, 3, DT))
    N = np.array(GEAR)
    np.testing.assert_allclose(model.dof_damping, 0.1 + N**2 * [1e-4, 2e-4, 3e-4],
                               rtol=1e-15)
    np.testing.assert_allclose(model.dof_frictionloss, 0.05 + N * [0.01, 0.02, 0.0],
                               rtol=1e-15)


def test_all_the_options_together_agree():
    """Parameter changes, payload, viscous friction, gear and rotor inertia, current limit,
    motor viscous friction, disturbances, measurement noise, encoder, delay and velocity
    filter at once, on the circle: the engines agree to rounding."""
    var = Variation(mass_scale=[1.0, 1.1, 1.2], payload=0.3, viscous=[0.2, 0.1, 0.05],
                    gear_ratio=GEAR, rotor_inertia=[2e-5, 1e-5, 1e-5], torque_constant=0.05,
                    current_limit=[40.0, 30.0, 20.0], motor_viscous=1e-4,
                    dist_constant=[0.5, -0.3, 0.1], dist_amplitude=0.5, dist_frequency=3.0,
                    dist_noise=0.2, dist_bandwidth=20.0, noise_q=1e-4, noise_qd=1e-3,
                    encoder_counts=2048, delay=1, velocity_cutoff=100.0, seed=11)
    e = ex.get("circle").replace(t_final=2.0)
    for law in ("pd", "ctc"):
        a, b = both(e, law, variation=var)
        assert_agree(a, b)
    nominal = e.run("ctc", ARM, method="rk4", control_dt=DT)
    assert np.abs(b.q - nominal.q).max() > 1e-3


def test_with_an_encoder_a_long_run_agrees_to_within_a_count():
    """The lab arm on the 20 s circle under computed torque: without the encoder the
    engines agree to rounding; with it their rounding-level difference, which the
    controller cannot see below a count, grows until it flips counts, and stays within a
    count of the finest joint (measured 6e-6 rad, a tenth of the 6.1e-5 rad count)."""
    lab = Variation(gear_ratio=GEAR, rotor_inertia=2e-5, torque_constant=0.05,
                    current_limit=40.0, encoder_counts=2048, delay=1, velocity_cutoff=100.0,
                    dist_constant=0.2, dist_noise=0.1, seed=3)
    e = ex.get("circle")
    a, b = both(e, "ctc", variation=lab)
    count = 2.0 * np.pi / (np.array(GEAR) * 2048)
    assert np.abs(b.q - a.q).max() < count.min()
    np.testing.assert_allclose(b.metrics().rms_task, a.metrics().rms_task, rtol=1e-3)
    a, b = both(e, "ctc", variation=dataclasses.replace(lab, encoder_counts=None))
    assert_agree(a, b)


# -- the Result ---------------------------------------------------------------------------
def test_the_result_is_a_planarm_result():
    import matplotlib

    matplotlib.use("Agg")
    _, b = both(ex.get("setpoint").replace(t_final=0.5), "pd")
    assert isinstance(b, planarm.Result) and b.experiment == "setpoint"
    assert b.method["mujoco"] == mujoco.__version__
    assert b.method["method"] == "rk4" and b.method["control_dt"] == DT
    fig = b.plot()
    assert fig.axes
    assert b.metrics().settling_time is not None   # a set point: settling measured


def test_a_diverging_run_is_a_simulation_error_with_the_partial_result():
    e = ex.get("setpoint")
    # (MuJoCo would reset the arm when the accelerations pass its limit)
    with pytest.raises(SimulationError, match=r"the state or its acceleration left the range "
                                              r"MuJoCo keeps .* at t = 0\.001 s, joint \d "
                                              r"\(velocity\)") as info:
        planarm.simulate(ARM, make("pd", ARM, kp=1e9, kd=0.0), e.reference, 1.0, q0=e.q0,
                         method="rk4", engine="mujoco")
    assert info.value.partial.t.tolist() == [0.0]


# -- what the engine refuses --------------------------------------------------------------
SETPOINT = ex.get("setpoint")


def run_mujoco(**options):
    return planarm.simulate(ARM, make("pd", ARM), SETPOINT.reference, 0.1, q0=SETPOINT.q0,
                            **({"engine": "mujoco"} | options))


def test_rk45_is_refused():
    with pytest.raises(ConfigError, match=r"^method: engine='mujoco' runs digital control on "
                                          r"MuJoCo's fixed-step RK4 integrator; expected "
                                          r"'rk4', got 'rk45'$"):
        run_mujoco()


def test_an_environment_is_refused():
    with pytest.raises(ConfigError, match=r"^environment: engine='mujoco' models no "
                                          r"environment \(contact\), got a Wall; expected "
                                          r"None$"):
        run_mujoco(method="rk4", environment=Wall(point=(1.8, 0.0), normal=(-1.0, 0.0)))


@pytest.mark.parametrize("start, name, what", [
    ({"qd0": [1e12, 0.0, 0.0]}, "qd0", "rates"),
    ({"q0": [0.3, -2e10, 0.1]}, "q0", "angles"),
    ({"qd0": [0.0, 0.0, -1e150]}, "qd0", "rates"),
])
def test_a_start_mujoco_would_reset_is_refused(start, name, what):
    # MuJoCo puts a state beyond mjMAXVAL back to its home pose and goes on (a warning
    # only): the run would be a different one, silently
    options = {"q0": SETPOINT.q0} | start
    bad = next(x for x in options[name] if abs(x) > 1e10)
    joint, got = list(options[name]).index(bad) + 1, re.escape(f"{bad:g}")
    with pytest.raises(ConfigError, match=rf"^{name}: engine='mujoco' takes joint {what} up "
                                          rf"to 1e\+10 in magnitude \(MuJoCo resets a state "
                                          rf"beyond it\), got {got} at joint {joint}$"):
        planarm.simulate(ARM, make("pd", ARM), SETPOINT.reference, 0.1, method="rk4",
                         engine="mujoco", **options)


def test_a_state_mujoco_resets_during_the_run_is_a_simulation_error():
    # an angle just under MuJoCo's limit, turning at 1e4 rad/s: it passes the limit in
    # the second step, where MuJoCo would put the arm back to its home pose and go on
    with pytest.raises(SimulationError, match=r"^simulation failed: the state or its "
                                              r"acceleration left the range MuJoCo keeps "
                                              r"\(\|value\| <= 1e\+10; it would "
                                              r"reset the arm to its home pose\) at t = 0\.002 "
                                              r"s, joint 1 \(angle\); the partial result up to "
                                              r"t = 0\.001 s is attached as \.partial$") as info:
        planarm.simulate(ARM, make("open", ARM), SETPOINT.reference, 0.01,
                         q0=[1e10 - 5.0, 0.0, 0.0], qd0=[1e4, 0.0, 0.0], method="rk4",
                         engine="mujoco", dt_out=0.001)
    partial = info.value.partial
    assert partial.t.tolist() == [0.0, 0.001]
    assert partial.q[-1, 0] == pytest.approx(1e10 - 5.0 + 10.0, abs=1e-3)   # not reset


@dataclasses.dataclass(frozen=True)
class WithBacklash(Variation):
    """A Variation with options the MuJoCo engine does not model (as a later Variation
    may add)."""

    backlash: object = 0.0
    hysteresis: object = None


def test_a_variation_field_the_engine_does_not_model_is_refused_by_name():
    var = WithBacklash(backlash=[0.0, 1e-3, 0.0], hysteresis=0.1, dist_constant=1.0)
    with pytest.raises(ConfigError) as info:
        run_mujoco(method="rk4", variation=var)
    assert str(info.value) == (
        "variation: backlash, hysteresis: not modelled by engine='mujoco' (it models the "
        "parameter changes, friction, torque disturbances, measurement noise, the "
        "actuators and the digital controller's sensors and delay); run them with "
        "engine='planarm'")
    # at their defaults (zeros given per joint too) they are no option
    quiet = WithBacklash(backlash=[0.0] * 3)
    np.testing.assert_array_equal(run_mujoco(method="rk4", variation=quiet).q,
                                  run_mujoco(method="rk4").q)


def test_the_settings_of_absent_disturbances_change_nothing():
    quiet = Variation(dist_constant=[0.0] * 3, dist_frequency=3.0, dist_bandwidth=9.0)
    np.testing.assert_array_equal(run_mujoco(method="rk4", variation=quiet).q,
                                  run_mujoco(method="rk4").q)


def test_an_unknown_engine_and_a_bad_variation_are_refused():
    with pytest.raises(ConfigError, match=r"^engine: expected one of 'planarm', 'mujoco', "
                                          r"got 'bullet'$"):
        run_mujoco(method="rk4", engine="bullet")
    with pytest.raises(ConfigError, match=r"^variation: expected a planarm.uncertainty."
                                          r"Variation, got dict$"):
        run_mujoco(method="rk4", variation={"viscous": 1.0})


def test_without_mujoco_installed_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)   # import mujoco raises ImportError
    with pytest.raises(ConfigError, match=r"^engine: 'mujoco' needs MuJoCo, which is not "
                                          r"installed; install it with pip install "
                                          r"planarm\[mujoco\]"):
        run_mujoco(method="rk4")


# -- to_mjcf's options ----------------------------------------------------------------------
def test_to_mjcf_writes_its_options_and_mujoco_reads_them():
    text = to_mjcf(ARM, armature=[0.1, 0.2, 0.3], damping=0.5, frictionloss=[0.0, 0.1, 0.2],
                   timestep=2e-4, integrator="implicitfast")
    model = mujoco.MjModel.from_xml_string(text)
    np.testing.assert_array_equal(model.dof_armature, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(model.dof_damping, [0.5, 0.5, 0.5])
    np.testing.assert_array_equal(model.dof_frictionloss, [0.0, 0.1, 0.2])
    assert model.opt.timestep == 2e-4
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.nu == 3 and not model.actuator_ctrllimited.any()
    np.testing.assert_array_equal(model.actuator_gear[:, 0], [1.0, 1.0, 1.0])
    assert not model.jnt_limited.any()
    # the defaults: MuJoCo's RK4 at 1 ms, no joint option written
    root = ET.fromstring(to_mjcf(ARM))
    assert root.find("option").get("integrator") == "RK4"
    assert root.find("option").get("timestep") == "0.001"
    assert [set(j.attrib) for j in root.iter("joint")] == [{"name", "type", "axis", "pos"}] * 3


@dataclasses.dataclass(frozen=True, eq=False)
class LimitedArm(PlanarArm):
    """An arm with joint and torque limits, under the attribute names to_mjcf reads."""

    q_min: object = None
    q_max: object = None
    tau_max: object = None


def test_to_mjcf_writes_an_arms_limits_unless_asked_not_to():
    arm = LimitedArm([1.0, 1.0, 0.8], [2.0, 1.5, 1.0], q_min=[-2.0, -1.5, -np.inf],
                     q_max=[2.0, 1.5, np.inf], tau_max=[100.0, 50.0, 20.0])
    model = mujoco.MjModel.from_xml_string(to_mjcf(arm))
    np.testing.assert_array_equal(model.jnt_limited, [1, 1, 0])
    np.testing.assert_array_equal(model.jnt_range[:2], [[-2.0, 2.0], [-1.5, 1.5]])
    np.testing.assert_array_equal(model.actuator_ctrllimited, [1, 1, 1])
    np.testing.assert_array_equal(model.actuator_ctrlrange,
                                  [[-100.0, 100.0], [-50.0, 50.0], [-20.0, 20.0]])
    bare = mujoco.MjModel.from_xml_string(to_mjcf(arm, limits=False))
    assert not bare.jnt_limited.any() and not bare.actuator_ctrllimited.any()
    # and MuJoCo applies the arm's torque limit that the run records
    res = planarm.simulate(arm, make("ctc", ARM), SETPOINT.reference, 0.2, q0=SETPOINT.q0,
                           method="rk4", engine="mujoco")
    assert np.abs(res.tau[:, 0]).max() <= 100.0 and np.abs(res.tau[:, 2]).max() == 20.0


@pytest.mark.parametrize("options, message", [
    ({"armature": [0.1, 0.2]}, "to_mjcf: armature: expected one value or 3 (one per joint) "
                               "[kg m^2], got shape (2,)"),
    ({"damping": -1.0}, "to_mjcf: damping: expected finite values >= 0 N m s/rad, got -1.0 "
                        "at joint 1"),
    ({"frictionloss": [0.0, np.nan, 0.0]}, "to_mjcf: frictionloss: expected finite values "
                                           ">= 0 N m, got nan at joint 2"),
    ({"damping": "lots"}, "to_mjcf: damping: expected a number or 3 numbers (one per joint) "
                          ">= 0 [N m s/rad], got 'lots'"),
    ({"timestep": 0.0}, "to_mjcf: timestep: expected a finite number > 0 [s], got 0.0"),
    ({"integrator": "rk4"}, "to_mjcf: integrator: expected one of 'Euler', 'RK4', "
                            "'implicit', 'implicitfast', got 'rk4'"),
    ({"limits": "yes"}, "to_mjcf: limits: expected True or False, got 'yes'"),
])
def test_to_mjcf_refuses_bad_options(options, message):
    with pytest.raises(ConfigError) as info:
        to_mjcf(ARM, **options)
    assert str(info.value) == message


# -- the command line ---------------------------------------------------------------------
def test_planarm_run_on_mujoco_reports_planarms_metrics():
    import json

    cmd = [sys.executable, "-m", "planarm.cli", "run", "circle", "--controller", "ctc",
           "--set", "t_final=2", "--json"]
    out = {}
    for engine in ("planarm", "mujoco"):
        extra = ["--engine", "mujoco"] if engine == "mujoco" else ["--method", "rk4"]
        r = subprocess.run(cmd + extra, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        out[engine] = json.loads(r.stdout)
    assert out["mujoco"]["method"]["engine"] == "mujoco"
    assert out["mujoco"]["rms_task"] == pytest.approx(out["planarm"]["rms_task"], rel=1e-10)
    np.testing.assert_allclose(out["mujoco"]["rms_joint"], out["planarm"]["rms_joint"],
                               rtol=1e-10)
