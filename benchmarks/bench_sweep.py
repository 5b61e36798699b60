"""Sweep throughput: the local engine against a Dask LocalCluster, same scenarios.

Default: 10,000 circle scenarios of 20 s under computed torque, digital control at
1 kHz with an RK4 plant (20,000 steps each, 2e8 steps), uncertain payload (0..2 kg)
and link masses (+-20 %), written to a SQLite database. Prints steps/s for the
local engine (the batched kernel on this machine's cores) and for a Dask
LocalCluster with 2 single-threaded workers on 127.0.0.1, their ratio, peak memory,
and checks that both databases hold bit-identical rows.

Timed: from the first chunk submitted to the last row committed (database writes
included). Not timed, and printed apart: JIT/cache loading and the cluster start.

    python benchmarks/bench_sweep.py            # the full 10,000-scenario run
    python benchmarks/bench_sweep.py --quick    # 16 scenarios x 0.5 s, a smoke test
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sqlite3
import sys
import tempfile
import time

import planarm
from planarm.sweep import parse_sweep, run_chunk, run_sweep
from planarm.sweep.engines import Job

from _common import circle_sweep


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def _rows(db):
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT * FROM scenarios ORDER BY scenario_id").fetchall()
    finally:
        con.close()


def build(scenarios: int, t_final: float, batch: int):
    return parse_sweep(circle_sweep(scenarios, t_final=t_final, batch_size=batch, parameters={
        "payload": {"distribution": "uniform", "low": 0.0, "high": 2.0},
        "mass_scale": {"distribution": "uniform", "low": 0.8, "high": 1.2,
                       "per_link": True}}), source="bench")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=10_000)
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--workers", type=int, default=2, help="Dask LocalCluster workers")
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--quick", action="store_true", help="16 scenarios of 0.5 s, batch 8")
    ap.add_argument("--keep", action="store_true", help="keep the two databases")
    args = ap.parse_args(argv)
    if args.quick:
        args.scenarios, args.t_final, args.batch_size = 16, 0.5, 8
    import logging

    import numba
    from distributed import Client, LocalCluster

    sweep = build(args.scenarios, args.t_final, args.batch_size)
    steps = sweep.steps_per_scenario()
    total = steps * len(sweep.scenarios)
    print(f"bench_sweep: {len(sweep.scenarios)} circle scenarios x {args.t_final:g} s, CTC, "
          f"rk4 at 1 kHz ({steps} steps each, {total:.3g} steps), batch "
          f"{args.batch_size}, {os.cpu_count()} cores, numba {numba.get_num_threads()} "
          f"threads, planarm {planarm.__version__}")

    t0 = time.perf_counter()
    job = Job.of(sweep)
    run_chunk(job, [s.task() for s in sweep.scenarios[:2]], True)
    run_chunk(job, [s.task() for s in sweep.scenarios[:2]], False)
    print(f"JIT / cache load (not timed below): {time.perf_counter() - t0:.2f} s")

    tmp = tempfile.mkdtemp(prefix="bench_sweep-")
    local_db = os.path.join(tmp, "local.sqlite")
    rss0 = _peak_rss_mb()
    local = run_sweep(sweep, local_db, engine="local")
    rss_local = _peak_rss_mb()

    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None,
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    start = time.perf_counter() - t0
    t0 = time.perf_counter()
    client.run(run_chunk, job, [s.task() for s in sweep.scenarios[:2]], False)
    warm = time.perf_counter() - t0
    dask_db = os.path.join(tmp, "dask.sqlite")
    dask = run_sweep(sweep, dask_db, engine="dask", scheduler=cluster.scheduler_address)
    worker_rss = sorted(client.run(_peak_rss_mb).values())
    client.close()
    cluster.close()

    rows = {"local": local, f"dask LocalCluster ({args.workers} workers)": dask}
    print(f"{'engine':<32} {'wall [s]':>9} {'scenarios/s':>12} {'steps/s':>10}")
    for name, r in rows.items():
        print(f"{name:<32} {r.elapsed:>9.2f} {r.scenarios_per_second:>12.4g} "
              f"{r.steps_per_second:>10.4g}")
    print(f"(cluster start {start:.2f} s and worker JIT/cache load {warm:.2f} s, not timed)")
    ratio = dask.steps_per_second / local.steps_per_second
    print(f"ratio dask/local steps/s: {ratio:.3f}")
    same = _rows(local_db) == _rows(dask_db)
    print(f"results bit-identical (local vs dask): {'yes' if same else 'NO'}")
    size = os.path.getsize(local_db) / 2**20
    print(f"database: {size:.2f} MiB for {local.computed} rows"
          + (f" (kept in {tmp})" if args.keep else ""))
    print(f"memory: peak RSS of this process {rss0:.0f} MiB before the local run, "
          f"{rss_local:.0f} MiB after it; dask workers peak RSS "
          + ", ".join(f"{m:.0f}" for m in worker_rss) + " MiB")
    if not args.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
