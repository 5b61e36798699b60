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
import subprocess
import sys
import tempfile
import time

GOAL_COLD, GOAL_WARM = 30.0, 10.0


def run(cache_dir: str, out_dir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "planarm.cli", "reproduce", "--out", out_dir,
                    "--no-open"], check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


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
          f"{'met' if cold < GOAL_COLD else 'NOT met'}")
    print(f"planarm reproduce, warm (cached):          {warm:6.1f} s   goal < {GOAL_WARM:g} s: "
          f"{'met' if warm < GOAL_WARM else 'NOT met'}")
    print(f"load average during the runs: {os.getloadavg()[0]:.2f} (on {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
