"""How planarm's objects show themselves: short ``repr`` texts and rich Jupyter output.

Everything here is called from one- or two-line hooks in the classes
(``Result.__repr__``, ``Result._repr_html_``, ``Result.animate``, ...), so the
display code lives in one place and the classes stay about their data.

- A ``repr`` states shapes and key numbers, never whole arrays.
- ``_repr_html_`` is self-contained: tables, images as ``data:`` URIs and a small
  canvas player whose script is inline (nothing is fetched from the network).
- :func:`register_ipython` lets a bare :class:`matplotlib.figure.Figure` (planarm
  builds figures without pyplot, so they never show or block in scripts) display
  as a PNG in a kernel where no ``%matplotlib inline`` was run.
"""

from __future__ import annotations

import base64
import html
import io
import itertools
import json
import sys
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from matplotlib.animation import FuncAnimation
    from matplotlib.artist import Artist
    from matplotlib.figure import Figure

    from .controllers import Controller
    from .experiments import Experiment
    from .metrics import Metrics
    from .model import PlanarArm
    from .result import Result
    from .simulate import BatchResult

_ids = itertools.count()


# -- figures in IPython ------------------------------------------------------------------
def figure_png(fig: Figure, dpi: float = 80.0) -> bytes:
    """The figure as PNG bytes (rendered with Agg, whatever the figure's canvas)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _figure_png_formatter(fig: Figure) -> bytes:
    return figure_png(fig, dpi=fig.get_dpi() * 0.9)


def register_ipython() -> bool:
    """In a running IPython, display matplotlib Figures as PNG (unless something,
    e.g. ``%matplotlib inline``, already does). IPython is never imported here.

    Returns whether a formatter for figures is in place.
    """
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    try:
        shell = ipython.get_ipython()
    except AttributeError:   # pragma: no cover - a partial IPython import
        return False
    if shell is None:
        return False
    png = shell.display_formatter.formatters["image/png"]
    mod = sys.modules.get("matplotlib.figure")
    if mod is not None:
        try:
            png.lookup_by_type(mod.Figure)
            return True      # matplotlib's inline backend (or an earlier call) has one
        except KeyError:
            pass
    elif ("matplotlib.figure", "Figure") in png.deferred_printers:
        return True
    png.for_type_by_name("matplotlib.figure", "Figure", _figure_png_formatter)
    return True


def _data_uri(fig: Figure, dpi: float = 72.0) -> str:
    return "data:image/png;base64," + base64.b64encode(figure_png(fig, dpi)).decode("ascii")


# -- small formatting helpers ------------------------------------------------------------
def _num(v: Any, digits: int = 4) -> str:
    if v is None:
        return "–"
    v = float(v)
    if not np.isfinite(v):
        return str(v)
    return f"{v:.{digits}g}"


def _vec(values: Any, digits: int = 4, limit: int = 6) -> str:
    """``[a, b, c]`` with ``digits`` significant digits, at most ``limit`` entries."""
    if values is None:
        return "None"
    vals = list(np.ravel(np.asarray(values, dtype=float)))
    body = ", ".join(_num(x, digits) for x in vals[:limit])
    if len(vals) > limit:
        body += f", ... ({len(vals)} values)"
    return f"[{body}]"


def _value(v: Any) -> str:
    """A gain or parameter of any kind: a number, a vector, a matrix, a string."""
    if isinstance(v, str) or v is None:
        return str(v)
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return str(v)
    if arr.ndim == 0:
        return _num(arr)
    if arr.ndim == 1:
        return _vec(arr)
    return "[" + ", ".join(_vec(row) for row in arr[:6]) + ("]" if len(arr) <= 6 else ", ...]")


_CSS = ("<style>.planarm-tbl{border-collapse:collapse;font-size:12px;margin:4px 0}"
        ".planarm-tbl th,.planarm-tbl td{border:1px solid #ccc;padding:2px 6px;"
        "text-align:right}.planarm-tbl th{background:#f3f3f3;text-align:left}"
        ".planarm-box{font-family:sans-serif;font-size:13px}"
        ".planarm-box .planarm-cap{font-weight:bold;margin:2px 0}</style>")


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    out = ['<table class="planarm-tbl"><tr>']
    out += [f"<th>{html.escape(str(h))}</th>" for h in header]
    out.append("</tr>")
    for row in rows:
        out.append("<tr>" + "".join(
            f"<th>{html.escape(str(c))}</th>" if k == 0 else f"<td>{html.escape(str(c))}</td>"
            for k, c in enumerate(row)) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _box(caption: str, body: str) -> str:
    return (f'{_CSS}<div class="planarm-box"><div class="planarm-cap">'
            f"{html.escape(caption)}</div>{body}</div>")


# -- the arm -------------------------------------------------------------------------------
#: the joint-limit columns of an arm's table: field, header
_LIMIT_COLUMNS = (("q_min", "q_min [rad]"), ("q_max", "q_max [rad]"),
                  ("qd_max", "qd_max [rad/s]"), ("tau_max", "tau_max [N m]"))


def arm_html(arm: PlanarArm) -> str:
    """The arm's links as a table; its joint limits as columns when it has any (a
    joint without one shows a dash)."""
    com, inertia = arm.com, arm.inertia
    assert com is not None and inertia is not None   # (PlanarArm fills in the defaults)
    limits = [(f, h) for f, h in _LIMIT_COLUMNS if np.isfinite(getattr(arm, f)).any()]
    rows = [(f"link {k + 1}", _num(a), _num(m), _num(c), _num(i),
             *(_num(getattr(arm, f)[k]) if np.isfinite(getattr(arm, f)[k]) else "—"
               for f, _ in limits))
            for k, (a, m, c, i) in enumerate(zip(arm.lengths, arm.masses, com, inertia))]
    cap = (f"PlanarArm '{arm.name}': {arm.n} links, reach {_num(arm.reach)} m, "
           f"g = {_num(arm.gravity)} m/s²")
    return _box(cap, _table(("", "length [m]", "mass [kg]", "com [m]", "inertia [kg m²]",
                             *(h for _, h in limits)), rows))


# -- metrics -------------------------------------------------------------------------------
_JOINT = (("rms_joint", "RMS error", "rad"), ("max_joint", "max |error|", "rad"),
          ("final_joint", "final |error|", "rad"), ("settling_time", "settling time (2 %)", "s"),
          ("overshoot", "overshoot", "%"), ("peak_torque", "peak |torque|", "N m"))
_SCALAR = (("rms_task", "RMS task error", "m"), ("max_task", "max task error", "m"),
           ("final_task", "final task error", "m"), ("effort", "effort ∫Στ² dt", "N² m² s"),
           ("chattering", "chattering", "N m/s"))


def metrics_repr(m: Metrics) -> str:
    parts = [f"rms_joint={_vec(m.rms_joint)}", f"rms_task={_num(m.rms_task)}",
             f"peak_torque={_vec(m.peak_torque)}", f"effort={_num(m.effort)}"]
    if m.settling_time is not None:
        parts.append(f"settling_time={_vec(m.settling_time)}")
    return f"Metrics({', '.join(parts)})"


def _metrics_table(m: Metrics) -> str:
    n = len(m.rms_joint)
    rows = []
    for key, label, unit in _JOINT:
        vals = getattr(m, key)
        if vals is None:
            continue
        rows.append((f"{label} [{unit}]", *(_num(x) for x in vals)))
    header = ("", *(f"joint {i + 1}" for i in range(n)))
    joint = _table(header, rows)
    scal = _table(("", "value"), [(f"{label} [{unit}]", _num(getattr(m, key)))
                                  for key, label, unit in _SCALAR])
    return (f'<div style="display:flex;gap:12px;flex-wrap:wrap;align-items:flex-start">'
            f"{joint}{scal}</div>")


def metrics_html(m: Metrics) -> str:
    return _box("Metrics", _metrics_table(m))


# -- controllers and experiments ------------------------------------------------------------
def controller_html(c: Controller) -> str:
    rows = []
    for g, val in c.gains().items():
        unit = ""
        if c.spec is not None:
            unit = next((x.unit for x in c.spec.gains if x.name == g), "")
        rows.append((g, unit, _value(val)))
    kind = "compiled law" if c.compiled else "Python compute()"
    cap = f"{type(c).__name__} ('{c.name}', {kind})"
    if c.model is not None:
        cap += f", own model '{c.model.name}'"
    body = _table(("gain", "unit", "value"), rows) if rows else "<div>no gains</div>"
    return _box(cap, body)


def experiment_repr(e: Experiment) -> str:
    ref = e.reference.describe().get("reference", type(e.reference).__name__)
    q0 = "on the reference" if e.q0 is None else _vec(e.q0)
    return (f"Experiment({e.name!r}, reference={ref}, t_final={_num(e.t_final)} s, "
            f"q0={q0}, controllers={list(e.controllers)})")


def experiment_html(e: Experiment) -> str:
    rows = [(k, _vec(v) if isinstance(v, (tuple, list, np.ndarray)) else
             ("on the reference" if v is None and k == "q0" else str(v)))
            for k, v in e.parameters().items()]
    rows.append(("report's controllers", ", ".join(e.controllers) or "–"))
    if e.environment is not None:
        rows.append(("environment", type(e.environment).__name__))
    return _box(f"Experiment '{e.name}': {e.description}", _table(("parameter", "value"), rows))


# -- a batch ------------------------------------------------------------------------------
def batch_repr(b: BatchResult) -> str:
    B = len(b)
    failed = int(np.count_nonzero(b.status))
    parts = [f"{B} scenarios", f"{failed} diverged"]
    rt = b.metrics.get("rms_task")
    if rt is not None and B - failed > 0:
        parts.append(f"rms_task median {_num(np.nanmedian(rt))} m")
    if b.t is not None and b.q is not None:
        parts.append(f"trajectories {tuple(b.q.shape)}")
    return f"BatchResult({', '.join(parts)})"


def batch_html(b: BatchResult) -> str:
    rows: list[tuple[str, ...]] = []
    ok = b.status == 0
    for key, arr in b.metrics.items():
        arr = np.asarray(arr, dtype=float)
        cols = [arr] if arr.ndim == 1 else [arr[:, j] for j in range(arr.shape[1])]
        for j, col in enumerate(cols):
            name = key if arr.ndim == 1 else f"{key} {j + 1}"
            vals = col[ok]
            if vals.size == 0:
                rows.append((name, "–", "–", "–", "–", "–"))
                continue
            q = np.quantile(vals, [0.0, 0.05, 0.5, 0.95, 1.0])
            rows.append((name, *(_num(x) for x in q)))
    cap = batch_repr(b)
    return _box(cap, _table(("metric (finished runs)", "min", "5 %", "median", "95 %", "max"),
                            rows))


# -- a result -------------------------------------------------------------------------------
def result_repr(res: Result) -> str:
    ctrl = res.controller.get("controller", "?")
    ref = res.reference.get("reference", "?")
    T = float(res.t[-1]) if res.t.shape[0] else 0.0
    exp = f"{res.experiment!r}, " if res.experiment else ""
    text = (f"Result({exp}controller={ctrl!r}, reference={ref!r}, n={res.n}, "
            f"N={res.t.shape[0]} samples over {_num(T)} s, method={res.method.get('method')!r}")
    if res.t.shape[0] == 0:
        return text + ")"
    m = res.metrics()
    return text + f", rms_joint={_vec(m.rms_joint)} rad, rms_task={_num(m.rms_task)} m)"


def _frame_index(t: NDArray[np.float64], max_frames: int) -> NDArray[np.intp]:
    N = t.shape[0]
    if N <= max_frames:
        return np.arange(N)
    return np.unique(np.linspace(0, N - 1, max_frames).round().astype(int))


def player_html(res: Result, *, max_frames: int = 150, size: int = 260) -> str:
    """A self-contained canvas player of the run: the arm, its end-effector trace and
    the reference path; play/pause and a time slider. No network, no libraries."""
    from .kinematics import joint_positions

    idx = _frame_index(res.t, max_frames)
    pts = joint_positions(res.arm, res.q[idx])
    ref_idx = _frame_index(res.t, 400)
    data = {"t": np.round(res.t[idx], 3).tolist(),
            "j": np.round(pts, 4).tolist(),
            "ref": np.round(res.x_ref[ref_idx, :2], 4).tolist(),
            "reach": float(res.arm.reach) * 1.08}
    uid = f"planarm-player-{next(_ids)}"
    script = """
(function(){
 const D = %(data)s, root = document.getElementById("%(uid)s");
 const cv = root.querySelector("canvas"), ctx = cv.getContext("2d");
 const btn = root.querySelector("button"), sl = root.querySelector("input"),
       lab = root.querySelector("span");
 const W = cv.width, s = W / (2 * D.reach);
 const X = x => W / 2 + x * s, Y = y => W / 2 - y * s;
 let k = 0, timer = null;
 function draw() {
  ctx.clearRect(0, 0, W, W);
  ctx.strokeStyle = "#999"; ctx.setLineDash([4, 3]); ctx.beginPath();
  D.ref.forEach((p, i) => i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1])));
  ctx.stroke(); ctx.setLineDash([]);
  ctx.strokeStyle = "#e377c2"; ctx.beginPath();
  for (let i = 0; i <= k; i++) { const p = D.j[i][D.j[i].length - 1];
    i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1])); }
  ctx.stroke();
  const J = D.j[k]; ctx.strokeStyle = "#1f77b4"; ctx.lineWidth = 4; ctx.beginPath();
  J.forEach((p, i) => i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1])));
  ctx.stroke(); ctx.lineWidth = 1; ctx.fillStyle = "#333";
  J.forEach(p => { ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), 3, 0, 6.3); ctx.fill(); });
  ctx.fillRect(X(0) - 8, Y(0), 16, 4);
  lab.textContent = "t = " + D.t[k].toFixed(2) + " s"; sl.value = k;
  root.dataset.frame = k;
 }
 function stop() { clearInterval(timer); timer = null; btn.textContent = "play"; }
 btn.onclick = () => { if (timer) { stop(); return; }
  if (k >= D.t.length - 1) k = 0; btn.textContent = "pause";
  const dt = D.t.length > 1 ? 1000 * (D.t[D.t.length - 1] - D.t[0]) / (D.t.length - 1) : 40;
  timer = setInterval(() => { if (k >= D.t.length - 1) { stop(); return; } k++; draw(); },
                      Math.max(20, Math.min(dt, 200))); };
 sl.oninput = () => { stop(); k = +sl.value; draw(); };
 draw();
})();
""" % {"data": json.dumps(data, separators=(",", ":")), "uid": uid}
    return (f'<div id="{uid}" class="planarm-player" data-frame="0" '
            f'style="display:inline-block;text-align:center">'
            f'<canvas width="{size}" height="{size}" style="border:1px solid #ddd"></canvas><br>'
            f'<button type="button">play</button> '
            f'<input type="range" min="0" max="{len(idx) - 1}" value="0" '
            f'style="width:{size - 120}px;vertical-align:middle"> <span></span>'
            f"<script>{script}</script></div>")


def result_html(res: Result) -> str:
    from .plotting import plot_result

    m = res.metrics()
    fig = plot_result(res, figsize=(9.0, 2.8))
    img = f'<img alt="result plot" style="max-width:100%" src="{_data_uri(fig)}">'
    cap = result_repr(res).removeprefix("Result(").removesuffix(")")
    cap = cap.split(", rms_joint=")[0]
    body = (_metrics_table(m) + img +
            f'<div>{player_html(res)}</div>')
    return _box(f"Result: {cap}", body)


# -- animation -----------------------------------------------------------------------------
def animate(res: Result, *, fps: float = 20.0, max_frames: int = 80, size: float = 3.5,
            dpi: float = 64.0, trace: bool = True) -> FuncAnimation:
    """A :class:`matplotlib.animation.FuncAnimation` of the run (see ``Result.animate``)."""
    from matplotlib.figure import Figure

    from .errors import ConfigError
    from .kinematics import joint_positions

    for name, val in (("fps", fps), ("size", size), ("dpi", dpi)):
        if not isinstance(val, (int, float)) or isinstance(val, bool) or not (
                np.isfinite(val) and val > 0):
            raise ConfigError(f"animate: {name} must be a number > 0, got {val!r}")
    if not isinstance(max_frames, int) or isinstance(max_frames, bool) or max_frames < 2:
        raise ConfigError(f"animate: max_frames must be an integer >= 2, got {max_frames!r}")
    t = res.t
    T = float(t[-1] - t[0]) if t.shape[0] > 1 else 0.0
    n_frames = max(2, min(max_frames, int(round(T * fps)) + 1))
    idx = _frame_index(t, n_frames)
    pts = joint_positions(res.arm, res.q[idx])
    reach = float(res.arm.reach) * 1.08

    fig = Figure(figsize=(size, size), dpi=dpi)
    fig.subplots_adjust(left=0.17, right=0.97, bottom=0.13, top=0.91)
    ax = fig.subplots()
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.plot(res.x_ref[:, 0], res.x_ref[:, 1], "k--", lw=0.8, label="reference")
    ee, = ax.plot([], [], "-", color="C6", lw=1.0, label="end effector")
    arm_line, = ax.plot([], [], "o-", color="C0", lw=3, ms=5)
    title = ax.set_title("")
    label = res.controller.get("controller", "")
    if res.experiment:
        label = f"{res.experiment}: {label}"
    ax.legend(loc="upper right", fontsize="small")

    def frame(k: int) -> tuple[Artist, ...]:
        arm_line.set_data(pts[k, :, 0], pts[k, :, 1])
        if trace:
            ee.set_data(pts[:k + 1, -1, 0], pts[:k + 1, -1, 1])
        title.set_text(f"{label}  t = {t[idx[k]]:.2f} s")
        return arm_line, ee, title

    interval = 1000.0 * (T / max(len(idx) - 1, 1)) if T > 0 else 1000.0 / fps
    return _Animation(fig, frame, frames=len(idx), interval=max(interval, 1000.0 / 60),
                      blit=False)


_ICONS = {"fa fa-minus": "&minus;", "fa fa-fast-backward": "&#x23EE;",
          "fa fa-step-backward": "&#x23F4;&#x2759;", "fa fa-play fa-flip-horizontal": "&#x25C0;",
          "fa fa-pause": "&#x23F8;", "fa fa-play": "&#x25B6;",
          "fa fa-step-forward": "&#x2759;&#x23F5;", "fa fa-fast-forward": "&#x23ED;",
          "fa fa-plus": "+"}


def offline_jshtml(text: str) -> str:
    """matplotlib's ``to_jshtml()`` without its one network request: the Font Awesome
    stylesheet (from a CDN) is dropped and the buttons' icons become Unicode symbols."""
    import re

    text = re.sub(r"<link[^>]*font-awesome[^>]*>", "", text)
    for cls, sym in _ICONS.items():
        text = text.replace(f'<i class="{cls}"></i>', sym)
    return text


def _animation_class() -> type[FuncAnimation]:
    from matplotlib.animation import FuncAnimation

    class Animation(FuncAnimation):
        """A FuncAnimation that shows itself as a JavaScript player in Jupyter even when
        ``rcParams["animation.html"]`` is ``"none"`` (matplotlib's default)."""

        def _repr_html_(self) -> str:
            import matplotlib

            if matplotlib.rcParams["animation.html"] == "none":
                return offline_jshtml(self.to_jshtml())
            return super()._repr_html_()

    return Animation


class _LazyAnimation:
    """Builds the FuncAnimation subclass on first use (matplotlib is imported lazily)."""

    cls: type[FuncAnimation] | None = None

    def __call__(self, *args: Any, **kwargs: Any) -> FuncAnimation:
        if _LazyAnimation.cls is None:
            _LazyAnimation.cls = _animation_class()
        return _LazyAnimation.cls(*args, **kwargs)


_Animation = _LazyAnimation()
