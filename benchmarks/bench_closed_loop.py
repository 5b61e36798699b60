"""Closed-loop benchmark: the report's circle under computed torque, 20 s, RK4 at 1 kHz.

Times, in one run and on one core, the same loop (computed torque
``tau = M (qdd_r + kv e' + kp e) + C qd + G`` held for 1 ms, the plant integrated over
each 1 ms control period) several ways:

* planarm: ``planarm.simulate(..., method="rk4", control_dt=1e-3)``, the whole loop
  (reference by analytic IK and the Jacobian, computed torque, four forward-dynamics
  evaluations per RK4 step) compiled;
* Pinocchio: a Python loop the way its users write it: ``crba`` + ``nonLinearEffects``
  for the law, ``aba`` four times per RK4 step;
* MuJoCo: a Python loop with ``mj_forward`` + ``mj_fullM`` + ``qfrc_bias`` for the
  law and ``mj_step`` (its RK4 integrator) with ``qfrc_applied``;

  each of these two loops twice: (a) with the circle's ``q_r, qd_r, qdd_r`` recomputed
  in numpy every tick (``reference_numpy``), (b) with them precomputed once into arrays
  before the loop (``Circle.evaluate``, timed separately), the way a careful user
  writes it. The fair ratio is against (b);
* Drake (optional, ``pip install drake``): a ``Simulator`` of a diagram, continuous
  ``MultibodyPlant`` parsed from ``to_urdf`` (gravity set to -y) <- ``ZeroOrderHold``
  (1 ms) <- ``InverseDynamicsController`` (kp, kd = kv, ki = 0, with the reference
  acceleration) <- ``TrajectorySource`` of the precomputed reference, all of it run in
  compiled code. Drake has no RK4: the plant is integrated at a fixed 1 ms step with
  RK3 (3 derivative evaluations per step, one fewer than RK4) and, to bracket RK4's
  cost, with RK5 (7). A continuous plant, because that is the problem the other loops
  solve (the trajectories agree to 5e-9 rad); a discrete ``MultibodyPlant``
  (``time_step=1e-3``) would integrate with Drake's first-order contact solver, a
  different computation.

Every loop records q on planarm's 10 ms output grid; the table prints each run's
largest deviation from planarm's trajectory and, for the 20 s runs, the task RMS error.
It prints steps per second and the ratios, the part of planarm's time spent in the
compiled loop itself (the rest is ``simulate``'s Python: validation, packing, the
Result), then the time of the whole report study
(setpoint + hold + circle for every controller) once compiled. First-run JIT
compilation (or cache loading), the reference's precomputation and Drake's diagram
construction are reported separately; the anchors' models are built before their
timed runs. No assertions on timing.

Usage: python benchmarks/bench_closed_loop.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import planarm
from planarm import experiments
from planarm.controllers import make
from planarm.io import to_mjcf, to_urdf
from planarm.kinematics import fk
from planarm.metrics import rms
from planarm.reference import Circle

GOAL_STEPS_PER_S = 3_000_000
GOAL_USER_LAW = 1_000_000
DT_OUT = 0.01   # the recorded grid: planarm's default output step


def reference_numpy(arm, circle, t):
    """The circle's q_r, qd_r, qdd_r by IK and the Jacobian, in numpy (per tick)."""
    a1, a2, a3 = arm.lengths
    cx, cy = circle.center
    r, om, phi = circle.radius, circle.omega, circle.phi
    ang = om * t
    x, y = cx + r * np.cos(ang), cy + r * np.sin(ang)
    xw, yw = x - a3 * np.cos(phi), y - a3 * np.sin(phi)
    c2 = np.clip((xw * xw + yw * yw - a1 * a1 - a2 * a2) / (2 * a1 * a2), -1, 1)
    q2 = np.arccos(c2)
    q1 = np.arctan2(yw, xw) - np.arctan2(a2 * np.sin(q2), a1 + a2 * np.cos(q2))
    q = np.array([q1, q2, phi - q1 - q2])
    th = np.cumsum(q)
    c, s = np.cos(th), np.sin(th)
    L = arm.lengths
    J = np.array([[-np.sum(L[j:] * s[j:]) for j in range(3)],
                  [np.sum(L[j:] * c[j:]) for j in range(3)], [1.0, 1.0, 1.0]])
    qd = np.linalg.solve(J, [-r * om * np.sin(ang), r * om * np.cos(ang), 0.0])
    w = np.cumsum(qd)
    Jd = np.array([[-np.sum(L[j:] * c[j:] * w[j:]) for j in range(3)],
                   [-np.sum(L[j:] * s[j:] * w[j:]) for j in range(3)], [0.0, 0.0, 0.0]])
    acc = np.array([-r * om * om * np.cos(ang), -r * om * om * np.sin(ang), 0.0])
    qdd = np.linalg.solve(J, acc - Jd @ qd)
    return q, qd, qdd


def run_planarm(arm, ctrl, circle, t_final):
    return planarm.simulate(arm, ctrl, circle, t_final, method="rk4", control_dt=1e-3,
                            dt_out=DT_OUT)


def reference_ticks(arm, circle, ticks, dt, ref):
    """The per-tick ``(q_r, qd_r, qdd_r)``: from ``ref`` (three (N, n) arrays, N > ticks)
    if given, else recomputed by ``reference_numpy`` at each tick."""
    if ref is None:
        return (reference_numpy(arm, circle, i * dt) for i in range(ticks))
    return zip(*(a[:ticks] for a in ref))


def pinocchio_model(arm):
    """Pinocchio's model of the arm from ``to_urdf``, gravity -y; ImportError without it."""
    import pinocchio as pin

    model = pin.buildModelFromXML(to_urdf(arm))
    model.gravity.linear = np.array([0.0, -arm.gravity, 0.0])
    return model


def run_pinocchio(model, arm, ctrl, circle, t_final, ref=None):
    import pinocchio as pin

    data = model.createData()
    kp, kv = np.asarray(ctrl.kp), np.asarray(ctrl.kd)
    dt = 1e-3
    every = int(round(DT_OUT / dt))
    q, qd, qdd_r = reference_numpy(arm, circle, 0.0)
    qd = np.zeros(3)

    def cfg(a):  # planarm angles -> the continuous joints' (cos, sin) configuration
        return np.column_stack([np.cos(a), np.sin(a)]).ravel()

    ticks = int(round(t_final / dt))
    out = np.empty((ticks // every + 1, 3))
    out[0] = q
    for i, (qr, qdr, qddr) in enumerate(reference_ticks(arm, circle, ticks, dt, ref)):
        M = pin.crba(model, data, cfg(q))
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, cfg(q), qd)
        tau = M @ (qddr + kv * (qdr - qd) + kp * (qr - q)) + h
        k1v, k1a = qd, pin.aba(model, data, cfg(q), qd, tau).copy()
        k2v = qd + 0.5 * dt * k1a
        k2a = pin.aba(model, data, cfg(q + 0.5 * dt * k1v), k2v, tau).copy()
        k3v = qd + 0.5 * dt * k2a
        k3a = pin.aba(model, data, cfg(q + 0.5 * dt * k2v), k3v, tau).copy()
        k4v = qd + dt * k3a
        k4a = pin.aba(model, data, cfg(q + dt * k3v), k4v, tau).copy()
        q = q + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        qd = qd + dt / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        if (i + 1) % every == 0:
            out[(i + 1) // every] = q
    return ticks, out


def mujoco_model(arm):
    """MuJoCo's model of the arm from ``to_mjcf``, 1 ms RK4; ImportError without it."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(to_mjcf(arm))
    m.opt.timestep = 1e-3
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    return m


def run_mujoco(m, arm, ctrl, circle, t_final, ref=None):
    import mujoco

    d = mujoco.MjData(m)
    kp, kv = np.asarray(ctrl.kp), np.asarray(ctrl.kd)
    every = int(round(DT_OUT / m.opt.timestep))
    q0, _, _ = reference_numpy(arm, circle, 0.0)
    d.qpos[:] = q0
    M = np.zeros((3, 3))
    ticks = int(round(t_final / m.opt.timestep))
    out = np.empty((ticks // every + 1, 3))
    out[0] = q0
    refs = reference_ticks(arm, circle, ticks, m.opt.timestep, ref)
    for i, (qr, qdr, qddr) in enumerate(refs):
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        q, qd = d.qpos, d.qvel
        d.qfrc_applied[:] = M @ (qddr + kv * (qdr - qd) + kp * (qr - q)) + d.qfrc_bias
        mujoco.mj_step(m, d)
        if (i + 1) % every == 0:
            out[(i + 1) // every] = d.qpos
    return ticks, out


def drake_diagram(arm, ctrl, t, ref):
    """Drake's closed loop as a diagram: plant <- 1 ms ZOH <- inverse-dynamics controller
    <- the precomputed reference ``ref`` on the grid ``t``; q logged every ``DT_OUT``.

    Returns ``(diagram, plant, logger)``; raises ImportError without Drake.
    """
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.controllers import InverseDynamicsController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput, TrajectorySource, ZeroOrderHold
    from pydrake.trajectories import PiecewisePolynomial

    def arm_plant():  # continuous (time_step = 0), one actuator per joint, gravity -y
        plant = MultibodyPlant(time_step=0.0)
        Parser(plant).AddModelsFromString(to_urdf(arm), "urdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link"))
        for k in range(1, arm.n + 1):
            plant.AddJointActuator(f"motor{k}", plant.GetJointByName(f"joint{k}"))
        plant.mutable_gravity_field().set_gravity_vector([0.0, -arm.gravity, 0.0])
        plant.Finalize()
        return plant

    qr, qdr, qddr = ref
    b = DiagramBuilder()
    plant = b.AddSystem(arm_plant())
    # the controller's own model (here the same arm), as Drake's examples do
    ctl = b.AddSystem(InverseDynamicsController(arm_plant(), np.asarray(ctrl.kp),
                                                np.zeros(arm.n), np.asarray(ctrl.kd),
                                                has_reference_acceleration=True))
    # the hold samples the torque only at the 1 ms ticks, the knots: the interpolation
    # between them never reaches the plant
    x_d = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(
        t, np.hstack([qr, qdr]).T)))
    a_d = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, qddr.T)))
    zoh = b.AddSystem(ZeroOrderHold(1e-3, arm.n))
    b.Connect(plant.get_state_output_port(), ctl.get_input_port_estimated_state())
    b.Connect(x_d.get_output_port(), ctl.get_input_port_desired_state())
    b.Connect(a_d.get_output_port(), ctl.get_input_port_desired_acceleration())
    b.Connect(ctl.get_output_port_control(), zoh.get_input_port())
    b.Connect(zoh.get_output_port(), plant.get_actuation_input_port())
    logger = LogVectorOutput(plant.get_state_output_port(), b, DT_OUT)
    return b.Build(), plant, logger


def run_drake(diagram, plant, logger, q0, t_final, scheme):
    """Simulate ``diagram`` from ``q0`` at rest for ``t_final`` with a fixed 1 ms step of
    the integrator ``scheme`` (Drake's name); returns (ticks, q (N, n) every DT_OUT)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

    sim = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=scheme, max_step_size=1e-3,
                                         use_error_control=False), sim)
    pc = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    plant.SetPositions(pc, q0)
    plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
    sim.Initialize()
    sim.AdvanceTo(t_final)
    log = logger.FindLog(sim.get_context())
    return sim.get_integrator().get_num_steps_taken(), log.data()[:plant.num_positions()].T


def task_rms(arm, circle, q):
    """The RMS end-effector position error [m] of ``q`` (N, n) on the ``DT_OUT`` grid."""
    t = np.arange(q.shape[0]) * DT_OUT
    return float(rms(np.linalg.norm(fk(arm, q)[:, :2] - circle.task(t)[0], axis=1)[:, None])[0])


def loop_only(arm, ctrl, circle, t_final, repeat=7):
    """Best time of the compiled loop alone on :func:`run_planarm`'s run: the arguments
    that ``simulate`` validates and packs, built once (private API: what is left of a
    run's time is simulate's Python around it)."""
    import importlib

    sim = importlib.import_module("planarm.simulate")
    p = sim.plan(arm, ctrl, circle, t_final, method="rk4", control_dt=1e-3, dt_out=DT_OUT)
    loop, args = sim._loop_args(p)
    return timed(loop, *args, repeat=repeat)[0]


def timed(fn, *args, repeat=1):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    args = ap.parse_args(argv)
    arm = planarm.PlanarArm.seed()
    ctrl = make("ctc", arm)
    circle = Circle()
    t_final = 2.0 if args.quick else 20.0
    ref_t = 0.2 if args.quick else 2.0   # the (a) loops, reference per tick, run a shorter span
    repeat = 1 if args.quick else 3      # best of, for every anchor run
    steps = int(round(t_final / 1e-3))

    t0 = time.perf_counter()
    run_planarm(arm, ctrl, circle, 0.01)
    jit = time.perf_counter() - t0
    t_pa, res = timed(run_planarm, arm, ctrl, circle, t_final, repeat=7)
    rate_pa = steps / t_pa
    t_loop = loop_only(arm, ctrl, circle, t_final)
    q_pa = res.q
    rows = [("planarm (compiled loop)", "in the loop", steps, t_pa, q_pa)]

    # a user's own law (benchmarks/_user_law.py): compiled, and on the Python path
    from _user_law import PDFeedforward, PythonPDFeedforward

    user = PDFeedforward(kp=ctrl.kp, kd=ctrl.kd)
    t0 = time.perf_counter()
    run_planarm(arm, user, circle, 0.01)
    jit_user = time.perf_counter() - t0
    t_u, res_u = timed(run_planarm, arm, user, circle, t_final, repeat=7)
    rows.append(("planarm, user's compiled law", "in the loop", steps, t_u, res_u.q))
    py_t = 0.2 if args.quick else 2.0
    python_law = PythonPDFeedforward(arm, ctrl.kp, ctrl.kd)
    run_planarm(arm, python_law, circle, 0.01)   # its kernels compiled or loaded first
    t_py, res_py = timed(run_planarm, arm, python_law, circle, py_t)
    rows.append(("planarm, user's Python law", "in the loop", int(round(py_t / 1e-3)), t_py,
                 res_py.q))

    t0 = time.perf_counter()
    t_ref = np.arange(steps + 1) * 1e-3
    ref = circle.evaluate(arm, t_ref)
    t_pre = time.perf_counter() - t0

    for name, build, fn in (("Pinocchio Python loop", pinocchio_model, run_pinocchio),
                            ("MuJoCo Python loop", mujoco_model, run_mujoco)):
        try:
            model = build(arm)
        except ImportError as exc:
            print(f"{name}: skipped ({exc})")
            continue
        t_a, (n_a, q_a) = timed(fn, model, arm, ctrl, circle, ref_t, repeat=repeat)
        t_b, (n_b, q_b) = timed(fn, model, arm, ctrl, circle, t_final, ref, repeat=repeat)
        rows.append((f"{name} (a)", "numpy per tick", n_a, t_a, q_a))
        rows.append((f"{name} (b)", "precomputed", n_b, t_b, q_b))

    t_build = None
    try:
        t0 = time.perf_counter()
        diagram = drake_diagram(arm, ctrl, t_ref, ref)
        t_build = time.perf_counter() - t0
    except ImportError:
        print("Drake Simulator: skipped: pip install drake")
    else:
        for scheme, label in (("runge_kutta3", "RK3"), ("runge_kutta5", "RK5")):
            t_d, (n_d, q_d) = timed(run_drake, *diagram, ref[0][0], t_final, scheme,
                                    repeat=repeat)
            rows.append((f"Drake Simulator {label}", "precomputed", n_d, t_d, q_d))

    print("circle under computed torque, 1 ms zero-order hold, RK4 at 1 kHz "
          f"(Drake has no RK4: RK3 and RK5 at 1 ms); best of 7 runs for planarm, of "
          f"{repeat} for the others")
    print(f"first call (JIT compile or cache load): {jit:.2f} s; reference precomputed "
          f"once (Circle.evaluate, {steps + 1:,} ticks): {t_pre:.3f} s"
          + ("" if t_build is None else f"; Drake diagram built: {t_build:.3f} s")
          + " (none of these in the times below)")
    print(f"{'engine':<28} {'reference':<15} {'steps':>6} {'time [s]':>9} {'steps/s':>11} "
          f"{'planarm ratio':>14} {'max|q - q_planarm| [rad]':>25}")
    rates = {}
    for name, how, n, t, q in rows:
        rates[name] = n / t
        dev = np.max(np.abs(q - (res_u.q if "user" in name else q_pa)[:q.shape[0]]))
        print(f"{name:<28} {how:<15} {n:>6d} {t:>9.4f} {n / t:>11,.0f} "
              f"{rate_pa * t / n:>13.1f}x {dev:>25.1e}")
    for name in ("Pinocchio", "MuJoCo"):
        a, b = (rates.get(f"{name} Python loop ({v})") for v in "ab")
        if a and b:
            print(f"planarm / {name} loop: {rate_pa / a:.0f}x with the reference recomputed "
                  f"per tick (a), {rate_pa / b:.0f}x with it precomputed (b, the fair ratio)")
    for name in (n for n in rates if n.startswith("Drake")):
        print(f"planarm / {name}: {rate_pa / rates[name]:.0f}x")

    def short(name):
        return name.replace(" Python loop", "").replace(" (compiled loop)", "").replace(
            " Simulator", "")

    full = [(name, q) for name, _, _, _, q in rows if q.shape[0] == q_pa.shape[0]]
    print(f"task RMS error over {t_final:g} s [m]: "
          + ", ".join(f"{short(name)} {task_rms(arm, circle, q):.4e}" for name, q in full)
          + f" (planarm's own metric: {res.metrics().rms_task:.4e})")
    print(f"goal: >= {GOAL_STEPS_PER_S:,} steps/s on one core: "
          f"{'met' if rate_pa >= GOAL_STEPS_PER_S else 'NOT met'} ({rate_pa:,.0f})")
    print(f"of planarm's {t_pa * 1e3:.2f} ms per run, the compiled loop (reference table, "
          f"law, plant, metrics) {t_loop * 1e3:.2f} ms ({t_loop * 1e9 / steps:.0f} ns per "
          f"step, {steps / t_loop:,.0f} steps/s); simulate's validation, packing and Result "
          f"{(t_pa - t_loop) * 1e3:.2f} ms")
    rate_u = steps / t_u
    rate_py = rates["planarm, user's Python law"]
    print(f"user's compiled law (PD + feedforward, benchmarks/_user_law.py): first use "
          f"{jit_user:.2f} s, {rate_u:,.0f} steps/s, {rate_u / rate_py:.0f}x "
          f"its Python compute(); goal >= {GOAL_USER_LAW:,}: "
          f"{'met' if rate_u >= GOAL_USER_LAW else 'NOT met'} (max |q - q_python| over the "
          f"Python run's span is in the table's last column)")

    # the report's whole study, once compiled
    def study():
        for exp in experiments.EXPERIMENTS.values():
            for c in ("open", "pd", "ctc", "gravity", "impedance", "smc", "pdg", "pid"):
                exp.run(c, arm)
    study()
    t_study, _ = timed(study, repeat=1 if args.quick else 3)
    print(f"setpoint + hold + circle for all 8 controllers (24 runs, rk45): {t_study:.3f} s "
          f"(goal < 2 s: {'met' if t_study < 2.0 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
