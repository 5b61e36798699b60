"""Tests of ``planarm.report`` and ``planarm reproduce``: the report's study as a page.

Three groups:

* the printed numbers (:mod:`planarm.report.printed`, ``planarm.validation.REPORT_*``)
  are compared with the text of the report itself, parsed from
  ``/work/shared/seed/000_4f15128531e1f8c4.txt`` (skipped when the file is absent);
* every planarm number on the page is read back from the HTML and compared with the
  study's results (and the exports: CSV, Markdown, metrics.json, series/); changing a
  gain and rebuilding changes exactly the planarm cells of that run;
* the command ``planarm reproduce`` is run as a real subprocess.

A study is run once per module (``study``) and built once (``built``); the other
builds use ``gifs=False`` or a reduced set of figures to stay within the time budget.
"""

from __future__ import annotations

import hashlib
import html as _html
import json
import math
import os
import re
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import planarm
import planarm.report as report
from planarm import experiments, validation
from planarm.dynamics import mass_matrix
from planarm.report import printed
from planarm.report.figures import figure_specs
from planarm.report.tables import build_tables

with warnings.catch_warnings():  # "slow" is not registered in pyproject's markers
    warnings.simplefilter("ignore", pytest.PytestUnknownMarkWarning)
    slow = pytest.mark.slow

REPORT_TXT = Path("/work/shared/seed/000_4f15128531e1f8c4.txt")
_SCRIPT = Path(sys.executable).with_name("planarm")
BASE = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "planarm.cli"]

TABLE_IDS = ["table1", "table2", "section3", "table3", "table5", "table8", "table9",
             "table10", "table11", "table12", "beyond_setpoint", "beyond_circle",
             "beyond_press", "beyond_tracking", "beyond_actuators", "beyond_linear",
             "beyond_linear_roa"]  # from beyond_press on: the interaction section
#: the report's row labels -> planarm's controller keys
REPORT_ROWS = {"PD": "pd", "CTC": "ctc", "Impedance": "impedance", "VSC": "smc",
               "Open Loop": "open", "Gravity Compensation": "gravity"}


# -- formatting, as the page prints numbers (written out here, not imported) ----------
def fixed(v, digits=4):
    """The page's fixed format: `digits` decimals, scientific below half a unit."""
    if v is None:
        return "—"
    v = float(v)
    if math.isnan(v):
        return "n/a"
    if v != 0 and abs(v) < 0.5 * 10 ** -digits:
        return f"{v:.2e}"
    return f"{v:.{digits}f}"


def sig4(v):
    return f"{float(v):.4g}"


def cell_format(table_id):
    if table_id == "table1":
        return lambda v: fixed(v, 3)
    if table_id in ("beyond_actuators", "beyond_linear_roa"):   # three significant digits
        return lambda v: f"{float(v):.3g}"
    if table_id.startswith("beyond_"):
        return sig4
    return fixed


# -- parsing the page ---------------------------------------------------------------
class _Tables(HTMLParser):
    """Every ``<table id=...>``: its header rows and body rows as cell texts."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tables = {}
        self._cur = None
        self._row = None
        self._cell = None
        self._section = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table" and "id" in a:
            self._cur = {"head": [], "rows": [], "classes": []}
            self.tables[a["id"]] = self._cur
        elif self._cur is None:
            return
        elif tag in ("thead", "tbody"):
            self._section = tag
        elif tag == "tr":
            self._row = []
            self._classes = []
        elif tag in ("td", "th"):
            self._cell = []
            self._classes.append(a.get("class", ""))

    def handle_endtag(self, tag):
        if self._cur is None:
            return
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if self._section == "thead":
                self._cur["head"].append(self._row)
            else:
                self._cur["rows"].append(self._row)
                self._cur["classes"].append(self._classes)
            self._row = None
        elif tag == "table":
            self._cur = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def ascii_formulas(text):
    """The page with each formula (MathML) put back as the ASCII it was written in."""
    return re.sub(r'<span class="formula" data-ascii="([^"]*)">.*?</span>', r"\1", text,
                  flags=re.S)


def parse_tables(text):
    p = _Tables()
    p.feed(text)
    return {tid: {"columns": t["head"][-1], "rows": t["rows"], "classes": t["classes"]}
            for tid, t in p.tables.items()}


def verdict(text, table_id):
    """The verdict paragraph printed after a table ('' when there is none)."""
    m = re.search(rf'<table id="{table_id}".*?</table>\n(?:<p class="note">.*?</p>\n)?'
                  rf'(?:<p class="verdict"><b>Verdict\.</b> (.*?)</p>)?', text, re.S)
    assert m, f"no table {table_id} on the page"
    return _html.unescape(m.group(1) or "")


def column(table, name):
    return table["columns"].index(name)


def label(c, printed_values):
    return printed.NAMES.get(c, c) + ("" if c in printed_values else " (not in the report)")


def tree_digest(root):
    root = Path(root)
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def leftovers(parent):
    return sorted(p.name for p in Path(parent).iterdir()
                  if ".partial-" in p.name or ".old-" in p.name)


# -- fixtures -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def study():
    return report.run_study()


@pytest.fixture(scope="module")
def built(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "site"
    labels = []
    index = report.build(study, out, progress=labels.append)
    text = Path(index).read_text(encoding="utf-8")
    return {"out": out, "index": Path(index), "html": text, "tables": parse_tables(text),
            "progress": labels}


@pytest.fixture(scope="module")
def rerun():
    """The set-point and circle PD runs with a different natural frequency (3 rad/s)."""
    return {(e, "pd"): experiments.get(e).run("pd", gains={"wn": 3.0})
            for e in ("setpoint", "circle")}


def few_figures(mp):
    """Only the comparison bar charts (the figures that read several runs): the
    builds that check tables need not redraw every figure (the full build does)."""
    real = report.figure_specs
    mp.setattr(report, "figure_specs",
               lambda st: [s for s in real(st) if s.id.startswith("compare_")])


@pytest.fixture(scope="module")
def changed(study, rerun, tmp_path_factory):
    """The report rebuilt from a plain dict with the two PD runs substituted."""
    results = dict(study.results)
    results.update(rerun)
    out = tmp_path_factory.mktemp("changed") / "site"
    with pytest.MonkeyPatch.context() as mp:
        few_figures(mp)
        index = report.build(results, out, gifs=False)
    text = Path(index).read_text(encoding="utf-8")
    return {"results": results, "html": text, "tables": parse_tables(text), "out": out}


# == 1. the printed numbers quote the report =========================================
@pytest.fixture(scope="module")
def report_text():
    if not REPORT_TXT.exists():
        pytest.skip(f"{REPORT_TXT} is not on this machine")
    return REPORT_TXT.read_text(encoding="utf-8")


def _num(cell):
    return float(re.sub(r"</?b>", "", cell).strip())


def report_table(text, number):
    """Rows (lists of tab-separated cells) of the report's 'Table N:'."""
    m = re.search(rf"^Table {number}:.*$", text, re.M)
    assert m, f"Table {number} not found in the report"
    block = text[m.end():].lstrip("\n").split("\n\n")[0]
    lines = [ln.split("\t") for ln in block.splitlines() if ln.strip()]
    assert len(lines) >= 2 and all(len(r) == len(lines[0]) for r in lines), \
        f"Table {number}: could not parse {block!r}"
    return lines[1:]


def report_section(text, heading):
    """The text of a section, from its heading to the next heading."""
    m = re.search(rf"^#+ {re.escape(heading)}\b.*$", text, re.M)
    assert m, f"section {heading} not found in the report"
    nxt = re.search(r"^#+ \d", text[m.end():], re.M)
    return text[m.end():m.end() + (nxt.start() if nxt else len(text))]


def section_rms(text, heading):
    """The 'Joint / RMS Error (rad)' list of a section 4.1.x."""
    sec = report_section(text, heading)
    vals = re.findall(r"^\$q_(\d)\$\t([-\d.]+)$", sec, re.M)
    assert [k for k, _ in vals] == ["1", "2", "3"], f"{heading}: RMS list not found"
    return tuple(float(v) for _, v in vals)


@pytest.mark.parametrize("number", [5, 6, 7])
def test_printed_gain_tables_quote_report(report_text, number):
    rows = report_table(report_text, number)
    assert [r[0] for r in rows] == ["1", "2", "3"]
    assert tuple(_num(r[1]) for r in rows) == printed.M_MAX
    assert tuple(_num(r[2]) for r in rows) == printed.KD
    assert tuple(_num(r[3]) for r in rows) == printed.KP


@pytest.mark.parametrize("heading", ["4.1.1", "4.1.2", "4.1.4"])
def test_printed_maxima_in_text_quote_report(report_text, heading):
    sec = report_section(report_text, heading)
    found = tuple(float(v) for v in re.findall(r"M_\{(?:11|22|33),\\max\}\$? = ([\d.]+)", sec))
    assert found == printed.M_MAX
    for k in range(3):  # the worked gains "K_{d,1} = 2 x 1 x 5 x 9.7058 = 97.058"
        kd = re.search(rf"K_{{[dv],{k + 1}}} = 2 \\times 1 \\times 5 \\times [\d.]+ = ([\d.]+)",
                       sec)
        kp = re.search(rf"K_{{p,{k + 1}}} = 25 \\times [\d.]+ = ([\d.]+)", sec)
        assert float(kd.group(1)) == printed.KD[k] and float(kp.group(1)) == printed.KP[k]


def test_printed_smc_parameters_quote_report(report_text):
    rows = report_table(report_text, 8)
    assert tuple(_num(r[1]) for r in rows) == printed.SMC_LAMBDA
    assert tuple(_num(r[2]) for r in rows) == printed.SMC_KS
    eps = re.search(r"Boundary layer.*?\\epsilon = ([\d.]+)", report_text)
    assert float(eps.group(1)) == printed.SMC_EPS


@pytest.mark.parametrize("number,attr", [(9, "TABLE9"), (10, "TABLE10")])
def test_printed_joint_tables_quote_report(report_text, number, attr):
    rows = report_table(report_text, number)
    quoted = getattr(printed, attr)
    got = {REPORT_ROWS[r[0]]: tuple(_num(c) for c in r[1:]) for r in rows}
    assert got == quoted
    for r in rows:  # the report's names are the page's names
        assert printed.NAMES[REPORT_ROWS[r[0]]] == r[0]


@pytest.mark.parametrize("number,attr", [(11, "TABLE11"), (12, "TABLE12")])
def test_printed_task_tables_quote_report(report_text, number, attr):
    rows = report_table(report_text, number)
    assert {REPORT_ROWS[r[0]]: _num(r[1]) for r in rows} == getattr(printed, attr)


def test_printed_section_rms_lists_quote_report(report_text):
    assert section_rms(report_text, "4.1.1") == printed.TABLE9["pd"]
    assert section_rms(report_text, "4.1.2") == printed.TABLE9["ctc"]
    assert section_rms(report_text, "4.1.4") == printed.IMPEDANCE_SECTION_414
    assert section_rms(report_text, "4.1.5") == printed.TABLE9["smc"]
    # the one place where the section and Table 9 disagree, as printed.py says
    assert printed.IMPEDANCE_SECTION_414[0] != printed.TABLE9["impedance"][0]
    assert printed.IMPEDANCE_SECTION_414[1:] == printed.TABLE9["impedance"][1:]


def test_printed_task_rms_in_sections_quote_report(report_text):
    for heading, key in (("4.2.2", "pd"), ("4.2.3", "ctc"), ("4.2.4", "impedance"),
                         ("4.2.5", "smc")):
        m = re.search(r"RMS Position Error = ([\d.]+) m", report_section(report_text, heading))
        assert float(m.group(1)) == printed.TABLE11[key], heading


def test_validation_constants_quote_section3(report_text):
    s31 = report_section(report_text, "3.1")
    q = re.search(r"\\theta_1 = ([-\d.]+)\^\\circ, \\theta_2 = ([-\d.]+)\^\\circ, "
                  r"\\theta_3 = ([-\d.]+)\^\\circ\$\n", s31)
    assert tuple(float(v) for v in q.groups()) == validation.Q_FK_DEG
    pose = re.search(r"pose was:\s+\$x = ([\d.]+)\$\s+m,\s+\$y = ([\d.]+)\$\s+m,\s+"
                     r"\$\\phi = ([\d.]+)\^\\circ\$", s31)
    assert tuple(float(v) for v in pose.groups()) == validation.REPORT_FK
    ik = re.search(r"returned:\s+\$\\theta_1 = ([-\d.]+)\^\\circ, \\theta_2 = ([-\d.]+)"
                   r"\^\\circ, \\theta_3 = ([-\d.]+)\^\\circ\$", s31)
    assert tuple(float(v) for v in ik.groups()) == validation.REPORT_IK

    s32 = report_section(report_text, "3.2")
    qd = re.search(r"q = \[([-\d]+)\^\\circ, ([-\d]+)\^\\circ, ([-\d]+)\^\\circ\]", s32)
    assert tuple(float(v) for v in qd.groups()) == validation.Q_DYN_DEG
    mats = re.findall(r"\\begin\{bmatrix\}(.*?)\\end\{bmatrix\}", s32, re.S)
    M = tuple(tuple(float(v) for v in row.split("&")) for row in mats[0].split("\\\\"))
    G = tuple(float(v) for v in mats[1].split("\\\\"))
    assert M == validation.REPORT_M
    assert G == validation.REPORT_G


# == 2. the page: every planarm number from the results ===============================
def test_page_has_every_table_and_section(built):
    assert list(built["tables"]) == TABLE_IDS
    for sid in ("arm", "validation", "setup", "gains", "setpoint", "hold", "circle",
                "comparison", "beyond", "interaction", "animation", "errata"):
        assert f'<section id="{sid}">' in built["html"]
    for text in printed.ERRATA.values():
        assert _html.escape(text) in ascii_formulas(built["html"])


@pytest.mark.parametrize("tid,experiment", [("table9", "setpoint"), ("table10", "hold"),
                                            ("beyond_setpoint", "setpoint"),
                                            ("beyond_circle", "circle"),
                                            ("table11", "circle"), ("table12", "hold")])
def test_tables_have_a_row_per_controller(built, study, tid, experiment):
    prn = {"table9": printed.TABLE9, "table10": printed.TABLE10, "table11": printed.TABLE11,
           "table12": printed.TABLE12}.get(tid)
    rows = built["tables"][tid]["rows"]
    ctrls = study.controllers(experiment)
    assert len(ctrls) >= 2
    want = [label(c, prn) if prn is not None else printed.NAMES[c] for c in ctrls]
    assert [r[0] for r in rows] == want


def _check_joint_table(table, results, experiment, prn):
    assert len(table["rows"]) == len([k for k in results if k[0] == experiment])
    for row, cls in zip(table["rows"], table["classes"]):
        c = next(k for k, v in printed.NAMES.items() if row[0] in (v, label(k, prn)))
        rms = results[(experiment, c)].metrics().rms_joint
        rep = prn.get(c)
        for k in range(3):
            assert row[column(table, f"planarm q{k + 1}")] == fixed(rms[k]), (c, k)
            assert row[column(table, f"report q{k + 1}")] == fixed(None if rep is None
                                                                   else rep[k])
            assert row[column(table, f"Δ q{k + 1}")] == (
                "—" if rep is None else fixed(rms[k] - rep[k]))
        assert cls[column(table, "planarm q1")] == "ours"
        assert cls[column(table, "report q1")] == "rep"


def _check_task_table(table, results, experiment, prn):
    assert table["columns"] == ["controller", "report", "planarm", "Δ (planarm - report)"]
    assert len(table["rows"]) == len([k for k in results if k[0] == experiment])
    for row in table["rows"]:
        c = next(k for k, v in printed.NAMES.items() if row[0] in (v, label(k, prn)))
        v = results[(experiment, c)].metrics().rms_task
        rep = prn.get(c)
        assert row[2] == fixed(v), c
        assert row[1] == fixed(rep)
        assert row[3] == ("—" if rep is None else fixed(v - rep))


def test_comparison_tables_are_the_results(built, study):
    t = built["tables"]
    _check_joint_table(t["table9"], study.results, "setpoint", printed.TABLE9)
    _check_joint_table(t["table10"], study.results, "hold", printed.TABLE10)
    _check_task_table(t["table11"], study.results, "circle", printed.TABLE11)
    _check_task_table(t["table12"], study.results, "hold", printed.TABLE12)


def test_beyond_tables_are_the_results(built, study):
    for exp in ("setpoint", "circle"):
        table = built["tables"][f"beyond_{exp}"]
        for row, c in zip(table["rows"], study.controllers(exp)):
            m = study.get(exp, c).metrics()
            tau = study.get(exp, c).tau
            assert row[1:8] == [sig4(np.mean(m.rms_joint)), sig4(m.rms_task), sig4(m.effort),
                                sig4(max(m.peak_torque)),
                                sig4(np.sum(np.abs(tau[1] - tau[0]))), sig4(m.chattering),
                                sig4(m.chattering_hf)], (exp, c)
            if m.settling_time is None:
                assert row[8] == "—"
            elif any(np.isnan(m.settling_time)):
                assert row[8] == "never"
            else:
                assert row[8] == f"{max(m.settling_time):.2f}"


def test_run_lines_are_the_results(built, study):
    for (exp, c), res in study.results.items():
        m = res.metrics()
        line = (f"<li>{_html.escape(printed.NAMES[c])}: RMS joint error ["
                + ", ".join(f"{v:.4f}" for v in m.rms_joint) + f"] rad, task {m.rms_task:.4g} m")
        sec = re.search(rf'<section id="{exp}">(.*?)</section>', built["html"], re.S).group(1)
        assert line in sec, (exp, c)


def test_gain_table_shows_the_gains_the_runs_used(built, study):
    """Table 5's planarm columns: M_ii,max of the arm, and the gains of the actual runs."""
    t = built["tables"]["table5"]
    arm = study.arm
    # M11 and M22 are largest stretched out (q2 = q3 = 0), M33 is constant (NOTES.md 3)
    m_max = np.diag(mass_matrix(arm, np.zeros(3)))
    pd = study.get("setpoint", "pd").controller
    ctc = study.get("setpoint", "ctc").controller
    imp = study.get("setpoint", "impedance").controller
    np.testing.assert_allclose(pd["kp"], 25 * m_max, rtol=1e-9)  # Kp = wn^2 M_ii,max
    np.testing.assert_allclose(pd["kd"], 10 * m_max, rtol=1e-9)  # Kd = 2 zeta wn M_ii,max
    np.testing.assert_allclose(ctc["kd"], pd["kd"], rtol=1e-12)
    np.testing.assert_allclose(imp["kp"], pd["kp"], rtol=1e-12)
    for k, row in enumerate(t["rows"]):
        assert row[column(t, "planarm M_ii,max")] == fixed(m_max[k])
        assert row[column(t, "planarm K_d")] == fixed(pd["kd"][k])
        assert row[column(t, "planarm K_p")] == fixed(pd["kp"][k])
        assert row[column(t, "report M_ii,max")] == fixed(printed.M_MAX[k])
        assert row[column(t, "report K_d")] == fixed(printed.KD[k])
        assert row[column(t, "report K_p")] == fixed(printed.KP[k])
        assert row[column(t, "Δ K_p")] == fixed(pd["kp"][k] - printed.KP[k])
    t8 = built["tables"]["table8"]
    smc = study.get("setpoint", "smc").controller
    for k, row in enumerate(t8["rows"]):
        assert row[column(t8, "planarm λ_i")] == fixed(np.broadcast_to(smc["lam"], 3)[k])
        assert row[column(t8, "planarm K_s,i")] == fixed(smc["ks"][k])
        assert row[column(t8, "planarm ε")] == fixed(smc["eps"])
        assert row[column(t8, "report K_s,i")] == fixed(printed.SMC_KS[k])


def test_section3_table_is_recomputed(built, study):
    s = validation.section3(study.arm)
    t = built["tables"]["section3"]
    ours = list(s.pose[:2]) + [np.rad2deg(s.pose[2])] + list(np.rad2deg(s.q_ik))
    ours += [s.M[i, j] for i in range(3) for j in range(i, 3)] + list(s.G)
    rep = list(validation.REPORT_FK) + list(validation.REPORT_IK)
    rep += [validation.REPORT_M[i][j] for i in range(3) for j in range(i, 3)]
    rep += list(validation.REPORT_G)
    assert len(t["rows"]) == len(ours)
    for row, o, r in zip(t["rows"], ours, rep):
        assert row[1:] == [fixed(r), fixed(o), fixed(o - r)], row[0]


def test_changing_a_gain_changes_exactly_its_cells(built, changed, rerun, study):
    old, new = built["tables"], changed["tables"]
    pd_new = rerun[("setpoint", "pd")].metrics().rms_joint
    pd_old = study.get("setpoint", "pd").metrics().rms_joint
    assert all(abs(a - b) > 1e-3 for a, b in zip(pd_new, pd_old))
    # Table 9: the PD row's planarm and Δ cells follow the new run; report cells do not
    _check_joint_table(new["table9"], changed["results"], "setpoint", printed.TABLE9)
    t_old, t_new = old["table9"], new["table9"]
    for j, col in enumerate(t_new["columns"]):
        if col.startswith("report") or col == "controller":
            assert [r[j] for r in t_new["rows"]] == [r[j] for r in t_old["rows"]], col
    assert t_new["rows"][0] != t_old["rows"][0]
    assert t_new["rows"][0][column(t_new, "planarm q1")] == fixed(pd_new[0])
    assert t_new["rows"][1:] == t_old["rows"][1:]  # every other controller unchanged
    # Table 11 likewise
    _check_task_table(new["table11"], changed["results"], "circle", printed.TABLE11)
    assert new["table11"]["rows"][0] != old["table11"]["rows"][0]
    assert new["table11"]["rows"][1:] == old["table11"]["rows"][1:]
    # tables that do not depend on these runs are unchanged
    for tid in ("table1", "table2", "section3", "table3", "table8", "table10", "table12"):
        assert new[tid] == old[tid], tid
    # the tables report the gains of the study's runs: the new PD gains are in the export
    data = json.loads((changed["out"] / "metrics.json").read_text(encoding="utf-8"))
    assert data["runs"]["setpoint/pd"]["controller"]["kp"] == \
        rerun[("setpoint", "pd")].controller["kp"]
    assert data["runs"]["setpoint/pd"]["rms_joint"] == pd_new


def test_verdicts_follow_the_numbers(built, changed, rerun):
    old11, new11 = verdict(built["html"], "table11"), verdict(changed["html"], "table11")
    assert old11 and new11 and old11 != new11
    v_new = rerun[("circle", "pd")].metrics().rms_task
    assert f"({v_new:.3g} m)" in new11
    for tid in ("table9", "table10", "table12", "table5", "beyond_setpoint"):
        assert verdict(built["html"], tid), f"{tid} has no verdict"


def test_table9_verdict_ranks_from_the_results(study):
    """A PD stiff enough to win makes the verdict's ranking start with PD."""
    st = report.Study(arm=study.arm, method=study.method, results=dict(study.results))
    st.results[("setpoint", "pd")] = experiments.get("setpoint").run("pd", gains={"wn": 20.0})
    means = {c: np.mean(st.get("setpoint", c).metrics().rms_joint)
             for c in ("pd", "ctc", "impedance", "smc")}
    assert min(means, key=means.get) == "pd"
    before = {t.id: t for t in build_tables(study)}["table9"].verdict
    after = {t.id: t for t in build_tables(st)}["table9"].verdict
    assert "ranked by mean joint RMS: VSC," in before
    assert "ranked by mean joint RMS: PD," in after
    assert before != after


def test_holding_verdicts_are_not_fixed_claims(study):
    """With the two holding runs swapped, the verdicts must not claim that gravity
    compensation holds the pose better than open loop."""
    st = report.Study(arm=study.arm, method=study.method, results=dict(study.results))
    st.results[("hold", "open")] = study.get("hold", "gravity")
    st.results[("hold", "gravity")] = study.get("hold", "open")
    tables = {t.id: t for t in build_tables(st)}
    g = np.mean(st.get("hold", "gravity").metrics().rms_joint)
    o = np.mean(st.get("hold", "open").metrics().rms_joint)
    assert g > o
    assert "qualitative claim holds" not in tables["table10"].verdict
    assert tables["table10"].verdict != {t.id: t for t in build_tables(study)}[
        "table10"].verdict


def _md_rows(md):
    lines = [ln for ln in md.splitlines() if ln.startswith("|")]
    # a cell may contain "|" only escaped as "\|"
    split = [[c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", ln)[1:-1]]
             for ln in lines]
    return split[0], split[2:]


@pytest.mark.parametrize("tid", TABLE_IDS)
def test_markdown_tables_agree_with_html(built, tid):
    t = built["tables"][tid]
    md = (built["out"] / "tables" / f"{tid}.md").read_text(encoding="utf-8")
    cols, rows = _md_rows(md)
    assert cols == t["columns"]
    assert rows == t["rows"]
    assert md in (built["out"] / "tables.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("tid", TABLE_IDS)
def test_csv_tables_agree_with_html(built, tid):
    import csv

    with open(built["out"] / "tables" / f"{tid}.csv", newline="", encoding="utf-8") as fh:
        data = list(csv.reader(fh))
    t = built["tables"][tid]
    fmt = cell_format(tid)
    assert data[0] == t["columns"]
    assert len(data) - 1 == len(t["rows"])
    for crow, hrow in zip(data[1:], t["rows"]):
        assert len(crow) == len(hrow)
        for c, h in zip(crow, hrow):
            if c == h:
                continue
            if c == "":
                assert h == "—"
            else:
                assert h == fmt(float(c)), (tid, c, h)


def test_metrics_json_and_series_agree_with_results(built, study):
    out = built["out"]
    data = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert data["arm"] == study.arm.to_dict()
    assert set(data["runs"]) == {f"{e}/{c}" for e, c in study.results}
    t9 = {r[0]: r for r in built["tables"]["table9"]["rows"]}
    for (exp, c), res in study.results.items():
        run = data["runs"][f"{exp}/{c}"]
        m = res.metrics()
        assert run["experiment"] == exp
        assert run["rms_joint"] == m.rms_joint and run["rms_task"] == m.rms_task
        if exp == "setpoint":
            row = t9[label(c, printed.TABLE9)]
            assert [row[2], row[5], row[8]] == [fixed(v) for v in run["rms_joint"]]
        # the series: recompute the RMS from the CSV columns (10 significant digits)
        path = out / "series" / f"{exp}_{c}.csv"
        header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
        arr = np.loadtxt(path, delimiter=",", skiprows=1)
        col = {h: arr[:, i] for i, h in enumerate(header)}
        np.testing.assert_allclose(col["t"], res.t, atol=1e-9)
        e = np.column_stack([col[f"q{k}"] - col[f"q_ref{k}"] for k in (1, 2, 3)])
        np.testing.assert_allclose(np.sqrt(np.mean(e ** 2, axis=0)), m.rms_joint,
                                   rtol=1e-6, atol=1e-9)
        exy = np.hypot(col["x"] - col["x_ref"], col["y"] - col["y_ref"])
        np.testing.assert_allclose(np.sqrt(np.mean(exy ** 2)), m.rms_task, rtol=1e-6,
                                   atol=1e-9)
    assert len(list((out / "series").glob("*.csv"))) == len(study.results)


def test_figures_png_and_svg_for_every_spec(built, study):
    from planarm.report.beyond import beyond_figures

    specs = figure_specs(study) + beyond_figures(study.extra)
    assert len(specs) >= 20
    figs = built["out"] / "figures"
    for spec in specs:
        png, svg = figs / f"{spec.id}.png", figs / f"{spec.id}.svg"
        with Image.open(png) as im:
            im.verify()
        with Image.open(png) as im:
            assert im.format == "PNG" and im.width > 100 and im.height > 100
        assert ET.parse(svg).getroot().tag.endswith("svg"), spec.id
        assert f'<img src="figures/{spec.id}.png"' in built["html"]
        assert f'href="figures/{spec.id}.svg"' in built["html"]
    assert sorted(p.stem for p in figs.glob("*.png")) == sorted(s.id for s in specs)
    assert sum(lab.startswith("figure ") for lab in built["progress"]) == len(specs)


def test_report_figures_have_no_mathtext(study):
    """Every text of the report's figures, tick labels included (made when drawn), is
    plain Unicode: none is parsed as mathtext, which is parsed anew for each format."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Text

    from planarm.report.beyond import beyond_figures

    for spec in figure_specs(study) + beyond_figures(study.extra):
        fig = spec.draw()
        fig.set_dpi(20)   # cheap: only the texts matter
        FigureCanvasAgg(fig).draw()
        texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text()]
        assert texts, spec.id
        maths = [t.get_text() for t in texts if t._preprocess_math(t.get_text())[1]]
        assert not maths, (spec.id, maths)


def test_gifs_for_circle_runs_are_animated(built, study):
    circle = study.controllers("circle")
    anim = built["out"] / "animations"
    assert sorted(p.name for p in anim.iterdir()) == sorted(f"circle_{c}.gif" for c in circle)
    for c in circle:
        with Image.open(anim / f"circle_{c}.gif") as im:
            assert im.format == "GIF" and im.is_animated and im.n_frames > 1, c
        assert f'<img src="animations/circle_{c}.gif"' in built["html"]


def test_player_data_covers_every_run(built, study):
    m = re.search(r'<script id="anim-data" type="application/json">(.*?)</script>',
                  built["html"], re.S)
    runs = json.loads(m.group(1))
    assert len(runs) == len(study.results)
    for run, ((exp, c), res) in zip(runs, study.results.items()):
        assert run["label"] == f"{exp} / {printed.NAMES[c]}"
        assert run["t"][0] == 0 and run["t"][-1] == pytest.approx(res.t[-1])
        assert len(run["joints"]) == len(run["t"]) > 1
        assert len(run["joints"][0]) == study.arm.n + 1


def test_no_leftover_directories_after_build(built):
    assert leftovers(built["out"].parent) == []


def _failing_specs(real):
    """Two figures drawn and written, then one whose draw raises, then one more."""
    def specs(study):
        out = [s for s in real(study) if s.id.startswith("setpoint_pd_")]
        assert len(out) == 2

        def boom():
            raise RuntimeError("boom: figure failed")
        return out + [replace(out[0], id="boom", draw=boom), out[1]]
    return specs


def test_build_is_atomic_when_it_fails(built, study, tmp_path, monkeypatch):
    import shutil

    out = tmp_path / "site"
    shutil.copytree(built["out"], out)
    before = tree_digest(out)
    monkeypatch.setattr(report, "figure_specs", _failing_specs(report.figure_specs))
    with pytest.raises(RuntimeError, match="boom"):
        report.build(study, out, gifs=False)
    assert tree_digest(out) == before  # the previous report is intact
    assert leftovers(tmp_path) == []
    # a first build that fails leaves nothing behind
    fresh = tmp_path / "fresh"
    with pytest.raises(RuntimeError, match="boom"):
        report.build(study, fresh, gifs=False)
    assert not fresh.exists()
    assert leftovers(tmp_path) == []


def _unrenderable_specs(real):
    """The two set-point PD figures with, between them, one that draws but fails when
    it is rendered (in a worker process when there are workers)."""
    def specs(study):
        out = [s for s in real(study) if s.id.startswith("setpoint_pd_")]

        def bad():
            fig = out[0].draw()
            fig.axes[0].set_title(r"$\notacommand$")
            return fig
        return [out[0], replace(out[0], id="bad_title", draw=bad), out[1]]
    return specs


@pytest.mark.parametrize("workers", [0, 1])
def test_build_names_a_figure_that_fails_to_render(built, study, tmp_path, monkeypatch,
                                                   workers):
    import shutil

    out = tmp_path / "site"
    shutil.copytree(built["out"], out)
    before = tree_digest(out)
    monkeypatch.setattr(report, "figure_specs", _unrenderable_specs(report.figure_specs))
    with pytest.raises(RuntimeError, match=r"figure 'bad_title' could not be written: "
                                           r"ValueError"):
        report.build(study, out, gifs=False, workers=workers)
    assert tree_digest(out) == before
    assert leftovers(tmp_path) == []


def test_figures_written_by_workers_are_the_ones_written_here(study, tmp_path, monkeypatch):
    few_figures(monkeypatch)
    digests = []
    for workers in (0, 2):
        report.build(study, tmp_path / f"w{workers}", gifs=False, workers=workers)
        digests.append(tree_digest(tmp_path / f"w{workers}" / "figures"))
    assert digests[0] == digests[1]
    assert len(digests[0]) >= 4 and {Path(k).suffix for k in digests[0]} == {".png", ".svg",
                                                                          ".pdf", ".csv"}


@pytest.mark.parametrize("workers", [-1, 1.5, True, "2"])
def test_bad_workers_raise_config_error(study, tmp_path, workers):
    with pytest.raises(planarm.ConfigError, match="workers: expected a number of processes"):
        report.build(study, tmp_path / "out", gifs=False, workers=workers)
    assert not (tmp_path / "out").exists()


SUBSET = {("setpoint", "pd"), ("setpoint", "smc"), ("hold", "open"), ("hold", "gravity"),
          ("circle", "ctc"), ("circle", "smc")}


def test_build_accepts_a_dict_with_a_subset_of_controllers(study, tmp_path, monkeypatch):
    keep = SUBSET
    results = {k: v for k, v in study.results.items() if k in keep}
    few_figures(monkeypatch)
    index = report.build(results, tmp_path / "sub", gifs=False)
    text = Path(index).read_text(encoding="utf-8")
    t = parse_tables(text)
    assert [r[0] for r in t["table9"]["rows"]] == ["PD", "VSC"]
    assert [r[0] for r in t["table11"]["rows"]] == ["CTC", "VSC"]
    assert [r[0] for r in t["beyond_circle"]["rows"]] == ["CTC", "VSC"]
    _check_joint_table(t["table9"], results, "setpoint", printed.TABLE9)
    _check_task_table(t["table11"], results, "circle", printed.TABLE11)
    assert "ranked by mean joint RMS: VSC, PD (" in verdict(text, "table9")
    assert sorted(p.name for p in (tmp_path / "sub" / "series").iterdir()) == sorted(
        f"{e}_{c}.csv" for e, c in keep)


def test_table9_verdict_compares_like_with_like(study):
    """With only PD and VSC run, the report's order of those two (VSC before PD) is
    ours: the verdict must not say the report's ranking fails."""
    st = report.Study(arm=study.arm, method=study.method,
                      results={k: v for k, v in study.results.items() if k in SUBSET})
    v9 = {t.id: t for t in build_tables(st)}["table9"].verdict
    assert "ranked by mean joint RMS: VSC, PD (" in v9
    assert "does not hold" not in v9, v9


@pytest.mark.parametrize("experiment", ["circle", "setpoint"])
def test_build_of_one_experiment_builds_or_says_why(study, tmp_path, monkeypatch,
                                                    experiment):
    """A dict with the runs of one experiment only: a page, or a ConfigError naming
    what is missing (never an IndexError from inside the table code)."""
    results = {k: v for k, v in study.results.items() if k[0] == experiment}
    few_figures(monkeypatch)
    try:
        index = report.build(results, tmp_path / "one", gifs=False)
    except planarm.ConfigError as exc:
        assert "hold" in str(exc) or "setpoint" in str(exc) or "circle" in str(exc)
        assert leftovers(tmp_path) == []
    else:
        rows = parse_tables(Path(index).read_text(encoding="utf-8"))
        tid = "table11" if experiment == "circle" else "table9"
        assert len(rows[tid]["rows"]) == len(results)


@pytest.mark.parametrize("bad", [
    pytest.param(None, id="none"),
    pytest.param([], id="list"),
    pytest.param({}, id="empty-dict"),
    pytest.param("setpoint", id="string"),
    pytest.param({"setpoint/pd": "RESULT"}, id="string-key"),
    pytest.param({("setpoint", "pd", "x"): "RESULT"}, id="triple-key"),
    pytest.param({("setpoint", "pd"): "not a result"}, id="value-not-a-result"),
    pytest.param({("setpoint", "pd"): "RESULT", ("circle", "pd"): 3.0},
                 id="one-value-not-a-result"),
])
def test_bad_inputs_raise_config_error(study, tmp_path, bad):
    if isinstance(bad, dict):
        bad = {k: (study.get("setpoint", "pd") if v == "RESULT" else v) for k, v in bad.items()}
    with pytest.raises(planarm.ConfigError) as exc:
        report.build(bad, tmp_path / "out", gifs=False)
    assert str(exc.value)
    assert not (tmp_path / "out").exists()
    assert leftovers(tmp_path) == []


def test_out_dir_that_is_a_file_raises_config_error(study, tmp_path):
    f = tmp_path / "afile"
    f.write_text("keep me", encoding="utf-8")
    with pytest.raises(planarm.ConfigError, match="not a directory"):
        report.build(study, f, gifs=False)
    assert f.read_text(encoding="utf-8") == "keep me"


# == 3. the command line ===============================================================
ARM2_TOML = """\
name = "two-link test arm"
gravity = 9.81

[[links]]
length = 1.0
mass = 2.0

[[links]]
length = 0.6
mass = 1.0
"""


@pytest.fixture(scope="module", autouse=True)
def _cli_started(request, tmp_path_factory):
    """Start the ``planarm reproduce`` subprocesses early, when a CLI test is selected,
    so that they run while the in-process tests do. They wait for ``study`` so that the
    compiled kernels are in numba's cache before three interpreters need them."""
    if not any(item.name.startswith("test_cli_") and item.module is request.module
               for item in request.session.items):
        yield None
        return
    request.getfixturevalue("study")
    d = tmp_path_factory.mktemp("cli")
    arm2 = d / "arm2.toml"
    arm2.write_text(ARM2_TOML, encoding="utf-8")
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    argvs = {
        "default": ["reproduce", "--out", str(d / "default"), "--no-open"],
        "rk4": ["reproduce", "--out", str(d / "rk4"), "--no-open", "--method", "rk4",
                "--robustness", "0"],
        "arm2": ["reproduce", "--out", str(d / "arm2"), "--no-open", "--arm", str(arm2)],
    }
    procs = {}
    for k, argv in argvs.items():  # output to files: nobody reads a pipe meanwhile
        with open(d / f"{k}.stdout", "wb") as out, open(d / f"{k}.stderr", "wb") as err:
            procs[k] = subprocess.Popen(BASE + argv, stdout=out, stderr=err, env=env, cwd=d)
    yield {"procs": procs, "dir": d, "runs": {}}
    for p in procs.values():  # only ours, by handle; normally they have all finished
        if p.poll() is None:
            p.kill()
            p.wait()


@pytest.fixture
def cli(_cli_started):
    d, runs = _cli_started["dir"], _cli_started["runs"]
    for k, p in _cli_started["procs"].items():
        if k not in runs:
            rc = p.wait(timeout=600)
            runs[k] = {"rc": rc, "dir": d / k,
                       "out": (d / f"{k}.stdout").read_text(encoding="utf-8"),
                       "err": (d / f"{k}.stderr").read_text(encoding="utf-8")}
    return runs


def _summary_numbers(stdout):
    """{(section, name): planarm value} from the summary lines 'name  report / planarm'."""
    got, section = {}, None
    for line in stdout.splitlines():
        if line.startswith("set point"):
            section = "setpoint"
        elif line.startswith("circle"):
            section = "circle"
        elif line.startswith("  ") and section:
            name, _, ours = line.strip().rpartition(" / ")
            got[(section, re.split(r"\s{2,}", name)[0])] = ours
    return got


def test_cli_reproduce_writes_the_page_and_prints_the_summary(cli):
    r = cli["default"]
    assert r["rc"] == 0, r["err"]
    index = r["dir"] / "index.html"
    assert index.is_file()
    assert f"wrote {index} ({len(report.PLAN) + len(report.BEYOND)} runs, " in r["out"]
    assert "Traceback" not in r["err"]
    data = json.loads((r["dir"] / "metrics.json").read_text(encoding="utf-8"))
    got = _summary_numbers(r["out"])
    want = {}
    for key, run in data["runs"].items():
        exp, c = key.split("/")
        name = printed.NAMES[c]
        if exp == "setpoint":
            want[(exp, name)] = f"{np.mean(run['rms_joint']):.4f}"
        elif exp == "circle":
            want[(exp, name)] = f"{run['rms_task']:.4g}"
    assert got == want
    text = index.read_text(encoding="utf-8")
    tables = parse_tables(text)
    # the reduced robustness study is part of the default page, with its verdict
    assert list(tables) == TABLE_IDS + ["robustness"]
    from planarm.report.robustness import REDUCED

    section = re.search(r'<section id="robustness">(.*?)</section>', text, re.S).group(1)
    assert f"{REDUCED} scenarios per controller" in section
    assert "sliding mode reaches" in verdict(text, "robustness")
    assert [row[2] for row in tables["robustness"]["rows"]] == [str(REDUCED)] * len(
        tables["robustness"]["rows"])
    assert (r["dir"] / "robustness.sqlite").is_file()
    for d in ("figures", "animations", "series", "tables"):
        assert any((r["dir"] / d).iterdir()), d


def test_cli_reproduce_two_link_arm_is_a_usage_error(cli):
    r = cli["arm2"]
    assert r["rc"] == 2
    lines = r["err"].strip().splitlines()
    assert len(lines) == 1, r["err"]
    assert lines[0].startswith("planarm: error: --arm") and "3-link" in lines[0]
    assert "Traceback" not in r["err"]
    assert r["out"] == ""
    assert not r["dir"].exists()


@slow
def test_cli_reproduce_rk4(cli):
    r = cli["rk4"]
    assert r["rc"] == 0, r["err"]
    index = r["dir"] / "index.html"
    text = index.read_text(encoding="utf-8")
    assert "RK4, digital control at 0.001 s" in text
    assert "with rk4." in text
    data = json.loads((r["dir"] / "metrics.json").read_text(encoding="utf-8"))
    assert {run["method"]["method"] for run in data["runs"].values()} == {"rk4"}
    assert {run["method"]["control_dt"] for run in data["runs"].values()} == {0.001}
    assert 'id="robustness"' not in text and not (r["dir"] / "robustness.sqlite").exists()
    t9 = parse_tables(text)["table9"]
    assert len(t9["rows"]) == sum(k.startswith("setpoint/") for k in data["runs"])


def test_a_site_directory_named_at_the_systems_limit_is_built_and_replaced(tmp_path):
    # its build directory out_dir.partial-PID beside it was a raw OSError (name too long)
    import planarm
    from planarm import report
    from planarm._files import name_max
    from planarm.errors import ConfigError

    res = planarm.simulate(planarm.PlanarArm.seed(), planarm.controllers.OpenLoop(),
                           planarm.reference.Hold([0.1, 0.2, 0.3]), 0.02)
    limit = name_max(tmp_path)
    out = tmp_path / ("s" * limit)
    for _ in range(2):   # built, then replaced (through out_dir.old-PID, as long)
        path = report.build({("hold", "open"): res}, out, gifs=False, workers=0)
        assert os.path.isfile(path)
        assert [p.name for p in tmp_path.iterdir()] == [out.name]
    with pytest.raises(ConfigError, match=r": the file name is longer than the system "
                                          rf"allows \({limit + 1} bytes, at most {limit}\)"):
        report.build({("hold", "open"): res}, tmp_path / ("s" * (limit + 1)), gifs=False,
                     workers=0)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]
