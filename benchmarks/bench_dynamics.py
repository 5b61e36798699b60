"""Time planarm's dynamics against Pinocchio, measured in the same run.

For the report's seed arm (3 links) this times, per state:

* ``M``, ``C qd``, ``G`` and forward dynamics from compiled code: a numba loop
  calling the private single-state kernels of :mod:`planarm._kernels.planar`
  over many different states;
* the same from Python through the public API (``planarm.mass_matrix(arm, q)``...);
* Pinocchio's ``crba``, ``nonLinearEffects`` (on a zero-gravity model, so C qd),
  ``computeGeneralizedGravity`` and ``aba`` called from Python the same way;

and for a batch of 100,000 states: planarm's batch API (``(B, n)`` arrays) against
a Python loop over Pinocchio and against Pinocchio's own batched functions
(``abaInParallel``, ``rneaInParallel`` on one thread), where they exist.

It prints a table with the times and the ratios planarm/pinocchio (below 1:
planarm is faster), and the issue's goals with whether each was met:
forward dynamics of one state from compiled code <= 0.1 us, and a
100,000-state batch <= 10 ms on one core. Times are the best of several repeats;
the JIT compile time is reported separately. Nothing here asserts a timing.

Usage::

    python benchmarks/bench_dynamics.py           # full run (about half a minute)
    python benchmarks/bench_dynamics.py --quick   # smoke run, smaller counts
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba as nb
import numpy as np
import pinocchio as pin

import planarm
from planarm._kernels import planar as kp
from planarm.io import to_urdf

GOAL_SINGLE_NS = 100.0  # forward dynamics of one state from compiled code
GOAL_BATCH_MS = 10.0  # a batch of 100,000 states on one core
BATCH = 100_000


# -- compiled loops over varying states (each returns a checksum so nothing is elided) --
@nb.njit(cache=False)
def loop_mass_matrix(P, Q, M, w):
    acc = 0.0
    for i in range(Q.shape[0]):
        kp.mass_matrix(P, Q[i], M, w)
        acc += M[0, 0]
    return acc


@nb.njit(cache=False)
def loop_coriolis(P, Q, QD, zero, out, w):
    acc = 0.0
    for i in range(Q.shape[0]):
        kp.rnea(P, 0.0, Q[i], QD[i], zero, out, w)  # tau at qdd = 0, g = 0: C qd
        acc += out[0]
    return acc


@nb.njit(cache=False)
def loop_gravity(P, g, Q, out, w):
    acc = 0.0
    for i in range(Q.shape[0]):
        kp.gravity(P, g, Q[i], out, w)
        acc += out[0]
    return acc


@nb.njit(cache=False)
def loop_forward_dynamics(P, g, Q, QD, TAU, qdd, w):
    acc = 0.0
    for i in range(Q.shape[0]):
        kp.forward_dynamics(P, g, Q[i], QD[i], TAU[i], qdd, w)
        acc += qdd[0]
    return acc


def best(fn, repeats: int) -> float:
    """Best wall time [s] of ``repeats`` calls of ``fn()``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def fmt_time(seconds: float) -> str:
    if seconds < 1e-6:
        return f"{seconds * 1e9:.1f} ns"
    if seconds < 1e-3:
        return f"{seconds * 1e6:.2f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def pin_q(q: np.ndarray) -> np.ndarray:
    """planarm angles -> Pinocchio's continuous-joint configuration (cos q_k, sin q_k)."""
    return np.stack([np.cos(q), np.sin(q)], axis=-1).reshape(*q.shape[:-1], 2 * q.shape[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: fewer states and one repeat (numbers are noisier)")
    args = parser.parse_args(argv)
    n_compiled = 100_000 if args.quick else 1_000_000
    n_python = 2_000 if args.quick else 30_000
    repeats = 1 if args.quick else 5

    arm = planarm.PlanarArm.seed()
    n, P, g = arm.n, arm.params, arm.gravity
    rng = np.random.default_rng(2025)

    def states(count):
        return (rng.uniform(-np.pi, np.pi, (count, n)), rng.uniform(-2.0, 2.0, (count, n)),
                rng.uniform(-10.0, 10.0, (count, n)))

    model = pin.buildModelFromXML(to_urdf(arm))
    model.gravity.linear = np.array([0.0, -g, 0.0])
    data = model.createData()
    model0 = pin.buildModelFromXML(to_urdf(arm))
    model0.gravity.linear = np.zeros(3)
    data0 = model0.createData()

    # -- JIT compile, measured separately ------------------------------------------------
    w = np.empty(kp.work_shape(n))
    M1, v1, z1 = np.empty((n, n)), np.empty(n), np.zeros(n)
    q, qd, tau = states(4)
    t0 = time.perf_counter()
    loop_mass_matrix(P, q, M1, w)
    loop_coriolis(P, q, qd, z1, v1, w)
    loop_gravity(P, g, q, v1, w)
    loop_forward_dynamics(P, g, q, qd, tau, v1, w)
    jit_loops = time.perf_counter() - t0
    t0 = time.perf_counter()
    planarm.mass_matrix(arm, q)
    planarm.coriolis_vector(arm, q, qd)
    planarm.gravity_vector(arm, q)
    planarm.forward_dynamics(arm, q, qd, tau)
    jit_api = time.perf_counter() - t0

    # -- (a) compiled single-state kernels ------------------------------------------------
    q, qd, tau = states(n_compiled)
    compiled = {
        "M": best(lambda: loop_mass_matrix(P, q, M1, w), repeats),
        "C qd": best(lambda: loop_coriolis(P, q, qd, z1, v1, w), repeats),
        "G": best(lambda: loop_gravity(P, g, q, v1, w), repeats),
        "FD": best(lambda: loop_forward_dynamics(P, g, q, qd, tau, v1, w), repeats),
    }
    compiled = {k: t / n_compiled for k, t in compiled.items()}

    # -- (b) planarm's Python API and (c) Pinocchio from Python, one state per call ------
    q, qd, tau = states(n_python)
    rows = list(zip(q, qd, tau))
    rows_pin = list(zip(pin_q(q), qd, tau))

    def per_call(body):
        return best(body, repeats) / n_python

    python_api = {
        "M": per_call(lambda: [planarm.mass_matrix(arm, a) for a, _, _ in rows]),
        "C qd": per_call(lambda: [planarm.coriolis_vector(arm, a, b) for a, b, _ in rows]),
        "G": per_call(lambda: [planarm.gravity_vector(arm, a) for a, _, _ in rows]),
        "FD": per_call(lambda: [planarm.forward_dynamics(arm, a, b, c) for a, b, c in rows]),
    }
    pin_python = {
        "M": per_call(lambda: [pin.crba(model, data, a) for a, _, _ in rows_pin]),
        "C qd": per_call(lambda: [pin.nonLinearEffects(model0, data0, a, b)
                                  for a, b, _ in rows_pin]),
        "G": per_call(lambda: [pin.computeGeneralizedGravity(model, data, a)
                               for a, _, _ in rows_pin]),
        "FD": per_call(lambda: [pin.aba(model, data, a, b, c) for a, b, c in rows_pin]),
    }

    # -- batches of 100,000 states ------------------------------------------------------
    q, qd, tau = states(BATCH)
    zero = np.zeros_like(q)
    batch_planarm = {
        "M": best(lambda: planarm.mass_matrix(arm, q), repeats),
        "C qd": best(lambda: planarm.coriolis_vector(arm, q, qd), repeats),
        "G": best(lambda: planarm.gravity_vector(arm, q), repeats),
        "FD": best(lambda: planarm.forward_dynamics(arm, q, qd, tau), repeats),
    }
    Qp = pin_q(q)
    rows_pin = list(zip(Qp, qd, tau))
    batch_pin_loop = {
        "M": best(lambda: [pin.crba(model, data, a) for a, _, _ in rows_pin], 1),
        "C qd": best(lambda: [pin.nonLinearEffects(model0, data0, a, b)
                              for a, b, _ in rows_pin], 1),
        "G": best(lambda: [pin.computeGeneralizedGravity(model, data, a)
                           for a, _, _ in rows_pin], 1),
        "FD": best(lambda: [pin.aba(model, data, a, b, c) for a, b, c in rows_pin], 1),
    }
    # Pinocchio's batched forms (column-major, nq x B), on one thread; none for crba
    pool, pool0 = pin.ModelPool(model, 1), pin.ModelPool(model0, 1)
    QpT, qdT, tauT, zeroT = (np.asfortranarray(x.T) for x in (Qp, qd, tau, zero))
    outT = np.asfortranarray(np.empty((n, BATCH)))
    batch_pin_native = {
        "M": None,
        "C qd": best(lambda: pin.rneaInParallel(1, pool0, QpT, qdT, zeroT, outT), repeats),
        "G": best(lambda: pin.rneaInParallel(1, pool, QpT, zeroT, zeroT, outT), repeats),
        "FD": best(lambda: pin.abaInParallel(1, pool, QpT, qdT, tauT, outT), repeats),
    }
    pin.abaInParallel(1, pool, QpT, qdT, tauT, outT)
    agree = np.max(np.abs(outT.T - planarm.forward_dynamics(arm, q, qd, tau)))

    # -- report -------------------------------------------------------------------------
    names = {"M": "M (crba)", "C qd": "C qd (nonLinearEffects, g = 0)",
             "G": "G (computeGeneralizedGravity)", "FD": "FD (aba)"}
    print(f"planarm {planarm.__version__} vs Pinocchio {pin.__version__}: seed arm "
          f"(n = {n}), numba {nb.__version__}, numpy {np.__version__}, "
          f"Python {platform.python_version()}, {os.cpu_count()} CPUs"
          f"{'  [--quick: fewer states, 1 repeat]' if args.quick else ''}")
    if hasattr(os, "getloadavg"):  # other processes on the machine make every time noisier
        print(f"load average at the end of the run: {os.getloadavg()[0]:.2f} "
              f"(1 min, {os.cpu_count()} CPUs)")
    print(f"JIT compile: benchmark loops {fmt_time(jit_loops)}; first calls of the planarm "
          f"API {fmt_time(jit_api)} (its kernels are cached on disk by numba)")
    print()
    print(f"Single state, per call ({n_compiled:,} states compiled, {n_python:,} from Python; "
          "best of " f"{repeats})")
    header = (f"  {'quantity (Pinocchio function)':32s}{'compiled':>11s}{'planarm py':>12s}"
              f"{'pin py':>11s}  {'ratio planarm/pin py':>20s}  {'compiled/pin py':>15s}")
    print(header)
    for key in names:
        print(f"  {names[key]:32s}{fmt_time(compiled[key]):>11s}"
              f"{fmt_time(python_api[key]):>12s}{fmt_time(pin_python[key]):>11s}"
              f"  {python_api[key] / pin_python[key]:>20.3f}"
              f"  {compiled[key] / pin_python[key]:>15.4f}")
    print()
    print(f"Batch of {BATCH:,} states, whole batch (one core)")
    print(f"  {'quantity (Pinocchio function)':32s}{'planarm':>11s}{'pin loop':>11s}"
          f"{'pin batched':>13s}  {'ratio planarm/pin loop':>22s}  "
          f"{'planarm/pin batched':>19s}")
    for key in names:
        native = batch_pin_native[key]
        print(f"  {names[key]:32s}{fmt_time(batch_planarm[key]):>11s}"
              f"{fmt_time(batch_pin_loop[key]):>11s}"
              f"{fmt_time(native) if native else 'n/a':>13s}"
              f"  {batch_planarm[key] / batch_pin_loop[key]:>22.3f}  "
              f"{f'{batch_planarm[key] / native:.3f}' if native else 'n/a':>19s}")
    print("  pin batched: rneaInParallel (C qd on the zero-gravity model with qdd = 0; G with "
          "qd = qdd = 0)")
    print("  and abaInParallel, 1 thread; Pinocchio has no batched crba. "
          f"FD agreement: max |planarm - aba| = {agree:.1e} rad/s^2")
    print()
    print("Goals")
    fd1 = compiled["FD"] * 1e9
    fdb = batch_planarm["FD"] * 1e3
    print(f"  forward dynamics of one state from compiled code <= {GOAL_SINGLE_NS:g} ns: "
          f"{fd1:.1f} ns -> {'met' if fd1 <= GOAL_SINGLE_NS else 'NOT met'}")
    print(f"  {BATCH:,}-state forward-dynamics batch <= {GOAL_BATCH_MS:g} ms on one core: "
          f"{fdb:.2f} ms -> {'met' if fdb <= GOAL_BATCH_MS else 'NOT met'}")
    others = ", ".join(f"{k} {batch_planarm[k] * 1e3:.2f} ms" for k in ("M", "C qd", "G"))
    print(f"  (other {BATCH:,}-state batches: {others})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
