"""``planarm.report.reasons``: every cell that differs from the report has a reason,
and every reason's number is computed.

* each comparison table's cells are checked against the tolerance written out here
  (half a unit of the report's last printed digit, plus 2 % on the simulated tables):
  a cell beyond it has a reason on the table, in its HTML (the Δ cell links to it)
  and in its Markdown; a cell within it has none;
* a reason that says "explained" has a hypothesis whose number is within tolerance
  of the report's on every cell of the same run; "unexplained" says so and lists
  every number tried;
* each documented cause's number changes when its hypothesis's parameters change;
* some hypothesis numbers are checked against independent closed forms (the FK of a
  0.5 m third link, the gains of the report's printed maxima, the linear closed loop
  of computed torque, the Minkowski bound of Table 12).
"""

from __future__ import annotations

import html as _html
import inspect
import math
import re

import numpy as np
import pytest

from planarm import experiments
from planarm.report import printed, run_study
from planarm.report import reasons as R
from planarm.report.tables import build_tables

SIMULATED = {"table9", "table10", "table11", "table12"}
#: decimals the report printed (read off its text: 1.375, 30.01, 9.7058, 97.058, 0.1659)
PRINTED_DECIMALS = {("section3", "fk"): 3, ("section3", "ik"): 2, ("section3", "M"): 4,
                    ("section3", "G"): 4, ("table5", "M_ii,max"): 4, ("table5", "K_d"): 3,
                    ("table5", "K_p"): 3, ("table8", ""): 2}


def my_tolerance(table, row, column, report):
    d = PRINTED_DECIMALS.get((table, column))
    if d is None:
        d = next((v for (t, p), v in PRINTED_DECIMALS.items() if t == table and p
                  and row.startswith(p)), 4)
    # half a unit inclusive (a relative 1e-9 for binary rounding), plus 2 % if simulated
    return 0.5 * 10.0 ** -d * (1 + 1e-9) + (0.02 if table in SIMULATED else 0.0) * abs(report)


@pytest.fixture(scope="module")
def study():
    return run_study(interaction=False)


@pytest.fixture(scope="module")
def tables(study):
    return {t.id: t for t in build_tables(study)}


def compared_cells(table):
    """(row key, column label, report, planarm) of every report/planarm pair."""
    for j, col in enumerate(table.columns):
        if col == "report" or col.startswith("report "):
            label = col[len("report"):].strip()
            for row, key in zip(table.rows, table.keys):
                rep, ours = row[j], row[j + 1]
                if isinstance(rep, (int, float)) and isinstance(ours, (int, float)):
                    yield key, label, float(rep), float(ours)


def test_tolerance_is_the_stated_one():
    assert R.tolerance("table9", "pd", "q1", 0.0721) == pytest.approx(0.5e-4 + 0.02 * 0.0721)
    assert R.tolerance("table5", "2", "K_p", 36.673) >= abs(25 * 1.4669 - 36.673)
    assert R.tolerance("section3", "ik_q1", "", 30.01) == pytest.approx(0.005)
    assert R.tolerance("section3", "fk_x", "", 1.375) == pytest.approx(0.0005)
    assert R.tolerance("table5", "1", "K_d", 97.058) == pytest.approx(0.0005)
    assert "0.02·|report|" in R.tolerance_text("table9")
    assert "%" not in R.tolerance_text("section3")


def test_every_differing_cell_has_a_reason_and_no_other_does(tables):
    n_differ = 0
    for tid in ("section3", "table5", "table8", "table9", "table10", "table11", "table12"):
        t = tables[tid]
        assert t.keys and len(t.keys) == len(t.rows), tid
        for key, label, rep, ours in compared_cells(t):
            differs = abs(ours - rep) > my_tolerance(tid, key, label, rep)
            assert ((key, label) in t.reasons) == differs, (tid, key, label, rep, ours)
            n_differ += differs
    assert n_differ == sum(len(t.reasons) for t in tables.values())
    # the rows issue 12 names all differ and all have one
    for cell in [("table9", "smc", "q1"), ("table9", "ctc", "q1"), ("table10", "open", "q1"),
                 ("table12", "open", ""), ("table11", "ctc", "")]:
        assert (cell[1], cell[2]) in tables[cell[0]].reasons, cell


def test_reason_text_quotes_the_numbers_and_every_hypothesis_tried(tables):
    for t in tables.values():
        for r in t.reasons.values():
            text = r.text()
            assert text.startswith(f"{r.label}: report {R._fmt(r.report)}, planarm "
                                   f"{R._fmt(r.planarm)}. ")
            for tried in r.tried:
                assert R._fmt(tried.value) in text, (r.anchor, tried.hypothesis.id)
            if r.status == "unexplained":
                assert f"Unexplained: planarm's value is {R._fmt(r.planarm)}" in text
            assert r.status in ("explained", "known cause", "unexplained")


def test_status_follows_the_numbers(tables):
    for t in tables.values():
        for r in t.reasons.values():
            hits = [x for x in r.tried if x.reproduces]
            assert (r.status == "explained") == bool(hits), r.anchor
            for x in hits:
                assert abs(x.value - r.report) <= r.tol
                # and on every other cell of the same run that the hypothesis computes
                for other in (o for tt in tables.values() for o in tt.reasons.values()
                              if R.run_of(o.table, o.row) == R.run_of(r.table, r.row)):
                    same = [y for y in other.tried if y.hypothesis.id == x.hypothesis.id]
                    assert all(abs(y.value - other.report) <= other.tol for y in same), (
                        r.anchor, other.anchor)
            if r.status == "known cause":
                gap = abs(r.planarm - r.report)
                assert any(x.hypothesis.known and
                           gap - abs(x.value - r.report) >= R.PART * gap for x in r.tried)


def test_one_cell_matching_alone_does_not_explain_its_run(tables):
    """A hypothesis landing on one joint of a run and missing the others is shown as
    such, not as an explanation."""
    for t in tables.values():
        for r in t.reasons.values():
            for x in r.tried:
                if x.cell_match and not x.reproduces:
                    assert "this cell alone" in r.text()


def _perturbed(h):
    """``h`` with each parameter changed: numbers scaled by 1.1, flags flipped."""
    sig = inspect.signature(h.fn)
    params = {k: p.default for k, p in list(sig.parameters.items())[1:]} | h.params
    changed = {}
    for k, v in params.items():
        if isinstance(v, bool):
            changed[k] = not v
        elif isinstance(v, (int, float)):
            changed[k] = v * 1.1 + (0.1 if v == 0 else 0.0)
        elif isinstance(v, tuple) and all(isinstance(a, (int, float)) for a in v):
            changed[k] = tuple(a * 1.1 for a in v)
    return changed


def test_known_cause_numbers_are_computed_from_their_hypothesis(study, tables):
    ctx = R._Context(study)
    used = {x.hypothesis.id: x.hypothesis for t in tables.values() for r in t.reasons.values()
            for x in r.tried if x.hypothesis.known and (x.reproduces or x.closes)}
    assert {"a3_0.5", "printed_maxima", "pd_gravity", "circle_on_path"} <= set(used)
    for hid, h in used.items():
        base = h.compute(ctx)
        changes = _perturbed(h)
        assert changes, hid
        moved = False
        for k, v in changes.items():
            other = h.with_params(**{k: v}).compute(ctx)
            moved |= any(not np.isclose(other.get(cell, {}).get(col, np.nan), val,
                                        rtol=1e-9, atol=1e-15)
                         for cell, cols in base.items() for col, val in cols.items())
        assert moved, hid


def test_every_hypothesis_applies_to_some_cell(study):
    ctx = R._Context(study)
    for h in R.HYPOTHESES:
        cells = h.compute(ctx)
        assert cells, h.id
        for (tid, row), cols in cells.items():
            assert all(math.isfinite(v) for v in cols.values()), (h.id, tid, row)


def test_short_third_link_reproduces_the_fk_example(tables):
    x = np.cos(np.radians(30)) + np.cos(np.radians(75)) + 0.5 * np.cos(np.radians(60))
    y = np.sin(np.radians(30)) + np.sin(np.radians(75)) + 0.5 * np.sin(np.radians(60))
    for key, want in (("fk_x", x), ("fk_y", y)):
        r = tables["section3"].reasons[(key, "")]
        hit = next(t for t in r.tried if t.hypothesis.id == "a3_0.5")
        assert hit.value == pytest.approx(want, abs=1e-12)
        assert r.status == "explained"


def test_printed_maxima_give_the_printed_gains(tables):
    for k in range(3):
        for col, want in (("K_d", 10.0 * printed.M_MAX[k]), ("K_p", 25.0 * printed.M_MAX[k])):
            r = tables["table5"].reasons[(str(k + 1), col)]
            hit = next(t for t in r.tried if t.hypothesis.id == "printed_maxima")
            assert hit.value == pytest.approx(want, rel=1e-14)


def test_ctc_cells_are_the_linear_closed_loop_whatever_the_plant(study, tables):
    """Computed torque with an exact model: e'' + kd e' + kp e = 0, solved here in
    closed form (the eigen-decomposition of the 2x2 companion matrix per joint)."""
    res = study.get("setpoint", "ctc")
    kp, kd = np.asarray(res.controller["kp"]), np.asarray(res.controller["kd"])
    sp = experiments.get("setpoint")
    e0 = np.asarray(sp.q0) - np.asarray(sp.reference.q_d)
    t = np.linspace(0.0, 5.0, 501)
    want = []
    for i in range(3):
        A = np.array([[0.0, 1.0], [-kp[i], -kd[i]]])
        w, V = np.linalg.eig(A)
        c = np.linalg.solve(V, [e0[i], 0.0])
        e = np.real((V[0] * c) @ np.exp(np.outer(w, t)))
        want.append(np.sqrt(np.mean(e ** 2)))
    np.testing.assert_allclose(res.metrics().rms_joint, want, rtol=1e-6)
    for i in range(3):
        r = tables["table9"].reasons[("ctc", f"q{i + 1}")]
        other = next(x for x in r.tried if x.hypothesis.id == "any_plant")
        assert other.value == pytest.approx(want[i], rel=1e-6)


def test_table12_bound_is_minkowskis(tables, study):
    a1, a2, a3 = study.arm.lengths
    q1, q2, q3 = printed.TABLE10["open"]
    want = (a1 + a2 + a3) * q1 + (a2 + a3) * q2 + a3 * q3
    r = tables["table12"].reasons[("open", "")]
    b = next(x for x in r.tried if x.hypothesis.kind == "bound")
    assert b.value == pytest.approx(want, rel=1e-14)
    assert b.value < printed.TABLE12["open"]
    assert "do not allow its value" in r.text()
    assert "hold_bound" in r.errata


def test_ode45_steps_emulation_is_the_rms_of_its_points():
    """On e'' = -e (cos t), points clustered by the solver give the mean of cos^2 over
    them, which for a long span approaches 1/2."""
    def rhs(t, s):
        return np.array([s[3], s[4], s[5], -s[0], -s[1], -s[2]])

    v = R.ode45_steps_rms(rhs, np.array([1.0, 2.0, 0.0]), 200 * np.pi, rtol=1e-8,
                          atol=1e-10)
    np.testing.assert_allclose(v, [np.sqrt(0.5), 2 * np.sqrt(0.5), 0.0], rtol=2e-2,
                               atol=1e-12)


def test_html_links_every_differing_cell_to_its_reason(tables):
    for tid in ("section3", "table5", "table9", "table10", "table11", "table12"):
        t = tables[tid]
        page = t.to_html()
        ids = set(re.findall(r'<li id="([^"]+)" class="reason', page))
        links = set(re.findall(r'<td class="diff differs [a-z-]+"><a href="#([^"]+)">', page))
        assert ids == links == {r.anchor for r in t.reasons.values()}, tid
        for r in t.reasons.values():
            assert _html.escape(r.text()) in page
        within = page.count('class="diff within"')
        compared = sum(1 for _ in compared_cells(t))
        assert within == compared - len(t.reasons), tid
        md = t.to_markdown()
        if t.reasons:
            assert "Why the cells differ:" in md and all(r.text() in md
                                                         for r in t.reasons.values())


def test_errata_link_to_the_cells_they_act_on(study, tmp_path):
    import planarm.report as report

    path = report.build(study, tmp_path / "site", gifs=False, workers=0)
    with open(path, encoding="utf-8") as fh:
        page = fh.read()
    errata = re.search(r'<ol class="errata">(.*?)</ol>', page, re.S).group(1)
    reason_ids = set(re.findall(r'<li id="(r-[^"]+)" class="reason', page))
    links = re.findall(r'href="#(r-[^"]+)"', errata)
    assert links and set(links) <= reason_ids
    for e in re.findall(r'href="#erratum-([^"]+)"', page):
        assert f'id="erratum-{e}"' in page, e
    all_reasons = R.reasons_for(study)
    for e, rs in R.by_erratum(all_reasons).items():
        item = re.search(rf'<li id="erratum-{re.escape(e)}">(.*?)</li>', errata, re.S)
        assert item, e
        assert {r.anchor for r in rs} == set(re.findall(r'href="#(r-[^"]+)"', item.group(1)))
