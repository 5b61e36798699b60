"""Tests of ``planarm run``: the real command, in a subprocess.

Every experiment x controller combination the report ran is run from the CLI and
its JSON compared with the library's result for the same run; the options
(``--method rk4 --control-dt``, ``--set``, ``--out``, ``--list``) and the error
paths (exit status 2, one line on stderr starting with "planarm", no traceback).

The commands are started together (a few at a time) the first time a test needs
them, since each one spends most of its ~1 s loading the compiled kernels.
"""

from __future__ import annotations

import atexit
import json
import shutil
import subprocess
import tempfile
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm._json import strict
from planarm import experiments as E

EXE = Path(sys.executable).with_name("planarm")
if not EXE.exists():  # pragma: no cover - the venv of the brief
    EXE = Path("/work/main/.venv/bin/planarm")

OUT = tempfile.mkdtemp(prefix="planarm-test-cli-")
atexit.register(shutil.rmtree, OUT, ignore_errors=True)

REPORT_RUNS = ([("setpoint", c) for c in ("pd", "ctc", "impedance", "smc", "open", "gravity")]
               + [("hold", c) for c in ("open", "gravity")]
               + [("circle", c) for c in ("pd", "ctc", "impedance", "smc")])

BAD = [
    (["run", "nope", "--controller", "pd"], "unknown experiment 'nope'"),
    (["run", "setpoint", "--controller", "hinf"], "unknown controller 'hinf'"),
    (["run", "setpoint"], "--controller"),
    (["run"], "EXPERIMENT"),
    (["run", "setpoint", "-c", "pd", "--method", "euler"], "--method"),
    (["run", "setpoint", "-c", "pd", "--set", "kp"], "--set: expected key=value"),
    (["run", "setpoint", "-c", "pd", "--set", "kq=1"], "unknown parameter 'kq'"),
    (["run", "setpoint", "-c", "pd", "--set", "kp=-1"], "pd: kp: expected values >= 0.0"),
    (["run", "setpoint", "-c", "pd", "--set", "t_final=0.005"], "dt_out: expected t_final"),
    (["run", "setpoint", "-c", "pd", "--set", "q_d=abc"], "q_d"),
    (["run", "circle", "-c", "pd", "--set", "center=abc"], "center"),
    (["run", "circle", "-c", "pd", "--set", "radius=5"], "unreachable"),
    (["run", "setpoint", "-c", "pd", "--set", "torque_limit=abc"], "torque_limit"),
    (["run", "setpoint", "-c", "pd", "--method", "rk4", "--set", "substeps=abc"], "substeps"),
    (["run", "setpoint", "-c", "pd", "--set", "max_steps=abc"], "max_steps"),
    (["run", "setpoint", "-c", "pd", "--control-dt", "0.001"], "control_dt: only used with"),
    (["run", "setpoint", "-c", "pd", "--method", "rk4", "--control-dt", "0.003"],
     "control_dt: expected dt_out"),
]

GOOD = ([["run", e, "--controller", c, "--json"] for e, c in REPORT_RUNS]
        + [["run", "setpoint", "--controller", "pd", "--json", "--method", "rk4",
            "--control-dt", "0.001"],
           ["run", "circle", "--controller", "ctc", "--json", "--method", "rk4"],
           ["run", "setpoint", "--controller", "pd", "--json", "--set", "kp=100,50,10",
            "--set", "t_final=2"],
           ["run", "setpoint", "--controller", "ctc", "--json", "--set", "kp=[30, 20, 10]",
            "--set", "kv=12"],
           ["run", "circle", "--controller", "smc", "--json", "--set", "t_final=2",
            "--set", "ks=5", "--set", "radius=0.3"],
           ["run", "--list"], ["run", "--list", "--json"],
           ["run", "setpoint", "--controller", "ctc", "--json", "--out", f"{OUT}/run1"],
           ["run", "hold", "--controller", "gravity", "--out", f"{OUT}/run2"]])

_cache: dict[tuple, subprocess.CompletedProcess] = {}


def _run(args):
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=600)


def cli(args):
    """The finished command (started in parallel with all the others on first use)."""
    key = tuple(args)
    if key not in _cache:
        todo = [a for a in GOOD + [b[0] for b in BAD] if tuple(a) not in _cache]
        if key not in map(tuple, todo):
            todo.append(list(args))
        with ThreadPoolExecutor(max_workers=4) as pool:
            for a, p in zip(todo, pool.map(_run, todo)):
                _cache[tuple(a)] = p
    return _cache[key]


def ok_json(args):
    p = cli(args)
    assert p.returncode == 0, p.stderr
    assert p.stderr == "" or "Traceback" not in p.stderr
    return json.loads(p.stdout)


KEYS = ("rms_joint", "rms_task", "max_joint", "effort", "peak_torque", "chattering")


def same_metrics(data, res):
    m = res.metrics().to_dict()
    for k in KEYS:
        np.testing.assert_allclose(data[k], m[k], rtol=1e-12, atol=0, err_msg=k)


@pytest.mark.parametrize("exp_name,cname", REPORT_RUNS, ids=[f"{e}-{c}" for e, c in REPORT_RUNS])
def test_report_combination_from_the_cli_equals_the_library(exp_name, cname):
    data = ok_json(["run", exp_name, "--controller", cname, "--json"])
    assert data["experiment"] == exp_name and data["controller"] == cname
    for k in KEYS:
        assert k in data, k
    assert len(data["rms_joint"]) == 3 and len(data["max_joint"]) == 3
    assert len(data["peak_torque"]) == 3
    assert isinstance(data["rms_task"], float) and isinstance(data["effort"], float)
    exp = E.get(exp_name)
    res = exp.run(cname)
    same_metrics(data, res)
    assert data["t_final"] == exp.t_final
    assert data["params"] == json.loads(json.dumps(res.controller))
    assert data["method"]["method"] == "rk45"


def test_rk4_with_control_dt():
    data = ok_json(["run", "setpoint", "--controller", "pd", "--json", "--method", "rk4",
                    "--control-dt", "0.001"])
    assert data["method"]["method"] == "rk4" and data["method"]["control_dt"] == 0.001
    same_metrics(data, E.get("setpoint").run("pd", method="rk4", control_dt=1e-3))
    # rk4 without --control-dt uses 1 ms
    data2 = ok_json(["run", "circle", "--controller", "ctc", "--json", "--method", "rk4"])
    assert data2["method"]["control_dt"] == 0.001
    same_metrics(data2, E.get("circle").run("ctc", method="rk4", control_dt=1e-3))
    # and it is not the rk45 run
    assert data["rms_joint"] != E.get("setpoint").run("pd").metrics().rms_joint


def test_set_gains_and_experiment_parameters():
    data = ok_json(["run", "setpoint", "--controller", "pd", "--json", "--set", "kp=100,50,10",
                    "--set", "t_final=2"])
    assert data["t_final"] == 2 and data["params"]["kp"] == [100.0, 50.0, 10.0]
    ctrl = planarm.controllers.make("pd", planarm.PlanarArm.seed(), kp=[100.0, 50.0, 10.0])
    assert data["params"]["kd"] == pytest.approx(ctrl.kd.tolist(), rel=1e-15)
    same_metrics(data, E.get("setpoint").replace(t_final=2.0).run(ctrl))

    data = ok_json(["run", "setpoint", "--controller", "ctc", "--json", "--set",
                    "kp=[30, 20, 10]", "--set", "kv=12"])
    # kv, the old name of computed torque's kd, is still accepted
    assert data["params"]["kp"] == [30.0, 20.0, 10.0] and data["params"]["kd"] == 12.0
    same_metrics(data, E.get("setpoint").run("ctc", gains={"kp": [30, 20, 10], "kd": 12}))

    data = ok_json(["run", "circle", "--controller", "smc", "--json", "--set", "t_final=2",
                    "--set", "ks=5", "--set", "radius=0.3"])
    assert data["reference"]["radius"] == 0.3 and data["params"]["ks"] == 5.0
    same_metrics(data, E.get("circle").replace(t_final=2, radius=0.3).run("smc",
                                                                           gains={"ks": 5}))


def test_out_writes_the_four_files():
    out = Path(OUT) / "run1"
    data = ok_json(["run", "setpoint", "--controller", "ctc", "--json", "--out", str(out)])
    assert sorted(f.name for f in out.iterdir()) == ["metrics.json", "plot.png",
                                                     "timeseries.csv", "timeseries.npz"]
    res = E.get("setpoint").run("ctc")
    same_metrics(data, res)
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "q1", "q2", "q3"] and "tau3" in header and "y_ref" in header
    csv = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert csv.shape == (501, len(header))
    np.testing.assert_allclose(csv[:, header.index("q2")], res.q[:, 1], rtol=1e-9, atol=1e-12)
    with np.load(out / "timeseries.npz") as z:
        assert {"t", "q", "qd", "tau", "q_ref", "qd_ref", "x", "x_ref", "z", "meta"} <= set(z.files)
        np.testing.assert_allclose(z["tau"], res.tau, rtol=1e-12)
    assert json.loads((out / "metrics.json").read_text()) == data
    png = (out / "plot.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    # the plain text output says where it wrote
    out2 = Path(OUT) / "run2"
    p2 = cli(["run", "hold", "--controller", "gravity", "--out", str(out2)])
    assert p2.returncode == 0, p2.stderr
    assert "hold / gravity" in p2.stdout and "RMS joint error" in p2.stdout
    assert f"wrote {out2}/timeseries.csv" in p2.stdout
    assert (out2 / "plot.png").exists() and (out2 / "timeseries.npz").exists()


def test_list_plain_and_json():
    p = cli(["run", "--list"])
    assert p.returncode == 0, p.stderr
    text = p.stdout
    assert text.startswith("experiments:") and "controllers:" in text
    for name in E.EXPERIMENTS:
        assert f"  {name} " in text
    for name in planarm.controllers.CONTROLLERS:
        assert f"  {name} " in text
    assert ("simulator (--set): dt_out, rtol, atol, substeps, torque_limit, max_steps, "
            "max_output_bytes") in text
    data = ok_json(["run", "--list", "--json"])
    assert set(data) >= {"experiments", "controllers", "simulator"}
    assert set(data["experiments"]) == set(E.EXPERIMENTS)
    assert set(data["controllers"]) == set(planarm.controllers.CONTROLLERS)
    sp = data["experiments"]["setpoint"]
    assert sp["parameters"]["t_final"] == 5.0
    assert sp["parameters"]["q0"] == [0.1, 0.1, -0.1]
    assert set(sp["report_controllers"]) >= {"pd", "ctc", "impedance", "smc"}
    assert data["experiments"]["circle"]["parameters"]["radius"] == 0.5
    # the controllers are their specs: gains, units, defaults and design rules
    for name, cls in planarm.controllers.CONTROLLERS.items():
        row = data["controllers"][name]
        assert row["parameters"] == strict(planarm.controllers.parameters(name))  # inf: null
        assert [(g["name"], g["unit"], g["default"]) for g in row["gains"]] == [
            (g.name, g.unit, g.default_text()) for g in cls.spec.gains]
        assert row["formula"] == cls.spec.formula
        assert f"  {name:<10} {cls.__name__:<24} {cls.spec.formula}" in text
    assert data["controllers"]["smc"]["parameters"]["ks"] == "Table 8's [50, 40, 30] (3 links)"
    assert "ks [rad/s^2] = Table 8's [50, 40, 30] (3 links)" in text
    assert data["controllers"]["ctc"]["class"] == "ComputedTorque"


@pytest.mark.parametrize("args,fragment", BAD, ids=[" ".join(a[1:]) or "run" for a, _ in BAD])
def test_bad_input_exits_2_with_one_line(args, fragment):
    p = cli(args)
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("planarm"), lines[0]
    assert "error" in lines[0]
    assert fragment in lines[0], lines[0]
    assert p.stdout == ""


@pytest.mark.parametrize("args", [["run", "setpoint", "--controller", "pd", "--json"],
                                  ["run", "--list", "--json"]])
def test_json_is_strict(args):
    """RFC 8259: no NaN or Infinity tokens (a settling time never reached is null)."""
    p = cli(args)
    assert p.returncode == 0, p.stderr
    json.loads(p.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))
    assert "NaN" not in p.stdout and "Infinity" not in p.stdout
