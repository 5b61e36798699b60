"""Gymnasium benchmark: planarm's environments against MuJoCo's ``Reacher-v5``.

Times, in one run, environment steps per second (one step = one 1 ms control tick,
the plant integrated by RK4) of

* ``gym.make("planarm/Reach-v0")``: a single environment, with Gymnasium's
  wrappers (order enforcing, passive checker, time limit), random actions;
* ``planarm.gym.VectorReach(256)``: 256 environments stepped in one compiled call
  (``gymnasium.vector.VectorEnv``), counted as 256 environment steps per call;
* the anchor, ``gym.make("Reacher-v5")`` single, and 256 of them in a
  ``gymnasium.vector.SyncVectorEnv`` (``gym.make_vec(..., vectorization_mode="sync")``);
  skipped with a message when ``gymnasium[mujoco]`` is not installed.

Actions are drawn before the timed loops; episodes that end are reset (the vector
environments autoreset). Each rate is given per second of wall time and per second
of this process's CPU time (``time.process_time``): on a machine shared with other
work the wall rate measures the share of the cores the process got, the CPU rate
what planarm costs; the load average is printed before and after. The goals of
issue 14 are printed with ``met`` / ``NOT met``; nothing is asserted.

Usage: python benchmarks/bench_gym.py [--quick]
"""

from __future__ import annotations

import sys
import time

import numpy as np

sys.path.insert(0, __import__("os").path.dirname(__file__))
from _common import load_line, verdict  # noqa: E402


def _single(env, steps, rng):
    a = rng.uniform(env.action_space.low if np.all(np.isfinite(env.action_space.low)) else -1,
                    env.action_space.high if np.all(np.isfinite(env.action_space.high)) else 1,
                    (steps,) + env.action_space.shape)
    env.reset(seed=0)
    for i in range(min(steps, 200)):       # warm up
        env.step(a[i])
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(steps):
        _, _, term, trunc, _ = env.step(a[i])
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)


def _vector(env, calls, rng):
    B = env.num_envs
    sp = env.single_action_space
    lo = np.where(np.isfinite(sp.low), sp.low, -1.0)
    hi = np.where(np.isfinite(sp.high), sp.high, 1.0)
    a = rng.uniform(lo, hi, (calls, B) + sp.shape)
    env.reset(seed=0)
    for i in range(min(calls, 20)):
        env.step(a[i])
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(calls):
        env.step(a[i])
    return calls * B / (time.perf_counter() - t0), calls * B / (time.process_time() - c0)


def main(quick: bool = False) -> None:
    import gymnasium as gym

    import planarm
    import planarm.gym  # noqa: F401  (registers the environments)

    rng = np.random.default_rng(1)
    steps = 5_000 if quick else 50_000
    calls = 50 if quick else 1_000
    B = 256
    print(f"bench_gym: planarm {planarm.__version__}, gymnasium {gym.__version__}; "
          f"{load_line()}")
    t0 = time.perf_counter()
    single = gym.make("planarm/Reach-v0")
    single.reset(seed=0)
    single.step(single.action_space.sample())
    vec = planarm.gym.VectorReach(B)
    vec.reset(seed=0)
    vec.step(np.zeros((B, 3)))
    print(f"first use (compile or load the kernels, build the environments): "
          f"{time.perf_counter() - t0:.2f} s")
    p1, p1c = _single(single, steps, rng)
    pv, pvc = _vector(vec, calls, rng)
    print(f"planarm/Reach-v0, gym.make, single:      {p1:12,.0f} steps/s")
    print(f"planarm VectorReach({B}), one call/step: {pv:12,.0f} env steps/s")
    print(f"  per second of this process's CPU time: single {p1c:,.0f} steps/s, vector "
          f"{pvc:,.0f} env steps/s ({1e6 * B / pvc:.0f} us of CPU per call of {B})")
    try:
        import mujoco  # noqa: F401
        r1env = gym.make("Reacher-v5")
    except Exception as exc:   # gymnasium[mujoco] missing
        print(f"Reacher-v5 anchor skipped: {type(exc).__name__}: {exc} "
              f"(pip install 'gymnasium[mujoco]')")
        print(f"goal >= 1,000,000 env steps/s for {B} environments: "
              f"{verdict(pv, 1e6, at_least=True)}")
        return
    r1, r1c = _single(r1env, steps, rng)
    rvenv = gym.make_vec("Reacher-v5", num_envs=B, vectorization_mode="sync")
    rv, rvc = _vector(rvenv, max(calls // 10, 5), rng)
    print(f"Reacher-v5, gym.make, single:            {r1:12,.0f} steps/s")
    print(f"Reacher-v5, SyncVectorEnv({B}):          {rv:12,.0f} env steps/s")
    print(f"  per second of CPU time: single {r1c:,.0f} steps/s, vector {rvc:,.0f} env steps/s")
    print(f"ratio single (planarm / Reacher-v5):     {p1 / r1:8.2f}x   goal >= 1x: "
          f"{verdict(p1 / r1, 1.0, at_least=True)}")
    print(f"ratio vector (planarm / Reacher-v5):     {pv / rv:8.1f}x   goal >= 30x: "
          f"{verdict(pv / rv, 30.0, at_least=True)}")
    print(f"goal >= 1,000,000 env steps/s for {B} environments: "
          f"{verdict(pv, 1e6, at_least=True)}")
    print(f"  the same per second of CPU time ({pvc:,.0f}): {verdict(pvc, 1e6, at_least=True)}; "
          f"{load_line()} at the end")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv[1:])
