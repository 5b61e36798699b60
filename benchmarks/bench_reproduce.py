"""How long ``planarm reproduce`` takes: cold (JIT compilation included) and warm.

Cold runs use an empty numba cache (``NUMBA_CACHE_DIR`` pointed at a new temporary
directory), as on a fresh install; warm runs reuse that cache. Each run is the real
command in a subprocess, writing the whole report. Goals (issue): under 30 s cold and
under 10 s warm on a 2-core machine. No assertions: it prints the numbers.

Usage: python benchmarks/bench_reproduce.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import tempfile

from _common import load_line, planarm_command, run_timed, verdict

GOAL_COLD, GOAL_WARM = 30.0, 10.0


def run(cache_dir: str, out_dir: str) -> float:
    r = run_timed(planarm_command() + ["reproduce", "--out", out_dir, "--no-open"], cache_dir)
    if not r.ok:
        raise SystemExit(f"planarm reproduce failed: {r.last_error_line()}")
    return r.wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="warm runs (default 2)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "numba-cache")
        out = os.path.join(tmp, "report")
        cold = run(cache, out)
        warm = min(run(cache, out) for _ in range(max(1, args.repeat)))
    print(f"planarm reproduce, cold (empty JIT cache): {cold:6.1f} s   goal < {GOAL_COLD:g} s: "
          f"{verdict(cold, GOAL_COLD)}")
    print(f"planarm reproduce, warm (cached):          {warm:6.1f} s   goal < {GOAL_WARM:g} s: "
          f"{verdict(warm, GOAL_WARM)}")
    print(f"{load_line()} after the runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
