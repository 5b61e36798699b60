"""Closed-loop benchmark: the report's circle under computed torque, 20 s, RK4 at 1 kHz.

Times, in one run and on one core, the same loop three ways:

* planarm: ``planarm.simulate(..., method="rk4", control_dt=1e-3)``, the whole loop
  (reference by analytic IK and the Jacobian, computed torque, four forward-dynamics
  evaluations per RK4 step) compiled;
* Pinocchio: a Python loop the way its users write it: numpy reference, ``crba`` +
  ``nonLinearEffects`` for the law, ``aba`` four times per RK4 step;
* MuJoCo: a Python loop with ``mj_forward`` + ``mj_fullM`` + ``qfrc_bias`` for the
  law and ``mj_step`` (its RK4 integrator) with ``qfrc_applied``.

It prints steps per second and the ratios, then the time of the whole report
study (setpoint + hold + circle for every controller) once compiled. First-run JIT
compilation (or cache loading) is reported separately. No assertions on timing.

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
from planarm.reference import Circle

GOAL_STEPS_PER_S = 2_500_000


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
    return planarm.simulate(arm, ctrl, circle, t_final, method="rk4", control_dt=1e-3)


def run_pinocchio(arm, ctrl, circle, t_final):
    import pinocchio as pin

    model = pin.buildModelFromXML(to_urdf(arm))
    model.gravity.linear = np.array([0.0, -arm.gravity, 0.0])
    data = model.createData()
    kp, kv = np.asarray(ctrl.kp), np.asarray(ctrl.kv)
    dt = 1e-3
    q, qd, qdd_r = reference_numpy(arm, circle, 0.0)
    qd = np.zeros(3)

    def cfg(a):  # planarm angles -> the continuous joints' (cos, sin) configuration
        return np.column_stack([np.cos(a), np.sin(a)]).ravel()

    ticks = int(round(t_final / dt))
    for i in range(ticks):
        qr, qdr, qddr = reference_numpy(arm, circle, i * dt)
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
    return ticks


def run_mujoco(arm, ctrl, circle, t_final):
    import mujoco

    m = mujoco.MjModel.from_xml_string(to_mjcf(arm))
    m.opt.timestep = 1e-3
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    kp, kv = np.asarray(ctrl.kp), np.asarray(ctrl.kv)
    q0, _, _ = reference_numpy(arm, circle, 0.0)
    d.qpos[:] = q0
    M = np.zeros((3, 3))
    ticks = int(round(t_final / m.opt.timestep))
    for i in range(ticks):
        qr, qdr, qddr = reference_numpy(arm, circle, i * m.opt.timestep)
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        q, qd = d.qpos, d.qvel
        d.qfrc_applied[:] = M @ (qddr + kv * (qdr - qd) + kp * (qr - q)) + d.qfrc_bias
        mujoco.mj_step(m, d)
    return ticks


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
    ref_t = 0.2 if args.quick else 2.0   # the Python loops run a shorter span
    steps = int(round(t_final / 1e-3))

    t0 = time.perf_counter()
    run_planarm(arm, ctrl, circle, 0.01)
    jit = time.perf_counter() - t0
    t_pa, res = timed(run_planarm, arm, ctrl, circle, t_final, repeat=7)
    rate_pa = steps / t_pa
    rows = [("planarm (compiled loop)", steps, t_pa, rate_pa)]
    for name, fn in (("Pinocchio Python loop", run_pinocchio), ("MuJoCo Python loop", run_mujoco)):
        try:
            t_ref, n_ref = timed(fn, arm, ctrl, circle, ref_t)
        except ImportError as exc:
            print(f"{name}: skipped ({exc})")
            continue
        rows.append((name, n_ref, t_ref, n_ref / t_ref))

    print(f"circle under computed torque, RK4 at 1 kHz (reference evaluation included)")
    print(f"first call (JIT compile or cache load): {jit:.2f} s")
    print(f"{'engine':<26} {'steps':>8} {'time [s]':>10} {'steps/s':>12} {'planarm ratio':>14}")
    for name, n, t, rate in rows:
        print(f"{name:<26} {n:>8d} {t:>10.4f} {rate:>12,.0f} {rate_pa / rate:>13.1f}x")
    print(f"goal: >= {GOAL_STEPS_PER_S:,} steps/s on one core: "
          f"{'met' if rate_pa >= GOAL_STEPS_PER_S else 'NOT met'} ({rate_pa:,.0f})")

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
