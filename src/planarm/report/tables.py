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
from dataclasses import dataclass, field

import numpy as np

from .. import validation
from .._text import markdown_cell
from ..design import max_inertia_gains
from ..controllers import make
from . import printed
from .printed import NAMES

__all__ = ["Table", "build_tables"]


@dataclass
class Table:
    """A table: a header, rows of cells (str, float or None), a note and a verdict."""

    id: str
    title: str
    columns: list
    rows: list
    note: str = ""
    verdict: str = ""
    report_table: str = ""
    digits: int = 4
    sig: bool = False
    groups: list = field(default_factory=list)  # (label, span) header groups

    def fmt(self, v) -> str:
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
        for row in self.rows:
            cells = []
            for j, c in enumerate(row):
                cls = ""
                col = self.columns[j]
                if col.startswith("report"):
                    cls = ' class="rep"'
                elif col.startswith("Δ"):
                    cls = ' class="diff"'
                elif col.startswith("planarm"):
                    cls = ' class="ours"'
                cells.append(f"<td{cls}>{html.escape(self.fmt(c))}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</tbody></table>")
        if self.note:
            out.append(f'<p class="note">{html.escape(self.note)}</p>')
        if self.verdict:
            out.append(f'<p class="verdict"><b>Verdict.</b> {html.escape(self.verdict)}</p>')
        return "\n".join(out)


def _cmp(report, ours):
    """[report, ours, ours - report] (report may be None)."""
    if report is None:
        return [None, ours, None]
    return [report, ours, float(ours) - float(report)]


def _mean(x):
    return float(np.mean(x))


def _rank(values: dict, better_low=True) -> list:
    return sorted(values, key=lambda k: values[k] if better_low else -values[k])


def _names(keys):
    return ", ".join(NAMES.get(k, k) for k in keys)


# -- individual tables ---------------------------------------------------------------
def table_params(study) -> list[Table]:
    arm = study.arm
    t1 = Table("table1", "Table 1: Denavit-Hartenberg parameters", ["i", "θ_i", "d_i [m]",
               "a_i [m]", "α_i"],
               [[str(k + 1), f"q{k + 1}", 0.0, float(arm.lengths[k]), 0.0] for k in range(arm.n)],
               report_table="Table 1", digits=3)
    t2 = Table("table2", "Table 2: physical and inertial parameters (centre of mass and "
               "inertia: homogeneous links, the report's assumption of section 2.2)",
               ["link", "length a_k [m]", "mass m_k [kg]", "COM r_k [m]",
                "inertia I_k [kg m²] about the COM"],
               [[str(k + 1), float(arm.lengths[k]), float(arm.masses[k]), float(arm.com[k]),
                 float(arm.inertia[k])] for k in range(arm.n)], report_table="Table 2")
    return [t1, t2]


def table_section3(study) -> list[Table]:
    s = validation.section3(study.arm)
    rows = []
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
    return [Table("section3", "Section 3: kinematic and dynamic model validation",
                  ["quantity", "report", "planarm", "Δ (planarm - report)"], rows,
                  note=" ".join(validation.REASONS.values()), report_table="Section 3")]


def table_gains(study) -> list[Table]:
    arm = study.arm
    d = max_inertia_gains(arm, zeta=1.0, wn=5.0)
    rows = []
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
              note=f"{printed.ERRATA['m_max']} Maxima found: {where}.")
    t.verdict = (
        f"The report's maxima are {'higher' if printed.M_MAX[2] > d.m_max[2] else 'lower'} "
        f"than its arm's for joint 3 ({printed.M_MAX[2]:.4f} vs {d.m_max[2]:.4f}) and "
        f"{'lower' if printed.M_MAX[0] < d.m_max[0] else 'higher'} for joints 1-2, so every "
        f"gain differs. In computed torque and impedance these gains give each joint "
        f"ω_n = sqrt(K_p) = [{', '.join(f'{w:.2f}' for w in wn_eff)}] rad/s and "
        f"ζ = K_d / (2 sqrt(K_p)) = [{', '.join(f'{z:.2f}' for z in zeta_eff)}], "
        f"not the designed 5 rad/s and 1. {printed.ERRATA['gains_model_based']}")
    smc = make("smc", arm) if arm.n == 3 else None
    rows8 = []
    if smc is not None:
        for k in range(3):
            rows8.append([str(k + 1)] + _cmp(printed.SMC_LAMBDA[k], float(smc.lam))
                         + _cmp(printed.SMC_KS[k], float(smc.ks[k])) + _cmp(printed.SMC_EPS,
                                                                            smc.eps))
    cols8 = ["joint"]
    for q in ("λ_i", "K_s,i", "ε"):
        cols8 += [f"report {q}", f"planarm {q}", f"Δ {q}"]
    t8 = Table("table8", "Table 8: sliding-mode (VSC) parameters", cols8, rows8,
               report_table="Table 8",
               note="We use the report's Table 8 values as given (λ = 2 ζ ω_n = 10).")
    return [t, t8]


def _joint_table(study, experiment, printed_values, tid, title, report_table, extra):
    rows = []
    ours = {}
    for c in study.controllers(experiment):
        res = study.get(experiment, c)
        rms = res.metrics().rms_joint
        ours[c] = rms
        rep = printed_values.get(c)
        row = [NAMES.get(c, c) + ("" if c in printed_values else " (not in the report)")]
        for k in range(3):
            row += _cmp(None if rep is None else rep[k], rms[k])
        rows.append(row)
    cols = ["controller"]
    for k in range(3):
        cols += [f"report q{k + 1}", f"planarm q{k + 1}", f"Δ q{k + 1}"]
    t = Table(tid, title, cols, rows, report_table=report_table, note=extra)
    return t, ours


def _ranking_verdict(ours: dict, report: dict, what: str) -> str:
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


def table_comparisons(study) -> list[Table]:
    tables = []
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
        rows = []
        ours = {}
        for c in study.controllers(exp):
            v = study.get(exp, c).metrics().rms_task
            ours[c] = v
            rows.append([NAMES.get(c, c) + ("" if c in prn else " (not in the report)")]
                        + _cmp(prn.get(c), v))
        t = Table(tid, title, ["controller", "report", "planarm", "Δ (planarm - report)"],
                  rows, report_table=rt)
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


def table_beyond(study) -> list[Table]:
    """Effort, peak torque, chattering and settling: the comparison beyond RMS."""
    tables = []
    for exp in ("setpoint", "circle"):
        rows = []
        data = {}
        for c in study.controllers(exp):
            m = study.get(exp, c).metrics()
            data[c] = m
            st = "—" if m.settling_time is None else (
                "never" if any(np.isnan(m.settling_time)) else f"{max(m.settling_time):.2f}")
            rows.append([NAMES.get(c, c), _mean(m.rms_joint), m.rms_task, m.effort,
                         max(m.peak_torque), m.chattering, st])
        t = Table(f"beyond_{exp}", f"Beyond RMS: effort, peak torque and chattering "
                  f"({'set point' if exp == 'setpoint' else 'circle'})",
                  ["controller", "mean joint RMS [rad]", "task RMS [m]",
                   "effort ∫Στ² dt [N²m²s]", "peak |τ| [N m]", "chattering [N m/s]",
                   "settling 2% [s]"], rows, digits=4, sig=True)
        if data:
            low_eff = min(data, key=lambda c: data[c].effort if c != "open" else np.inf)
            chat = max(data, key=lambda c: data[c].chattering)
            peak = max(data, key=lambda c: max(data[c].peak_torque))
            t.verdict = (
                f"Excluding open loop, {NAMES.get(low_eff)} uses the least effort "
                f"({data[low_eff].effort:.4g} N²m²s); {NAMES.get(peak)} needs the largest "
                f"torque ({max(data[peak].peak_torque):.4g} N m) and {NAMES.get(chat)} "
                f"chatters most ({data[chat].chattering:.4g} N m/s). Low RMS is bought with "
                f"torque: compare the columns before choosing a controller.")
        tables.append(t)
    return tables


def build_tables(study) -> list[Table]:
    """All tables, in the report's order."""
    return (table_params(study) + table_section3(study) + table_gains(study)
            + table_comparisons(study) + table_beyond(study))
