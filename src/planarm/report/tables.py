"""The report's tables, recomputed, each value beside the report's printed one.

Where the report printed one number, a table has three columns: the report's,
planarm's, and the difference (planarm - report). Every planarm number is read
from the study's results when the table is built; verdicts are generated from
them.
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .. import validation
from .._text import markdown_cell
from ..design import max_inertia_gains
from ..controllers import make
from . import printed
from .printed import NAMES

if TYPE_CHECKING:
    from ..metrics import Metrics
    from ..result import Result
    from .reasons import Reason
    from .study import Study

__all__ = ["Table", "build_tables"]

#: a table cell: text, a number, or None (no value: "—")
Cell = str | float | None


@dataclass
class Table:
    """A table: a header, rows of cells (str, float or None), a note and a verdict."""

    id: str
    title: str
    columns: list[str]
    rows: Sequence[Sequence[Cell]]
    note: str = ""
    verdict: str = ""
    report_table: str = ""
    digits: int = 4
    sig: bool = False
    groups: list[tuple[str, int]] = field(default_factory=list)  # (label, span) header groups
    #: one key per row (a controller, ``"fk_x"``, a joint number) naming the row's
    #: cells for :mod:`planarm.report.reasons`; empty for tables without comparisons
    keys: list[str] = field(default_factory=list)
    #: ``{(row key, column label): Reason}`` of the cells that differ from the report
    reasons: dict[tuple[str, str], Reason] = field(default_factory=dict)

    def fmt(self, v: Cell) -> str:
        if v is None:
            return "—"
        if isinstance(v, str):
            return v
        v = float(v)
        if math.isnan(v):
            return "n/a"
        if self.sig:
            return f"{v:.{self.digits}g}"
        if v != 0 and abs(v) < 0.5 * 10 ** -self.digits:
            return f"{v:.2e}"
        return f"{v:.{self.digits}f}"

    def to_markdown(self) -> str:
        lines = [f"**{self.title}**", "", "| " + " | ".join(self.columns) + " |",
                 "|" + "|".join("---" for _ in self.columns) + "|"]
        cell = markdown_cell   # no raw HTML, no column break from a (sweep) label
        lines[2] = "| " + " | ".join(cell(c) for c in self.columns) + " |"
        for row in self.rows:
            lines.append("| " + " | ".join(cell(self.fmt(c)) for c in row) + " |")
        if self.verdict:   # it may quote labels: no raw HTML either
            lines += ["", html.escape(self.verdict, quote=False)]
        if self.reasons:
            from .reasons import reasons_markdown

            lines += ["", "Why the cells differ:", "", reasons_markdown(self).rstrip("\n")]
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for row in self.rows:
            w.writerow(["" if c is None else (c if isinstance(c, str) else repr(float(c)))
                        for c in row])
        return buf.getvalue()

    def to_html(self) -> str:
        out = [f'<table id="{self.id}" class="cmp">',
               f"<caption>{html.escape(self.title)}</caption><thead>"]
        if self.groups:
            out.append("<tr>" + "".join(
                f'<th colspan="{span}">{html.escape(label)}</th>' for label, span in self.groups)
                + "</tr>")
        out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in self.columns)
                   + "</tr></thead><tbody>")
        from .reasons import anchor, reasons_html

        labels = {j: col[len("Δ"):].strip() for j, col in enumerate(self.columns)
                  if col.startswith("Δ")}
        labels = {j: ("" if lab.startswith("(") else lab) for j, lab in labels.items()}
        for i, row in enumerate(self.rows):
            cells = []
            key = self.keys[i] if i < len(self.keys) else None
            for j, c in enumerate(row):
                cls = ""
                col = self.columns[j]
                text = html.escape(self.fmt(c))
                if col.startswith("report"):
                    cls = ' class="rep"'
                elif col.startswith("Δ"):
                    r = self.reasons.get((key, labels[j])) if key is not None else None
                    if r is not None and key is not None:
                        cls = f' class="diff differs {r.status.replace(" ", "-")}"'
                        text = f'<a href="#{anchor(self.id, key, labels[j])}">{text}</a>'
                    elif c is not None and key is not None and self.keys:
                        cls = ' class="diff within"'
                    else:
                        cls = ' class="diff"'
                elif col.startswith("planarm"):
                    cls = ' class="ours"'
                cells.append(f"<td{cls}>{text}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</tbody></table>")
        if self.note:
            out.append(f'<p class="note">{html.escape(self.note)}</p>')
        if self.verdict:
            out.append(f'<p class="verdict"><b>Verdict.</b> {html.escape(self.verdict)}</p>')
        if self.keys:
            out.append(reasons_html(self))
        return "\n".join(out)


def _cmp(report: float | None, ours: float) -> list[Cell]:
    """[report, ours, ours - report] (report may be None)."""
    if report is None:
        return [None, ours, None]
    return [report, ours, float(ours) - float(report)]


def _run(study: Study, experiment: str, controller: str) -> Result:
    """The study's run of ``controller`` on ``experiment`` (one ``study.controllers``
    lists)."""
    res = study.get(experiment, controller)
    assert res is not None, f"the study has no run {experiment!r} / {controller!r}"
    return res


def _mean(x: Sequence[float] | NDArray[np.float64]) -> float:
    return float(np.mean(x))


def _rank(values: Mapping[str, float], better_low: bool = True) -> list[str]:
    return sorted(values, key=lambda k: values[k] if better_low else -values[k])


def _names(keys: Iterable[str]) -> str:
    return ", ".join(NAMES.get(k, k) for k in keys)


# -- individual tables ---------------------------------------------------------------
def table_params(study: Study) -> list[Table]:
    arm = study.arm
    com, inertia = arm.com, arm.inertia
    assert com is not None and inertia is not None   # (PlanarArm fills in the defaults)
    t1 = Table("table1", "Table 1: Denavit-Hartenberg parameters", ["i", "θ_i", "d_i [m]",
               "a_i [m]", "α_i"],
               [[str(k + 1), f"q{k + 1}", 0.0, float(arm.lengths[k]), 0.0] for k in range(arm.n)],
               report_table="Table 1", digits=3)
    t2 = Table("table2", "Table 2: physical and inertial parameters (centre of mass and "
               "inertia: homogeneous links, the report's assumption of section 2.2)",
               ["link", "length a_k [m]", "mass m_k [kg]", "COM r_k [m]",
                "inertia I_k [kg m²] about the COM"],
               [[str(k + 1), float(arm.lengths[k]), float(arm.masses[k]), float(com[k]),
                 float(inertia[k])] for k in range(arm.n)], report_table="Table 2")
    return [t1, t2]


def table_section3(study: Study) -> list[Table]:
    s = validation.section3(study.arm)
    rows: list[Sequence[Cell]] = []
    labels = ("x [m]", "y [m]", "φ [deg]")
    ours = (s.pose[0], s.pose[1], np.rad2deg(s.pose[2]))
    for lab, rep, o in zip(labels, validation.REPORT_FK, ours):
        rows.append([f"FK at [30, 45, -15] deg: {lab}"] + _cmp(rep, o))
    for k in range(3):
        rows.append([f"IK round trip: q{k + 1} [deg]"]
                    + _cmp(validation.REPORT_IK[k], np.rad2deg(s.q_ik[k])))
    for i in range(3):
        for j in range(i, 3):
            rows.append([f"M{i + 1}{j + 1} at [14, 14, -9] deg [kg m²]"]
                        + _cmp(validation.REPORT_M[i][j], s.M[i, j]))
    for i in range(3):
        rows.append([f"G{i + 1} at [14, 14, -9] deg [N m]"] + _cmp(validation.REPORT_G[i], s.G[i]))
    keys = (["fk_x", "fk_y", "fk_phi"] + [f"ik_q{k + 1}" for k in range(3)]
            + [f"M{i + 1}{j + 1}" for i in range(3) for j in range(i, 3)]
            + [f"G{i + 1}" for i in range(3)])
    return [Table("section3", "Section 3: kinematic and dynamic model validation",
                  ["quantity", "report", "planarm", "Δ (planarm - report)"], rows,
                  note=" ".join(validation.REASONS.values()), report_table="Section 3",
                  keys=keys)]


def table_gains(study: Study) -> list[Table]:
    arm = study.arm
    d = max_inertia_gains(arm, zeta=1.0, wn=5.0)
    rows: list[Sequence[Cell]] = []
    for k in range(arm.n):
        rep = (printed.M_MAX[k], printed.KD[k], printed.KP[k]) if k < 3 and arm.n == 3 \
            else (None, None, None)
        rows.append([str(k + 1)] + _cmp(rep[0], d.m_max[k]) + _cmp(rep[1], d.kd[k])
                    + _cmp(rep[2], d.kp[k]))
    cols = ["joint"]
    for q in ("M_ii,max", "K_d", "K_p"):
        cols += [f"report {q}", f"planarm {q}", f"Δ {q}"]
    wn_eff = np.sqrt(d.kp)
    zeta_eff = d.kd / (2 * wn_eff)
    where = "; ".join(f"M{k + 1}{k + 1} at q = [" + ", ".join(
        f"{a:.0f}" for a in np.rad2deg(d.q_at_max[k])) + "] deg" for k in range(arm.n))
    t = Table("table5", "Tables 5-7: maximum diagonal inertia and the PD / CTC / impedance "
              "gains (ζ = 1, ω_n = 5 rad/s)", cols, rows, report_table="Tables 5, 6, 7",
              note=f"{printed.ERRATA['m_max']} Maxima found: {where}.",
              keys=[str(k + 1) for k in range(arm.n)])
    t.verdict = (
        f"The report's maxima are {'higher' if printed.M_MAX[2] > d.m_max[2] else 'lower'} "
        f"than its arm's for joint 3 ({printed.M_MAX[2]:.4f} vs {d.m_max[2]:.4f}) and "
        f"{'lower' if printed.M_MAX[0] < d.m_max[0] else 'higher'} for joints 1-2, so every "
        f"gain differs. In computed torque and impedance these gains give each joint "
        f"ω_n = sqrt(K_p) = [{', '.join(f'{w:.2f}' for w in wn_eff)}] rad/s and "
        f"ζ = K_d / (2 sqrt(K_p)) = [{', '.join(f'{z:.2f}' for z in zeta_eff)}], "
        f"not the designed 5 rad/s and 1. {printed.ERRATA['gains_model_based']}")
    smc = make("smc", arm).gains() if arm.n == 3 else None
    rows8: list[Sequence[Cell]] = []
    if smc is not None:
        for k in range(3):
            rows8.append([str(k + 1)] + _cmp(printed.SMC_LAMBDA[k], float(smc["lam"]))
                         + _cmp(printed.SMC_KS[k], float(smc["ks"][k])) + _cmp(printed.SMC_EPS,
                                                                               smc["eps"]))
    cols8 = ["joint"]
    for q in ("λ_i", "K_s,i", "ε"):
        cols8 += [f"report {q}", f"planarm {q}", f"Δ {q}"]
    t8 = Table("table8", "Table 8: sliding-mode (VSC) parameters", cols8, rows8,
               report_table="Table 8",
               note="We use the report's Table 8 values as given (λ = 2 ζ ω_n = 10).",
               keys=[str(k + 1) for k in range(len(rows8))])
    return [t, t8]


def _joint_table(study: Study, experiment: str,
                 printed_values: Mapping[str, Sequence[float]], tid: str, title: str,
                 report_table: str, extra: str) -> tuple[Table, dict[str, list[float]]]:
    rows: list[Sequence[Cell]] = []
    ours: dict[str, list[float]] = {}
    keys = list(study.controllers(experiment))
    for c in keys:
        res = _run(study, experiment, c)
        rms = res.metrics().rms_joint
        ours[c] = rms
        rep = printed_values.get(c)
        row: list[Cell] = [NAMES.get(c, c)
                           + ("" if c in printed_values else " (not in the report)")]
        for k in range(3):
            row += _cmp(None if rep is None else rep[k], rms[k])
        rows.append(row)
    cols = ["controller"]
    for k in range(3):
        cols += [f"report q{k + 1}", f"planarm q{k + 1}", f"Δ q{k + 1}"]
    t = Table(tid, title, cols, rows, report_table=report_table, note=extra, keys=keys)
    return t, ours


def _ranking_verdict(ours: Mapping[str, float], report: Mapping[str, float], what: str) -> str:
    """Compare our ranking with the report's on the controllers both have."""
    common = [c for c in ours if c in report]
    if len(common) < 2:
        return ""
    rank = _rank({c: ours[c] for c in common})
    rep_rank = _rank({c: report[c] for c in common})
    count = "the report's four controllers" if len(common) == 4 else \
        f"the {len(common)} controllers the report also ran"
    return (f"Among {count}, ranked by {what}: {_names(rank)} (the report: "
            f"{_names(rep_rank)}). " + ("The report's ranking holds. " if rank == rep_rank
                                        else "The report's ranking does not hold in our "
                                             "simulation. "))


def table_comparisons(study: Study) -> list[Table]:
    tables: list[Table] = []
    if study.controllers("setpoint"):
        t9, ours9 = _joint_table(study, "setpoint", printed.TABLE9, "table9",
                                 "Table 9: joint-space RMS errors [rad], set-point regulation",
                                 "Table 9", printed.ERRATA["pd_gravity"] + " "
                                 + printed.ERRATA["impedance"])
        mean9 = {c: _mean(v) for c, v in ours9.items()}
        same_ctc_imp = ("ctc" in ours9 and "impedance" in ours9
                        and np.allclose(ours9["ctc"], ours9["impedance"], rtol=1e-9,
                                        atol=1e-12))
        best_all = _rank(mean9)
        t9.verdict = (
            _ranking_verdict(mean9, {c: _mean(v) for c, v in printed.TABLE9.items()},
                             "mean joint RMS")
            + ("Computed torque and impedance give identical errors, as their laws are the "
               "same. " if same_ctc_imp else "")
            + f"Over all controllers run, the lowest mean joint RMS is "
              f"{NAMES.get(best_all[0], best_all[0])}'s ({mean9[best_all[0]]:.4f} rad).")
        tables.append(t9)

    if study.controllers("hold"):
        t10, ours10 = _joint_table(study, "hold", printed.TABLE10, "table10",
                                   "Table 10: joint-space RMS errors [rad], static holding",
                                   "Table 10", "Holding q0 = [14, 5, -9] deg from rest for 5 s; "
                                   "RMS relative to the initial pose.")
        if "gravity" in ours10 and "open" in ours10:
            g, o = _mean(ours10["gravity"]), _mean(ours10["open"])
            holds = g < o
            t10.verdict = (
                f"Gravity compensation: mean RMS {g:.1e} rad; open loop: {o:.4f} rad. "
                + ("Gravity compensation holds the pose and the open-loop arm falls: the "
                   "report's qualitative claim holds; " if holds else
                   "Gravity compensation does not beat open loop here: the report's claim "
                   "does not hold; ")
                + f"its open-loop numbers (mean {_mean(printed.TABLE10['open']):.4f} rad) "
                  f"differ from ours.")
        tables.append(t10)

    for exp, prn, tid, title, rt in (
            ("circle", printed.TABLE11, "table11",
             "Table 11: task-space RMS position errors [m], circle tracking", "Table 11"),
            ("hold", printed.TABLE12, "table12",
             "Table 12: task-space RMS errors [m], static holding", "Table 12")):
        if not study.controllers(exp):
            continue
        rows: list[Sequence[Cell]] = []
        ours: dict[str, float] = {}
        for c in study.controllers(exp):
            v = _run(study, exp, c).metrics().rms_task
            ours[c] = v
            rows.append([NAMES.get(c, c) + ("" if c in prn else " (not in the report)")]
                        + _cmp(prn.get(c), v))
        t = Table(tid, title, ["controller", "report", "planarm", "Δ (planarm - report)"],
                  rows, report_table=rt, keys=list(study.controllers(exp)))
        if exp == "circle":
            t.note = printed.ERRATA["circle_start"]
            best = _rank(ours)[0]
            sag = ""
            if "pd" in ours:
                sag = f" PD without gravity compensation ({ours['pd']:.3g} m)"
                if "pdg" in ours:
                    sag += f" against PD + gravity ({ours['pdg']:.3g} m)"
                sag += "."
            t.verdict = (_ranking_verdict(ours, prn, "task-space RMS")
                         + f"The lowest error is {NAMES.get(best, best)}'s ({ours[best]:.2e} m)."
                         + sag)
        else:
            if "gravity" in ours and "open" in ours:
                t.verdict = (f"Gravity compensation keeps the end effector in place "
                             f"({ours['gravity']:.1e} m); open loop drifts {ours['open']:.3f} m "
                             f"RMS (the report: {prn['open']} m).")
        tables.append(t)
    return tables


def _first_step(res: Result) -> float:
    """The torque step of the first control tick, sum_i |tau_i(t_1) - tau_i(t_0)| [N m]."""
    tau = np.asarray(res.tau)
    return float(np.sum(np.abs(tau[1] - tau[0]))) if len(tau) > 1 else 0.0


def table_beyond(study: Study) -> list[Table]:
    """Effort, peak torque, the initial torque step, chattering and settling: the
    comparison beyond RMS."""
    from ..metrics import CHATTER_SKIP, chattering_hf

    tables: list[Table] = []
    for exp in ("setpoint", "circle"):
        rows: list[Sequence[Cell]] = []
        data: dict[str, tuple[Metrics, float, float]] = {}
        for c in study.controllers(exp):
            res = _run(study, exp, c)
            m = res.metrics()
            data[c] = (m, _first_step(res), chattering_hf(res.t, res.tau, skip=1.0))
            st = "—" if m.settling_time is None else (
                "never" if any(np.isnan(m.settling_time)) else f"{max(m.settling_time):.2f}")
            rows.append([NAMES.get(c, c), _mean(m.rms_joint), m.rms_task, m.effort,
                         max(m.peak_torque), data[c][1], m.chattering, m.chattering_hf, st])
        t = Table(f"beyond_{exp}", f"Beyond RMS: effort, peak torque, initial step and "
                  f"chattering ({'set point' if exp == 'setpoint' else 'circle'})",
                  ["controller", "mean joint RMS [rad]", "task RMS [m]",
                   "effort ∫Στ² dt [N²m²s]", "peak |τ| [N m]",
                   "first-tick step Σ|Δτ| [N m]", "torque variation [N m/s]",
                   f"chattering, high-pass, t ≥ {CHATTER_SKIP:g} s [N m/s]",
                   "settling 2% [s]"], rows, digits=4, sig=True,
                  note=("Torque variation is the total variation of τ per second, "
                        "sum_i sum_k |τ_i(k+1) - τ_i(k)| / T: it counts the initial torque "
                        "step (the first-tick column) as much as chattering. The chattering "
                        "column leaves out the first "
                        f"{CHATTER_SKIP:g} s and the slow part of τ: the total variation per "
                        "second of τ minus its 0.1 s centred moving average "
                        "(planarm.metrics.chattering_hf)."))
        if data:
            low_eff = min(data, key=lambda c: data[c][0].effort if c != "open" else np.inf)
            chat = max(data, key=lambda c: data[c][0].chattering_hf)
            var = max(data, key=lambda c: data[c][0].chattering)
            step = max(data, key=lambda c: data[c][1])
            peak = max(data, key=lambda c: max(data[c][0].peak_torque))
            late = max(data, key=lambda c: data[c][2])
            t.verdict = (
                f"Excluding open loop, {NAMES.get(low_eff)} uses the least effort "
                f"({data[low_eff][0].effort:.4g} N²m²s); {NAMES.get(peak)} needs the largest "
                f"torque ({max(data[peak][0].peak_torque):.4g} N m). "
                f"The largest torque variation is {NAMES.get(var)}'s "
                f"({data[var][0].chattering:.4g} N m/s), "
                + ("almost all of it its initial step"
                   if data[var][0].chattering_hf < 0.1 * data[var][0].chattering else
                   "much of it after the first ticks")
                + f" ({NAMES.get(step)} has the largest first-tick step, "
                  f"{data[step][1]:.4g} N m). Without the initial step, "
                  f"{NAMES.get(chat)} chatters most ({data[chat][0].chattering_hf:.4g} N m/s "
                  f"high-pass after {CHATTER_SKIP:g} s); after 1 s the most is "
                  f"{NAMES.get(late)}'s {data[late][2]:.3g} N m/s. Low RMS is bought with "
                  f"torque: compare the columns before choosing a controller.")
        tables.append(t)
    return tables


def build_tables(study: Study, *, reasons: bool = True) -> list[Table]:
    """All tables, in the report's order; with ``reasons``, each comparison table's
    differing cells carry their :class:`~planarm.report.reasons.Reason`
    (``table.reasons``)."""
    tables = (table_params(study) + table_section3(study) + table_gains(study)
              + table_comparisons(study) + table_beyond(study))
    if reasons:
        from .reasons import attach

        attach(tables, study)
    return tables
