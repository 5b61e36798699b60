"""The robustness study's background process runs the sweep from planarm.sweep alone:
it writes the study's database without importing matplotlib (the report package's
import), and its database equals run_robustness's."""

from __future__ import annotations

import pickle
import subprocess
import sys

from planarm.report.robustness import _BOOT, _parse_args, run_robustness
from planarm.sweep import read_results


def test_the_background_process_skips_the_report_package_and_writes_the_study(tmp_path):
    db = str(tmp_path / "bg.sqlite")
    proc = subprocess.run([sys.executable, "-c",
                           _BOOT + "; print(sorted(m for m in sys.modules if m in "
                                   "('matplotlib', 'planarm.report')))"],
                          input=pickle.dumps((list(sys.path), _parse_args(1, None), db, 1)),
                          capture_output=True, timeout=600)
    assert proc.returncode == 0, proc.stderr.decode()
    assert proc.stdout.decode().strip() == "[]"
    here = run_robustness(str(tmp_path / "here.sqlite"), 1)
    a, b = read_results(db), read_results(here)
    metrics = ["rms_task", "peak_torque", "chattering"]
    cols = [c for c in a.columns if any(c.startswith(m) for m in metrics)]
    assert len(a) == len(b) == 4 and cols
    assert a.sort_values("scenario_id")[cols].to_numpy().tolist() == \
        b.sort_values("scenario_id")[cols].to_numpy().tolist()
