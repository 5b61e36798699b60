"""Running sweeps on the local engine: bit-identical results whatever the batch or thread
count, the SQLite database, resuming (also after SIGKILL and Ctrl-C), summaries, the CLI."""

from __future__ import annotations

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm import ConfigError
from planarm.sweep import load_sweep, read_results, run_sweep, summarize
from planarm.uncertainty import Variation

ROOT = Path(__file__).resolve().parents[1]
PLANARM = [sys.executable, "-m", "planarm.cli"]

SMALL = """
[sweep]
name = "small"
experiment = "circle"
seed = 11
samples = 6
metrics = ["rms_task", "peak_torque"]

[experiment]
t_final = {t_final}

[controllers.ctc]
[controllers.smc]
[controllers.wild]          # diverges: a digital PD far too stiff for 1 kHz
law = "pd"
kp = 1e7
kd = 1e4

[parameters.payload]
distribution = "uniform"
low = 0.0
high = 1.0

[parameters.mass_scale]
distribution = "normal"
mean = 1.0
std = 0.1
low = 0.8
high = 1.2
per_link = true

[parameters]
dist_noise = 0.5            # band-limited torque noise: random phases from each seed
noise_q = 1e-4              # measurement noise, drawn per control tick
"""


def write(tmp_path, text=SMALL, name="small.toml", **fmt):
    p = tmp_path / name
    p.write_text(text.format(**({"t_final": 0.2} | fmt)))
    return p


def rows(db):
    con = sqlite3.connect(db)
    try:
        cur = con.execute("SELECT * FROM scenarios ORDER BY scenario_id")
        cols = [d[0] for d in cur.description]
        return cols, cur.fetchall()
    finally:
        con.close()


def cli(*args, check=True, **kw):
    proc = subprocess.run([*PLANARM, *map(str, args)], capture_output=True, text=True,
                          timeout=300, **kw)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope="module")
def reference_db(tmp_path_factory):
    """The small sweep computed once, in one chunk per 64 scenarios, all threads."""
    tmp = tmp_path_factory.mktemp("ref")
    sweep = load_sweep(write(tmp))
    db = tmp / "ref.sqlite"
    run = run_sweep(sweep, str(db), batch_size=64)
    assert run.computed == len(sweep.scenarios) == 18
    return db


@pytest.mark.parametrize("batch, workers", [(1, 1), (7, 2), (64, 1)])
def test_bit_identical_for_any_batch_size_and_thread_count(tmp_path, reference_db, batch,
                                                            workers):
    sweep = load_sweep(write(tmp_path))
    db = tmp_path / "r.sqlite"
    run = run_sweep(sweep, str(db), batch_size=batch, workers=workers)
    assert run.chunks == -(-18 // batch)
    assert rows(db) == rows(reference_db)


def test_rows_hold_parameters_metrics_and_failures(reference_db, tmp_path):
    df = read_results(reference_db)
    assert len(df) == 18 and df["scenario_id"].is_unique
    for col in ("payload", "mass_scale_1", "mass_scale_3", "dist_noise", "noise_q",
                "rms_task", "peak_torque_3", "chattering", "planarm_version",
                "sweep_sha256", "definition", "seed", "sample", "status", "fail_time"):
        assert col in df.columns, col
    assert set(df["planarm_version"]) == {planarm.__version__}
    wild = df[df["controller"] == "wild"]
    assert (wild["status"] != 0).all() and wild["rms_task"].isna().all()
    assert (wild["fail_time"] > 0).all()
    ok = df[df["controller"] != "wild"]
    assert (ok["status"] == 0).all() and ok["rms_task"].notna().all()
    assert ok["fail_time"].isna().all()
    # common random numbers: every controller saw the same plants and seeds
    per = {c: g.sort_values("sample")[["seed", "payload"]].to_numpy()
           for c, g in df.groupby("controller")}
    assert np.array_equal(per["ctc"], per["smc"]) and np.array_equal(per["ctc"], per["wild"])


def test_a_row_is_reproduced_by_a_single_simulation_from_its_definition(reference_db):
    df = read_results(reference_db)
    r = df[df["controller"] == "smc"].iloc[2]
    d = json.loads(r["definition"])
    arm = planarm.PlanarArm.seed()
    exp = planarm.experiments.get("circle").replace(t_final=0.2)
    ctrl = planarm.controllers.make(d["law"], arm, model=arm, **d["gains"])
    res = planarm.simulate(arm, ctrl, exp.reference, exp.t_final, qd0=exp.qd0, method="rk4",
                           control_dt=1e-3, variation=Variation(**d["variation"]))
    m = res.metrics()
    assert d["variation"]["seed"] == r["seed"]
    assert r["rms_task"] == pytest.approx(m.rms_task, rel=1e-9)
    assert r["peak_torque_2"] == pytest.approx(m.peak_torque[1], rel=1e-9)


def test_each_sample_has_its_own_noise_seed(tmp_path):
    text = SMALL.replace("samples = 6", "samples = 3").split("[parameters.payload]")[0]
    text += "[parameters]\ndist_noise = 2.0\n"
    sweep = load_sweep(write(tmp_path, text))
    assert len({sc.variation["seed"] for sc in sweep.scenarios}) == 3
    run_sweep(sweep, str(tmp_path / "n.sqlite"))
    df = read_results(tmp_path / "n.sqlite")
    ctc = df[df["controller"] == "ctc"]["rms_task"]
    assert ctc.nunique() == 3  # same plant, different noise realisations


def test_resume_computes_only_the_missing_scenarios(tmp_path, reference_db):
    path = write(tmp_path)
    db = str(tmp_path / "r.sqlite")
    first = run_sweep(load_sweep(path, samples=2), db)
    assert (first.existing, first.computed) == (0, 6)
    second = run_sweep(load_sweep(path), db, batch_size=5)
    assert (second.existing, second.computed) == (6, 12)
    third = run_sweep(load_sweep(path), db)
    assert (third.existing, third.computed, third.chunks) == (18, 0, 0)
    assert rows(db) == rows(reference_db)


def test_a_database_holds_one_sweep(tmp_path):
    path = write(tmp_path)
    db = str(tmp_path / "r.sqlite")
    run_sweep(load_sweep(path, samples=1), db)
    other = write(tmp_path, name="other.toml", t_final=0.3)
    with pytest.raises(ConfigError, match=r"holds the results of a different sweep: the "
                                          r"sweep file contents differ"):
        run_sweep(load_sweep(other, samples=1), db)
    with pytest.raises(ConfigError, match=r"the arm differs; resume with the same inputs, "
                                          r"or use another results database"):
        arm = planarm.PlanarArm([1.0, 1.0, 0.8], [2.0, 1.5, 1.2])
        run_sweep(load_sweep(path, samples=1, arm=arm), db)
    with pytest.raises(ConfigError, match=r"experiment overrides differ"):
        run_sweep(load_sweep(path, samples=1, overrides={"radius": 0.4}), db)
    (tmp_path / "junk.sqlite").write_text("not a database" * 100)
    with pytest.raises(ConfigError, match="not a results database"):
        run_sweep(load_sweep(path, samples=1), str(tmp_path / "junk.sqlite"))


def test_progress_bar_shows_rate_and_eta(tmp_path, capsys):
    sweep = load_sweep(write(tmp_path), samples=2)
    run_sweep(sweep, str(tmp_path / "p.sqlite"), batch_size=2, progress=True)
    err = capsys.readouterr().err
    assert "small: 100%" in err and "6/6" in err and "scenario/s" in err
    assert "steps/s" in err and "00:00" in err  # elapsed<remaining (ETA)


def test_run_sweep_argument_errors(tmp_path):
    sweep = load_sweep(write(tmp_path), samples=1)
    db = str(tmp_path / "r.sqlite")
    for kw, msg in (({"engine": "spark"}, "engine: expected one of local, dask"),
                    ({"scheduler": "tcp://x:1"}, "scheduler: only used with engine='dask'"),
                    ({"workers": 0}, "workers: expected an integer >= 1"),
                    ({"workers": 999}, "workers: expected at most"),
                    ({"batch_size": 0}, "batch_size: expected an integer >= 1")):
        with pytest.raises(ConfigError, match="^" + re.escape(msg)):
            run_sweep(sweep, db, **kw)


def test_summary_percentiles_plots_and_csv(reference_db, tmp_path):
    s = summarize(reference_db)
    assert s.metrics == ("rms_task", "peak_torque")
    assert s.controllers == ("ctc", "smc", "wild")
    df = read_results(reference_db)
    smc = df[df["controller"] == "smc"]
    t = s.table.set_index(["controller", "metric"])
    assert t.loc[("smc", "rms_task"), "p95"] == pytest.approx(
        np.percentile(smc["rms_task"], 95), rel=1e-12)
    peak = smc[["peak_torque_1", "peak_torque_2", "peak_torque_3"]].max(axis=1)
    assert t.loc[("smc", "peak_torque"), "max"] == peak.max()
    assert t.loc[("smc", "peak_torque"), "p50"] == pytest.approx(np.median(peak))
    assert t.loc[("wild", "rms_task"), "failed"] == 6 and t.loc[("wild", "rms_task"), "n"] == 0
    text = s.text()
    assert "rms_task [m]" in text and "peak_torque [N m] (max over joints)" in text
    from planarm.sweep.summary import write as write_summary

    paths = write_summary(s, str(tmp_path / "out"))
    import pandas as pd

    csv = pd.read_csv(paths[0])
    assert list(csv.columns) == ["controller", "metric", "n", "failed", "p50", "p95", "max",
                                 "mean"]
    assert len(csv) == 6
    png = Path(paths[1]).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    with pytest.raises(ConfigError, match="no metric 'speed'"):
        summarize(reference_db, metrics="speed")
    with pytest.raises(ConfigError, match="^metrics: expected at least one metric name"):
        summarize(reference_db, metrics=" , ")
    only = summarize(reference_db, metrics="rms_joint_2, effort")
    assert only.metrics == ("rms_joint_2", "effort")


def test_the_example_study_runs_quickly(tmp_path):
    sweep = load_sweep(ROOT / "examples" / "robustness.toml", samples=2,
                       overrides={"t_final": 0.5})
    run = run_sweep(sweep, str(tmp_path / "ex.sqlite"))
    assert (run.computed, run.failed) == (10, 0)
    s = summarize(tmp_path / "ex.sqlite")
    assert s.controllers == ("ctc", "smc", "pdg", "pid", "ctc_wn5")
    assert s.metrics == ("rms_task", "peak_torque", "chattering")
    assert (s.table["n"] == 2).all()


# -- the command line ----------------------------------------------------------------------
def test_cli_sweep_then_summary(tmp_path, reference_db):
    path = write(tmp_path)
    db = tmp_path / "cli.sqlite"
    proc = cli("sweep", path, "--db", db, "--batch-size", 4, "--json")
    out = json.loads(proc.stdout)
    assert (out["total"], out["computed"], out["failed"]) == (18, 18, 6)
    assert rows(db) == rows(reference_db)
    summ = cli("sweep", "summary", db, "--out", tmp_path / "sum")
    assert "rms_task [m]" in summ.stdout and "smc" in summ.stdout
    assert (tmp_path / "sum" / "summary.csv").exists()
    assert (tmp_path / "sum" / "summary.png").exists()
    js = json.loads(cli("sweep", "summary", db, "--json", "--no-plots",
                        "--out", tmp_path / "s2").stdout)
    assert js["controllers"]["wild"]["rms_task"]["failed"] == 6
    assert js["controllers"]["ctc"]["peak_torque"]["n"] == 6


@pytest.mark.parametrize("args, msg", [
    (["sweep", "missing.toml"], "planarm: error: missing.toml: no such file"),
    (["sweep", "summary"], "sweep summary: expected the results database"),
    (["sweep", "summary", "nothere.sqlite"], "nothere.sqlite: no such results database"),
    (["sweep", "{f}", "extra.sqlite"], "unexpected argument 'extra.sqlite'"),
    (["sweep", "{f}", "--engine", "spark"], "argument --engine: invalid choice"),
    (["sweep", "{f}", "--set", "radiuss=1"], "unknown parameter 'radiuss'"),
    (["sweep", "{f}", "--samples", "0"], "--samples: expected an integer >= 1"),
    (["sweep", "summary", "x.sqlite", "--workers", "2"], "--workers: not used by"),
    (["sweep", "{f}", "--metrics", "rms_task"], "--metrics: only used by"),
])
def test_cli_errors_are_one_line_exit_2(tmp_path, monkeypatch, capsys, args, msg):
    from planarm.cli import main

    f = write(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main([a.format(f=f) for a in args]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.glob("*.sqlite"))  # failed before any work


def test_cli_error_from_the_real_command(tmp_path):
    bad = write(tmp_path, SMALL.replace("[parameters.payload]", "[parameters.payloadd]"))
    proc = cli("sweep", bad, "--db", tmp_path / "x.sqlite", check=False)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"planarm: error: {bad}: parameters.payloadd: unknown "
                                  f"parameter 'payloadd'")
    assert not (tmp_path / "x.sqlite").exists()


def _start(path, db, batch):
    return subprocess.Popen([*PLANARM, "sweep", str(path), "--db", str(db), "--batch-size",
                             str(batch)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _count(db):
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT count(*) FROM scenarios").fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:
        return 0


def _wait_rows(proc, db, at_least, timeout=120):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        n = _count(db)
        if n >= at_least:
            return n
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended before it was interrupted: {proc.stderr.read()}")
        time.sleep(0.005)
    pytest.fail("no rows appeared")


LONG = SMALL.replace("samples = 6", "samples = 40")


def test_sigkill_mid_run_then_resume_gives_the_uninterrupted_row_set(tmp_path):
    path = write(tmp_path, LONG, t_final=0.4)
    sweep = load_sweep(path)
    total = len(sweep.scenarios)
    full = tmp_path / "full.sqlite"
    run_sweep(sweep, str(full), batch_size=64)
    db = tmp_path / "killed.sqlite"
    proc = _start(path, db, 3)
    _wait_rows(proc, db, 6)
    # hold the write lock, so that the sweep cannot store its last chunks between the
    # rows seen above and the kill (on a loaded machine it could finish in between)
    lock = sqlite3.connect(db, timeout=60, isolation_level=None)
    lock.execute("BEGIN IMMEDIATE")
    try:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        lock.execute("ROLLBACK")
        lock.close()
    assert proc.returncode == -signal.SIGKILL
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    done = con.execute("SELECT count(*) FROM scenarios").fetchone()[0]
    # whole chunks only: never a half-written row or a partial chunk
    assert 0 < done < total and done % 3 == 0
    assert con.execute("SELECT count(*) FROM scenarios WHERE status = 0 AND "
                       "rms_task IS NULL").fetchone()[0] == 0
    con.close()
    run = run_sweep(sweep, str(db), batch_size=7)
    assert (run.existing, run.computed) == (done, total - done)
    assert rows(db) == rows(full)


def _wait_open(proc, db, timeout=120):
    """Wait until the process ``proc`` has the file ``db`` open (it is then inside
    run_sweep, which opens the database and keeps it open until it returns)."""
    fds = Path(f"/proc/{proc.pid}/fd")
    if not fds.parent.is_dir():
        pytest.skip("needs /proc to see the files a process has open")
    target = str(Path(db).resolve())
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended before it was interrupted: {proc.stderr.read()}")
        try:
            if any(os.readlink(fd) == target for fd in fds.iterdir()):
                return
        except OSError:   # a descriptor closed while listed
            pass
        time.sleep(0.005)
    pytest.fail("the sweep never opened its database")


def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path):
    """SIGINT in the middle of a sweep: exit 130, a message, nothing half-written.

    The signal must reach a sweep that is still running. Sending it once some rows
    are stored is a race (the other 117 scenarios take about a second; on a loaded
    machine the signal arrived after the sweep had finished and exited 0). Here the
    sweep cannot finish: this test holds the database's write lock, so the sweep
    computes its first chunk and waits to store it; the signal is sent once the
    sweep has the database open, and the lock is released after it."""
    path = write(tmp_path, LONG, t_final=0.4)
    db = tmp_path / "int.sqlite"
    cli("sweep", path, "--db", db, "--samples", 1)   # the tables and 3 rows
    n = _count(db)
    assert n == 3
    lock = sqlite3.connect(db, timeout=60, isolation_level=None)
    lock.execute("BEGIN IMMEDIATE")
    try:
        proc = _start(path, db, 3)
        _wait_open(proc, db)
        proc.send_signal(signal.SIGINT)
    finally:
        lock.execute("ROLLBACK")
        lock.close()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert f"sweep interrupted: 3 of 120 scenarios are in {db}" in err
    assert "run the same command again" in err and "planarm: interrupted" in err
    assert "Traceback" not in err
    assert _count(db) == n   # the chunk in flight is not stored, not half-stored
    cli("sweep", path, "--db", db)
    assert _count(db) == len(load_sweep(path).scenarios) == 120
