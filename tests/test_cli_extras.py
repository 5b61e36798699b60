"""`planarm run --gains` and `planarm reproduce --robustness`: the real command."""

from __future__ import annotations

import json
import os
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


def _reproduce_in_process(capsys, *args):
    from planarm import cli

    rc = cli.main(["reproduce", "--no-open", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def _one_error_line(rc, out, err):
    assert rc == 2 and out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planarm: error: "), err
    return lines[0][len("planarm: error: "):]


def test_reproduce_robustness_db_that_is_a_directory_says_so(tmp_path, capsys):
    # was "no such results database" for a directory that is there
    db = tmp_path / "results.sqlite"
    db.mkdir()
    out_dir = tmp_path / "site"
    msg = _one_error_line(*_reproduce_in_process(capsys, "--out", str(out_dir),
                                                 "--robustness-db", str(db)))
    assert msg == f"--robustness-db {db}: expected a results database file, got a directory"
    assert not out_dir.exists() and sorted(p.name for p in tmp_path.iterdir()) == [db.name]


def test_reproduce_robustness_db_missing_or_under_a_file_is_still_no_such_database(
        tmp_path, capsys):
    plain = tmp_path / "plain.txt"
    plain.write_text("x", encoding="utf-8")
    for db in (tmp_path / "missing.sqlite", plain / "r.sqlite"):
        msg = _one_error_line(*_reproduce_in_process(capsys, "--out", str(tmp_path / "site"),
                                                     "--robustness-db", str(db)))
        assert msg == f"--robustness-db {db}: no such results database"
    # a regular file is opened as a database, as before: one that is not SQLite is named
    msg = _one_error_line(*_reproduce_in_process(capsys, "--out", str(tmp_path / "site"),
                                                 "--robustness-db", str(plain)))
    assert msg.startswith(f"{plain}: not a ") and "results database" in msg
    assert not (tmp_path / "site").exists()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_reproduce_robustness_db_that_is_a_fifo_says_so_and_never_hangs(tmp_path):
    # was "no such results database"; opening the FIFO to read it would wait for a
    # writer for ever, so the real command runs with a timeout
    fifo = tmp_path / "results.sqlite"
    os.mkfifo(fifo)
    p = subprocess.run(CLI + ["reproduce", "--no-open", "--out", str(tmp_path / "site"),
                              "--robustness-db", str(fifo)],
                       capture_output=True, text=True, timeout=300)
    msg = _one_error_line(p.returncode, p.stdout, p.stderr)
    assert msg == f"--robustness-db {fifo}: expected a results database (a regular file), " \
                  f"got a FIFO"
    assert not (tmp_path / "site").exists()
