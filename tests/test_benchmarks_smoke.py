"""The dynamics, closed-loop and first-use (compile) benchmarks run (``--quick``) and print
their tables; timings are not checked."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_dynamics.py"
BENCH_COMPILE = BENCH.with_name("bench_compile.py")
ROWS = ["M (crba)", "C qd (nonLinearEffects, g = 0)", "G (computeGeneralizedGravity)",
        "FD (aba)"]
TIME = r"\d+(?:\.\d+)? (?:ns|us|ms|s)"
NUM = r"\d+(?:\.\d+)?(?:e[+-]?\d+)?"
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
                     r"\d+\.\d ns -> (?:met|NOT met)", out), out
    assert re.search(r"100,000-state forward-dynamics batch <= 10 ms on one core: "
                     r"\d+\.\d+ ms -> (?:met|NOT met)", out), out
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
    assert re.search(r"^user's compiled law \(PD \+ feedforward, benchmarks/_user_law\.py\): "
                     rf"first use \d+\.\d+ s, {RATE} steps/s, \d+x its Python compute\(\); "
                     r"goal >= 1,000,000: (?:met|NOT met)", out, re.M), out
    m = re.search(r"task RMS error over 2 s \[m\]: planarm (\S+), .*"
                  r"\(planarm's own metric: (\S+)\)", out)
    assert m and m.group(1).rstrip(",") == m.group(2), out


def test_bench_compile_quick_runs_and_prints_its_table():
    proc = subprocess.run([sys.executable, str(BENCH_COMPILE), "--quick"], capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    out = proc.stdout
    assert re.search(r"^bench_compile: planarm \S+ \(.*planarm", out, re.M), out
    assert re.search(r"^case\s+what\s+cache\s+wall \[s\]\s+goal\s+verdict\s+command$", out,
                     re.M), out
    run = r"circle/smc rk45\s+"
    cmd = r"planarm run circle --controller smc --json$"
    assert re.search(rf"^run\s+{run}cold\s+{NUM}\s+<= 5 s\s+(?:met|NOT met)\s+{cmd}", out,
                     re.M), out
    assert re.search(rf"^run\s+{run}warm\s+{NUM}\s+-\s+-\s+{cmd}", out, re.M), out
    for cache in ("cold", "warm"):
        assert re.search(rf"^sweep\s+200 scenarios x 20 s\s+{cache}\s+{NUM}\s+-\s+-\s+"
                         r"planarm sweep FILE --db DB --json$", out, re.M), out
    assert "200 circle scenarios x 20 s at 1 kHz (ctc/smc, uniform payload 0-2 kg)" in out
    assert re.search(rf"closed-loop steps/s, whole process on the warm cache: {NUM}\s+"
                     r"goal >= 5,000,000: (?:met|NOT met)$", out, re.M), out
    assert "compilation notice on stderr" in out
    for case in (rf"run\s+{run}", r"sweep\s+200 scenarios x 20 s\s+"):
        assert re.search(rf"^{case}cold\s+{NUM} s\s+\S.*\S$", out, re.M), out
    assert not re.search(r"^(?:pairs|readme|reproduce)\s", out, re.M), out
