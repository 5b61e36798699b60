"""The dynamics benchmark runs (``--quick``) and prints its table; timings are not checked."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_dynamics.py"
ROWS = ["M (crba)", "C qd (nonLinearEffects, g = 0)", "G (computeGeneralizedGravity)",
        "FD (aba)"]
TIME = r"\d+(?:\.\d+)? (?:ns|us|ms|s)"
RATIO = r"\d+\.\d+"


def test_bench_dynamics_quick_runs_and_prints_ratios():
    proc = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "ratio planarm/pin py" in out and "ratio planarm/pin loop" in out
    assert re.search(rf"JIT compile: benchmark loops {TIME}; first calls of the planarm API "
                     rf"{TIME}", out), out
    for row in ROWS:
        lines = [ln for ln in out.splitlines() if ln.strip().startswith(row)]
        assert len(lines) == 2, f"{row!r}: expected a single-state and a batch row\n{out}"
        single, batch = lines
        # three times, then the two ratios planarm/pinocchio
        assert re.search(rf"(?:{TIME}\s+){{3}}{RATIO}\s+{RATIO}$", single), single
        assert re.search(rf"(?:{TIME}\s+){{2}}(?:{TIME}|n/a)\s+{RATIO}\s+(?:{RATIO}|n/a)$",
                         batch), batch
        assert float(single.split()[-2]) > 0 and float(batch.split()[-2]) > 0
    assert re.search(r"forward dynamics of one state from compiled code <= 100 ns: "
                     rf"\d+\.\d ns -> (?:met|NOT met)", out), out
    assert re.search(r"100,000-state forward-dynamics batch <= 10 ms on one core: "
                     rf"\d+\.\d+ ms -> (?:met|NOT met)", out), out
    m = re.search(r"FD agreement: max \|planarm - aba\| = (\S+) rad/s\^2", out)
    assert m and float(m.group(1)) < 1e-8, out
