"""`planarm run --gains` and `planarm reproduce --robustness`: the real command."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import planarm

CLI = [sys.executable, "-m", "planarm.cli"]


def run(*args, check=True):
    p = subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=900)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def test_run_with_a_gains_file_uses_its_gains(tmp_path):
    from planarm.sweep.tune import write_gains

    path = tmp_path / "smc.toml"
    write_gains(str(path), "smc", {"lam": 12.0, "ks": [60.0, 40.0, 20.0]})
    out = json.loads(run("run", "setpoint", "--gains", str(path), "--json").stdout)
    assert out["controller"] == "smc"
    assert out["params"]["lam"] == 12.0 and out["params"]["ks"] == [60.0, 40.0, 20.0]
    ref = planarm.experiments.get("setpoint").run("smc", gains={"lam": 12.0,
                                                               "ks": [60.0, 40.0, 20.0]})
    assert out["rms_joint"] == pytest.approx(ref.metrics().rms_joint, rel=1e-12)
    # --set overrides the file
    out = json.loads(run("run", "setpoint", "--gains", str(path), "--set", "lam=8",
                         "--json").stdout)
    assert out["params"]["lam"] == 8.0


def test_run_with_a_gains_file_for_another_law_exits_2(tmp_path):
    from planarm.sweep.tune import write_gains

    path = tmp_path / "smc.toml"
    write_gains(str(path), "smc", {"lam": 12.0})
    p = run("run", "setpoint", "--controller", "pd", "--gains", str(path), check=False)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "Traceback" not in p.stderr
    assert "'smc'" in p.stderr and "'pd'" in p.stderr


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """One ``planarm reproduce --json --robustness 2`` (the study takes most of a
    minute), which the robustness and the JSON tests both read."""
    out = tmp_path_factory.mktemp("reproduce") / "site"
    p = run("reproduce", "--out", str(out), "--no-open", "--robustness", "2", "--json")
    return out, p


def test_reproduce_robustness_section(reproduced):
    out, p = reproduced
    html = (out / "index.html").read_text(encoding="utf-8")
    assert '<section id="robustness">' in html
    assert (out / "robustness.sqlite").is_file()
    assert (out / "figures" / "robustness_box.png").is_file()
    from planarm.sweep import read_results

    df = read_results(str(out / "robustness.sqlite"))
    assert sorted(set(df["controller"])) == ["ctc", "pdg", "pid", "smc"]
    assert len(df) == 4 * 2
    # the verdict quotes the database's own 95th percentile of sliding mode
    import numpy as np

    v = np.percentile(df[df["controller"] == "smc"]["rms_task"], 95)
    assert f"sliding mode reaches {v:.3g} m" in html
    # it says what it wrote (with --json, as the field "out")
    assert json.loads(p.stdout)["out"] == str(out / "index.html")


def test_reproduce_bad_robustness_options_exit_2(tmp_path):
    p = run("reproduce", "--out", str(tmp_path / "x"), "--no-open", "--robustness", "-1",
            check=False)
    assert p.returncode == 2 and "--robustness" in p.stderr and "Traceback" not in p.stderr
    p = run("reproduce", "--out", str(tmp_path / "x"), "--no-open", "--robustness-db",
            str(tmp_path / "missing.sqlite"), check=False)
    assert p.returncode == 2 and "no such results database" in p.stderr


def test_reproduce_json_is_strict_json_of_every_run(reproduced):
    out, p = reproduced
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))
    assert d["runs"] == len(d["metrics"]) and "circle/smc" in d["metrics"]
    assert d["metrics"]["setpoint/pd"]["settling_time"] is None or \
        isinstance(d["metrics"]["setpoint/pd"]["settling_time"], list)
    assert (out / "index.html").is_file()
