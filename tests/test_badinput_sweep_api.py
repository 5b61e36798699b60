"""Bad input to planarm.sweep's public functions and to uncertainty.Variation: every
wrong type, path or value is a ConfigError naming the argument (or file) and showing
the value, and a sweep that fails before its first chunk leaves no results database."""

from __future__ import annotations

import math
import os
import sqlite3

import numpy as np
import pytest

import planarm
import planarm.io
import planarm.sweep as sw
from planarm import ConfigError
from planarm._validate import shown
from planarm.sweep import engines
from planarm.uncertainty import Variation

TABLE = {"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
                   "metrics": ["rms_task"]},
         "experiment": {"t_final": 0.2},
         "controllers": {"pd": {}},
         "parameters": {"payload": {"values": [0.0, 1.0]}}}

BAD = [None, 3, 2.5, [1], {"a": 1}, b"x.sqlite", ""]


@pytest.fixture(scope="module")
def sweep():
    return sw.parse_sweep(TABLE)


def _refused(call, *parts):
    with pytest.raises(ConfigError) as info:
        call()
    for p in parts:
        assert p in str(info.value), (p, str(info.value))
    return str(info.value)


# -- 1. wrong types of the path, data and option arguments ------------------------------------
@pytest.mark.parametrize("bad", BAD, ids=repr)
def test_path_arguments_of_wrong_type(tmp_path, sweep, bad):
    got = shown(bad)
    gains = str(tmp_path / "g.toml")
    for call, name in (
            (lambda: sw.load_sweep(bad), "load_sweep: path"),
            (lambda: sw.run_sweep(sweep, bad), "run_sweep: db_path"),
            (lambda: sw.summarize(bad), "summarize: path"),
            (lambda: sw.read_meta(bad), "read_meta: path"),
            (lambda: sw.read_results(bad), "read_results: path"),
            (lambda: sw.read_gains(bad), "read_gains: path"),
            (lambda: sw.load_tune(bad), "load_tune: path"),
            (lambda: sw.write_gains(bad, "pd", {"kp": 1.0}), "write_gains: path"),
            (lambda: sw.ResultsDB(bad, sweep), "ResultsDB: path")):
        _refused(call, f"{name}: expected a file name", f"got {got}")
    assert not os.path.exists(gains) and not os.path.exists("x.sqlite")


@pytest.mark.parametrize("bad", [None, 3, [1], "sweep", {"name": 1}], ids=repr)
def test_run_sweep_sweep_argument(tmp_path, bad):
    db = tmp_path / "r.sqlite"
    _refused(lambda: sw.run_sweep(bad, str(db)), "run_sweep: sweep: expected a "
             "planarm.sweep.Sweep", f"got {type(bad).__name__}")
    _refused(lambda: sw.ResultsDB(str(db), bad), "ResultsDB: sweep: expected")
    assert not db.exists()


def test_run_sweep_options(tmp_path, sweep):
    db = tmp_path / "r.sqlite"
    for kw, msg in (({"engine": ["local"]}, "engine: expected one of local, dask, got ['local']"),
                    ({"engine": "dask", "scheduler": 8786},
                     "scheduler: expected the address of a Dask scheduler"),
                    ({"progress": None}, "progress: expected True or False, got None"),
                    ({"progress": "yes"}, "progress: expected True or False, got 'yes'"),
                    ({"connect_timeout": None}, "connect_timeout: expected a number, got None"),
                    ({"connect_timeout": -1.0}, "connect_timeout: expected a value > 0"),
                    ({"connect_timeout": math.nan}, "connect_timeout: expected a finite")):
        _refused(lambda: sw.run_sweep(sweep, str(db), **kw), msg)
    assert not db.exists()


def test_parse_sweep_arguments():
    for kw, msg in (({"source": None}, "parse_sweep: source: expected a name"),
                    ({"source": 3}, "got 3"),
                    ({"arm": 3}, "parse_sweep: arm: expected a planarm.PlanarArm, got int"),
                    ({"arm": [1.0, 1.0]}, "parse_sweep: arm: expected a planarm.PlanarArm"),
                    ({"overrides": 3}, "parse_sweep: overrides: expected a mapping"),
                    ({"overrides": [("t_final", 1.0)]}, "got [('t_final', 1.0)]"),
                    ({"overrides": {1: 2}}, "parse_sweep: overrides: expected parameter names"),
                    ({"raw": "text"}, "parse_sweep: raw: expected the file's bytes"),
                    ({"raw": 3}, "got int"),
                    ({"require_controllers": None},
                     "parse_sweep: require_controllers: expected True or False")):
        _refused(lambda: sw.parse_sweep(TABLE, **kw), msg)


def test_summarize_metrics_and_read_gains_controller(tmp_path, sweep):
    db = str(tmp_path / "r.sqlite")
    sw.run_sweep(sweep, db)
    for bad in (3, [1, 2], ("rms_task", None)):
        _refused(lambda: sw.summarize(db, bad), "metrics: expected metric names",
                 shown(bad))
    g = tmp_path / "g.toml"
    sw.write_gains(g, "pd", {"kp": 10.0})
    for bad in (3, ["pd"]):
        _refused(lambda: sw.read_gains(g, controller=bad),
                 "read_gains: controller: expected a law's name")
    _refused(lambda: sw.load_tune(g, method=3), "load_tune: method: expected one of es, de")


# -- 2. a failed sweep leaves no half-made database; summarize of an empty one ----------------
def test_failure_before_the_first_chunk_leaves_no_database(tmp_path, sweep, monkeypatch):
    db = tmp_path / "r.sqlite"

    def fail(*a, **k):
        raise ConfigError("a check of the first chunk")

    monkeypatch.setattr(engines, "run_chunk", fail)
    _refused(lambda: sw.run_sweep(sweep, str(db)), "a check of the first chunk")
    assert sorted(os.listdir(tmp_path)) == []
    # the caller's own (empty) file is not this run's to remove
    db.write_bytes(b"")
    _refused(lambda: sw.run_sweep(sweep, str(db)), "a check of the first chunk")
    assert db.exists()


def test_workers_checked_before_the_database_is_made(tmp_path, sweep):
    db = tmp_path / "r.sqlite"
    _refused(lambda: sw.run_sweep(sweep, str(db), workers=100000),
             "workers: expected at most")
    assert not db.exists()


def test_failure_keeps_an_existing_database_whole(tmp_path, monkeypatch):
    db = str(tmp_path / "r.sqlite")
    first = sw.run_sweep(sw.parse_sweep(TABLE), db)
    assert first.computed == 4
    more = sw.parse_sweep(TABLE, samples=3)

    def fail(*a, **k):
        raise ConfigError("a check of the first chunk")

    monkeypatch.setattr(engines, "run_chunk", fail)
    _refused(lambda: sw.run_sweep(more, db), "a check of the first chunk")
    assert len(sw.read_results(db)) == 4
    # the grown sweep's new scenarios fail a check made when parsed (not when run):
    # refused before the database is opened, which keeps its rows
    long = TABLE | {"parameters": TABLE["parameters"] | {"delay": {"values": [0, 1000]}}}
    _refused(lambda: sw.run_sweep(sw.parse_sweep(long), db), "variation: delay")
    monkeypatch.undo()
    assert len(sw.read_results(db)) == 4
    assert sw.run_sweep(more, db).computed == 2


def test_summarize_a_database_without_rows_or_meta(tmp_path, sweep):
    db = str(tmp_path / "r.sqlite")
    with sw.ResultsDB(db, sweep):   # the tables and meta, no scenario yet
        pass
    assert len(sw.read_results(db)) == 0
    _refused(lambda: sw.summarize(db), f"{db}: no scenario rows in the results database")
    db = str(tmp_path / "no-meta.sqlite")
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE scenarios (scenario_id TEXT)")
    con.commit()
    con.close()
    _refused(lambda: sw.summarize(db), f"{db}: not a planarm results database")


def test_sweep_whose_delay_outlasts_the_run_is_refused_when_parsed(tmp_path):
    data = TABLE | {"parameters": {"delay": {"values": [0, 1000]}}}
    _refused(lambda: sw.parse_sweep(data, source="s.toml"),
             "s.toml: parameters: delay value 1: variation: delay: expected at most the "
             "run's 200 control periods, got 1000")


# -- 3. a directory, a file that is not SQLite ---------------------------------------------------
def test_readers_on_a_directory(tmp_path):
    for call in (sw.summarize, sw.read_meta, sw.read_results):
        _refused(lambda: call(tmp_path),
                 f"{tmp_path}: expected a results database file, got a directory")


def test_readers_and_writers_on_a_fifo_or_device_say_what_it_is(tmp_path):
    # were "no such results database" (readers) and a hang-prone open (writers)
    import os
    import threading

    fifo = tmp_path / "results.fifo"
    os.mkfifo(fifo)
    for call in (sw.summarize, sw.read_meta, sw.read_results):
        _refused(lambda: call(fifo), f"{fifo}: expected a results database (a regular "
                                     f"file), got a FIFO")
    spec = sw.parse_sweep(TABLE | {"sweep": TABLE["sweep"] | {"samples": 1}})
    done = []
    t = threading.Thread(target=lambda: done.append(_refused(
        lambda: sw.run_sweep(spec, str(fifo)), "expected a results database (a regular "
                                               "file), got a FIFO")), daemon=True)
    t.start()
    t.join(30)
    assert done, "run_sweep on a FIFO did not return"
    _refused(lambda: sw.read_meta("/dev/null"), "/dev/null: expected a results database (a "
                                                "regular file), got a character device")
    _refused(lambda: sw.read_meta(tmp_path / "none.sqlite"), "no such results database")


def test_report_build_says_what_its_robustness_db_is(tmp_path):
    import planarm.report as report

    res = planarm.simulate(planarm.PlanarArm.seed(), planarm.controllers.OpenLoop(),
                           planarm.reference.Hold([0.1, 0.2, 0.3]), 0.02)
    for path, what in ((tmp_path, "expected a results database file, got a directory"),
                       (tmp_path / "none.sqlite", "no such results database")):
        _refused(lambda: report.build({("hold", "open"): res}, tmp_path / "site",
                                      robustness_db=path),
                 f"robustness_db {path}: {what}")
    assert not (tmp_path / "site").exists()


def test_readers_on_a_file_that_is_not_sqlite(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database at all\n" * 20)
    empty = tmp_path / "empty.sqlite"
    empty.write_bytes(b"")
    for call in (sw.summarize, sw.read_meta, sw.read_results):
        _refused(lambda: call(junk), f"{junk}: not a results database, or a damaged one: "
                 "the file is corrupted or not an SQLite database")
        _refused(lambda: call(empty), f"{empty}: not a planarm results database (an empty "
                 "file)")


# -- 4. write_gains refuses what read_gains would not read back -------------------------------
@pytest.mark.parametrize("gains, msg", [
    ({"kp": math.nan}, "gains.kp: expected finite numbers, got nan"),
    ({"kp": math.inf}, "gains.kp: expected finite numbers, got inf"),
    ({"kp": [1.0, math.nan, 2.0]}, "gains.kp: expected finite numbers, got [1.0, nan, 2.0]"),
    ({"bogus": 1.0}, "gains: 'bogus': unknown gain of 'pd'; accepted: kp, kd"),
    ({3: 1.0}, "gains: 3: unknown gain of 'pd'"),
    ({"kp": "x"}, "gains.kp: expected a number or a list of numbers, got 'x'"),
    ({"kp": None}, "gains.kp: expected a number or a non-empty list of numbers, got None"),
    ({"kp": True}, "gains.kp: expected a number or a non-empty list of numbers, got True"),
    ({"kp": []}, "gains.kp: expected a number or a non-empty list of numbers, got []"),
    ({"kp": [[1.0]]}, "gains.kp: expected a number or a non-empty list of numbers, got [[1.0]]"),
], ids=repr)
def test_write_gains_refuses_bad_gains(tmp_path, gains, msg):
    p = tmp_path / "g.toml"
    _refused(lambda: sw.write_gains(p, "pd", gains), msg)
    assert not p.exists()


def test_write_gains_other_arguments(tmp_path):
    p = tmp_path / "g.toml"
    for args, msg in ((("pd", None), "gains: expected a mapping of gain names to values"),
                      (("pd", [("kp", 1.0)]), "got [('kp', 1.0)]"),
                      ((["pd"], {"kp": 1.0}), "controller: unknown ['pd']"),
                      (("pd", {"kp": 1.0}, 3), "provenance: expected a mapping"),
                      (("pd", {"kp": 1.0}, {"x": object()}), "provenance: x: expected a number")):
        _refused(lambda: sw.write_gains(p, *args), msg)
    assert not p.exists()


def test_read_gains_reads_what_write_gains_writes_and_nothing_non_finite(tmp_path):
    import numpy as np

    p = tmp_path / "g.toml"
    gains = {"lam": np.float64(2.5), "ks": np.array([60.0, 40.0, 20.0]), "eps": 1,
             "switching": "tanh"}
    sw.write_gains(p, "smc", gains, {"value": math.nan, "note": "x"})
    assert sw.read_gains(p) == ("smc", {"lam": 2.5, "ks": [60.0, 40.0, 20.0], "eps": 1.0,
                                        "switching": "tanh"})
    p.write_text('controller = "pd"\n[gains]\nkp = nan\n')
    _refused(lambda: sw.read_gains(p), f"{p}: gains.kp: expected finite numbers, got nan")
    p.write_text('controller = "pd"\n[gains]\nkp = [1.0, inf, 2.0]\n')
    _refused(lambda: sw.read_gains(p), "gains.kp: expected finite numbers")


# -- 5. Variation: huge delays and overflowing reflections ------------------------------------
@pytest.mark.parametrize("kw, msg", [
    ({"delay": 1e300}, "variation: delay: expected a whole number of control ticks from 0 "
                       "to 2**53, got 1e+300"),
    ({"delay": 2**70}, "got 1180591620717411303424"),
    ({"gear_ratio": 1e300}, "variation: gear_ratio: expected values for which N^2"),
    ({"gear_ratio": 1e100, "rotor_inertia": 1e200},
     "variation: rotor_inertia: expected values for which the armature N^2 J_m is finite, "
     "got 1e+200 with gear_ratio 1e+100"),
    ({"gear_ratio": 1e150, "motor_viscous": 1e100}, "variation: motor_viscous:"),
    ({"gear_ratio": 1e150, "motor_coulomb": 1e200}, "variation: motor_coulomb:"),
    ({"torque_constant": 1e300, "current_limit": 1e300}, "variation: current_limit:"),
], ids=repr)
def test_variation_refuses_huge_fields(kw, msg):
    _refused(lambda: Variation(**kw), msg)


def test_variation_delay_bound_and_valid_actuators():
    _refused(lambda: Variation(delay=2**53 + 1), "got 9007199254740993")
    v = Variation(delay=2**53, gear_ratio=[100.0, 50.0, 1e100], rotor_inertia=1e-5,
                  current_limit=[math.inf, 2.0, 3.0])
    assert v.delay == 2**53


# -- 6. the sweep's arm does not fit the experiment --------------------------------------------
@pytest.mark.parametrize("experiment, reason", [
    ("circle", "Circle: the analytic reference needs a 3-link arm, this one has 2"),
    ("setpoint", "Setpoint: q_d: expected 2 joint values for this 2-link arm, got 3"),
    ("hold", "Hold: q0: expected 2 joint values for this 2-link arm, got 3"),
])
def test_two_link_arm_for_a_three_link_experiment(tmp_path, experiment, reason):
    arm_file = tmp_path / "two.toml"
    planarm.io.save_arm(planarm.PlanarArm([1.0, 1.0], [1.0, 1.0], name="two"), arm_file)
    path = tmp_path / "s.toml"
    path.write_text(f'[sweep]\nexperiment = "{experiment}"\n[controllers.pd]\n')
    db = tmp_path / "r.sqlite"
    _refused(lambda: sw.run_sweep(sw.load_sweep(path, arm=planarm.io.load_arm(arm_file)),
                                  str(db)),
             f"{path}: experiment {experiment!r} cannot run on the sweep's 2-link arm "
             f"('two'): {reason}")
    assert not db.exists()


def test_two_link_arm_with_a_fitting_experiment(tmp_path):
    arm = planarm.PlanarArm([1.0, 1.0], [1.0, 1.0])
    data = {"sweep": {"experiment": "setpoint"},
            "experiment": {"t_final": 0.1, "q0": [0.1, 0.1], "qd0": [0.0, 0.0],
                           "q_d": [0.3, 0.2]},
            "controllers": {"pd": {}}}
    s = sw.parse_sweep(data, arm=arm)
    assert sw.run_sweep(s, str(tmp_path / "r.sqlite")).computed == 1
    bad = data | {"experiment": data["experiment"] | {"qd0": [0.0, 0.0, 0.0]}}
    _refused(lambda: sw.parse_sweep(bad, arm=arm, source="s.toml"),
             "s.toml: experiment 'setpoint' cannot run on the sweep's 2-link arm "
             "('planar arm'): its qd0 has 3 values")


def test_an_arm_whose_limits_exclude_the_start_is_refused_when_the_sweep_is_read(tmp_path):
    # was "scenario 0: q0: ... (or pass joint_stops=False)" when the run started, naming
    # neither the file nor the experiment, with advice a sweep file cannot follow
    arm = planarm.PlanarArm([1.0, 1.0, 0.8], [10.0, 5.0, 2.0], q_min=[-0.5, -np.inf, -np.inf],
                            q_max=[3.0, np.inf, np.inf])
    data = {"sweep": {"experiment": "circle"}, "experiment": {"t_final": 0.1},
            "controllers": {"pd": {}}}
    _refused(lambda: sw.parse_sweep(data, arm=arm, source="s.toml"),
             "s.toml: experiment 'circle' cannot run on the sweep's 3-link arm ('planar arm'): "
             "q0: joint 1 starts at -0.927295 rad, below its limit q_min = -0.5 rad, inside the "
             "joint stop; expected a start within the arm's position limits")
    ok = data | {"experiment": {"t_final": 0.1, "q0": [0.0, 0.5, 0.5]}}
    assert len(sw.parse_sweep(ok, arm=arm).scenarios) == 1


def test_a_variation_whose_arm_overflows_names_the_variation():
    # said "link 1: inertia must be finite, got inf" (and numpy's overflow warning)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _refused(lambda: Variation(length_scale=1e200).plant(planarm.PlanarArm.seed()),
                 "variation (length_scale): the varied arm is not one float64 can hold: "
                 "link 1: inertia must be finite, got inf")


def test_summarize_a_database_whose_metric_column_holds_text(tmp_path):
    # a hand-edited database: was numpy's ValueError (the CLI's exit 1, "internal error")
    data = {"sweep": {"experiment": "setpoint", "metrics": ["rms_task"]},
            "experiment": {"t_final": 0.05}, "controllers": {"pd": {}}}
    db = str(tmp_path / "r.sqlite")
    sw.run_sweep(sw.parse_sweep(data), db)
    with sqlite3.connect(db) as con:
        con.execute("UPDATE scenarios SET rms_task = 'abc'")
    _refused(lambda: sw.summarize(db),
             "metrics: the database's column 'rms_task' holds values that are not numbers")


@pytest.mark.parametrize("law, gains", [
    ("pid", {"kp": 100.0, "integral_limit": math.inf}),   # inf: "no limit", its default
    ("cartesian", {"task": "pose", "kx": [[2000.0, 0, 0], [0, 2000.0, 0], [0, 0, 50.0]]}),
    ("smc", {"switching": "tanh", "ks": [50, 40, 30]}),
])
def test_gains_files_take_what_the_laws_take(tmp_path, law, gains):
    # inf, a choice other than switching and a matrix were refused by write_gains (after a
    # tuning had run) or by read_gains
    p = tmp_path / "g.toml"
    sw.write_gains(p, law, gains)
    back = sw.read_gains(p)
    assert back[0] == law and back[1] == {k: (np.asarray(v, float).tolist()
                                              if not isinstance(v, str) else v)
                                          for k, v in gains.items()}
    planarm.controllers.make(law, planarm.PlanarArm.seed(), **back[1])


@pytest.mark.parametrize("law, gains, msg", [
    ("pid", {"kp": math.nan}, "gains.kp: expected finite numbers, got nan"),
    ("pid", {"kp": math.inf}, "gains.kp: expected finite numbers, got inf"),
    ("pid", {"integral_limit": math.nan}, "gains.integral_limit: expected numbers or inf"),
    ("cartesian", {"task": "joint"}, "gains.task: expected one of 'position', 'pose', got "
                                     "'joint'"),
])
def test_write_gains_refuses_by_the_laws_spec(tmp_path, law, gains, msg):
    _refused(lambda: sw.write_gains(tmp_path / "g.toml", law, gains), msg)


def test_gear_grids_that_overflow_only_together_are_refused_when_read():
    # each value alone is a valid Variation; N^2 J_m of the largest two overflows: found
    # mid-run before (after chunks were written)
    data = {"sweep": {"experiment": "setpoint"}, "experiment": {"t_final": 0.05},
            "controllers": {"pd": {}},
            "parameters": {"gear_ratio": {"values": [1.0, 1e100]},
                           "rotor_inertia": {"values": [0.0, 1e200]}}}
    _refused(lambda: sw.parse_sweep(data, source="s.toml"),
             "s.toml: parameters: the largest values of gear_ratio, rotor_inertia: variation: "
             "rotor_inertia: expected values for which the armature N^2 J_m is finite")
    ok = data | {"parameters": {"gear_ratio": {"values": [1.0, 100.0]},
                                "rotor_inertia": {"values": [0.0, 1e-5]}}}
    assert len(sw.parse_sweep(ok).scenarios) == 4


def test_sampled_fields_that_overflow_only_together_are_refused_when_read(tmp_path):
    # each draw alone is a valid Variation; N^2 J_m of samples 2 and 6 overflows (not
    # sample 0's, the only one built when the file was read): found mid-run, after
    # chunks were written
    gear = {"distribution": "uniform", "low": 1.0, "high": 1.3e154}
    rotor = {"distribution": "lognormal", "median": 1.0, "sigma": 1.0}
    data = {"sweep": {"experiment": "setpoint", "samples": 20, "seed": 1},
            "experiment": {"t_final": 0.05}, "controllers": {"pd": {}},
            "parameters": {"gear_ratio": gear, "rotor_inertia": rotor}}
    _refused(lambda: sw.parse_sweep(data, source="s.toml"),
             "s.toml: parameters: sample 2: variation: rotor_inertia: expected values for "
             "which the armature N^2 J_m is finite")
    # a grid's largest value meets every sample (the grid and the samples are a product)
    mixed = data | {"parameters": {"gear_ratio": {"values": [1.0, 1.3e154]},
                                   "rotor_inertia": rotor}}
    with pytest.raises(ConfigError, match=r"^s\.toml: parameters: sample \d+ with the largest "
                                          r"values of gear_ratio: variation: rotor_inertia: "):
        sw.parse_sweep(mixed, source="s.toml")
    # draws whose products stay finite run
    ok = data | {"parameters": {"gear_ratio": gear | {"high": 1e150},
                                "rotor_inertia": rotor}}
    s = sw.parse_sweep(ok)
    assert sw.run_sweep(s, str(tmp_path / "ok.sqlite")).computed == 20


def test_checking_each_samples_gear_is_one_pass(monkeypatch):
    # each sample's gear products are computed together, not a Variation per sample
    # (100,000 samples took 20 s instead of 3)
    import planarm.uncertainty as unc

    built = []
    real = unc.Variation.__post_init__
    monkeypatch.setattr(unc.Variation, "__post_init__",
                        lambda self: (built.append(1), real(self))[1])
    data = {"sweep": {"experiment": "setpoint", "samples": 500, "seed": 1},
            "experiment": {"t_final": 0.05}, "controllers": {"pd": {}},
            "parameters": {"gear_ratio": {"distribution": "uniform", "low": 1.0, "high": 100.0},
                           "rotor_inertia": {"distribution": "uniform", "low": 0.0,
                                             "high": 1e-5}}}
    sw.parse_sweep(data)
    assert len(built) < 20, len(built)
