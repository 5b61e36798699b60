"""First-use compile time of single compiled functions, each on an empty numba cache.

Each target is compiled in a new process whose ``NUMBA_CACHE_DIR`` is a new empty
directory, after numba has compiled a trivial function (so that LLVM's start-up is not
counted). A ``numba.core.event`` listener on ``numba:compile`` records every function
numba compiles, with the process's CPU time (``time.process_time``, less sensitive to
the machine's load than the wall clock) and the wall time at its start and end:
"inclusive" is the target's event with the functions it compiles, "exclusive" each
function's own share (its event minus the events nested in it).

    python scripts/compile_times.py                    # every target, 3 repeats
    python scripts/compile_times.py osc adaptive -r 5  # some targets
    python scripts/compile_times.py --detail osc       # per-function exclusive times

Targets: the laws ``osc``, ``cartesian``, ``adaptive``, ``lqr``; the references
``circle``, ``lissajous``, ``task_poly``; the batch loops ``fk_rows``,
``jacobian_rows``; the Riccati integrator ``riccati``. Prints the median over the
repeats; no goals, no assertions.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

TARGETS = ("osc", "cartesian", "adaptive", "lqr", "circle", "lissajous", "task_poly",
           "fk_rows", "jacobian_rows", "riccati")


def _compile(name: str) -> None:
    """Compile (only) the target ``name`` in this process."""
    import numpy as np

    from planarm._kernels import fn as kfn
    if name in ("osc", "cartesian", "adaptive", "lqr"):
        from planarm.controllers import adaptive, linear, task
        law = {"osc": task.operational_space_law, "cartesian": task.cartesian_law,
               "adaptive": adaptive.adaptive_law, "lqr": linear.lqr_law}[name]
        law.compile(kfn.law_signature())
    elif name in ("circle", "lissajous", "task_poly"):
        from planarm._kernels import references as kref
        getattr(kref, name).compile(kfn.REF)
    elif name in ("fk_rows", "jacobian_rows"):
        from planarm._kernels import batch
        P = np.ones((4, 3))
        Q = np.zeros((2, 3))
        out = np.empty((2, 3) if name == "fk_rows" else (2, 3, 3))
        (batch.fk if name == "fk_rows" else batch.jacobian)(P, Q, out)
    elif name == "riccati":
        from planarm._kernels import riccati
        nx, m, N = 6, 1, 2
        A = np.zeros((2 * m * N + 1, nx, nx))
        S = np.zeros_like(A)
        Q = np.eye(nx)
        P = np.empty((N + 1, nx, nx))
        riccati.riccati_rk4(A, S, Q, np.eye(nx), 1e-3, m, P, np.empty((8, nx, nx)))
    else:
        raise SystemExit(f"compile_times: unknown target {name!r}; expected one of "
                         f"{', '.join(TARGETS)}")


def _child(name: str) -> None:
    import numba
    import numba.core.event as ev

    numba.njit(lambda x: x + 1)(1)          # LLVM and numba's start-up, not counted
    import planarm._kernels.fn  # noqa: F401  (imports as the target would)

    events: list[dict] = []
    stack: list[dict] = []

    class Rec(ev.Listener):
        def on_start(self, event):
            d = event.data["dispatcher"]
            e = {"name": f"{d.py_func.__module__}.{d.py_func.__qualname__}",
                 "cpu0": time.process_time(), "wall0": time.perf_counter(), "child_cpu": 0.0,
                 "child_wall": 0.0, "depth": len(stack)}
            stack.append(e)

        def on_end(self, event):
            e = stack.pop()
            e["cpu"] = time.process_time() - e.pop("cpu0")
            e["wall"] = time.perf_counter() - e.pop("wall0")
            if stack:
                stack[-1]["child_cpu"] += e["cpu"]
                stack[-1]["child_wall"] += e["wall"]
            events.append(e)

    ev.register("numba:compile", Rec())
    _compile(name)
    print(json.dumps(events))


def _run(name: str) -> list[dict]:
    with tempfile.TemporaryDirectory(prefix="compile_times-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        proc = subprocess.run([sys.executable, __file__, "--child", name], env=env,
                              capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise SystemExit(f"compile_times: {name} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("targets", nargs="*", help=f"some of {', '.join(TARGETS)} (default all)")
    ap.add_argument("-r", "--repeats", type=int, default=3)
    ap.add_argument("--detail", action="store_true", help="per-function exclusive times")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child)
        return 0
    print(f"{'target':<14} {'cpu incl [s]':>12} {'wall incl [s]':>13}  functions "
          f"(median of {args.repeats}; load {os.getloadavg()[0]:.2f})")
    for name in args.targets or TARGETS:
        runs = [_run(name) for _ in range(args.repeats)]
        cpu = statistics.median(sum(e["cpu"] for e in r if e["depth"] == 0) for r in runs)
        wall = statistics.median(sum(e["wall"] for e in r if e["depth"] == 0) for r in runs)
        print(f"{name:<14} {cpu:12.2f} {wall:13.2f}  {len(runs[0])}", flush=True)
        if args.detail:
            excl: dict[str, list[float]] = {}
            for r in runs:
                for e in r:
                    excl.setdefault(e["name"], []).append(e["cpu"] - e["child_cpu"])
            for fname, xs in sorted(excl.items(), key=lambda kv: -statistics.median(kv[1])):
                print(f"    {statistics.median(xs):6.2f} s cpu excl  x{len(xs) // len(runs)}"
                      f"  {fname}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
