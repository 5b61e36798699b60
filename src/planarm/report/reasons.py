r"""Why a table cell differs from the report: named hypotheses, each computed.

For every cell where planarm's value and the report's printed one differ by more
than the table's tolerance (:data:`DECIMALS`, :func:`tolerance`), the page gives a
:class:`Reason`: every :class:`Hypothesis` that applies to that cell, with the
number the cell takes under it, computed when the page is built (a rerun of the
experiment with the report's gains, the circle started on the path, PD with the
gravity term, the report's a3 = 0.5 m arm, ...). Nothing is typed in and nothing is
tuned: a hypothesis is an assumption about what the report did, stated before its
number is known, and its number is shown whether or not it lands on the report's.

A reason's status is

* ``"explained"``: a hypothesis reproduces the report's value within tolerance;
* ``"known cause"``: no hypothesis reproduces it, but a documented error of the
  report (an erratum, :attr:`Hypothesis.erratum`) acts on the cell; its number is
  shown beside the report's, and the rest of the difference is called unexplained;
* ``"unexplained"``: "planarm's value is X under every assumption tried: ...".

Tolerance: a cell differs when ``|planarm - report| > 0.5 * 10**-d + r * |report|``
with ``d`` the number of decimals the report printed (half a unit of its last digit,
its rounding) and ``r`` = 2 % for the simulated Tables 9-12 (what no two integrators
share: step control, output interpolation), 0 for the closed-form section 3 and
Tables 5-8 (:data:`DECIMALS`, :data:`REL_TOL`). A hypothesis *reproduces* the
report's value under the same test.

Examples
--------
>>> from planarm.report import run_study                       # doctest: +SKIP
>>> from planarm.report.reasons import reasons_for              # doctest: +SKIP
>>> r = reasons_for(run_study())[("section3", "fk_x", "")]     # doctest: +SKIP
>>> r.status, round(r.tried[0].value, 4)                       # doctest: +SKIP
('explained', 1.3748)
"""

from __future__ import annotations

import dataclasses
import html
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import experiments
from ..design import max_inertia
from ..dynamics import gravity_vector, mass_matrix
from ..kinematics import fk, ik
from ..validation import Q_DYN_DEG, Q_FK_DEG, REPORT_FK
from . import printed

if TYPE_CHECKING:
    from ..experiments import Experiment
    from ..model import PlanarArm
    from ..result import Result
    from .study import Study
    from .tables import Table

#: what a hypothesis computes: ``{(table, row): {column: value}}``
Cells = dict[tuple[str, str], dict[str, float]]
#: a joint vector (angles [rad], rates [rad/s])
_Floats = Sequence[float] | NDArray[np.float64]
#: the right-hand side ``f(t, s)`` of an ODE
_Rhs = Callable[[float, NDArray[np.float64]], NDArray[np.float64]]

__all__ = ["Hypothesis", "Tried", "Reason", "HYPOTHESES", "DECIMALS", "REL_TOL", "tolerance",
           "reasons_for", "attach", "PART", "run_of", "table_name", "errata_index", "by_erratum",
           "reasons_html", "reasons_markdown", "anchor",
           "ode45_steps_rms"]

#: relative part of a table's tolerance: 2 % where a simulation is compared (what no two
#: integrators share), none for closed-form quantities (section 3, Tables 5-8)
REL_TOL = {"section3": 0.0, "table5": 0.0, "table8": 0.0, "table9": 0.02, "table10": 0.02,
           "table11": 0.02, "table12": 0.02}
#: the share of the gap a documented cause must close alone, on every differing cell of
#: the run, to be called a known cause
PART = 0.25
#: decimals the report printed, per table and column group (the absolute tolerance is
#: half a unit of the last one); a row key prefix can override a table's default
DECIMALS = {
    "section3": {"fk": 3, "ik": 2, "M": 4, "G": 4},
    "table5": {"M_ii,max": 4, "K_d": 3, "K_p": 3},
    "table8": {"": 2},
    "table9": {"": 4}, "table10": {"": 4}, "table11": {"": 4}, "table12": {"": 4},
}


def run_of(table: str, row: str) -> tuple[str, ...]:
    """Which computation a row's cells come from; rows of the same computation (the M
    and G of section 3.2 at one q, the three maxima of Table 5, the holding test's
    joint RMS in Table 10 and task RMS in Table 12) are judged together: a hypothesis
    must hold on all of them."""
    if table == "section3":
        return ("section3", "fk" if row.startswith("fk") else "ik" if row.startswith("ik")
                else "dynamics")
    if table in ("table5", "table8"):
        return (table,)
    if table in ("table10", "table12"):
        return ("hold", row)
    return (table, row)


def _decimals(table: str, row: str, column: str) -> int:
    d = DECIMALS.get(table, {})
    if column in d:
        return d[column]
    for prefix, v in d.items():
        if prefix and row.startswith(prefix):
            return v
    return d.get("", 4)


def tolerance(table: str, row: str, column: str, report: float) -> float:
    """The tolerance of a cell: ``0.5 * 10**-d + REL_TOL[table] * |report|`` (see the
    module)."""
    # (1 + 1e-9): a value exactly half a unit off, such as 25 * 1.4669 = 36.6725
    # printed as 36.673, is within it despite its binary rounding
    return (0.5 * 10.0 ** -_decimals(table, row, column) * (1.0 + 1e-9)
            + REL_TOL.get(table, 0.02) * abs(float(report)))


def anchor(table: str, row: str, column: str) -> str:
    """The HTML id of a cell's reason (``r-table9-ctc-q1``)."""
    raw = "-".join(p for p in ("r", table, row, column) if p)
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in raw)


# -- hypotheses -----------------------------------------------------------------------
@dataclass(frozen=True)
class Hypothesis:
    """An assumption about what the report did, and the function that computes the
    cells under it.

    ``fn(ctx, **params)`` returns ``{(table, row): {column: value}}`` for the cells it
    applies to (``ctx`` is a :class:`_Context`: the study and cached runs).
    ``erratum`` names the errata entry when the hypothesis is a documented error of
    the report (a *known cause*); ``kind`` is ``"assumption"`` (the cell's value
    under the assumption) or ``"bound"`` (the largest value the report's other
    printed numbers allow for the cell).
    """

    id: str
    title: str
    fn: Callable[..., Cells] = field(repr=False)
    params: dict[str, Any] = field(default_factory=dict)
    erratum: str | None = None
    kind: str = "assumption"

    def compute(self, ctx: _Context) -> Cells:
        return self.fn(ctx, **self.params)

    def with_params(self, **params: Any) -> Hypothesis:
        """The same hypothesis with some parameters changed (tests use it to show a
        reason's number is computed from them)."""
        return dataclasses.replace(self, params=self.params | params)

    @property
    def known(self) -> bool:
        return self.erratum is not None


class _Context:
    """The study and memoised reruns of its experiments."""

    def __init__(self, study: Study) -> None:
        self.study = study
        self.arm = study.arm
        self.opts: dict[str, Any] = {"method": study.method}
        if study.method == "rk4":
            first = next(iter(study.results.values()))
            self.opts["control_dt"] = first.method.get("control_dt", 1e-3)
        self._runs: dict[tuple[str, ...], Result] = {}

    def run(self, exp: str, ctrl: str, *, gains: Mapping[str, Any] | None = None,
            arm: PlanarArm | None = None, sim: dict[str, Any] | None = None,
            **changes: Any) -> Result:
        """``exp`` with ``changes`` (experiment fields) run under ``ctrl``; ``sim``:
        simulation options beyond the study's method."""
        if not (gains or changes or sim) and arm is None:
            done = self.study.get(exp, ctrl)      # the study ran it with the same options
            if done is not None:
                return done
        key = (exp, ctrl, repr(sorted((gains or {}).items(), key=lambda kv: kv[0])),
               repr(arm), repr(sorted(changes.items())), repr(sorted((sim or {}).items())))
        if key not in self._runs:
            e = experiments.get(exp)
            if changes:
                e = e.replace(**changes)
            self._runs[key] = e.run(ctrl, self.arm if arm is None else arm,
                                    gains=dict(gains) if gains else None,
                                    **(self.opts | (sim or {})))
        return self._runs[key]


def _joint_cells(res: Result) -> dict[str, float]:
    return {f"q{k + 1}": float(v) for k, v in enumerate(res.metrics().rms_joint)}


def _report_gains(zeta: float = 1.0, wn: float = 5.0,
                  m_max: Sequence[float] = printed.M_MAX) -> dict[str, NDArray[np.float64]]:
    """kp, kd of the report's method applied to the given maxima."""
    m = np.asarray(m_max, dtype=float)
    return {"kp": wn ** 2 * m, "kd": 2.0 * zeta * wn * m}


# section 3 and Table 5 ----------------------------------------------------------------
def _h_short_link3(ctx: _Context, a3: float = 0.5) -> Cells:
    arm = ctx.arm.replace(lengths=list(ctx.arm.lengths[:2]) + [a3], com=None, inertia=None)
    q = np.deg2rad(Q_FK_DEG)
    x, y, _ = fk(arm, q)
    q_ik = np.rad2deg(ik(arm, REPORT_FK[0], REPORT_FK[1], np.deg2rad(REPORT_FK[2])))
    out: Cells = {("section3", "fk_x"): {"": float(x)}, ("section3", "fk_y"): {"": float(y)}}
    for k in range(3):
        out[("section3", f"ik_q{k + 1}")] = {"": float(q_ik[k])}
    out |= _dynamics_cells(arm, np.deg2rad(Q_DYN_DEG))
    out |= _max_cells(arm)
    return out


def _dynamics_cells(arm: PlanarArm, q: ArrayLike) -> Cells:
    M, G = mass_matrix(arm, q), gravity_vector(arm, q)
    out = {("section3", f"M{i + 1}{j + 1}"): {"": float(M[i, j])}
           for i in range(3) for j in range(i, 3)}
    out |= {("section3", f"G{i + 1}"): {"": float(G[i])} for i in range(3)}
    return out


def _max_cells(arm: PlanarArm) -> Cells:
    mx = max_inertia(arm).m_max
    return {("table5", str(k + 1)): {"M_ii,max": float(mx[k])} for k in range(3)}


def _h_rad_as_deg(ctx: _Context, q_deg: _Floats = Q_DYN_DEG) -> Cells:
    """The section 3.2 angles fed to cos/sin as radians."""
    return _dynamics_cells(ctx.arm, np.asarray(q_deg, dtype=float))


def _h_point_masses(ctx: _Context, fraction: float = 1.0) -> Cells:
    """Each link's mass concentrated at ``fraction`` of its length, no own inertia."""
    L = np.asarray(ctx.arm.lengths, dtype=float)
    arm = ctx.arm.replace(com=list(fraction * L), inertia=[0.0] * 3)
    return _dynamics_cells(arm, np.deg2rad(Q_DYN_DEG)) | _max_cells(arm)


def printed_gravity(arm: PlanarArm, q: _Floats) -> NDArray[np.float64]:
    """The report's section 2.1.3 G(q), as printed (homogeneous links)."""
    m1, m2, m3 = arm.masses
    a1, a2, a3 = arm.lengths
    g = arm.gravity
    q1, q2, q3 = q
    return g * np.array([
        (m1 * a1 / 2 + m2 * a1 + m2 * a2 / 2 * np.cos(q2) + m3 * a1 + m3 * a2 * np.cos(q2)
         + m3 * a3 / 2 * np.cos(q2 + q3)) * np.cos(q1),
        (m2 * a2 / 2 + m3 * a2 + m3 * a3 / 2 * np.cos(q3)) * np.cos(q1 + q2),
        m3 * a3 / 2 * np.cos(q1 + q2 + q3)])


def printed_mass_matrix(arm: PlanarArm, q: _Floats) -> NDArray[np.float64]:
    """The report's section 2.1.3 M(q), as printed (l = a, r = a/2, I = m a^2/12)."""
    m1, m2, m3 = arm.masses
    l1, l2, l3 = arm.lengths
    r1, r2, r3 = l1 / 2, l2 / 2, l3 / 2
    I1, I2, I3 = (m * a * a / 12 for m, a in zip(arm.masses, arm.lengths))
    c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    M11 = (I1 + I2 + I3 + m1 * r1 ** 2 + m2 * (l1 ** 2 + r2 ** 2 + 2 * l1 * r2 * c2)
           + m3 * (l1 ** 2 + l2 ** 2 + r3 ** 2 + 2 * l1 * l2 * c2 + 2 * l1 * r3 * c23
                   + 2 * l2 * r3 * c3))
    M12 = (I2 + I3 + m2 * (r2 ** 2 + l1 * r2 * c2)
           + m3 * (l2 ** 2 + r3 ** 2 + l1 * l2 * c2 + l1 * r3 * c23 + 2 * l2 * r3 * c3))
    M13 = I3 + m3 * (r3 ** 2 + l1 * r3 * c23 + l2 * r3 * c3)
    M22 = I2 + I3 + m2 * r2 ** 2 + m3 * (l2 ** 2 + r3 ** 2 + 2 * l2 * r3 * c3)
    M23 = I3 + m3 * (r3 ** 2 + l2 * r3 * c3)
    M33 = I3 + m3 * r3 ** 2
    return np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])


def printed_coriolis(arm: PlanarArm, q: _Floats, qd: _Floats) -> NDArray[np.float64]:
    """The report's section 2.1.3 C(q, qd) qd, as printed (m2 terms only)."""
    k = arm.masses[1] * arm.lengths[0] * arm.lengths[1] * np.sin(q[1])
    return np.array([-k * qd[1] ** 2 - k * qd[0] * qd[1], k * qd[0] ** 2, 0.0])


def _h_printed_g(ctx: _Context, q_deg: _Floats = Q_DYN_DEG) -> Cells:
    G = printed_gravity(ctx.arm, np.deg2rad(q_deg))
    return {("section3", f"G{i + 1}"): {"": float(G[i])} for i in range(3)}


def _h_printed_maxima(ctx: _Context, zeta: float = 1.0, wn: float = 5.0,
                      m_max: Sequence[float] = printed.M_MAX) -> Cells:
    g = _report_gains(zeta, wn, m_max)
    return {("table5", str(k + 1)): {"K_d": float(g["kd"][k]), "K_p": float(g["kp"][k])}
            for k in range(3)}


# Table 9 ---------------------------------------------------------------------------
def _h_report_gains_setpoint(ctx: _Context, zeta: float = 1.0, wn: float = 5.0,
                             m_max: Sequence[float] = printed.M_MAX) -> Cells:
    g = _report_gains(zeta, wn, m_max)
    return {("table9", c): _joint_cells(ctx.run("setpoint", c, gains=g))
            for c in ("pd", "ctc", "impedance") if ctx.study.get("setpoint", c) is not None}


def _h_pd_gravity_setpoint(ctx: _Context, report_gains: bool = False) -> Cells:
    g = _report_gains() if report_gains else None
    if ctx.study.get("setpoint", "pd") is None:
        return {}
    return {("table9", "pd"): _joint_cells(ctx.run("setpoint", "pdg", gains=g))}


def _h_setpoint_duration(ctx: _Context, t_final: float = 20.0) -> Cells:
    return {("table9", c): _joint_cells(ctx.run("setpoint", c, t_final=t_final))
            for c in ("pd", "ctc", "impedance", "smc") if ctx.study.get("setpoint", c) is not None}


def _h_setpoint_q0_degrees(ctx: _Context, q0_deg: _Floats = (0.1, 0.1, -0.1)) -> Cells:
    q0 = tuple(np.deg2rad(q0_deg))
    return {("table9", c): _joint_cells(ctx.run("setpoint", c, q0=q0))
            for c in ("pd", "ctc", "impedance", "smc") if ctx.study.get("setpoint", c) is not None}


def _h_setpoint_gravity_up(ctx: _Context, sign: float = -1.0) -> Cells:
    """Gravity along +y (G with the opposite sign). Reflecting the plane in the x axis
    maps q to -q and turns gravity over, so this is the run from -q(0) to -q_d under
    ordinary gravity (its joint RMS are the same numbers). ``sign = 1`` is the study's."""
    sp = experiments.get("setpoint")
    q0 = tuple(sign * np.asarray(sp.q0))
    qd = tuple(sign * _set_point(sp))
    return {("table9", c): _joint_cells(ctx.run("setpoint", c, q0=q0, q_d=qd))
            for c in ("pd",) if ctx.study.get("setpoint", c) is not None}


def _set_point(sp: Experiment) -> NDArray[np.float64]:
    """The set point ``q_d`` [rad] of the set-point experiment ``sp``."""
    from ..reference import Setpoint

    ref = sp.reference
    assert isinstance(ref, Setpoint), type(ref)   # the report's set point
    return np.asarray(ref.q_d, dtype=float)


def _error_rhs(ctrl: str, params: Mapping[str, Any]) -> _Rhs:
    """The closed loop of an exact-model law in error coordinates e = q - q_d, which
    involves no plant: e'' = -kd e' - kp e (CTC, impedance) or
    e'' = -lam e' - ks sat((e' + lam e) / eps) (sliding mode)."""
    if ctrl == "smc":
        lam, ks, eps = (np.asarray(params[k], dtype=float) for k in ("lam", "ks", "eps"))

        def rhs(t: float, s: NDArray[np.float64]) -> NDArray[np.float64]:
            e, ed = s[:3], s[3:]
            return np.concatenate([ed, -lam * ed - ks * np.clip((ed + lam * e) / eps, -1, 1)])
    else:
        kp, kd = (np.asarray(params[k], dtype=float) for k in ("kp", "kd"))

        def rhs(t: float, s: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.concatenate([s[3:], -kd * s[3:] - kp * s[:3]])
    return rhs


def ode45_steps_rms(rhs: _Rhs, e0: ArrayLike, t_final: float, *, rtol: float = 1e-3,
                    atol: float = 1e-6, refine: int = 4) -> NDArray[np.float64]:
    """Per-joint RMS of ``e`` sampled where a MATLAB ``ode45`` call with a two-element
    time span outputs it: at the solver's own steps, ``refine`` points per step
    (MATLAB's default Refine = 4), with MATLAB's default tolerances. Emulated with
    SciPy's Dormand-Prince 5(4) (the same pair; step control differs in detail)."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(rhs, (0.0, t_final), np.concatenate([e0, np.zeros(3)]), rtol=rtol,
                    atol=atol, dense_output=True)
    ts = sol.t
    frac = np.arange(1, refine + 1) / refine
    pts = np.concatenate([[ts[0]], (ts[:-1, None] + np.diff(ts)[:, None] * frac).ravel()])
    y = sol.sol(pts)
    rms: NDArray[np.float64] = np.sqrt(np.mean(y[:3] ** 2, axis=1))
    return rms


def _h_ode45_steps(ctx: _Context, rtol: float = 1e-3, atol: float = 1e-6, refine: int = 4,
                   controllers: Sequence[str] = ("ctc", "impedance")) -> Cells:
    """``controllers``: sliding mode is left out by default: in its boundary layer
    (K_s / eps = 5000 1/s) the emulation takes about 7,000 steps and 3 s (it gives
    0.0376, 0.0206, 0.0237 rad; docs/report-errata.md)."""
    out: Cells = {}
    sp = experiments.get("setpoint")
    e0 = np.asarray(sp.q0) - _set_point(sp)
    for c in controllers:
        res = ctx.study.get("setpoint", c)
        if res is None:
            continue
        v = ode45_steps_rms(_error_rhs(c, res.controller), e0, sp.t_final, rtol=rtol,
                            atol=atol, refine=refine)
        out[("table9", c)] = {f"q{k + 1}": float(v[k]) for k in range(3)}
    return out


def _h_any_plant(ctx: _Context, a3: float = 0.5) -> Cells:
    """CTC, impedance and sliding mode cancel the plant exactly (the closed loop is
    e'' + K_d e' + K_p e = 0, or s' = -K_s sat(s/eps)): rerun on another arm, plant and
    model alike, the cells do not move, so the report's M and G cannot be the reason."""
    other = ctx.arm.replace(lengths=list(ctx.arm.lengths[:2]) + [a3], com=None, inertia=None)
    out: Cells = {}
    for c in ("ctc", "impedance", "smc"):
        res = ctx.study.get("setpoint", c)
        if res is None:
            continue
        p = res.controller
        gains = ({k: p[k] for k in ("lam", "ks", "eps")} if c == "smc"
                 else {k: p[k] for k in ("kp", "kd")})
        out[("table9", c)] = _joint_cells(ctx.run("setpoint", c, gains=gains, arm=other))
    return out


def _h_loose_tolerances(ctx: _Context, rtol: float = 1e-3, atol: float = 1e-6) -> Cells:
    if ctx.study.method != "rk45":
        return {}
    return {("table9", c): _joint_cells(ctx.run("setpoint", c, sim={"rtol": rtol, "atol": atol}))
            for c in ("pd", "ctc", "impedance", "smc") if ctx.study.get("setpoint", c) is not None}


def _h_loose_tolerances_circle(ctx: _Context, rtol: float = 1e-3,
                               atol: float = 1e-6) -> Cells:
    if ctx.study.method != "rk45" or not ctx.study.controllers("circle"):
        return {}
    qd0 = _circle_qd0(ctx)
    return {("table11", c): _task(ctx.run("circle", c, qd0=qd0, sim={"rtol": rtol, "atol": atol}))
            for c in ("ctc", "impedance", "smc") if ctx.study.get("circle", c) is not None}


# Tables 10 and 12 ------------------------------------------------------------------
def _hold_cells(res: Result) -> Cells:
    return {("table10", "open"): _joint_cells(res),
            ("table12", "open"): {"": float(res.metrics().rms_task)}}


def _h_hold_duration(ctx: _Context, t_final: float = 20.0) -> Cells:
    if ctx.study.get("hold", "open") is None:
        return {}
    return _hold_cells(ctx.run("hold", "open", t_final=t_final))


def _h_hold_on_circle(ctx: _Context) -> Cells:
    """Section 4.2.1: "initialized at a point on the reference trajectory"."""
    if ctx.study.get("hold", "open") is None:
        return {}
    first = next(iter(ctx.study.controllers("circle")), None)
    circ = None if first is None else ctx.study.get("circle", first)
    if circ is None:   # the circle's first reference sample, from a one-tick run
        circ = ctx.run("circle", "open", t_final=0.01)
    return _hold_cells(ctx.run("hold", "open", q0=tuple(float(a) for a in circ.q_ref[0])))


def _h_hold_deg_as_rad(ctx: _Context, q0: _Floats = (14.0, 5.0, -9.0)) -> Cells:
    if ctx.study.get("hold", "open") is None:
        return {}
    return _hold_cells(ctx.run("hold", "open", q0=tuple(float(a) for a in q0)))


def _h_hold_gravity_up(ctx: _Context, sign: float = -1.0) -> Cells:
    """Gravity along +y: by the mirror symmetry of the plane, the holding test from
    -q0 under ordinary gravity (same RMS numbers)."""
    if ctx.study.get("hold", "open") is None:
        return {}
    q0 = tuple(sign * np.asarray(experiments.get("hold").q0))
    return _hold_cells(ctx.run("hold", "open", q0=q0))


def _h_hold_printed_model(ctx: _Context, t_final: float = 5.0) -> Cells:
    """The open-loop arm with the report's printed M, C q̇ and G (section 2.1.3) as its
    dynamics (tau = 0)."""
    from scipy.integrate import solve_ivp

    if ctx.study.get("hold", "open") is None:
        return {}
    arm = ctx.arm
    hold = experiments.get("hold")
    q0 = np.asarray(hold.q0)

    def rhs(t: float, s: NDArray[np.float64]) -> NDArray[np.float64]:
        q, qd = s[:3], s[3:]
        h = printed_coriolis(arm, q, qd) + printed_gravity(arm, q)
        return np.concatenate([qd, np.linalg.solve(printed_mass_matrix(arm, q), -h)])

    t = np.linspace(0.0, t_final, int(round(t_final / 0.01)) + 1)
    sol = solve_ivp(rhs, (0.0, t_final), np.concatenate([q0, np.zeros(3)]), t_eval=t,
                    rtol=1e-8, atol=1e-10)
    q = sol.y[:3].T
    e = q - q0
    x0 = fk(arm, q0)[:2]
    xs = np.array([fk(arm, qk)[:2] for qk in q])
    return {("table10", "open"): {f"q{k + 1}": float(v) for k, v in
                                  enumerate(np.sqrt(np.mean(e ** 2, axis=0)))},
            ("table12", "open"): {"": float(np.sqrt(np.mean(np.sum((xs - x0) ** 2, axis=1))))}}


def _h_table10_bound(ctx: _Context, joint_rms: _Floats = printed.TABLE10["open"]) -> Cells:
    """The largest task-space RMS that the report's own Table 10 joint RMS allow:
    |x(q) - x(q0)| <= sum_i (a_i + ... + a_n) |dq_i| pointwise, so by Minkowski's
    inequality RMS_xy <= sum_i (a_i + ... + a_n) RMS_i."""
    reach = np.cumsum(np.asarray(ctx.arm.lengths, dtype=float)[::-1])[::-1]
    return {("table12", "open"): {"": float(np.dot(reach, joint_rms))}}


# Table 11 ----------------------------------------------------------------------------
def _circle_qd0(ctx: _Context, fraction: float = 1.0) -> tuple[float, ...]:
    """The circle reference's joint velocity at t = 0 (times ``fraction``)."""
    res = ctx.study.get("circle", ctx.study.controllers("circle")[0])
    assert res is not None   # (a controller the study lists)
    return tuple(fraction * float(v) for v in res.qd_ref[0])


def _task(res: Result) -> dict[str, float]:
    return {"": float(res.metrics().rms_task)}


def _h_circle_on_path(ctx: _Context, fraction: float = 1.0) -> Cells:
    if not ctx.study.controllers("circle"):
        return {}
    qd0 = _circle_qd0(ctx, fraction)
    return {("table11", c): _task(ctx.run("circle", c, qd0=qd0))
            for c in ("pd", "ctc", "impedance", "smc") if ctx.study.get("circle", c) is not None}


def _h_report_gains_circle(ctx: _Context, zeta: float = 1.0, wn: float = 5.0,
                           m_max: Sequence[float] = printed.M_MAX,
                           on_path: bool = False) -> Cells:
    g = _report_gains(zeta, wn, m_max)
    extra: dict[str, Any] = ({"qd0": _circle_qd0(ctx)}
                             if on_path and ctx.study.controllers("circle") else {})
    return {("table11", c): _task(ctx.run("circle", c, gains=g, **extra))
            for c in ("pd", "ctc", "impedance") if ctx.study.get("circle", c) is not None}


def _h_pd_gravity_circle(ctx: _Context, on_path: bool = False,
                         report_gains: bool = False) -> Cells:
    if ctx.study.get("circle", "pd") is None:
        return {}
    extra: dict[str, Any] = {"qd0": _circle_qd0(ctx)} if on_path else {}
    g = _report_gains() if report_gains else None
    return {("table11", "pd"): _task(ctx.run("circle", "pdg", gains=g, **extra))}


#: every hypothesis tried, in the order the page lists them
HYPOTHESES = (
    Hypothesis("a3_0.5", "the report's arm has a 0.5 m third link (what its FK example "
               "implies), homogeneous links; its IK fed the printed, rounded pose",
               _h_short_link3, {"a3": 0.5}, erratum="fk"),
    Hypothesis("printed_G", "the report's printed G formula (section 2.1.3)", _h_printed_g,
               erratum="g"),
    Hypothesis("deg_as_rad", "the angles [14, 14, -9] fed to cos and sin as radians",
               _h_rad_as_deg),
    Hypothesis("point_masses", "each link a point mass at its far end (no own inertia)",
               _h_point_masses, {"fraction": 1.0}),
    Hypothesis("printed_maxima", "the report's method (K_d = 2 ζ ω_n M_ii,max, "
               "K_p = ω_n² M_ii,max, ζ = 1, ω_n = 5 rad/s) applied to its printed maxima",
               _h_printed_maxima, erratum="m_max"),
    Hypothesis("report_gains", "the report's Table 5 gains on our plant",
               _h_report_gains_setpoint, erratum="m_max"),
    Hypothesis("pd_gravity", "PD with the gravity term G(q) (our gains)",
               _h_pd_gravity_setpoint, erratum="pd_gravity"),
    Hypothesis("pd_gravity_report_gains", "PD with the gravity term and the report's "
               "Table 5 gains", _h_pd_gravity_setpoint, {"report_gains": True},
               erratum="pd_gravity"),
    Hypothesis("any_plant", "another plant (the a3 = 0.5 m arm, plant and model alike): "
               "with an exact model the closed loop (e'' + K_d e' + K_p e = 0; sliding "
               "mode s' = -K_s sat(s/ε)) has no plant term, so the report's M and G cannot "
               "move these cells", _h_any_plant, {"a3": 0.5}),
    Hypothesis("ode45_tolerances", "MATLAB ode45's default tolerances (rtol 1e-3, "
               "atol 1e-6) instead of ours", _h_loose_tolerances,
               {"rtol": 1e-3, "atol": 1e-6}),
    Hypothesis("ode45_steps", "RMS over ode45's own output points (a two-element time "
               "span: its adaptive steps, Refine 4, rtol 1e-3, atol 1e-6) instead of the "
               "0.01 s grid", _h_ode45_steps),
    Hypothesis("setpoint_20s", "the set point simulated for 20 s (Table 4's duration) "
               "instead of Table 3's 5 s", _h_setpoint_duration, {"t_final": 20.0}),
    Hypothesis("q0_degrees", "q(0) = [0.1, 0.1, -0.1] read as degrees",
               _h_setpoint_q0_degrees),
    Hypothesis("setpoint_gravity_up", "gravity along +y (G's sign flipped; by mirror "
               "symmetry, the run from -q(0) to -q_d)", _h_setpoint_gravity_up,
               {"sign": -1.0}),
    Hypothesis("hold_gravity_up", "gravity along +y (G's sign flipped; by mirror "
               "symmetry, the holding test from -q0)", _h_hold_gravity_up, {"sign": -1.0}),
    Hypothesis("hold_20s", "the holding test run for 20 s (Table 4's duration)",
               _h_hold_duration, {"t_final": 20.0}),
    Hypothesis("hold_on_circle", "the holding test started on the circle (section 4.2.1: "
               "\"initialized at a point on the reference trajectory\")", _h_hold_on_circle),
    Hypothesis("hold_deg_as_rad", "q0 = [14, 5, -9] read as radians", _h_hold_deg_as_rad),
    Hypothesis("hold_printed_model", "the report's printed M, C q̇ and G as the arm's "
               "dynamics (section 2.1.3)", _h_hold_printed_model, erratum="g"),
    Hypothesis("table10_bound", "the largest task-space RMS the report's own Table 10 "
               "joint RMS allow (Σ_i (a_i + ... + a_3) RMS_i, by the triangle and "
               "Minkowski inequalities)", _h_table10_bound, kind="bound",
               erratum="hold_bound"),
    Hypothesis("circle_on_path", "the circle started on the path, q̇(0) = the "
               "reference's velocity, instead of from rest", _h_circle_on_path,
               {"fraction": 1.0}, erratum="circle_start"),
    Hypothesis("report_gains_circle", "the report's Table 5 gains on our plant, from "
               "rest", _h_report_gains_circle, erratum="m_max"),
    Hypothesis("report_gains_circle_on_path", "the report's Table 5 gains, started on "
               "the path", _h_report_gains_circle, {"on_path": True}, erratum="m_max"),
    Hypothesis("circle_on_path_ode45_tolerances", "the circle started on the path and "
               "integrated with ode45's default tolerances (rtol 1e-3, atol 1e-6)",
               _h_loose_tolerances_circle, {"rtol": 1e-3, "atol": 1e-6}),
    Hypothesis("pd_gravity_circle", "PD with the gravity term G(q) (our gains), from rest",
               _h_pd_gravity_circle, erratum="pd_gravity"),
    Hypothesis("pd_gravity_circle_on_path", "PD with the gravity term, started on the path",
               _h_pd_gravity_circle, {"on_path": True}, erratum="pd_gravity"),
)


# -- reasons ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Tried:
    """One hypothesis on one cell: its number, and whether it reproduces the report's."""

    hypothesis: Hypothesis
    value: float
    reproduces: bool
    #: within tolerance on this cell alone (maybe not on the rest of its row)
    cell_match: bool = False
    #: a documented cause that closes at least PART of the gap on every cell of the run
    closes: bool = False

    def describe(self, fmt: Callable[[float], str]) -> str:
        extra = (" (this cell alone: not the other cells of the same run)"
                 if self.cell_match and not self.reproduces else "")
        return f"{self.hypothesis.title}: {fmt(self.value)}{extra}"


@dataclass(frozen=True)
class Reason:
    """Why one cell differs from the report."""

    table: str
    row: str
    column: str
    label: str
    report: float
    planarm: float
    tol: float
    tried: tuple[Tried, ...]
    status: str

    @property
    def anchor(self) -> str:
        return anchor(self.table, self.row, self.column)

    @property
    def errata(self) -> list[str]:
        """The errata entries whose cause acts on this cell."""
        out: list[str] = []
        for t in self.tried:
            e = t.hypothesis.erratum
            acts = (t.reproduces or t.closes
                    or (t.hypothesis.kind == "bound" and t.value < self.report))
            if e and e not in out and acts:
                out.append(e)
        return out

    def text(self) -> str:
        fmt = _fmt
        rep, ours = fmt(self.report), fmt(self.planarm)
        parts = [t for t in self.tried if t.hypothesis.kind == "assumption"]
        bounds = [t for t in self.tried if t.hypothesis.kind == "bound"]
        head = f"{self.label}: report {rep}, planarm {ours}. "
        if self.status == "explained":
            hit = [t for t in parts if t.reproduces]
            body = "Explained: " + "; ".join(
                f"under {t.hypothesis.title}, planarm gives {fmt(t.value)}" for t in hit) + "."
            rest = [t for t in parts if not t.reproduces]
        elif self.status == "known cause":
            known = [t for t in parts if t.closes]
            body = ("Known cause, not the whole difference: " + "; ".join(
                f"{t.describe(fmt)} (report {rep})" for t in known)
                + "; the rest of the difference is unexplained.")
            rest = [t for t in parts if t not in known]
        else:
            body = (f"Unexplained: planarm's value is {ours}; no assumption tried gives "
                    f"the report's {rep}"
                    + (": " + "; ".join(t.describe(fmt) for t in parts) if parts
                       else " (none applies to this cell)") + ".")
            rest = []
        if rest:
            body += " Also tried: " + "; ".join(t.describe(fmt) for t in rest) + "."
        for b in bounds:
            body += (f" The report's own numbers do not allow its value: "
                     f"{b.hypothesis.title} is {fmt(b.value)}, below its {rep}."
                     if b.value < self.report else
                     f" {b.hypothesis.title}: {fmt(b.value)}.")
        return head + body


def _fmt(v: float) -> str:
    v = float(v)
    if math.isnan(v):
        return "n/a"
    if v != 0 and abs(v) < 5e-5:
        return f"{v:.2e}"
    return f"{v:.4f}"


def _triples(table: Table) -> list[tuple[str, int]]:
    """(column label, index of the report column) of each report/planarm/Δ triple."""
    out: list[tuple[str, int]] = []
    for j, c in enumerate(table.columns):
        if c == "report" or c.startswith("report "):
            out.append((c[len("report"):].strip(), j))
    return out


def reasons_for(study: Study, tables: Sequence[Table] | None = None,
                hypotheses: Sequence[Hypothesis] = HYPOTHESES
                ) -> dict[tuple[str, str, str], Reason]:
    """``{(table, row, column): Reason}`` for every cell of ``tables`` (default: the
    comparison tables built from ``study``) that differs from the report's value by
    more than its :func:`tolerance`.

    A hypothesis *reproduces* a cell when its number is within the cell's tolerance
    of the report's *and* so is its number for every other cell of the same row it
    computes (the three joints of a Table 9 row are one run: a hypothesis that lands
    on one joint and misses the others explains none). A documented cause
    (:attr:`Hypothesis.erratum`) that does not reproduce the cell but closes at least
    :data:`PART` of the gap makes the cell ``"known cause"``.
    """
    from .tables import build_tables

    tables = build_tables(study, reasons=False) if tables is None else tables
    ctx = _Context(study)
    computed: list[tuple[Hypothesis, Cells]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for h in hypotheses:
            computed.append((h, h.compute(ctx)))
    # every compared cell: (table, row) -> {label: (report, planarm, tol, row name)}
    cells: dict[tuple[str, str], dict[str, tuple[float, float, float, str]]] = {}
    for t in tables:
        if not t.keys:
            continue
        for row, key in zip(t.rows, t.keys):
            for label, j in _triples(t):
                rep, ours = row[j], row[j + 1]
                if isinstance(rep, (int, float)) and isinstance(ours, (int, float)):
                    cells.setdefault((t.id, key), {})[label] = (
                        float(rep), float(ours), tolerance(t.id, key, label, rep),
                        f"{row[0]}" + (f", {label}" if label else ""))

    groups: dict[tuple[str, ...], list[tuple[str, str]]] = {}
    for tk in cells:
        groups.setdefault(run_of(*tk), []).append(tk)

    def group(tk: tuple[str, str]) -> list[tuple[str, str]]:
        return groups[run_of(*tk)]

    def verdicts(h: Hypothesis, values: Cells, tk: tuple[str, str]) -> tuple[bool, bool]:
        """(reproduces, closes): over every cell of the run ``tk`` belongs to that
        ``h`` computes, all within tolerance / each differing one's gap closed by PART."""
        hits: list[bool] = []
        closes: list[bool] = []
        for g in group(tk):
            for lab, (rep, ours, tol, _) in cells[g].items():
                v = values.get(g, {}).get(lab)
                if v is None:
                    continue
                hits.append(abs(v - rep) <= tol)
                gap = abs(ours - rep)
                if gap > tol:
                    closes.append(gap - abs(v - rep) >= PART * gap)
        return bool(hits) and all(hits), bool(closes) and all(closes)

    out: dict[tuple[str, str, str], Reason] = {}
    for tk, row_cells in cells.items():
        run = {h.id: verdicts(h, values, tk) for h, values in computed}
        for label, (rep, ours, tol, name) in row_cells.items():
            if abs(ours - rep) <= tol:
                continue
            tried: list[Tried] = []
            for h, values in computed:
                v = values.get(tk, {}).get(label)
                if v is None:
                    continue
                cell_hit = h.kind == "assumption" and abs(float(v) - rep) <= tol
                tried.append(Tried(h, float(v), cell_hit and run[h.id][0], cell_hit,
                                   h.kind == "assumption" and h.known and run[h.id][1]))
            if any(x.reproduces for x in tried):
                status = "explained"
            elif any(x.closes for x in tried):
                status = "known cause"
            else:
                status = "unexplained"
            out[(tk[0], tk[1], label)] = Reason(tk[0], tk[1], label, name, rep, ours, tol,
                                                tuple(tried), status)
    return out


def attach(tables: Sequence[Table], study: Study, hypotheses: Sequence[Hypothesis] = HYPOTHESES
           ) -> dict[tuple[str, str, str], Reason]:
    """Compute the reasons of ``tables`` and store each table's on ``table.reasons``
    (``{(row, column): Reason}``); returns all of them."""
    all_reasons = reasons_for(study, tables, hypotheses)
    for t in tables:
        t.reasons = {(r.row, r.column): r for (tid, _, _), r in all_reasons.items()
                     if tid == t.id}
    return all_reasons


def tolerance_text(table_id: str) -> str:
    d = DECIMALS.get(table_id, {})
    digits = ", ".join(map(str, sorted(set(d.values()))))
    r = REL_TOL.get(table_id, 0.02)
    if r == 0:
        return ("Tolerance: a cell differs from the report's when |planarm − report| > "
                f"0.5·10^−d, d the decimals the report printed ({digits}): its rounding.")
    return ("Tolerance: a cell differs from the report's when |planarm − report| > "
            f"0.5·10^−d + {r:g}·|report|, d the decimals the report printed ({digits}): "
            f"its rounding plus {100 * r:g} % for integrator details.")


def reasons_html(table: Table) -> str:
    """The reasons list below a table: one ``<li id=anchor class="reason STATUS">``
    per differing cell, with links to the errata entries it cites."""
    reasons = getattr(table, "reasons", {})
    if not table.keys:
        return ""
    items: list[str] = []
    for r in reasons.values():
        links = "".join(f' <a class="erratum-link" href="#erratum-{e}">erratum</a>'
                        for e in r.errata)
        items.append(f'<li id="{r.anchor}" class="reason {r.status.replace(" ", "-")}" '
                     f'data-status="{r.status}">{html.escape(r.text())}{links}</li>')
    head = f'<p class="tolerance">{html.escape(tolerance_text(table.id))} '
    if not items:
        return head + "Every cell is within it.</p>"
    return (head + f"{len(items)} cells differ; why:</p>"
            f'<ol class="reasons" data-table="{table.id}">' + "".join(items) + "</ol>")


def reasons_markdown(table: Table) -> str:
    reasons = getattr(table, "reasons", {})
    if not reasons:
        return ""
    return "\n".join(f"- {r.text()}" for r in reasons.values()) + "\n"


def table_name(table_id: str) -> str:
    """``"table9"`` -> ``"Table 9"``, ``"section3"`` -> ``"Section 3"``."""
    for prefix in ("table", "section"):
        if table_id.startswith(prefix) and table_id[len(prefix):].isdigit():
            return f"{prefix.capitalize()} {table_id[len(prefix):]}"
    return table_id


def errata_index(all_reasons: Mapping[tuple[str, str, str], Reason]) -> str:
    """Markdown: per errata entry, the cells it acts on with their status (what
    docs/report-errata.md shows)."""
    lines: list[str] = []
    for e, rs in by_erratum(all_reasons).items():
        lines.append(f"- `{e}`: " + "; ".join(
            f"{table_name(r.table)} {r.label} ({r.status}, #{r.anchor})" for r in rs))
    return "\n".join(lines) + "\n"


def by_erratum(all_reasons: Mapping[tuple[str, str, str], Reason]) -> dict[str, list[Reason]]:
    """``{erratum: [Reason]}``: the cells each errata entry explains."""
    out: dict[str, list[Reason]] = {}
    for r in all_reasons.values():
        for e in r.errata:
            out.setdefault(e, []).append(r)
    return out
