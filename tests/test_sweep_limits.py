"""Bounded work and trustworthy files in sweeps: the scenario count is checked before
anything is expanded, scenarios stream in chunks (memory follows the chunk, not the
sweep), one run's output is bounded, the results database refuses what it cannot hold
(read-only, corrupted, foreign, changed gains files), and what is written for
spreadsheets and Markdown is escaped."""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm import ConfigError, PlanarmError
from planarm.sweep import load_sweep, parse_sweep, read_meta, run_sweep, summarize
from planarm.sweep import engines
from planarm.sweep.db import ResultsDB
from planarm.sweep.spec import (_VARIATION, INTEGER_FIELDS, MAX_SCENARIOS, canonical,
                                 sample_seeds)
from planarm.sweep.tune import write_gains
from planarm.uncertainty import Variation

PLANARM = [sys.executable, "-m", "planarm.cli"]

TINY = """
[sweep]
experiment = "circle"
seed = 3
samples = {samples}

[experiment]
t_final = 0.02

[controllers.ctc]
{extra}
[parameters.payload]
distribution = "uniform"
low = 0.0
high = 1.0
"""


def cli(*args, timeout=120):
    return subprocess.run([*PLANARM, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def tiny(tmp_path, samples=1, extra="", name="tiny.toml"):
    p = tmp_path / name
    p.write_text(TINY.format(samples=samples, extra=extra))
    return p


def spec(**parts):
    base = {"sweep": {"experiment": "circle", "seed": 1, "samples": 2},
            "controllers": {"ctc": {}, "smc": {}},
            "parameters": {"wn": {"values": [3.0, 4.0, 5.0]}}}
    for k, v in parts.items():
        base[k] = base.get(k, {}) | v
    return base


def err(data, **kw) -> str:
    with pytest.raises(ConfigError) as e:
        parse_sweep(data, source="s.toml", **kw)
    return str(e.value)


# -- the scenario count, before expanding anything -----------------------------------------
def test_the_count_is_checked_before_the_grids_exist():
    # two grids of a million points: 10^12 scenarios, refused before either is built
    msg = err(spec(parameters={"wn": {"linspace": [1.0, 10.0, 1_000_000]},
                               "zeta": {"linspace": [0.5, 1.0, 1_000_000]}},
                   sweep={"samples": 1}))
    assert msg == ("s.toml: 2 controllers x 1,000,000,000,000 grid points x 1 sample = "
                   "2,000,000,000,000 scenarios, more than the limit of 1,000,000; to run "
                   "them, raise the limit (max_scenarios = 2000000000000 in [sweep], or the "
                   "max_scenarios argument), or use fewer grid points or samples")
    msg = err(spec(sweep={"samples": 1_000_000_000}))
    assert "2 controllers x 3 grid points x 1,000,000,000 samples = 6,000,000,000 " \
           "scenarios, more than the limit of 1,000,000" in msg
    assert MAX_SCENARIOS == 1_000_000


def test_the_limit_is_exact_and_raised_by_the_file_or_the_argument():
    data = spec()   # 2 x 3 x 2 = 12 scenarios
    assert len(parse_sweep(data, max_scenarios=12).scenarios) == 12
    assert "= 12 scenarios, more than the limit of 11;" in err(data, max_scenarios=11)
    assert len(parse_sweep(spec(sweep={"max_scenarios": 12})).scenarios) == 12
    assert "limit of 11" in err(spec(sweep={"max_scenarios": 11}))
    # the argument overrides the file's key, both ways
    assert len(parse_sweep(spec(sweep={"max_scenarios": 5}), max_scenarios=12).scenarios) == 12
    assert "limit of 5" in err(spec(sweep={"max_scenarios": 100}), max_scenarios=5)
    assert "s.toml: sweep.max_scenarios: expected a value >= 1, got 0" in err(
        spec(sweep={"max_scenarios": 0}))
    assert "s.toml: sweep.max_scenarios: expected an integer, got 'many'" in err(
        spec(sweep={"max_scenarios": "many"}))
    assert err(spec(), max_scenarios=0) == "max_scenarios: expected an integer >= 1, got 0"
    # a tune file (no controllers) counts its points, and a generation its candidates
    assert "1 grid point x 50 samples = 50 scenarios, more than the limit of 40" in err(
        {"sweep": {"experiment": "circle", "samples": 50, "max_scenarios": 40}},
        require_controllers=False)


def test_a_generation_of_tuning_is_bounded_too(tmp_path):
    from planarm.sweep.tune import load_tune

    p = tmp_path / "t.toml"
    p.write_text('[sweep]\nexperiment = "circle"\nsamples = 10\nmax_scenarios = 100\n'
                 '[experiment]\nt_final = 0.1\n'
                 '[tune]\ncontroller = "smc"\npopulation = 16\n'
                 '[tune.gains]\nlam = {low = 1.0, high = 40.0}\n')
    with pytest.raises(ConfigError) as e:
        load_tune(p)
    assert str(e.value) == (f"{p}: tune.population: 16 candidates x 1 grid points x 10 "
                            f"samples = 160 scenarios per generation, more than the limit of "
                            f"100; use fewer, or raise max_scenarios in [sweep]")
    assert load_tune(p, population=10).population == 10


def test_the_command_line_refuses_in_one_line_and_says_how_to_raise_it(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text('[sweep]\nexperiment = "circle"\n[controllers.ctc]\n'
                   '[parameters.wn]\nlinspace = [1, 10, 1000000]\n'
                   '[parameters.zeta]\nlinspace = [0.5, 1, 1000000]\n')
    proc = cli("sweep", big, "--db", tmp_path / "big.sqlite", timeout=120)
    assert proc.returncode == 2
    assert proc.stderr == (
        f"planarm: error: {big}: 1 controller x 1,000,000,000,000 grid points x 1 sample = "
        f"1,000,000,000,000 scenarios, more than the limit of 1,000,000; to run them, raise "
        f"the limit (max_scenarios = 1000000000000 in [sweep], or the max_scenarios "
        f"argument), or use fewer grid points or samples (on the command line: "
        f"--max-scenarios 1000000000000)\n")
    assert not (tmp_path / "big.sqlite").exists()
    path = tiny(tmp_path, samples=3)
    proc = cli("sweep", path, "--db", tmp_path / "t.sqlite", "--max-scenarios", 2)
    assert proc.returncode == 2 and "= 3 scenarios, more than the limit of 2" in proc.stderr
    assert "--max-scenarios 3)" in proc.stderr and len(proc.stderr.splitlines()) == 1
    proc = cli("sweep", path, "--db", tmp_path / "t.sqlite", "--max-scenarios", 0)
    assert proc.returncode == 2
    assert proc.stderr == "planarm: error: --max-scenarios: expected an integer >= 1, got 0\n"
    proc = cli("sweep", path, "--db", tmp_path / "t.sqlite", "--max-scenarios", 3, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["computed"] == 3


# -- scenarios stream ----------------------------------------------------------------------
def _definition_id(sweep, sc):
    """The id from its definition, through the general (slower) canonical JSON."""
    d = json.loads(sc.definition)
    text = canonical(d)
    assert text == sc.definition
    return hashlib.sha256((sweep.common + "\n" + text).encode()).hexdigest()[:32]


def test_the_sequence_is_controller_major_product_of_grids_and_samples():
    data = spec(parameters={"zeta": {"values": [0.7, 1.0]},
                            "smc.eps": {"geomspace": [0.001, 0.1, 3]},
                            "payload": {"distribution": "uniform", "low": 0.0, "high": 2.0}},
                sweep={"samples": 4})
    s = parse_sweep(data)
    sc = s.scenarios
    C, G, S = 2, 3 * 2 * 3, 4
    assert len(sc) == C * G * S == 144
    grids = sorted((p for p in s.parameters if p.kind == "grid"), key=lambda p: p.name)
    combos = list(itertools.product(*[p.values for p in grids]))
    seeds = [v for _, v in sample_seeds(1, S)]
    listed = list(sc)
    for i, x in enumerate(listed):
        c, rest = divmod(i, G * S)
        g, smp = divmod(rest, S)
        assert (x.controller, x.grid, x.sample, x.seed) == (["ctc", "smc"][c], g, smp,
                                                            seeds[smp])
        assert {p.name: x.values[p.name] for p in grids} == dict(
            zip([p.name for p in grids], combos[g]))
        assert x.id == _definition_id(s, x)
    # indexing, negative indexing and slices give the same scenarios
    assert [sc[i].id for i in range(len(sc))] == [x.id for x in listed]
    assert sc[-1].id == listed[-1].id and sc[-len(sc)].id == listed[0].id
    assert [x.id for x in sc[70:75]] == [x.id for x in listed[70:75]]
    assert [x.id for x in sc[::37]] == [x.id for x in listed[::37]]
    assert sc[5:2] == ()
    with pytest.raises(IndexError):
        sc[len(sc)]
    # chunks are consecutive
    assert [x.id for ch in sc.chunks(10) for x in ch] == [x.id for x in listed]
    assert [len(ch) for ch in sc.chunks(50)] == [50, 50, 44]
    # the draws of a sample do not depend on how the scenarios are reached
    assert all(a.values == b.values for a, b in zip(listed[::G * S], sc[::G * S]))


def test_iterating_a_large_sweep_holds_one_chunk_not_the_sweep():
    s = parse_sweep({"sweep": {"experiment": "circle", "samples": 30_000},
                     "controllers": {"ctc": {}}})
    list(s.scenarios[:10])   # imports and caches warmed up
    tracemalloc.start()
    kept = list(s.scenarios[:3000])
    kept_3k = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    del kept
    tracemalloc.start()
    n = sum(1 for _ in s.scenarios)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert n == 30_000
    # all 30,000 held would take ten times what 3,000 take; iterating takes less than 3,000
    assert peak < kept_3k, (peak, kept_3k)


def test_run_sweep_streams_chunks_and_resumes_without_holding_ids(tmp_path, monkeypatch):
    calls = []

    def fake_chunk(job, tasks, parallel=True):   # no simulation: the engine's bookkeeping
        calls.append(len(tasks))
        return [{"status": 0, "fail_time": None, "rms_task": float(len(t[0]))} for t in tasks]

    monkeypatch.setattr(engines, "run_chunk", fake_chunk)
    data = {"sweep": {"experiment": "circle", "samples": 20_000, "batch_size": 64},
            "controllers": {"ctc": {}}, "experiment": {"t_final": 0.02}}
    db = str(tmp_path / "big.sqlite")
    run_sweep(parse_sweep(data, samples=10), str(tmp_path / "warm.sqlite"))   # imports done
    calls.clear()
    tracemalloc.start()
    run = run_sweep(parse_sweep(data, samples=10_000), db)
    first_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert (run.total, run.existing, run.computed, run.chunks) == (10_000, 0, 10_000, 157)
    assert calls == [64] * 156 + [16]
    calls.clear()
    tracemalloc.start()
    run = run_sweep(parse_sweep(data), db, batch_size=250)
    second_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert (run.total, run.existing, run.computed, run.chunks) == (20_000, 10_000, 10_000, 40)
    assert calls == [250] * 40
    con = sqlite3.connect(db)
    assert con.execute("SELECT count(*), count(DISTINCT scenario_id), max(sample) "
                       "FROM scenarios").fetchone() == (20_000, 20_000, 19_999)
    con.close()
    s = parse_sweep(data)
    held = list(s.scenarios[:5000])
    del held
    tracemalloc.start()
    held = list(s.scenarios[:5000])
    hold_5k = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    del held
    # neither run held its 10,000 (or 20,000) scenarios, nor the stored ids: each held
    # less than 5,000 scenarios take
    assert first_peak < hold_5k and second_peak < hold_5k, (first_peak, second_peak, hold_5k)


def test_sample_draws_check_what_a_variation_checks():
    """The sweep checks each draw against its field's domain instead of building a
    Variation per scenario: the domains are the Variation's."""
    for name, (lo, strict, per_link, _) in _VARIATION.items():
        value = (lambda x: [x, 1.0, 1.0]) if per_link else (lambda x: x)
        if lo is None:
            Variation(**{name: value(-1.0)})
            continue
        eps = 1.0 if name in INTEGER_FIELDS else 1e-3   # whole numbers: a step of one
        Variation(**{name: value(lo + eps)})
        with pytest.raises(ConfigError):
            Variation(**{name: value(lo - eps)})
        if strict:
            with pytest.raises(ConfigError):
                Variation(**{name: value(lo)})
        else:
            Variation(**{name: value(lo)})
    msg = err(spec(parameters={"dist_constant": {"distribution": "normal", "mean": 0.0,
                                                 "std": 1e308}}, sweep={"samples": 20}))
    assert "s.toml: parameters.dist_constant: sample " in msg
    assert "expected a finite value; narrow the normal distribution" in msg


# -- the output of one run -----------------------------------------------------------------
def test_a_run_too_long_to_record_is_refused_before_allocating():
    arm = planarm.PlanarArm.seed()
    ctrl = planarm.controllers.make("pd", arm)
    circle = planarm.experiments.get("circle").reference
    with pytest.raises(ConfigError) as e:
        planarm.simulate(arm, ctrl, circle, 1e12)
    assert str(e.value) == (
        "t_final: 1e+12 s at dt_out = 0.01 s would record 1e+14 output samples "
        "(2.01e+07 GiB), more than the limit of 1 GiB (1073741824 bytes); lengthen dt_out, "
        "shorten t_final, or raise max_output_bytes")
    with pytest.raises(ConfigError, match=r"would record inf output samples"):
        planarm.simulate(arm, ctrl, circle, 1.0, dt_out=1e-310)
    with pytest.raises(ConfigError, match="^t_final: 1e"):   # every scenario's: none named
        planarm.simulate_batch(arm, [ctrl], circle, 1e12)
    with pytest.raises(ConfigError, match="^max_output_bytes: expected an integer >= 1"):
        planarm.simulate(arm, ctrl, circle, 1.0, max_output_bytes=0)


def test_the_output_limit_is_what_the_loop_allocates_and_an_argument_raises_it():
    from planarm.simulate import _loop_args, _output_size, _outputs, plan

    arm = planarm.PlanarArm.seed()
    ctrl = planarm.controllers.make("pd", arm)
    circle = planarm.experiments.get("circle").reference
    p = plan(arm, ctrl, circle, 1.0, method="rk4")
    loop, args = _loop_args(p)
    outs = _outputs(loop, args)[:4]   # time, state, torque, reference
    assert [a.shape[0] for a in outs] == [101] * 4
    samples, size = _output_size(1.0, 0.01, arm.n)
    assert samples == 101 and size == sum(a.nbytes for a in outs)   # time, x, tau, ref
    with pytest.raises(ConfigError, match=r"would record 101 output samples .*limit of "
                                          r"0.0191 MiB \(20000 bytes\)"):
        planarm.simulate(arm, ctrl, circle, 1.0, max_output_bytes=20_000)
    res = planarm.simulate(arm, ctrl, circle, 1.0, max_output_bytes=int(size))
    assert res.t.shape == (101,)


def test_cli_refuses_a_run_or_sweep_whose_output_is_too_large(tmp_path):
    proc = cli("run", "circle", "-c", "ctc", "--set", "t_final=1e12")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("planarm: error: t_final: 1e+12 s at dt_out = 0.01 s would "
                                  "record 1e+14 output samples")
    assert len(proc.stderr.splitlines()) == 1
    path = tiny(tmp_path)
    proc = cli("sweep", path, "--db", tmp_path / "x.sqlite", "--set", "t_final=1e12")
    assert proc.returncode == 2
    assert proc.stderr == (
        f"planarm: error: {path}: simulation: t_final = 1e+12 s at dt_out = 0.01 s would "
        f"give each scenario a time grid of 1e+14 samples (2.01e+07 GiB of output), more "
        f"than the limit of 1 GiB per run; lengthen dt_out or shorten t_final\n")
    assert not (tmp_path / "x.sqlite").exists()



def test_a_raised_output_limit_that_the_machine_cannot_allocate_is_one_line():
    proc = cli("run", "circle", "-c", "pd", "--set", "t_final=1e12",
               "--set", "max_output_bytes=1e30")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ("planarm: error: t_final: 1e+12 s at dt_out = 0.01 s needs "
                           "100,000,000,000,001 output samples, more than this machine can "
                           "allocate; lengthen dt_out or shorten t_final\n")

# -- the results database ------------------------------------------------------------------
@pytest.fixture()
def stored(tmp_path):
    """A one-scenario results database (closed: no -wal file left)."""
    path = tiny(tmp_path)
    db = tmp_path / "r.sqlite"
    run_sweep(load_sweep(path), str(db))
    return path, db


class _ReadOnly:
    """The file cannot be written, even by root (the immutable attribute), else by
    its permissions."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        if os.geteuid() == 0:
            if shutil.which("chattr") is None or subprocess.run(
                    ["chattr", "+i", str(self.path)], capture_output=True).returncode != 0:
                pytest.skip("root, and chattr +i is not available here")
        else:
            self.path.chmod(0o444)
        return self

    def __exit__(self, *exc):
        if os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(self.path)], check=True)
        else:
            self.path.chmod(0o644)


def test_a_read_only_database_is_a_clear_error_and_still_readable(stored):
    path, db = stored
    with _ReadOnly(db):
        with pytest.raises(ConfigError) as e:
            run_sweep(load_sweep(path, samples=2), str(db))   # one scenario to store
        assert isinstance(e.value, PlanarmError)
        assert str(e.value) == (f"{db}: cannot write the results database: the file (or "
                                f"its directory) is read-only (attempt to write a readonly "
                                f"database)")
        done = run_sweep(load_sweep(path), str(db))           # nothing to store: fine
        assert (done.existing, done.computed) == (1, 0)
        assert len(summarize(db).frame) == 1
        proc = cli("sweep", path, "--db", db, "--samples", 2)
        assert proc.returncode == 2
        assert proc.stderr == f"planarm: error: {e.value}\n"


def test_a_corrupted_database_is_a_clear_error(stored, tmp_path):
    path, db = stored
    data = bytearray(db.read_bytes())
    rng = np.random.default_rng(0)
    data[100:] = rng.integers(0, 256, len(data) - 100, dtype=np.uint8).tobytes()
    db.write_bytes(bytes(data))   # SQLite's header, then garbage
    expected = (f"{db}: not a results database, or a damaged one: the file is corrupted or "
                f"not an SQLite database (database disk image is malformed)")
    for call in (lambda: run_sweep(load_sweep(path), str(db)), lambda: summarize(db),
                 lambda: read_meta(db)):
        with pytest.raises(ConfigError) as e:
            call()
        assert str(e.value) == expected
    proc = cli("sweep", "summary", db, "--out", tmp_path / "s")
    assert (proc.returncode, proc.stderr) == (2, f"planarm: error: {expected}\n")
    garbage = tmp_path / "garbage.sqlite"
    garbage.write_bytes(rng.integers(0, 256, 8192, dtype=np.uint8).tobytes())
    with pytest.raises(ConfigError) as e:
        run_sweep(load_sweep(path), str(garbage))
    assert str(e.value) == (f"{garbage}: not a results database, or a damaged one: the file "
                            f"is corrupted or not an SQLite database (file is not a database)")
    with pytest.raises(ConfigError) as e:
        run_sweep(load_sweep(path), str(tmp_path / "nodir" / "x.sqlite"))
    assert str(e.value) == (f"{tmp_path / 'nodir' / 'x.sqlite'}: cannot open the results "
                            f"database: cannot open the file (unable to open database file)")
    proc = cli("sweep", path, "--db", tmp_path / "nodir" / "x.sqlite")   # checked first
    assert proc.returncode == 2
    assert proc.stderr == (f"planarm: error: --db {tmp_path / 'nodir' / 'x.sqlite'}: no such "
                           f"directory {tmp_path / 'nodir'}\n")


def test_a_foreign_sqlite_file_is_refused_and_left_as_it_was(tmp_path):
    path = tiny(tmp_path)
    other = tmp_path / "other.sqlite"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE foo (x INTEGER)")
    con.execute("INSERT INTO foo VALUES (42)")
    con.commit()
    con.close()
    before = other.read_bytes()
    for call in (lambda: run_sweep(load_sweep(path), str(other)),
                 lambda: ResultsDB(str(other), load_sweep(path))):
        with pytest.raises(ConfigError) as e:
            call()
        assert str(e.value) == (f"{other}: not a planarm results database: an SQLite "
                                f"database with the tables foo (a results database has meta "
                                f"and scenarios); it is left as it is: give the results "
                                f"another file")
    for call in (lambda: summarize(other), lambda: read_meta(other)):
        with pytest.raises(ConfigError, match="not a planarm results database"):
            call()
    assert other.read_bytes() == before
    assert not Path(f"{other}-wal").exists()
    # an empty file (or an SQLite database without tables) becomes one
    empty = tmp_path / "empty.sqlite"
    empty.write_bytes(b"")
    assert run_sweep(load_sweep(path), str(empty)).computed == 1
    assert read_meta(empty)["format"] == "1"


def test_a_changed_gains_file_is_a_different_sweep(tmp_path):
    gains = tmp_path / "gains.toml"
    write_gains(str(gains), "smc", {"lam": 10.0})
    extra = '[controllers.tuned]\nlaw = "smc"\nfile = "gains.toml"\n'
    path = tiny(tmp_path, extra=extra)
    db = tmp_path / "g.sqlite"
    run_sweep(load_sweep(path), str(db))
    first = hashlib.sha256(gains.read_bytes()).hexdigest()
    assert json.loads(read_meta(db)["references"]) == {
        "tuned": {"file": "gains.toml", "sha256": first}}
    again = run_sweep(load_sweep(path, samples=2), str(db))   # same file: resumes
    assert (again.existing, again.computed) == (2, 2)
    write_gains(str(gains), "smc", {"lam": 12.0})
    second = hashlib.sha256(gains.read_bytes()).hexdigest()
    with pytest.raises(ConfigError) as e:
        run_sweep(load_sweep(path, samples=3), str(db))
    assert str(e.value) == (
        f"{db}: holds the results of a different sweep: the gains files differ "
        f"(controllers.tuned.file gains.toml has sha256 {second[:12]}, the database's rows "
        f"were computed from gains.toml with sha256 {first[:12]}); resume with the same "
        f"inputs, or use another results database")
    con = sqlite3.connect(db)
    assert con.execute("SELECT count(*) FROM scenarios").fetchone()[0] == 4   # unchanged
    con.close()


def test_a_database_from_before_references_were_recorded(tmp_path):
    path = tiny(tmp_path)
    db = tmp_path / "old.sqlite"
    run_sweep(load_sweep(path), str(db))
    con = sqlite3.connect(db)
    con.execute("DELETE FROM meta WHERE key = 'references'")
    con.commit()
    con.close()
    # without gains files it is the same sweep; with one, it cannot be told: refused
    assert run_sweep(load_sweep(path, samples=2), str(db)).computed == 1
    write_gains(str(tmp_path / "gains.toml"), "smc", {"lam": 10.0})
    other = tiny(tmp_path, extra='[controllers.t]\nlaw = "smc"\nfile = "gains.toml"\n')
    with pytest.raises(ConfigError, match="the sweep file contents differ"):
        run_sweep(load_sweep(other), str(db))


class _Interrupted:
    """A connection that raises KeyboardInterrupt right after COMMIT returns, as a
    Ctrl-C landing during the commit does."""

    def __init__(self, con):
        self._con = con

    def execute(self, sql, *args):
        out = self._con.execute(sql, *args)
        if sql == "COMMIT":
            raise KeyboardInterrupt
        return out

    def __getattr__(self, name):
        return getattr(self._con, name)


def test_ctrl_c_just_after_a_commit_is_a_keyboard_interrupt_and_the_chunk_is_kept(stored):
    path, db = stored
    sweep = load_sweep(path, samples=3)
    with ResultsDB(str(db), sweep) as rdb:
        real = rdb.con
        rdb.con = _Interrupted(real)
        rows = [engines.row(s, {"status": 0, "fail_time": None, "rms_task": 1.0},
                            sweep.sha256) for s in sweep.scenarios[1:3]]
        with pytest.raises(KeyboardInterrupt):   # not "cannot rollback - no transaction"
            rdb.insert(rows)
        rdb.con = real
        assert rdb.count() == 3 and not real.in_transaction


# -- what a gains file reference says about the file ---------------------------------------
@pytest.mark.parametrize("content, says", [
    ('controller = "hunter2-secret"\n', "controller: not a known controller; expected one of"),
    ('controller = "pd"\ngains = "hunter2-secret"\n', "gains: expected a [gains] table"),
    ('controller = "pd"\n[gains]\nkp = "hunter2-secret"\n',
     "gains.kp: expected a number or a list of numbers"),
    ('controller = "pd"\n[gains]\nkp = -4.0e77\n',
     "gains.kp: not accepted by 'pd' (outside its domain or of the wrong size; the value is "
     "not repeated here)"),
    ('controller = "pd"\n[gains]\nkp = [1.0, 2.0, 3.0, 4.0e77]\n',
     "gains.kp: expected one value or 3 (one per joint), got 4"),
    ('hunter2 = "secret-value"\n', "unknown key 'hunter2'; a gains file has controller"),
    ("root:x:0:0:hunter2-secret:/root:/bin/bash\n", "invalid TOML"),
])
def test_errors_about_a_referenced_file_name_the_key_not_the_value(tmp_path, content, says):
    (tmp_path / "ref.toml").write_text(content)
    path = tiny(tmp_path, extra='[controllers.mine]\nlaw = "pd"\nfile = "ref.toml"\n')
    with pytest.raises(ConfigError) as e:
        load_sweep(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: controllers.mine.file: {tmp_path / 'ref.toml'}: ")
    assert says in msg
    assert "secret" not in msg and "4e+77" not in msg and "4.0e77" not in msg


# -- escaping --------------------------------------------------------------------------------
LABELS = ["=1+2", "@SUM(A1)", "+cmd", "-x", 'a,"b', "ctc"]


def test_summary_csv_cells_are_not_formulas_and_still_csv(tmp_path):
    extra = "".join(f'[controllers.{json.dumps(lab)}]\nlaw = "pd"\n' for lab in LABELS)
    p = tmp_path / "esc.toml"
    p.write_text(TINY.format(samples=1, extra="").replace("[controllers.ctc]\n", extra))
    db = tmp_path / "esc.sqlite"
    run_sweep(load_sweep(p), str(db))
    from planarm.sweep.summary import write

    paths = write(summarize(db, metrics="rms_task"), str(tmp_path / "out"), plots=False)
    with open(paths[0], newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:2] == ["controller", "metric"]
    assert [r[0] for r in rows[1:]] == ["'=1+2", "'@SUM(A1)", "'+cmd", "'-x", 'a,"b', "ctc"]
    text = Path(paths[0]).read_text()
    assert '"a,""b"' in text                              # quoted as CSV quotes
    assert all(float(r[4]) > 0 for r in rows[1:])         # numbers untouched
    from planarm._text import csv_cell

    assert csv_cell("\tx") == "'\tx" and csv_cell("\rx") == "'\rx" and csv_cell("x=") == "x="


def test_markdown_tables_show_labels_as_text_not_html():
    from planarm.report.tables import Table

    t = Table("robustness", "Robustness", ["controller", "metric", "p50"],
              [["<script>alert(1)</script>", "rms_task", 0.5],
               ["a|b\\", "x & <y>", 1.0], ["two\nlines", "z", 2.0]], digits=3, sig=True,
              verdict="<img src=x onerror=alert(1)> did better")
    md = t.to_markdown()
    assert "<script>" not in md and "<img" not in md and "<y>" not in md
    lines = md.splitlines()
    assert lines[4] == "| &lt;script&gt;alert(1)&lt;/script&gt; | rms_task | 0.5 |"
    assert lines[5] == "| a\\|b\\\\ | x &amp; &lt;y&gt; | 1 |"
    assert lines[6] == "| two lines | z | 2 |"
    assert lines[-1] == "&lt;img src=x onerror=alert(1)&gt; did better"
