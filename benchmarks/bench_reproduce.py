"""How long ``planarm reproduce`` takes: cold (JIT compilation included) and warm.

Cold runs use an empty numba cache (``NUMBA_CACHE_DIR`` pointed at a new temporary
directory), as on a fresh install; warm runs reuse that cache. Each run is the real
command in a subprocess, writing the whole report. Goals (issue): under 30 s cold and
under 10 s warm on a 2-core machine. Beside each wall time it prints the CPU time of
the whole process tree (the command, its robustness and figure-writing processes and
the compiling child; user + system), which the machine's load changes much less than
the wall time: on a busy machine compare CPU times. No assertions: it prints the
numbers.

Usage: python benchmarks/bench_reproduce.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile

from _common import load_line, planarm_command, run_timed, verdict

GOAL_COLD, GOAL_WARM = 30.0, 10.0


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run(cache_dir: str, out_dir: str) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``planarm reproduce``; CPU counts the processes it
    waited for (all of its helpers)."""
    cpu = _children_cpu()
    r = run_timed(planarm_command() + ["reproduce", "--out", out_dir, "--no-open"], cache_dir)
    if not r.ok:
        raise SystemExit(f"planarm reproduce failed: {r.last_error_line()}")
    return r.wall, _children_cpu() - cpu


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="warm runs (default 2)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "numba-cache")
        out = os.path.join(tmp, "report")
        cold, cold_cpu = run(cache, out)
        warm, warm_cpu = min(run(cache, out) for _ in range(max(1, args.repeat)))
    print(f"planarm reproduce, cold (empty JIT cache): {cold:6.1f} s   goal < {GOAL_COLD:g} s: "
          f"{verdict(cold, GOAL_COLD)}   (CPU {cold_cpu:.1f} s)")
    print(f"planarm reproduce, warm (cached):          {warm:6.1f} s   goal < {GOAL_WARM:g} s: "
          f"{verdict(warm, GOAL_WARM)}   (CPU {warm_cpu:.1f} s, of the fastest run)")
    print(f"{load_line()} after the runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
