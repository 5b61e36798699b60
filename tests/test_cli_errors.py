"""The command line never shows a traceback: every subcommand, given a bad path, a bad
number and a bad file, exits with status 2 and ONE line ``planarm: error: ...``; an
unexpected exception is one line asking for a report (exit 1), the traceback only with
``--debug`` or ``PLANARM_DEBUG=1``; operating-system errors on output paths name the
path and the reason, before any work is done.

The table ``ROWS`` is checked against the parser: a new subcommand without its three
rows fails :func:`test_every_subcommand_has_a_bad_path_a_bad_number_and_a_bad_file`.
The rows run as the real command (``python -m planarm.cli``), a few at a time.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import errno
import importlib
import io
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from planarm import cli
from planarm.errors import ConfigError
from planarm.io import save_arm
from planarm.model import PlanarArm

CLI = [sys.executable, "-m", "planarm.cli"]
ENV = dict(os.environ, PYTHONWARNINGS="ignore", COLUMNS="200")
ENV.pop("PLANARM_DEBUG", None)
#: the first line of every error (argparse's own usage errors name the subcommand
#: after it: ``planarm: error: fk: argument Q: ...``)
ERROR_LINE = re.compile(r"^planarm: error: \S")

SWEEP = """
[sweep]
name = "tiny"
experiment = "setpoint"
seed = 1
samples = 1
metrics = ["rms_joint"]

[experiment]
t_final = 0.05

[controllers.pd]

[parameters.payload]
distribution = "uniform"
low = 0.0
high = 1.0
"""

TUNE = SWEEP + """
[tune]
controller = "pd"
objective = "rms_joint"
statistic = "max"
generations = 2
population = 4

[tune.gains]
kp = {low = 1.0, high = 400.0, scale = "log"}
"""

# A directory nobody can write in, even root: sysfs refuses new files. Elsewhere (not
# Linux) the rows that need it are skipped.
READONLY = "/sys" if sys.platform.startswith("linux") and os.path.isdir("/sys") else None


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli-errors")
    (d / "bad.toml").write_text("[[links]\nlength = 1\n", encoding="utf-8")
    (d / "deep.toml").write_text("a = " + "[" * 100_000 + "\n", encoding="utf-8")
    (d / "strlen.toml").write_text('[[links]]\nlength = "long"\nmass = 1.0\n', encoding="utf-8")
    (d / "table.csv").write_text("a,b\n1,2\n", encoding="utf-8")
    (d / "afile").write_text("not a directory\n", encoding="utf-8")
    (d / "sweep.toml").write_text(SWEEP, encoding="utf-8")
    (d / "tune.toml").write_text(TUNE, encoding="utf-8")
    save_arm(PlanarArm([1.0, 0.6], [2.0, 1.0]), d / "arm2.toml")
    # lab logs: one with an incomplete set of qd columns for the 2-link arm, one too short
    (d / "log.csv").write_text("t,q1,q2,qd1,tau1,tau2\n" + "".join(
        f"{0.001 * i},0,0,0,0,0\n" for i in range(300)), encoding="utf-8")
    # 210 samples: enough to identify from, until the default hold-out takes a quarter
    (d / "log210.csv").write_text("t,q1,q2,q3,tau1,tau2,tau3\n" + "".join(
        f"{0.001 * i},{0.001 * i},0,0,0,0,0\n" for i in range(210)), encoding="utf-8")
    # a 3-joint log, for the 2-link arm (its third joint's columns were dropped silently)
    (d / "log3.csv").write_text("t,q1,q2,q3,tau1,tau2,tau3\n" + "".join(
        f"{0.001 * i},0,0,0,0,0,0\n" for i in range(300)), encoding="utf-8")
    (d / "short.csv").write_text("t,q1,q2,q3,tau1,tau2,tau3\n" + "".join(
        f"{0.001 * i},{i},0,0,0,0,0\n" for i in range(3)), encoding="utf-8")
    # lengths near the largest float64: every product with them overflows
    (d / "huge.toml").write_text("[[links]]\nlength = 1e308\nmass = 1.0\ninertia = 1.0\n" * 2,
                                 encoding="utf-8")
    return {"d": str(d), "missing": str(d / "missing.toml"), "bad": str(d / "bad.toml"),
            "deep": str(d / "deep.toml"), "strlen": str(d / "strlen.toml"),
            "csv": str(d / "table.csv"), "afile": str(d / "afile"),
            "sweep": str(d / "sweep.toml"), "tune": str(d / "tune.toml"),
            "arm2": str(d / "arm2.toml"), "db": str(d / "tiny.sqlite"),
            "huge": str(d / "huge.toml"), "log": str(d / "log.csv"),
            "log3": str(d / "log3.csv"), "log210": str(d / "log210.csv"),
            "shortlog": str(d / "short.csv"),
            "ro": READONLY or "/nonexistent-readonly"}


#: rows whose numbers overflow float64: the library may refuse them (its message) or
#: return inf/NaN, which the command refuses (its message, tested exactly below); either
#: way one line and exit 2
OVERFLOW = ""

# (command, kind, argv after ``planarm``, a fragment the error line must hold)
ROWS = [
    # info
    ("info", "path", ["info", "--arm", "{missing}"], "{missing}: no such arm file"),
    ("info", "number", ["info", "--arm", "{strlen}"],
     "links[1].length: expected a number, got 'long'"),
    ("info", "file", ["info", "--arm", "{bad}"], "{bad}: invalid TOML: "),
    ("info", "file", ["info", "--arm", "{huge}"], OVERFLOW),
    ("info", "file", ["info", "--arm", "{deep}"], "{deep}: invalid TOML: arrays or inline"),
    # fk
    ("fk", "path", ["fk", "0", "0", "0", "--arm", "{d}"],
     "{d}: expected a TOML file, got a directory"),
    ("fk", "number", ["fk", "abc", "0", "0"], "argument Q: invalid float value: 'abc'"),
    ("fk", "number", ["fk", "1e400", "0", "0"], "Q: expected finite numbers"),
    ("fk", "file", ["fk", "0", "0", "0", "--arm", "{csv}"], "{csv}: invalid TOML: "),
    ("fk", "file", ["fk", "0", "0", "--arm", "{huge}"], OVERFLOW),
    # ik
    ("ik", "path", ["ik", "1", "0", "0", "--arm", "{afile}/arm.toml"],
     "{afile}/arm.toml: cannot read the arm file: "),
    ("ik", "number", ["ik", "1", "x", "0"], "argument y: invalid float value: 'x'"),
    ("ik", "number", ["ik", "nan", "0", "0"], "x: expected a finite number, got nan"),
    ("ik", "number", ["ik", "1", "0", "0", "--arm", "{arm2}", "--elbow", "up"],   # was ignored
     "--elbow up: chooses a branch of the 3-link arm's analytic solution; this arm has 2 "
     "links and is solved numerically (damped least squares)"),
    ("ik", "file", ["ik", "1", "0", "0", "--arm", "{strlen}"], "links[1].length"),
    # dynamics
    ("dynamics", "path", ["dynamics", "0", "0", "0", "--arm", "{missing}"], "no such arm file"),
    ("dynamics", "number", ["dynamics", "0", "0", "0", "--qd", "1e200", "0", "0"], OVERFLOW),
    ("dynamics", "file", ["dynamics", "0", "0", "--arm", "{huge}"], OVERFLOW),
    ("dynamics", "number", ["dynamics", "0", "0", "0", "--qd", "1", "2"],
     "--qd: expected 3 joint values"),
    ("dynamics", "file", ["dynamics", "0", "0", "--arm", "{bad}"], "{bad}: invalid TOML: "),
    # derive
    ("derive", "path", ["derive", "--arm", "{missing}"], "{missing}: no such arm file"),
    ("derive", "number", ["derive", "--links", "0"], "--links: expected an integer >= 1, got 0"),
    ("derive", "number", ["derive", "--links", "abc"], "argument --links: invalid int value"),
    ("derive", "number", ["derive", "--links", "9"],
     "--links 9: the command line derives at most 8 links"),
    ("derive", "number", ["derive", "--links", "1000000"],
     "--links 1000000: the command line derives at most 8 links"),
    ("derive", "file", ["derive", "--arm", "{csv}"], "{csv}: invalid TOML: "),
    # run
    ("run", "path", ["run", "setpoint", "-c", "pd", "--out", "/proc/x"],
     "--out /proc/x: cannot write in /proc: "),
    ("run", "path", ["run", "setpoint", "-c", "pd", "--out", "{afile}"],
     "--out {afile}: expected a directory, got a file"),
    ("run", "path", ["run", "setpoint", "-c", "pd", "--out", "{ro}/x"],
     "--out {ro}/x: cannot write in {ro}: "),
    ("run", "path", ["run", "setpoint", "-c", "pd", "--gains", "{missing}"],
     "{missing}: no such file"),
    ("run", "number", ["run", "setpoint", "-c", "smc", "--set", "eps=abc"],
     "eps: expected a number, got 'abc'"),
    ("run", "number", ["run", "setpoint", "-c", "pd", "--set", "qd0=[1,2]"],
     "qd0: expected shape (3,)"),
    ("run", "number", ["run", "setpoint", "-c", "pd", "--control-dt", "abc"],
     "argument --control-dt: invalid float value: 'abc'"),
    ("run", "number", ["run", "setpoint", "-c", "pd", "--engine", "bullet"],
     "argument --engine: invalid choice: 'bullet'"),
    ("run", "number", ["run", "setpoint", "-c", "pd", "--engine", "mujoco", "--method", "rk45"],
     "--engine mujoco: runs digital control on MuJoCo's RK4; expected --method rk4"),
    ("run", "file", ["run", "setpoint", "-c", "pd", "--gains", "{csv}"],
     "{csv}: invalid TOML: "),
    # reproduce
    ("reproduce", "path", ["reproduce", "--no-open", "--out", "{afile}"],
     "--out {afile}: expected a directory, got a file"),
    ("reproduce", "path", ["reproduce", "--no-open", "--out", "/proc/x"],
     "--out /proc/x: cannot write in /proc: "),
    ("reproduce", "path", ["reproduce", "--no-open", "--out", "{ro}/x"],
     "--out {ro}/x: cannot write in {ro}: "),
    ("reproduce", "number", ["reproduce", "--robustness", "-1"],
     "--robustness: expected a number of scenarios per controller from 0 to 250,000, got -1"),
    # was exit 1 ("internal error") once the study had started
    ("reproduce", "number", ["reproduce", "--robustness", "1000000000000000", "--no-open",
                             "--out", "{d}/rp"],
     "--robustness: expected a number of scenarios per controller from 0 to 250,000, got "
     "1000000000000000"),
    ("reproduce", "number", ["reproduce", "--robustness", "10", "--robustness-db", "{db}",
                             "--no-open", "--out", "{d}/rp"],
     "--robustness: not used with --robustness-db"),
    ("reproduce", "file", ["reproduce", "--no-open", "--robustness-db", "{csv}"],
     "{csv}: not a results database"),
    # validate
    ("validate", "path", ["validate", "--arm", "{missing}"], "{missing}: no such arm file"),
    ("validate", "number", ["validate", "--arm", "{strlen}"], "expected a number, got 'long'"),
    ("validate", "file", ["validate", "--arm", "{deep}"], "{deep}: invalid TOML: "),
    # sweep FILE and sweep summary DB
    ("sweep", "path", ["sweep", "{missing}"], "{missing}: no such file"),
    ("sweep", "path", ["sweep", "summary", "{d}/missing.sqlite"], "no such results database"),
    ("sweep", "path", ["sweep", "summary", "{db}", "--out", "/proc/x"],
     "--out /proc/x: cannot write in /proc: "),
    ("sweep", "path", ["sweep", "summary", "{db}", "--out", "{afile}"],
     "--out {afile}: expected a directory, got a file"),
    ("sweep", "path", ["sweep", "summary", "{db}", "--out", "{ro}/x"],
     "--out {ro}/x: cannot write in {ro}: "),
    ("sweep", "path", ["sweep", "{sweep}", "--db", "/proc/x.sqlite"],
     "--db /proc/x.sqlite: cannot write in /proc: "),
    ("sweep", "path", ["sweep", "{sweep}", "--db", "{ro}/x.sqlite"],
     "--db {ro}/x.sqlite: cannot write in {ro}: "),
    ("sweep", "path", ["sweep", "{sweep}", "--db", "{d}"],
     "--db {d}: expected a file, got a directory"),
    ("sweep", "number", ["sweep", "{sweep}", "--db", "{d}/n.sqlite", "--set", "t_final=abc"],
     "experiment.t_final: expected a number, got 'abc'"),
    ("sweep", "number", ["sweep", "{sweep}", "--db", "{d}/n.sqlite", "--samples", "0"],
     "--samples: expected an integer >= 1, got 0"),
    # said batch_size (the library's argument) and engine='dask'
    ("sweep", "number", ["sweep", "{sweep}", "--batch-size", "0"],
     "--batch-size: expected an integer >= 1, got 0"),
    ("sweep", "number", ["sweep", "{sweep}", "--scheduler", "tcp://127.0.0.1:1"],
     "--scheduler: only used with --engine dask"),
    ("tune", "number", ["tune", "{tune}", "--population", "1"],
     "--population: expected an integer >= 2, got 1"),

    ("sweep", "number", ["sweep", "{sweep}", "--db", "{d}/n.sqlite", "--engine", "dask",
                         "--scheduler", "not a url"],
     "--scheduler 'not a url': expected the address of a Dask scheduler"),
    ("sweep", "file", ["sweep", "{csv}"], "{csv}: invalid TOML: "),
    ("sweep", "file", ["sweep", "{deep}"], "{deep}: invalid TOML: arrays or inline"),
    ("sweep", "file", ["sweep", "summary", "{csv}"], "{csv}: not a results database"),
    # the arm of --arm that cannot run the experiment: the file is named (and no database)
    ("sweep", "file", ["sweep", "{sweep}", "--arm", "{arm2}", "--db", "{d}/unfit.sqlite"],
     "cannot run on the sweep's 2-link arm ('planar arm'): Setpoint: q_d: expected 2 joint "
     "values for this 2-link arm, got 3 (the arm of --arm {arm2})"),
    ("sweep", "number", ["sweep", "summary", "{db}", "--engine", "dask"],   # were ignored
     "--engine: not used by `sweep summary`"),
    ("sweep", "number", ["sweep", "summary", "{db}", "--arm", "{arm2}"],
     "--arm: not used by `sweep summary`"),
    ("run", "number", ["run", "setpoint", "-c", "pd", "--method", "rk4", "--set", "rtol=1e-3"],
     "rtol: only used with method='rk45' (adaptive steps); method='rk4' takes fixed steps"),
    # tune: the output path is checked before tuning
    ("tune", "path", ["tune", "{tune}", "--out", "/proc/x.toml"],
     "--out /proc/x.toml: cannot write in /proc: "),
    ("tune", "path", ["tune", "{tune}", "--out", "{d}"], "--out {d}: expected a file, got a "
     "directory"),
    ("tune", "path", ["tune", "{tune}", "--out", "{afile}/g.toml"],
     "--out {afile}/g.toml: {afile} is not a directory"),
    ("tune", "path", ["tune", "{tune}", "--out", "{ro}/g.toml"],
     "--out {ro}/g.toml: cannot write in {ro}: "),
    ("tune", "number", ["tune", "{tune}", "--set", "t_final=abc"],
     "t_final: expected a number, got 'abc'"),
    ("tune", "number", ["tune", "{tune}", "--generations", "-1"],
     "--generations: expected an integer >= 1, got -1"),
    ("tune", "file", ["tune", "{csv}"], "{csv}: invalid TOML: "),
    ("tune", "file", ["tune", "{tune}", "--arm", "{arm2}", "--out", "{d}/unfit.toml"],
     "cannot run on the sweep's 2-link arm ('planar arm'): Setpoint: q_d: expected 2 joint "
     "values for this 2-link arm, got 3 (the arm of --arm {arm2})"),
    # workspace
    ("workspace", "path", ["workspace", "--out", "{d}/nodir/map.png"],
     "--out {d}/nodir/map.png: no such directory {d}/nodir"),
    ("workspace", "path", ["workspace", "--out", "{ro}/map.png"],
     "--out {ro}/map.png: cannot write in {ro}: "),
    ("workspace", "number", ["workspace", "--phi", "nan"], "--phi: expected a finite number"),
    # were ignored (and --elbow reported in the JSON)
    ("workspace", "number", ["workspace", "--elbow", "up"],
     "--elbow up: chooses the analytic branch of a 3-link arm at a fixed --phi; give --phi"),
    ("workspace", "number", ["workspace", "--arm", "{arm2}", "--phi", "0", "--elbow", "up"],
     "--elbow up: chooses the analytic branch of a 3-link arm at a fixed --phi; this arm has "
     "2 links"),
    ("workspace", "number", ["workspace", "--deg"], "--deg: the unit of --phi; give --phi"),
    ("docs", "path", ["docs", "--arm", "{missing}", "--no-serve"],
     "--arm: not used by `planarm docs`"),
    ("workspace", "number", ["workspace", "--resolution", "1"], "--resolution: expected an "
     "integer >= 2"),
    ("workspace", "file", ["workspace", "--arm", "{bad}"], "{bad}: invalid TOML: "),
    # identify LOG.csv and excitation: output paths and options checked before the work
    ("identify", "path", ["identify", "{missing}"], "{missing}: no such log file"),
    ("identify", "path", ["identify", "{csv}", "--out", "/proc/x.toml"],
     "--out /proc/x.toml: cannot write in /proc: "),
    ("identify", "path", ["identify", "{csv}", "--plot", "{afile}/v.png"],
     "--plot {afile}/v.png: {afile} is not a directory"),
    ("identify", "number", ["identify", "{csv}", "--holdout", "2"],
     "--holdout: expected a fraction in [0, 0.9), got 2"),
    ("identify", "number", ["identify", "{csv}", "--cutoff", "abc"],
     "argument --cutoff: invalid float value: 'abc'"),
    ("identify", "number", ["identify", "{csv}", "--cutoff", "-3"],
     "--cutoff: expected a value > 0, got -3.0"),
    ("identify", "file", ["identify", "{csv}"],
     "{csv}: line 1: expected the columns t, q1..q3, tau1..tau3 (and optionally qd1..qd3) for "
     "this 3-link arm, missing t, q1, q2, q3, tau1, tau2, tau3"),
    ("identify", "file", ["identify", "{log}", "--arm", "{arm2}"],
     "{log}: line 1: expected all of qd1..qd2 or none, got qd1"),
    ("identify", "file", ["identify", "{log210}"],   # said "got 158" without why
     "{log210}: --holdout 0.25 keeps the last 52 of its 210 samples for validation and "
     "leaves 158 to identify from; expected at least 200"),
    ("identify", "file", ["identify", "{log3}", "--arm", "{arm2}"],
     "{log3}: line 1: the log has columns of more joints than this 2-link arm (q3, tau3); "
     "expected the arm the log was recorded on, with q1..q2, tau1..tau2"),
    ("identify", "file", ["identify", "{shortlog}", "--holdout", "0"],
     "{shortlog}: t: expected at least 200 samples for an identification, got 3"),
    ("excitation", "path", ["excitation", "--out", "/proc/x.csv"],
     "--out /proc/x.csv: cannot write in /proc: "),
    ("excitation", "path", ["excitation", "--out", "{d}"],
     "--out {d}: expected a file, got a directory"),
    ("excitation", "number", ["excitation", "--out", "{d}/x.csv", "--harmonics", "1"],
     "harmonics: expected an integer >= 2, got 1"),
    ("excitation", "number", ["excitation", "--out", "{d}/x.csv", "--qd-max", "1", "2"],
     "qd_max: expected a number or 3 numbers (one per joint), got shape (2,)"),
    ("excitation", "file", ["excitation", "--out", "{d}/x.csv", "--arm", "{bad}"],
     "{bad}: invalid TOML: "),
    ("docs", "path", ["docs", "--no-serve", "--out", "/proc/x"],
     "--out /proc/x: cannot write in /proc: "),
    ("docs", "number", ["docs", "--port", "99999999"],
     "--port: expected a port number in 1..65535, got 99999999"),
    ("docs", "file", ["docs", "--no-serve", "--out", "{afile}"],
     "--out {afile}: expected a directory, got a file"),
]


def _subcommands() -> set[str]:
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return set(sub.choices)


def test_every_subcommand_has_a_bad_path_a_bad_number_and_a_bad_file():
    have = {(c, k) for c, k, _, _ in ROWS}
    want = {(c, k) for c in _subcommands() for k in ("path", "number", "file")}
    assert want - have == set(), "subcommands without a row of that kind"
    assert {c for c, _ in have} <= _subcommands()


@pytest.fixture(scope="module")
def results(files):
    """Every row, run as the real command, two at a time (plus the database the
    ``sweep summary`` rows read, made first by a real sweep)."""
    made = subprocess.run([*CLI, "sweep", files["sweep"], "--db", files["db"],
                           "--no-progress"], capture_output=True, text=True, timeout=600,
                          env=ENV, cwd=files["d"])
    assert made.returncode == 0, made.stderr

    def run(row):
        argv = [a.format(**files) for a in row[2]]
        return subprocess.run([*CLI, *argv], capture_output=True, text=True, timeout=300,
                              env=ENV, cwd=files["d"])

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(range(len(ROWS)), pool.map(run, ROWS)))


@pytest.mark.parametrize("i", range(len(ROWS)),
                         ids=[f"{c}-{k}-{' '.join(a[1:])[:40]}" for c, k, a, _ in ROWS])
def test_bad_input_is_one_line_and_exit_2(results, files, i, refuses_files):
    command, kind, argv, fragment = ROWS[i]
    if "{ro}" in " ".join(argv) and (READONLY is None or not refuses_files(READONLY)):
        pytest.skip("no directory here that refuses new files")
    r = results[i]
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert ERROR_LINE.match(lines[0]), lines[0]
    assert fragment.format(**files) in lines[0]
    assert r.returncode == 2, r.stderr
    assert r.stdout == ""


def test_no_output_is_left_behind_by_the_refused_rows(results, files):
    """The path checks create nothing: no directory, no gains file, no probe file."""
    names = set(os.listdir(files["d"]))
    assert not any(n.startswith(".planarm-probe-") for n in names), names
    assert not {"n.sqlite", "pd-gains.toml", "nodir", "planarm-report", "x.csv"} & names, names
    assert not os.path.exists("/proc/x")


# -- the top-level catch: internal errors, --debug, PLANARM_DEBUG, Ctrl-C, OS errors --------
def _in_process(argv, monkeypatch, exc, debug_env=None):
    import planarm.design

    def boom(*a, **k):
        raise exc

    monkeypatch.setattr(planarm.design, "max_inertia", boom)
    if debug_env is None:
        monkeypatch.delenv("PLANARM_DEBUG", raising=False)
    else:
        monkeypatch.setenv("PLANARM_DEBUG", debug_env)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


def test_an_unexpected_exception_is_one_line_asking_for_a_report(monkeypatch):
    rc, out, err = _in_process(["info"], monkeypatch, ZeroDivisionError("float division"))
    assert (rc, out) == (1, "")
    assert err == ("planarm: error: internal error: ZeroDivisionError: float division "
                   "(please report this, with the command that caused it; rerun with "
                   "--debug for the traceback)\n")


@pytest.mark.parametrize("argv, env", [(["--debug", "info"], None), (["info", "--debug"], None),
                                       (["info"], "1")])
def test_debug_adds_the_traceback(monkeypatch, argv, env):
    rc, _, err = _in_process(argv, monkeypatch, ZeroDivisionError("float division"),
                             debug_env=env)
    assert rc == 1
    assert err.startswith("Traceback (most recent call last):")
    assert ", in boom\n" in err and "\nZeroDivisionError: float division\n" in err
    assert err.splitlines()[-1] == (
        "planarm: error: internal error: ZeroDivisionError: float division (please report "
        "this, with the command that caused it; and the traceback above)")


def test_planarm_debug_0_is_off(monkeypatch):
    rc, _, err = _in_process(["info"], monkeypatch, KeyError("x"), debug_env="0")
    assert rc == 1 and "Traceback" not in err and len(err.splitlines()) == 1


def test_debug_shows_the_traceback_of_a_planarm_error_too(monkeypatch):
    rc, _, err = _in_process(["--debug", "info"], monkeypatch, ConfigError("bad value"))
    assert rc == 2
    assert err.startswith("Traceback") and err.splitlines()[-1] == "planarm: error: bad value"


def test_a_message_over_several_lines_is_printed_on_one(monkeypatch):
    rc, _, err = _in_process(["info"], monkeypatch, ConfigError("first\n  second\n"))
    assert (rc, err) == (2, "planarm: error: first second\n")


def test_an_os_error_the_checks_could_not_foresee_is_one_line(monkeypatch):
    exc = OSError(errno.ENOSPC, "No space left on device", "/data/out/plot.png")
    rc, _, err = _in_process(["info"], monkeypatch, exc)
    assert (rc, err) == (2, "planarm: error: /data/out/plot.png: No space left on device\n")


def test_running_out_of_memory_is_one_line_and_exit_2(monkeypatch):
    exc = MemoryError("Unable to allocate 7.28 TiB for an array")
    rc, _, err = _in_process(["info"], monkeypatch, exc)
    assert (rc, err) == (2, "planarm: error: out of memory: Unable to allocate 7.28 TiB for "
                            "an array (ask for less: fewer samples, grid points or output "
                            "times)\n")


def test_ctrl_c_is_one_line_and_exit_130(monkeypatch):
    rc, out, err = _in_process(["info"], monkeypatch, KeyboardInterrupt())
    assert (rc, out, err) == (130, "", "planarm: interrupted\n")


_BOOM = ("import sys, planarm.design as d\n"
         "def boom(*a, **k):\n    raise ZeroDivisionError('from boom')\n"
         "d.max_inertia = boom\n"
         "from planarm.cli import main\nsys.exit(main(sys.argv[1:]))\n")


@pytest.mark.parametrize("argv, env, traceback", [
    (["info"], {}, False),
    (["--debug", "info"], {}, True),
    (["info"], {"PLANARM_DEBUG": "1"}, True),
])
def test_internal_error_in_a_real_process(argv, env, traceback):
    r = subprocess.run([sys.executable, "-c", _BOOM, *argv], capture_output=True, text=True,
                       timeout=120, env=ENV | env)
    assert r.returncode == 1
    last = r.stderr.splitlines()[-1]
    assert last.startswith("planarm: error: internal error: ZeroDivisionError: from boom "
                           "(please report this")
    assert ("Traceback" in r.stderr) is traceback
    if not traceback:
        assert len(r.stderr.splitlines()) == 1


def test_debug_after_the_command_keeps_working_with_a_good_command():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["fk", "0", "0", "0", "--debug"]) == 0
    assert out.getvalue().startswith("x = ")


def test_derive_takes_the_number_of_links_from_the_arm_file(files):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["derive", "--arm", files["arm2"], "--json"]) == 0
    import json

    d = json.loads(out.getvalue())
    assert d["links"] == 2 and len(d["M"]) == 2 and len(d["G"]) == 2
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert cli.main(["derive", "--arm", files["arm2"], "--links", "3"]) == 2
    assert err.getvalue() == f"planarm: error: --links 3: {files['arm2']} has 2 links\n"


# -- a result that is not finite is refused by the command itself --------------------------
@pytest.mark.parametrize("argv, module, func, message", [
    (["dynamics", "0", "0", "0", "--qd", "1", "0", "0"], "planarm.dynamics", "coriolis_vector",
     "planarm: error: dynamics: C(q, qd) qd is not finite at q = [0, 0, 0] rad, qd = "
     "[1, 0, 0] rad/s (got [nan, 0, inf]); the input overflows float64"),
    (["dynamics", "0", "0", "0"], "planarm.dynamics", "mass_matrix",
     "planarm: error: dynamics: M(q) is not finite at q = [0, 0, 0] rad, qd = [0, 0, 0] "
     "rad/s (got [nan, 0, 0, 0, 0, 0, 0, 0, inf]); the input overflows float64"),
    (["fk", "0", "0", "0"], "planarm.kinematics", "fk",
     "planarm: error: fk: the pose (x, y, phi) is not finite at q = [0, 0, 0] rad (got "
     "[nan, 0, inf]); the input overflows float64"),
    (["info"], "planarm.design", "max_inertia", None),
])
def test_a_non_finite_result_is_not_printed(monkeypatch, argv, module, func, message):
    mod = importlib.import_module(module)
    real = getattr(mod, func)
    bad = np.array([np.nan, 0.0, np.inf])

    def patched(*a, **k):
        out = real(*a, **k)
        if func == "max_inertia":
            return dataclasses.replace(out, m_max=bad)
        if func == "mass_matrix":
            return np.diag(bad)
        return tuple(bad) if func == "fk" else bad

    monkeypatch.setattr(mod, func, patched)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    assert (rc, out.getvalue()) == (2, "")
    if message is None:
        message = (f"planarm: error: info: M_ii max is not finite for "
                   f"{PlanarArm.seed().name} (got [nan, 0, inf]); the input overflows float64")
    assert err.getvalue() == message + "\n"


# -- numbers that must end in one line, not a hang ------------------------------------------
@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_a_huge_initial_velocity_ends_in_one_line(method):
    r = subprocess.run([*CLI, "run", "setpoint", "-c", "pd", "--method", method, "--set",
                        "qd0=[1e300,0,0]", "--set", "t_final=0.2"], capture_output=True,
                       text=True, timeout=600, env=ENV)
    errors = [ln for ln in r.stderr.splitlines() if not ln.startswith("planarm: compiling")]
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(errors) == 1 and errors[0].startswith("planarm: error: simulation failed: "), \
        r.stderr
    assert "joint 1" in errors[0]


def test_a_joint_that_never_settles_is_said_in_words_not_nan():
    # PD without gravity compensation leaves a steady-state error outside the 2 % band
    r = subprocess.run([*CLI, "run", "setpoint", "-c", "pd"], capture_output=True, text=True,
                       timeout=600, env=ENV)
    assert r.returncode == 0, r.stderr
    (line,) = [ln for ln in r.stdout.splitlines() if "settling time" in ln]
    assert line.endswith("[not settled, not settled, not settled]"), line
    assert "nan" not in r.stdout.lower()


def test_a_negative_number_in_any_form_is_a_value_not_an_option(capsys):
    # argparse alone takes -1e-3, -.5e1 and -inf for options ("unrecognized arguments")
    import json

    assert cli.main(["fk", "-1e-3", "-.5", "-2E-1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["q"] == [-0.001, -0.5, -0.2]
    assert cli.main(["fk", "-inf", "0", "0"]) == 2
    err = capsys.readouterr().err
    assert err == "planarm: error: Q: expected finite numbers, got [-inf, 0.0, 0.0]\n"
    assert cli.main(["fk", "-x", "0", "0"]) == 2   # an option still
    assert "unrecognized arguments: -x" in capsys.readouterr().err


def test_numpys_floating_point_warnings_do_not_add_lines_to_the_error():
    # LQR weights of 1e300 overflow in numpy on the way to the check that refuses them:
    # its RuntimeWarning came first on stderr, then the error line
    r = subprocess.run([sys.executable, "-m", "planarm.cli", "run", "setpoint", "-c", "lqr",
                        "--set", "wq=1e300", "--set", "t_final=0.1"], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 2
    lines = r.stderr.splitlines()
    lines = [line for line in lines if not line.startswith("planarm: compiling")]
    assert len(lines) == 1, lines
    assert lines[0].startswith("planarm: error: controller 'lqr' at q_r = [0.785398, 0.523599, "
                               "-0.523599]: (A, Q) is not detectable"), lines


def _path_arguments():
    """Every argument of every command whose metavar names a path (or an address)."""
    import argparse

    from planarm.cli._common import _PATHLIKE

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        for a in sp._actions:
            if _PATHLIKE.search(str(a.metavar or "")):
                yield name, a


def test_every_file_option_is_found_by_the_empty_path_check():
    # a path option without a path-like metavar would slip past the check below
    import argparse

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    found = {(n, a.dest) for n, a in _path_arguments()}
    for name, sp in sub.choices.items():
        for a in sp._actions:
            if a.type is not None or a.choices or not isinstance(a, argparse._StoreAction):
                continue   # numbers, choices, flags
            text = f"{a.dest} {a.help or ''}".lower()
            if any(w in text for w in ("file", "directory", "database", "path", " log")):
                assert (name, a.dest) in found, (name, a.dest, a.metavar)


@pytest.mark.parametrize("command,dest", [(n, a.dest) for n, a in _path_arguments()])
def test_an_empty_path_is_refused_not_taken_as_not_given(capsys, command, dest):
    # `--out ""` read as "no --out" (a run that wrote nothing, exit 0)
    parser = cli.build_parser()
    import argparse

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    action = next(a for a in sub.choices[command]._actions if a.dest == dest)
    argv = [command]
    if action.option_strings:
        argv += [action.option_strings[0], ""]
    else:
        before = [a for a in sub.choices[command]._actions
                  if not a.option_strings and a is not action]
        argv += ["x"] * sum(1 for a in before if sub.choices[command]._actions.index(a)
                            < sub.choices[command]._actions.index(action)) + [""]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    name = "/".join(action.option_strings) or action.metavar
    assert err.startswith(f"planarm: error: {command}: argument {name}: expected "), err
    assert err.endswith(", got an empty string\n") and err.count("\n") == 1


def test_derive_names_the_arm_file_when_it_has_too_many_links(tmp_path, capsys):
    # said "--links 9" where no --links was given
    save_arm(PlanarArm([1.0] * 9, [1.0] * 9), tmp_path / "nine.toml")
    assert cli.main(["derive", "--arm", str(tmp_path / "nine.toml")]) == 2
    assert capsys.readouterr().err.startswith(
        f"planarm: error: --arm {tmp_path / 'nine.toml'} (9 links): the command line derives "
        f"at most 8 links")
