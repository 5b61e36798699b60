"""The sweep benchmark runs (``--quick``), prints its table and finds local and Dask rows
bit-identical; timings are printed, not checked."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_sweep.py"
NUM = r"\d+(?:\.\d+)?(?:e[+-]?\d+)?"


def test_bench_sweep_quick():
    proc = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    out = proc.stdout
    assert "16 circle scenarios x 0.5 s, CTC, rk4 at 1 kHz (500 steps each" in out, out
    for engine in ("local", r"dask LocalCluster \(2 workers\)"):
        assert re.search(rf"^{engine}\s+{NUM}\s+{NUM}\s+{NUM}$", out, re.M), out
    m = re.search(rf"ratio dask/local steps/s: ({NUM})", out)
    assert m and float(m.group(1)) > 0, out
    assert "results bit-identical (local vs dask): yes" in out
    assert re.search(rf"database: {NUM} MiB for 16 rows", out)
    assert re.search(rf"memory: peak RSS of this process {NUM} MiB .* dask workers peak RSS "
                     rf"{NUM}, {NUM} MiB", out), out
