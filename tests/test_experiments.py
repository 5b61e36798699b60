"""Tests of planarm.experiments.

The parameters are compared with the report's own text (Tables 3 and 4 and
section 4.1.3, parsed from the report file, skipped when it is absent); the PD
set point's steady-state error with the equilibrium ``K_p (q_d - q) = G(q)``
solved here by ``scipy.optimize.fsolve``; holding with and without gravity
compensation with what the physics requires (no motion, and motion).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import fsolve

import planarm
from planarm import ConfigError, PlanarArm
from planarm import experiments as E
from planarm import reference as ref

PI = np.pi
SEED = PlanarArm.seed()
REPORT = Path("/work/shared/seed/000_4f15128531e1f8c4.txt")


# -- the report's text ----------------------------------------------------------------


@pytest.fixture(scope="module")
def report():
    if not REPORT.exists():
        pytest.skip(f"the report {REPORT} is not available")
    return REPORT.read_text(encoding="utf-8")


def section(text, start, end):
    i = text.index(start)
    return text[i:text.index(end, i + len(start))]


def row(table, label):
    """The value cell of the table row whose label contains ``label``."""
    for line in table.splitlines():
        if label in line and "\t" in line:
            return line.split("\t", 1)[1].strip()
    raise AssertionError(f"no row {label!r} in the table")


def number(cell):
    m = re.search(r"-?\d+(?:\.\d+)?", cell)
    assert m, cell
    return float(m.group())


def vector(cell):
    """``$[0.1, 0.1, -0.1]^T$`` or ``$[\\pi/4, \\pi/6, -\\pi/6]^T$`` as floats."""
    inner = re.search(r"\[([^\]]*)\]", cell).group(1)
    out = []
    for item in inner.split(","):
        item = item.strip().replace("^\\circ", "")
        m = re.fullmatch(r"(-?)\\pi/(\d+)", item)
        out.append((-1 if m.group(1) else 1) * PI / float(m.group(2)) if m else float(item))
    return np.array(out)


def test_setpoint_is_table_3(report):
    table = section(report, "Table 3:", "Table 4:")
    exp = E.get("setpoint")
    assert exp.t_final == number(row(table, "Simulation duration"))
    assert isinstance(exp.reference, ref.Setpoint)
    np.testing.assert_allclose(exp.q0, vector(row(table, "Initial joint positions")), rtol=1e-15)
    np.testing.assert_allclose(exp.qd0, vector(row(table, "Initial joint velocities")))
    np.testing.assert_allclose(exp.reference.q_d, vector(row(table, "Desired joint config")),
                               rtol=1e-15)
    np.testing.assert_allclose(exp.reference.q_d, [PI / 4, PI / 6, -PI / 6], rtol=1e-15)
    # the output grid step is the report's time step
    res = exp.run("gravity", dt_out=number(row(table, "Time step")))
    assert res.t[1] - res.t[0] == pytest.approx(number(row(table, "Time step")))
    assert planarm.simulate.__kwdefaults__["dt_out"] == number(row(table, "Time step"))


def test_arm_is_table_3(report):
    table = section(report, "Table 3:", "Table 4:")
    lengths = [float(v) for v in re.findall(r"\d+\.\d+", row(table, "Link lengths"))]
    masses = [float(v) for v in re.findall(r"\d+\.\d+", row(table, "Link masses"))]
    np.testing.assert_array_equal(SEED.lengths, lengths)
    np.testing.assert_array_equal(SEED.masses, masses)
    assert SEED.gravity == number(row(table, "Gravity"))


def test_circle_is_table_4(report):
    table = section(report, "Table 4:", "## 4 ")
    exp = E.get("circle")
    c = exp.reference
    assert isinstance(c, ref.Circle)
    assert exp.t_final == number(row(table, "Simulation duration"))
    centre = re.search(r"\((-?[\d.]+),\s*(-?[\d.]+)\)", row(table, "trajectory center"))
    assert c.center == (float(centre.group(1)), float(centre.group(2)))
    assert c.radius == number(row(table, "radius"))
    assert c.omega == number(row(table, "angular velocity"))
    assert c.phi == number(row(table, "orientation"))
    assert "inverse kinematics" in row(table, "Initial joint positions")
    assert exp.q0 is None                      # by IK from the path at t = 0
    np.testing.assert_allclose(exp.qd0, vector(row(table, "Initial joint velocities")))
    assert c.elbow == "down" and c.phase == 0.0
    # the path of section 4.2: x = x0 + r cos(wt), y = y0 + r sin(wt)
    xy, _ = c.task([0.0, 1.0])
    np.testing.assert_allclose(xy[1], [1.5 + 0.5 * np.cos(0.5), 0.5 * np.sin(0.5)])


def test_hold_is_section_4_1_3(report):
    text = section(report, "#### 4.1.3", "#### 4.1.4")
    m = re.search(r"Initial joint configuration:\*\*\s*\$q_0 = (\[[^\]]*\])", text)
    q0_deg = vector(m.group(1))
    m2 = re.search(r"Initial joint velocities:\*\*\s*\$\\dot\{q\}_0 = (\[[^\]]*\])", text)
    exp = E.get("hold")
    np.testing.assert_allclose(exp.q0, np.deg2rad(q0_deg), rtol=1e-15)
    np.testing.assert_allclose(exp.reference.q0, np.deg2rad(q0_deg), rtol=1e-15)
    np.testing.assert_allclose(exp.qd0, vector(m2.group(1)))
    np.testing.assert_allclose(q0_deg, [14.0, 5.0, -9.0])


def test_report_controllers():
    assert set(E.get("setpoint").controllers) >= {"pd", "ctc", "impedance", "smc"}
    assert set(E.get("hold").controllers) == {"open", "gravity"}
    assert set(E.get("circle").controllers) == {"pd", "ctc", "impedance", "smc"}
    for name, exp in E.EXPERIMENTS.items():
        assert exp.name == name and E.get(name) is exp
        assert exp.description


def test_get_unknown():
    with pytest.raises(ConfigError, match=re.escape(
            "unknown experiment 'nope'; expected one of " + ", ".join(E.EXPERIMENTS))):
        E.get("nope")


# -- replace() --------------------------------------------------------------------------


def test_replace_changes_experiment_and_reference_fields():
    sp = E.get("setpoint")
    new = sp.replace(t_final=2.0, q_d=[0.1, 0.2, 0.3], q0=(0.0, 0.0, 0.0))
    assert new.t_final == 2.0 and new.q0 == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(new.reference.q_d, [0.1, 0.2, 0.3])
    # the original is untouched
    assert sp.t_final == 5.0 and sp.q0 == (0.1, 0.1, -0.1)
    np.testing.assert_allclose(sp.reference.q_d, [PI / 4, PI / 6, -PI / 6])
    res = new.run("pdg")
    assert res.t[-1] == 2.0
    np.testing.assert_array_equal(res.q[0], 0.0)
    np.testing.assert_array_equal(res.q_ref[-1], [0.1, 0.2, 0.3])

    c = E.get("circle").replace(radius=0.3, omega=1.0, phase=0.5, t_final=1.0)
    assert (c.reference.radius, c.reference.omega, c.reference.phase) == (0.3, 1.0, 0.5)
    assert c.reference.center == (1.5, 0.0) and E.get("circle").reference.radius == 0.5
    res = c.run("ctc")
    np.testing.assert_allclose(res.x[0, :2], [1.5 + 0.3 * np.cos(0.5), 0.3 * np.sin(0.5)],
                               atol=1e-12)


def test_replace_hold_pose_moves_both_start_and_target():
    q = (0.3, -0.2, 0.1)
    h = E.get("hold").replace(q0=q)
    assert h.q0 == q
    np.testing.assert_array_equal(h.reference.q0, q)
    res = h.run("gravity")
    assert np.max(np.abs(res.q - np.array(q))) < 1e-9


@pytest.mark.parametrize("name,bad,accepted", [
    ("setpoint", "radius", "q0, q_d, qd0, t_final"),
    ("circle", "q_d", "center, elbow, omega, phase, phi, q0, qd0, radius, t_final"),
    ("hold", "q_d", "q0, qd0, t_final"),
    ("stretch", "breaks", "elbow, end, phi, q0, qd0, start, t_end, t_final"),
])
def test_replace_rejects_unknown_names(name, bad, accepted):
    with pytest.raises(ConfigError, match=re.escape(
            f"experiment {name!r}: unknown parameter {bad!r}; accepted: {accepted}")):
        E.get(name).replace(**{bad: 1.0})


def test_replace_validates_reference_values():
    with pytest.raises(ConfigError, match="Circle: radius: expected a value > 0"):
        E.get("circle").replace(radius=-1.0)


def test_run_rejects_gains_with_a_controller_object():
    with pytest.raises(ConfigError, match=re.escape("gains: only used when the controller is "
                                                    "given by name")):
        E.get("setpoint").run(planarm.controllers.OpenLoop(), gains={"kp": 1.0})


@pytest.mark.parametrize("args, kw, msg", [
    ((), {"gains": 3}, "gains: expected a mapping of gain names to values (a dict), got int"),
    ((), {"gains": [("kp", 1.0)]}, "gains: expected a mapping of gain names to values (a "
                                   "dict), got list"),
    ((), {"bogus": 1}, "bogus: not an option of the 'setpoint' experiment's run; expected model, "
                       "gains or an option of planarm.simulate: atol, control_dt, dt_out, "
                       "engine, environment, joint_stops, max_output_bytes, max_steps, method, "
                       "rtol, substeps, torque_limit, variation"),
    ((), {"q0": [0.0, 0.0, 0.0]}, "q0: not an option of the 'setpoint' experiment's run (the "
                                  "experiment's own); expected model"),
    (("x",), {}, "arm: expected a planarm.PlanarArm, got str"),
    ((), {"model": "x"}, "model: expected a planarm.PlanarArm, got str"),
])
def test_run_refuses_what_it_cannot_pass_on(args, kw, msg):
    # were TypeErrors from ** or from simulate(), and AttributeErrors for the arm
    with pytest.raises(ConfigError, match="^" + re.escape(msg)):
        E.get("setpoint").run("pd", *args, **kw)


def test_run_by_name_uses_make_with_gains():
    a = E.get("setpoint").run("pd", gains={"kp": [50.0, 20.0, 5.0], "kd": 3.0})
    b = E.get("setpoint").run(planarm.controllers.PD([50.0, 20.0, 5.0], 3.0))
    np.testing.assert_array_equal(a.q, b.q)
    assert a.controller == b.controller


# -- physics of the report's experiments ---------------------------------------------------


def test_pd_setpoint_steady_state_error_is_kp_inverse_g():
    exp = E.get("setpoint").replace(t_final=20.0)
    c = planarm.controllers.make("pd", SEED)
    res = exp.run(c)
    q_d = np.asarray(exp.reference.q_d)
    assert np.max(np.abs(res.qd[-1])) < 1e-8  # at rest: the run is long enough

    def equilibrium(q):
        return c.kp * (q_d - q) - planarm.gravity_vector(SEED, q)

    q_eq, info, ier, msg = fsolve(equilibrium, q_d, full_output=True, xtol=1e-14)
    assert ier == 1, msg
    np.testing.assert_allclose(equilibrium(q_eq), 0.0, atol=1e-10)
    np.testing.assert_allclose(res.q[-1], q_eq, atol=1e-7)
    # NOTES item 7: the error at the end is K_p^-1 G(q_final), and it is not small
    q_f = res.q[-1]
    np.testing.assert_allclose(q_d - q_f, planarm.gravity_vector(SEED, q_f) / c.kp, atol=1e-7)
    assert np.max(np.abs(q_d - q_f)) > 0.1
    np.testing.assert_allclose(res.metrics().final_joint, np.abs(q_d - q_eq), atol=1e-7)


def test_pd_with_gravity_compensation_has_no_steady_state_error():
    res = E.get("setpoint").replace(t_final=20.0).run("pdg")
    np.testing.assert_allclose(res.q[-1], res.q_ref[-1], atol=1e-7)


def test_hold_with_gravity_compensation_stays_and_open_loop_drifts():
    exp = E.get("hold")
    g = exp.run("gravity").metrics()
    assert max(g.rms_joint) < 1e-9 and g.rms_task < 1e-9
    assert max(g.max_joint) < 1e-9
    o = exp.run("open")
    mo = o.metrics()
    assert min(mo.rms_joint) > 0.05 and mo.rms_task > 0.5
    # it falls: the potential energy drops from where it was held
    v = planarm.potential_energy(SEED, o.q)
    assert v[-1] < v[0] - 1.0 or np.min(v) < v[0] - 1.0
    # and energy is conserved while it falls (no torque)
    e = planarm.total_energy(SEED, o.q, o.qd)
    assert np.max(np.abs(e - e[0])) < 1e-6 * max(1.0, np.max(np.abs(v)))


def test_experiment_parameters():
    p = E.get("circle").parameters()
    assert p["t_final"] == 20.0 and p["radius"] == 0.5 and p["center"] == [1.5, 0.0]
    assert "reference" not in p
    assert E.get("setpoint").parameters()["q_d"] == pytest.approx([PI / 4, PI / 6, -PI / 6])


@pytest.mark.parametrize("name", list(E.EXPERIMENTS))
def test_every_listed_parameter_is_settable(name):
    """What ``planarm run --list`` shows (parameters()) is what replace (--set, a sweep's
    experiment parameters) takes: set back to its own values, nothing changes."""
    e = E.get(name)
    again = e.replace(**e.parameters())
    assert again.parameters() == e.parameters()
    for f in ("breaks", "coef"):
        if hasattr(e.reference, f):
            np.testing.assert_allclose(getattr(again.reference, f), getattr(e.reference, f),
                                       rtol=0, atol=1e-15)


def test_replace_stretch_draws_the_line_again():
    e = E.get("stretch").replace(start=[2.2, 0.1], end=[2.7, -0.1], phi=[0.0, 0.2], t_end=2.5)
    line = ref.task_line((2.2, 0.1), (2.7, -0.1), 2.5, phi0=0.0, phi1=0.2)
    np.testing.assert_array_equal(e.reference.breaks, line.breaks)
    np.testing.assert_array_equal(e.reference.coef, line.coef)
    xy, phi = e.reference.task([2.5])
    np.testing.assert_allclose(np.r_[xy[0], phi], [2.7, -0.1, 0.2], atol=1e-12)


@pytest.mark.parametrize("kw,msg", [
    ({"t_end": 0.0}, "task line: t_end: expected a time after the line's start t = 0 s, got 0"),
    ({"phi": 1.0}, "task line: phi: expected 2 finite angles (start, end) [rad], got 1.0"),
    ({"phi": [np.nan, 0.0]}, "task line: phi: expected 2 finite angles"),
    # named as the parameters are (were task_line's p0 and p1), and not converted
    ({"end": [2.7]}, "task line: end: expected two finite numbers (x, y), got [2.7]"),
    ({"start": "abc"}, "task line: start: expected two finite numbers (x, y), got 'abc'"),
    ({"start": (True, 0)}, "task line: start: expected two finite numbers (x, y), got True "
                           "(a bool) at index [0]"),
    ({"start": ("2.3", "0")}, "task line: start: expected two finite numbers (x, y), got "
                              "'2.3' at index [0]"),
    ({"start": [[2.3], [0.0]]}, "task line: start: expected two finite numbers (x, y)"),
    ({"elbow": "left"}, "task line: elbow"),
])
def test_replace_stretch_validates(kw, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        E.get("stretch").replace(**kw)


def test_a_general_task_path_is_changed_by_its_fields():
    path = ref.TaskPath([0.0, 1.0], np.zeros((1, 2, 3)) + [1.5, 0.0, 0.0])
    assert path.settable() == ("breaks", "coef", "elbow", "kind")
    moved = path.changed(breaks=[0.0, 2.0])
    assert moved.breaks.tolist() == [0.0, 2.0]


@pytest.mark.parametrize("kw, msg", [
    # were an AttributeError, simulate's TypeError at run(), or taken silently
    ({"reference": "abc"}, "experiment 'circle': reference: expected a planarm.reference."
                           "Reference, got str"),
    ({"options": {"bogus": 1}}, "experiment 'circle': options: 'bogus' is not an option of "
                                "planarm.simulate"),
    ({"options": "x"}, "experiment 'circle': options: expected a dict of planarm.simulate's "
                       "options, got 'x'"),
    ({"name": 5}, "experiment: name: expected a non-empty str, got 5"),
    ({"controllers": 3}, "experiment 'circle': controllers: expected a tuple of controller "
                         "names, got 3"),
    ({"description": None}, "experiment 'circle': description: expected a str, got None"),
    ({"environment": "wall"}, "experiment 'circle': environment: expected a planarm."
                              "environment.Environment"),
    ({"t_final": -1.0}, "experiment 'circle': t_final: expected a value > 0, got -1.0"),
    ({"qd0": [True, 0, 0]}, "experiment 'circle': qd0: expected joint values (one per joint), "
                            "got True (a bool) at index [0]"),
    ({"qd0": [[0.0, 0.0, 0.0]]}, "experiment 'circle': qd0: expected finite joint values"),
])
def test_replace_checks_the_experiments_own_fields(kw, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        E.get("circle").replace(**kw)


def test_an_experiments_fields_are_kept_as_given():
    # a sweep's scenario ids hash them: t_final = 2 must stay 2 (resumed databases)
    e = E.get("setpoint").replace(t_final=2, q0=[0, 0, 0], controllers=["pd"])
    assert e.t_final == 2 and type(e.t_final) is int and e.q0 == [0, 0, 0]
    assert e.controllers == ("pd",)
