"""The Dask engine on a real LocalCluster on 127.0.0.1 (no mocks): the same rows as the
local engine, and a worker killed in the middle of a chunk loses nothing."""

from __future__ import annotations

import json
import logging
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from distributed import Client, LocalCluster

from planarm import ConfigError
from planarm.sweep import load_sweep, run_sweep

PLANARM = [sys.executable, "-m", "planarm.cli"]

SWEEP = """
[sweep]
name = "dask"
experiment = "circle"
seed = 5
samples = {samples}

[experiment]
t_final = {t_final}

[controllers.ctc]
[controllers.smc]

[parameters.payload]
distribution = "uniform"
low = 0.0
high = 1.5

[parameters]
dist_noise = 0.3
noise_qd = 1e-3
"""


def rows(db):
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT * FROM scenarios ORDER BY scenario_id").fetchall()
    finally:
        con.close()


def make(tmp_path, name, samples, t_final):
    p = tmp_path / f"{name}.toml"
    p.write_text(SWEEP.format(samples=samples, t_final=t_final))
    return p


def test_dask_engine_on_its_own_localcluster_matches_local(tmp_path):
    path = make(tmp_path, "small", 7, 0.3)
    local = tmp_path / "local.sqlite"
    run_sweep(load_sweep(path), str(local), batch_size=64)
    db = tmp_path / "dask.sqlite"
    proc = subprocess.run([*PLANARM, "sweep", str(path), "--db", str(db), "--engine", "dask",
                           "--workers", "2", "--batch-size", "3", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert (out["engine"], out["workers"], out["computed"], out["chunks"]) == ("dask", 2, 14, 5)
    assert len(rows(db)) == 14
    assert rows(db) == rows(local)  # bit-identical, other batch size, other processes


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR) as c:
        with Client(c) as client:
            yield c, client


def _gone(pid, timeout=30.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def _executing(dask_worker):
    return dask_worker.state.executing_count


def test_a_worker_killed_mid_chunk_loses_nothing(tmp_path, cluster):
    c, client = cluster
    assert c.scheduler_address.startswith("tcp://127.0.0.1:")
    path = make(tmp_path, "long", 24, 10.0)
    local = tmp_path / "local.sqlite"
    sweep = load_sweep(path)
    run_sweep(sweep, str(local))
    db = tmp_path / "dask.sqlite"
    pids = client.run(os.getpid)
    proc = subprocess.Popen([*PLANARM, "sweep", str(path), "--db", str(db), "--engine", "dask",
                             "--scheduler", c.scheduler_address, "--batch-size", "6",
                             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    victim = None
    t0 = time.monotonic()
    while victim is None and time.monotonic() - t0 < 180:
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended before a worker was killed: {proc.stderr.read()}")
        busy = [addr for addr, n in client.run(_executing).items() if n > 0]
        if busy:
            victim = busy[0]
            os.kill(pids[victim], signal.SIGKILL)  # in the middle of a chunk
        else:
            time.sleep(0.01)
    assert victim is not None, "no worker ever ran a chunk"
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert _gone(pids[victim])  # it really died (its nanny started a new one)
    res = json.loads(out)
    assert res["computed"] == len(sweep.scenarios) == 48
    assert rows(db) == rows(local)  # every scenario, once, bit-identical to the local run


def test_an_unreachable_scheduler_is_a_config_error(tmp_path):
    path = make(tmp_path, "x", 1, 0.1)
    with pytest.raises(ConfigError, match=r"^scheduler: cannot reach a Dask scheduler at "
                                          r"tcp://127\.0\.0\.1:9"):
        run_sweep(load_sweep(path), str(tmp_path / "x.sqlite"), engine="dask",
                  scheduler="tcp://127.0.0.1:9", connect_timeout=2)
    with pytest.raises(ConfigError, match=r"^scheduler: expected the address of a Dask "
                                          r"scheduler such as tcp://10\.0\.0\.1:8786, got "
                                          r"'not a url' \("):
        run_sweep(load_sweep(path), str(tmp_path / "x.sqlite"), engine="dask",
                  scheduler="not a url", connect_timeout=2)
    with pytest.raises(ConfigError, match="^workers: the workers of an existing scheduler"):
        run_sweep(load_sweep(path), str(tmp_path / "x.sqlite"), engine="dask",
                  scheduler="tcp://127.0.0.1:9", workers=2)
