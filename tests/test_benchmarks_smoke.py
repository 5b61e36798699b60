"""The dynamics and closed-loop benchmarks run (``--quick``) and print their tables; timings
are not checked."""

from __future__ import annotations

import importlib.util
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


CLOSED = BENCH.with_name("bench_closed_loop.py")
RATE = r"[\d,]+"


def test_bench_closed_loop_quick_runs_and_prints_ratios():
    """Every engine's row, the ratios and the RMS line; the loops agree with planarm's
    trajectory (they compute the same thing); Drake's rows or its skip line."""
    proc = subprocess.run([sys.executable, str(CLOSED), "--quick"], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    has_drake = importlib.util.find_spec("pydrake") is not None
    rows = ["planarm (compiled loop)", "Pinocchio Python loop (a)", "Pinocchio Python loop (b)",
            "MuJoCo Python loop (a)", "MuJoCo Python loop (b)"]
    drake = ["Drake Simulator RK3", "Drake Simulator RK5"]
    for row in rows + (drake if has_drake else []):
        m = re.search(rf"^{re.escape(row)}\s+(?:in the loop|numpy per tick|precomputed)\s+"
                      rf"\d+\s+\d+\.\d+\s+{RATE}\s+\d+\.\dx\s+(\S+)$", out, re.M)
        assert m, f"{row!r}\n{out}"
        assert float(m.group(1)) < 1e-6, f"{row!r} leaves planarm's trajectory\n{out}"
    for name in ("Pinocchio", "MuJoCo"):
        assert re.search(rf"planarm / {name} loop: \d+x with the reference recomputed per tick "
                         r"\(a\), \d+x with it precomputed \(b, the fair ratio\)", out), out
    if has_drake:
        assert re.search(r"planarm / Drake Simulator RK3: \d+x", out), out
    else:
        assert "Drake Simulator: skipped: pip install drake" in out, out
    m = re.search(r"task RMS error over 2 s \[m\]: planarm (\S+), .*"
                  r"\(planarm's own metric: (\S+)\)", out)
    assert m and m.group(1).rstrip(",") == m.group(2), out
