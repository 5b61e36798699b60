"""Tests of the ``planarm`` command line, run as the real executable in subprocesses.

Each invocation starts a fresh interpreter (about a second, mostly importing numba),
so every command of ``COMMANDS`` is launched once, concurrently, by the
module-scoped ``runs`` fixture; further cases in ``IN_PROCESS`` go through
``planarm.cli.main`` in this process. The tests then check the recorded results
against the library API.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import subprocess
import sys
import traceback
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm import PlanarArm, cli, design
from planarm.io import load_arm, save_arm
from planarm.validation import section3

_SCRIPT = Path(sys.executable).with_name("planarm")
BASE = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "planarm.cli"]
SEED = PlanarArm.seed()

ARM2_TOML = """\
name = "two-link test arm"
gravity = 9.81

[[links]]
length = 1.0
mass = 2.0

[[links]]
length = 0.6
mass = 1.0
com = 0.2
"""
ARM3 = PlanarArm([0.9, 0.7, 0.4], [1.5, 1.0, 0.5], com=[0.3, 0.35, 0.1],
                 inertia=[0.1, 0.05, 0.01], gravity=3.7, name="mars arm")
Q2 = (0.3, 0.4)  # the ik target of the 2-link arm is its FK at Q2

COMMANDS = {
    # name: argv after ``planarm`` ({arm2}, {arm3}, {missing}, {negmass} ... are files)
    "info": ["info"],
    "info_json": ["info", "--json"],
    "fk": ["fk", "30", "45", "-15", "--deg"],
    "fk_json": ["fk", "30", "45", "-15", "--deg", "--json"],
    "ik": ["ik", "1.5", "0.0", "0", "--elbow", "up"],
    "ik_json": ["ik", "1.5", "0.0", "0", "--elbow", "up", "--json"],
    "dynamics": ["dynamics", "0.2", "0.3", "-0.1", "--qd", "1", "0", "0"],
    "dynamics_json": ["dynamics", "0.2", "0.3", "-0.1", "--qd", "1", "0", "0", "--json"],
    "validate": ["validate"],
    "validate_json": ["validate", "--json"],
    "arm2_info_json": ["info", "--arm", "{arm2}", "--json"],
    "arm2_fk": ["fk", "0.3", "0.4", "--arm", "{arm2}"],
    "arm2_ik_json": ["ik", "{x2}", "{y2}", "{phi2}", "--arm", "{arm2}", "--json"],
    "arm3_dynamics_json": ["dynamics", "0.5", "-0.5", "1.0", "--qd", "0.1", "0.2", "0.3",
                           "--arm", "{arm3}", "--json"],
    # bad input
    "err_fk_count": ["fk", "1", "2"],
    "err_ik_unreachable": ["ik", "10", "0", "0"],
    "err_arm_missing": ["info", "--arm", "{missing}"],
    "err_arm_negmass": ["dynamics", "0", "0", "0", "--arm", "{negmass}"],
    "err_unknown_option": ["fk", "1", "2", "3", "--bogus"],
    "err_non_numeric": ["fk", "a", "0", "0"],
}

# More cases, run in-process through planarm.cli.main (same code path after start-up,
# without paying an interpreter start each).
IN_PROCESS = {
    "fk_rad_json": ["fk", "0.1", "0.2", "0.3", "--json"],
    "ik_deg_json": ["ik", "1.5", "0.5", "30", "--deg", "--json"],
    "dynamics_deg_json": ["dynamics", "10", "20", "30", "--deg", "--json"],
    "arm3_validate_json": ["validate", "--arm", "{arm3}", "--json"],
    "err_dyn_qd_count": ["dynamics", "0", "0", "0", "--qd", "1", "2"],
    "err_arm2_fk_count": ["fk", "0.1", "0.2", "0.3", "--arm", "{arm2}"],
    "err_ik_numeric_unreachable": ["ik", "10", "0", "0", "--arm", "{arm2}"],
    "err_arm_badtoml": ["fk", "0", "0", "0", "--arm", "{badtoml}"],
    "err_nan_angle": ["fk", "nan", "0", "0"],
    "err_elbow": ["ik", "1", "1", "0", "--elbow", "sideways"],
    "err_validate_two_links": ["validate", "--arm", "{arm2}"],
    "err_unknown_command": ["frobnicate"],
    "err_arm_not_a_directory": ["info", "--arm", "{notdir}"],
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    arm2 = d / "arm2.toml"
    arm2.write_text(ARM2_TOML, encoding="utf-8")
    arm3 = d / "arm3.toml"
    save_arm(ARM3, arm3)
    bad = d / "bad.toml"
    bad.write_text("[[links]\nlength = 1\n", encoding="utf-8")
    neg = d / "neg.toml"
    neg.write_text(ARM2_TOML.replace("mass = 1.0", "mass = -1.0"), encoding="utf-8")
    afile = d / "afile"
    afile.write_text("", encoding="utf-8")
    x2, y2, phi2 = planarm.fk(load_arm(arm2), np.array(Q2))
    return {"notdir": str(afile / "arm.toml"), "arm2": str(arm2), "arm3": str(arm3),
            "missing": str(d / "missing.toml"),
            "badtoml": str(bad), "negmass": str(neg),
            "x2": repr(float(x2)), "y2": repr(float(y2)), "phi2": repr(float(phi2))}


@pytest.fixture(scope="module")
def runs(files):
    env = dict(os.environ, PYTHONWARNINGS="ignore", COLUMNS="200")

    def run(argv):
        argv = [a.format(**files) for a in argv]
        return subprocess.run(BASE + argv, capture_output=True, text=True, timeout=120, env=env)

    with ThreadPoolExecutor(max_workers=(os.cpu_count() or 2) + 1) as pool:
        results = dict(zip(COMMANDS, pool.map(run, COMMANDS.values())))
    results.update(_run_in_process(files))
    return results


def _run_in_process(files):
    out = {}
    for name, argv in IN_PROCESS.items():
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                rc = cli.main([a.format(**files) for a in argv])
            except BaseException as exc:  # noqa: BLE001 - recorded, asserted on below
                rc = f"raised {exc!r}"
                traceback.print_exc(file=stderr)
        out[name] = subprocess.CompletedProcess(argv, rc, stdout.getvalue(), stderr.getvalue())
    return out


def ok(runs, name):
    r = runs[name]
    assert r.returncode == 0, f"{name}: exit {r.returncode}, stderr:\n{r.stderr}"
    assert "Traceback" not in r.stderr
    return r.stdout


def ok_json(runs, name):
    out = ok(runs, name)
    assert out.count("\n") == 1, "--json prints exactly one line"
    return json.loads(out)


def usage_error(runs, name):
    """Exit 2, nothing on stdout, one line ``planarm[ cmd]: error: ...`` on stderr."""
    r = runs[name]
    assert r.returncode == 2, f"{name}: exit {r.returncode}\nstdout:{r.stdout}\nstderr:{r.stderr}"
    assert "Traceback" not in r.stderr
    assert r.stdout == ""
    lines = r.stderr.rstrip("\n").split("\n")
    assert len(lines) == 1, f"{name}: expected a single line on stderr, got:\n{r.stderr}"
    assert re.match(r"^planarm( [a-z]+)?: error: \S", lines[0]), lines[0]
    return lines[0]


def _floats(text, label):
    m = re.search(rf"{label} = (-?[0-9.]+(?:e[-+]?\d+)?)", text)
    assert m, f"no '{label} = ' in {text!r}"
    return float(m.group(1))


# -- info --------------------------------------------------------------------------------


def test_info_text(runs):
    out = ok(runs, "info")
    assert out.startswith("report RRR arm: 3 revolute links in the XY plane, gravity 9.81 m/s^2 "
                          "along -y, reach 2.8 m\n")
    rows = [line.split() for line in out.splitlines()[2:5]]
    mx = design.max_inertia(SEED)
    for k, row in enumerate(rows):
        assert int(row[0]) == k + 1
        np.testing.assert_allclose([float(v) for v in row[1:]],
                                   [SEED.lengths[k], SEED.masses[k], SEED.com[k],
                                    SEED.inertia[k], mx.m_max[k]], rtol=1e-5)


def test_info_json(runs):
    data = ok_json(runs, "info_json")
    assert data["n"] == 3 and data["reach"] == 2.8
    assert data["name"] == SEED.name and data["gravity"] == 9.81
    assert data["links"] == SEED.to_dict()["links"]
    mx = design.max_inertia(SEED)
    np.testing.assert_allclose(data["m_ii_max"], mx.m_max, rtol=1e-15)
    np.testing.assert_allclose(data["q_at_max"], mx.q_at_max, rtol=1e-15)


# -- fk ------------------------------------------------------------------------------------


def test_fk_text(runs):
    out = ok(runs, "fk")
    x, y, phi = planarm.fk(SEED, np.deg2rad([30.0, 45.0, -15.0]))
    assert _floats(out, "x") == pytest.approx(x, abs=1e-6)
    assert _floats(out, "y") == pytest.approx(y, abs=1e-6)
    assert _floats(out, "phi") == pytest.approx(60.0, abs=1e-6)
    assert "phi = 60.000000 deg" in out


def test_fk_prints_a_huge_angle_in_exponent_form(capsys):
    # phi = 1e308 rad was printed with .6f: 309 digits
    from planarm import cli

    assert cli.main(["fk", "1e308", "0", "0"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == "phi = 1.000000e+308 rad"
    assert max(len(line) for line in out.splitlines()) < 40


def test_fk_json_degrees(runs):
    data = ok_json(runs, "fk_json")
    q = np.deg2rad([30.0, 45.0, -15.0])
    x, y, phi = planarm.fk(SEED, q)
    assert data["unit"] == "deg"
    np.testing.assert_allclose(data["q"], [30.0, 45.0, -15.0], rtol=1e-15)
    assert data["x"] == pytest.approx(x, abs=1e-15) and data["y"] == pytest.approx(y, abs=1e-15)
    assert data["phi"] == pytest.approx(np.rad2deg(phi), abs=1e-12)
    np.testing.assert_allclose(data["joints"], planarm.joint_positions(SEED, q), atol=1e-15)


def test_fk_json_radians(runs):
    data = ok_json(runs, "fk_rad_json")
    q = np.array([0.1, 0.2, 0.3])
    assert data["unit"] == "rad" and data["q"] == q.tolist()
    np.testing.assert_allclose([data["x"], data["y"], data["phi"]], planarm.fk(SEED, q),
                               atol=1e-15)


# -- ik ------------------------------------------------------------------------------------


def test_ik_text(runs):
    out = ok(runs, "ik")
    q = planarm.ik(SEED, 1.5, 0.0, 0.0, elbow="up")
    for k in range(3):
        assert _floats(out, f"q{k + 1}") == pytest.approx(q[k], abs=1e-6)
    assert "(analytic, elbow up; FK position error" in out


def test_ik_json(runs):
    data = ok_json(runs, "ik_json")
    q = planarm.ik(SEED, 1.5, 0.0, 0.0, elbow="up")
    np.testing.assert_allclose(data["q"], q, atol=1e-15)
    assert data["q"][1] <= 0
    assert data["unit"] == "rad" and data["method"] == "analytic, elbow up"
    assert 0 <= data["position_error"] < 1e-12


def test_ik_json_degrees_default_elbow_down(runs):
    data = ok_json(runs, "ik_deg_json")
    q = planarm.ik(SEED, 1.5, 0.5, np.deg2rad(30.0), elbow="down")
    np.testing.assert_allclose(data["q"], np.rad2deg(q), atol=1e-12)
    assert data["q"][1] >= 0 and data["unit"] == "deg"
    assert data["method"] == "analytic, elbow down"


# -- dynamics --------------------------------------------------------------------------------


def test_dynamics_text(runs):
    out = ok(runs, "dynamics")
    q, qd = np.array([0.2, 0.3, -0.1]), np.array([1.0, 0.0, 0.0])
    lines = out.splitlines()
    assert lines[0] == "q = [0.2, 0.3, -0.1] rad, qd = [1, 0, 0] rad/s"
    assert lines[1] == "M(q) [kg m^2] ="
    M = np.array([[float(v) for v in line.split()] for line in lines[2:5]])
    np.testing.assert_allclose(M, planarm.mass_matrix(SEED, q), rtol=1e-5)
    cqd = [float(v) for v in re.search(r"C\(q, qd\) qd \[N m\] = \[(.*)\]", out).group(1)
           .split(",")]
    np.testing.assert_allclose(cqd, planarm.coriolis_vector(SEED, q, qd), rtol=1e-5)
    g = [float(v) for v in re.search(r"G\(q\) \[N m\] = \[(.*)\]", out).group(1).split(",")]
    np.testing.assert_allclose(g, planarm.gravity_vector(SEED, q), rtol=1e-5)


def test_dynamics_json(runs):
    data = ok_json(runs, "dynamics_json")
    q, qd = np.array([0.2, 0.3, -0.1]), np.array([1.0, 0.0, 0.0])
    assert data["q"] == q.tolist() and data["qd"] == qd.tolist()
    np.testing.assert_allclose(data["M"], planarm.mass_matrix(SEED, q), rtol=1e-15)
    np.testing.assert_allclose(data["C_qd"], planarm.coriolis_vector(SEED, q, qd), rtol=1e-15)
    np.testing.assert_allclose(data["G"], planarm.gravity_vector(SEED, q), rtol=1e-15)


def test_dynamics_json_degrees_without_qd(runs):
    data = ok_json(runs, "dynamics_deg_json")
    q = np.deg2rad([10.0, 20.0, 30.0])
    np.testing.assert_allclose(data["q"], q, rtol=1e-15)  # reported in rad
    assert data["qd"] == [0.0, 0.0, 0.0] and data["C_qd"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(data["G"], planarm.gravity_vector(SEED, q), rtol=1e-15)


# -- validate ----------------------------------------------------------------------------------


def test_validate_text(runs):
    out = ok(runs, "validate")
    assert out == section3().text() + "\n"
    assert "planarm: x = 1.5248 m, y = 2.1587 m, phi = 60.0000 deg" in out
    assert "report:  x = 1.375 m, y = 1.899 m, phi = 60.0 deg" in out


def test_validate_json(runs):
    data = ok_json(runs, "validate_json")
    assert data == json.loads(json.dumps(section3().to_dict()))
    np.testing.assert_allclose(data["dynamics"]["M"],
                               planarm.mass_matrix(SEED, np.deg2rad([14.0, 14.0, -9.0])))


# -- --arm FILE ----------------------------------------------------------------------------------


def test_arm_file_info(runs, files):
    data = ok_json(runs, "arm2_info_json")
    arm = load_arm(files["arm2"])
    assert data["n"] == 2 and data["name"] == "two-link test arm" and data["reach"] == 1.6
    assert data["links"] == arm.to_dict()["links"]
    assert data["links"][1]["com"] == 0.2
    np.testing.assert_allclose(data["m_ii_max"], design.max_inertia(arm).m_max, rtol=1e-15)


def test_arm_file_fk(runs, files):
    out = ok(runs, "arm2_fk")
    x, y, phi = planarm.fk(load_arm(files["arm2"]), np.array(Q2))
    assert _floats(out, "x") == pytest.approx(x, abs=1e-6)
    assert _floats(out, "y") == pytest.approx(y, abs=1e-6)
    assert _floats(out, "phi") == pytest.approx(phi, abs=1e-6)


def test_arm_file_ik_uses_numeric_ik(runs, files):
    data = ok_json(runs, "arm2_ik_json")
    assert data["method"] == "damped least squares"
    arm = load_arm(files["arm2"])
    p = planarm.fk(arm, np.array(data["q"]))
    np.testing.assert_allclose(p[:2], [float(files["x2"]), float(files["y2"])], atol=1e-10)
    assert data["position_error"] < 1e-10


def test_arm_file_dynamics(runs, files):
    data = ok_json(runs, "arm3_dynamics_json")
    arm = load_arm(files["arm3"])
    assert arm == ARM3
    q, qd = np.array([0.5, -0.5, 1.0]), np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(data["M"], planarm.mass_matrix(ARM3, q), rtol=1e-15)
    np.testing.assert_allclose(data["C_qd"], planarm.coriolis_vector(ARM3, q, qd), rtol=1e-15)
    np.testing.assert_allclose(data["G"], planarm.gravity_vector(ARM3, q), rtol=1e-15)


def test_arm_file_validate(runs):
    data = ok_json(runs, "arm3_validate_json")
    assert data == json.loads(json.dumps(section3(ARM3).to_dict()))


# -- bad input: exit 2, one line on stderr, no traceback -------------------------------------


def test_wrong_number_of_angles(runs):
    assert usage_error(runs, "err_fk_count") == (
        "planarm: error: Q: expected 3 joint values for this 3-link arm, got 2")
    assert usage_error(runs, "err_dyn_qd_count") == (
        "planarm: error: --qd: expected 3 joint values for this 3-link arm, got 2")
    assert usage_error(runs, "err_arm2_fk_count") == (
        "planarm: error: Q: expected 2 joint values for this 2-link arm, got 3")


def test_unreachable_ik_target(runs):
    line = usage_error(runs, "err_ik_unreachable")
    assert line == ("planarm: error: target unreachable: the wrist centre (9.2, 0) is 9.2 m "
                    "from the base, outside the reachable annulus [0, 2] m of links 1-2")
    line = usage_error(runs, "err_ik_numeric_unreachable")
    assert line.startswith("planarm: error: ik_numeric: did not converge")
    assert "the target may be unreachable" in line


def test_bad_arm_files(runs, files):
    assert usage_error(runs, "err_arm_missing") == (
        f"planarm: error: {files['missing']}: no such arm file")
    assert usage_error(runs, "err_arm_badtoml").startswith(
        f"planarm: error: {files['badtoml']}: invalid TOML: ")
    line = usage_error(runs, "err_arm_not_a_directory")
    assert line.startswith(f"planarm: error: {files['notdir']}: ")
    assert usage_error(runs, "err_arm_negmass") == (
        f"planarm: error: {files['negmass']}: links[2].mass: mass must be > 0 kg, got -1.0")


def test_unknown_option(runs):
    assert usage_error(runs, "err_unknown_option") == (
        "planarm: error: unrecognized arguments: --bogus")


def test_unknown_command(runs):
    line = usage_error(runs, "err_unknown_command")
    assert "invalid choice: 'frobnicate'" in line


def test_non_numeric_and_non_finite_angles(runs):
    assert usage_error(runs, "err_non_numeric") == (
        "planarm: error: fk: argument Q: invalid float value: 'a'")
    line = usage_error(runs, "err_nan_angle")
    assert line.startswith("planarm: error: Q: expected finite numbers")


def test_bad_choice(runs):
    line = usage_error(runs, "err_elbow")
    assert line.startswith("planarm: error: ik: argument --elbow: invalid choice: 'sideways'")


def test_validate_needs_three_links(runs):
    assert usage_error(runs, "err_validate_two_links") == (
        "planarm: error: validate: the report's checks are for 3 links, this arm has 2")
