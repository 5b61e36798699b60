"""The HTML page: one self-contained file, figures beside it, styles and scripts inline.

:func:`page` assembles the sections and then, on the assembled HTML, wraps every
table in its own scrolling box, aligns each column (numbers right, text left, a
header cell like its column), colours every Δ cell by its significance
(:func:`delta_class`) and writes the formulas of the notes as MathML (:data:`MATHS`).
Nothing is loaded from the network.
"""

from __future__ import annotations

import html
import json
import math
import re
from collections.abc import Sequence
from typing import Any

__all__ = ["page", "player_html", "figure_html", "delta_class", "mathml", "MATHS",
           "MINOR"]

CSS = """
:root{--fg:#1d1d1f;--muted:#555;--bg:#fafafa;--panel:#fff;--line:#ccc;--head:#e8eef5;
 --accent:#1f4e79;--link:#1f4e79;--verdict:#eef6ee;--verdict-line:#3a7d44;
 --same:inherit;--minor-bg:#fff4d6;--minor:#7a5300;--major-bg:#fde4e1;--major:#9b1c1c;
 --rep:#666;--code:#eee;color-scheme:light dark}
@media (prefers-color-scheme:dark){:root{--fg:#e6e6e6;--muted:#b0b0b0;--bg:#15171a;
 --panel:#1e2125;--line:#3a3f45;--head:#263241;--accent:#8ab4e0;--link:#9cc3ee;
 --verdict:#1d2a1f;--verdict-line:#5fae6b;--minor-bg:#3b3116;--minor:#f2d08a;
 --major-bg:#3d1d1d;--major:#f4a3a3;--rep:#a0a0a0;--code:#2a2e33}}
*,*::before,*::after{box-sizing:border-box}
html{scroll-padding-top:3.2em}
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:var(--fg);
 line-height:1.45;background:var(--bg);overflow-wrap:break-word}
a{color:var(--link)}
header{background:#1f4e79;color:#fff;padding:1.2em clamp(.8em,4vw,2em)}
header h1{margin:0 0 .2em;font-size:clamp(1.25em,4vw,1.6em)}
header p{margin:0;opacity:.92}
nav{background:var(--head);padding:.45em clamp(.8em,4vw,2em);position:sticky;top:0;z-index:2;
 font-size:.9em;border-bottom:1px solid var(--line)}
nav #nav-links{display:flex;flex-wrap:wrap;gap:.1em 1em}
nav a{color:var(--link);text-decoration:none;white-space:nowrap}
nav a:hover,nav a:focus{text-decoration:underline}
#nav-toggle{display:none;font:inherit;background:var(--panel);color:var(--fg);
 border:1px solid var(--line);border-radius:4px;padding:.2em .7em}
main{max-width:1100px;margin:0 auto;padding:1em clamp(.8em,4vw,2em) 4em}
h2{border-bottom:2px solid var(--accent);padding-bottom:.2em;margin-top:2em}
figure{display:inline-block;margin:.5em;vertical-align:top;max-width:min(100%,640px)}
figure img{max-width:100%;height:auto;border:1px solid var(--line);background:#fff}
figcaption{font-size:.85em;color:var(--muted)}
figcaption .files a{margin-left:.4em}
table.cmp{border-collapse:collapse;font-size:.85em;margin:1em 0;
 display:block;max-width:100%;width:max-content;overflow-x:auto}
table.cmp:focus{outline:2px solid var(--accent)}
table.cmp caption{font-weight:bold;text-align:left;padding:.3em 0;caption-side:top}
table.cmp th,table.cmp td{border:1px solid var(--line);padding:.25em .5em;text-align:left;
 vertical-align:top}
table.cmp td{background:var(--panel)}
table.cmp th{background:var(--head)}
table.cmp [data-num]{text-align:right;font-variant-numeric:tabular-nums}
table.cmp th[data-group]{text-align:center}
td.rep{color:var(--rep)}
td.ours{font-weight:600}
table.cmp td[data-sig=same]{color:var(--muted)}
table.cmp td[data-sig=minor]{background:var(--minor-bg);color:var(--minor)}
table.cmp td[data-sig=major]{background:var(--major-bg);color:var(--major);font-weight:600}
.key span{padding:0 .4em;border:1px solid var(--line)}
.key [data-sig=minor]{background:var(--minor-bg);color:var(--minor)}
.key [data-sig=major]{background:var(--major-bg);color:var(--major)}
p.note{font-size:.85em;color:var(--muted);max-width:900px}
p.verdict{background:var(--verdict);border-left:4px solid var(--verdict-line);
 padding:.5em .8em;max-width:900px}
.errata li{margin-bottom:.6em}
math{font-size:1.05em}
.formula{white-space:normal}
#player{background:var(--panel);border:1px solid var(--line);padding:1em;max-width:100%;
 width:680px}
#player:focus{outline:2px solid var(--accent)}
#player canvas{display:block;width:100%;height:auto;border:1px solid var(--line);
 margin-bottom:.5em;background:var(--panel)}
#player .controls{display:flex;gap:.5em .8em;align-items:center;flex-wrap:wrap}
#player .controls select{max-width:100%}
#player #scrub{flex:1 1 160px;min-width:120px}
#player .readout{font-variant-numeric:tabular-nums;font-size:.9em;margin:.4em 0 0}
#player .help{font-size:.8em;color:var(--muted);margin:.3em 0 0}
code{background:var(--code);padding:0 .2em}
footer{text-align:center;font-size:.8em;color:var(--muted);padding:1em}
@media (max-width:900px){
 html{scroll-padding-top:0}
 nav{position:static}
 .js #nav-toggle{display:inline-block}
 .js nav:not(.open) #nav-links{display:none}
 nav.open #nav-links{flex-direction:column;padding-top:.4em}
 figure{display:block;margin:.5em 0}
}
@media print{
 :root{--fg:#000;--muted:#333;--bg:#fff;--panel:#fff;--line:#999;--head:#eee;--link:#000;
  --rep:#444;color-scheme:light}
 nav,#player,#nav-toggle,.files{display:none !important}
 body{background:#fff;font-size:10.5pt;line-height:1.35}
 header{background:none;color:#000;padding:0 0 .5em;border-bottom:2px solid #000}
 main{max-width:none;padding:0}
 h2{break-after:avoid;border-bottom-color:#000}
 figure,table.cmp,p.verdict{break-inside:avoid}
 table.cmp{overflow:visible;width:auto;display:table}
 figure{display:inline-block;max-width:48%;margin:.3em .5%}
 figure.anim{display:none}
 p.print-only{display:block}
 a{text-decoration:none}
 @page{margin:1.6cm}
}
p.print-only{display:none}
"""

NAV_JS = r"""
document.documentElement.classList.add('js');
(function(){
  const nav = document.querySelector('nav'), b = document.getElementById('nav-toggle');
  b.addEventListener('click', () => { const open = nav.classList.toggle('open');
    b.setAttribute('aria-expanded', String(open)); });
  nav.querySelectorAll('#nav-links a').forEach(a => a.addEventListener('click', () => {
    nav.classList.remove('open'); b.setAttribute('aria-expanded', 'false'); }));
  function pad(){   // a link's target lands below the sticky bar, never under it
    const sticky = getComputedStyle(nav).position === 'sticky';
    document.documentElement.style.scrollPaddingTop = sticky ? (nav.offsetHeight + 8) + 'px' : '0';
  }
  pad(); window.addEventListener('resize', pad);
})();
"""

PLAYER_JS = r"""
(function(){
  const runs = JSON.parse(document.getElementById('anim-data').textContent);
  const box = document.getElementById('player');
  const canvas = document.getElementById('arm-canvas');
  const ctx = canvas.getContext('2d', {willReadFrequently: true});
  const sel = document.getElementById('run');
  const play = document.getElementById('play');
  const scrub = document.getElementById('scrub');
  const speed = document.getElementById('speed');
  const label = document.getElementById('time');
  const torques = document.getElementById('torques');
  const L = 52, R = 12, T = 12, B = 40;
  let W = 640;
  let run = runs[0], frame = 0, playing = false, last = null, clock = 0, view = null;
  runs.forEach((r, i) => { const o = document.createElement('option');
    o.value = i; o.textContent = r.label; sel.appendChild(o); });
  function colours(){ const s = getComputedStyle(document.documentElement);
    const v = n => s.getPropertyValue(n).trim();
    return {fg: v('--fg'), muted: v('--muted'), line: v('--line'), bg: v('--panel')}; }
  // the canvas in CSS pixels (its column's width), drawn at the screen's resolution
  function layout(){
    const dpr = window.devicePixelRatio || 1;
    W = Math.max(240, Math.round(canvas.clientWidth || 640));
    const b = run.box, w = b[2] - b[0], h = b[3] - b[1];
    const s = (W - L - R) / w, H = Math.round(Math.min(1.4 * W, h * s + T + B));
    const sy = (H - T - B) / h, k = Math.min(s, sy);
    canvas.width = Math.round(W * dpr); canvas.height = Math.round(H * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    view = {k: k, x0: b[0] - ((W - L - R) / k - w) / 2, y1: b[3] + ((H - T - B) / k - h) / 2, H: H};
  }
  function px(p){ return [L + (p[0] - view.x0) * view.k, T + (view.y1 - p[1]) * view.k]; }
  function niceStep(span){ const raw = span / 6, e = Math.pow(10, Math.floor(Math.log10(raw)));
    const m = raw / e; return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * e; }
  function axes(c){
    const xs = view.x0, xe = view.x0 + (W - L - R) / view.k;
    const ye = view.y1, ys = view.y1 - (view.H - T - B) / view.k;
    const st = niceStep(Math.max(xe - xs, ye - ys));
    const dec = Math.max(0, -Math.floor(Math.log10(st) + 1e-9));
    ctx.font = '12px system-ui, sans-serif'; ctx.lineWidth = 1; ctx.setLineDash([]);
    ctx.fillStyle = c.muted; ctx.strokeStyle = c.line;
    ctx.textAlign = 'center'; ctx.textBaseline = 'top';
    for (let x = Math.ceil(xs / st) * st; x <= xe + 1e-9; x += st) {
      const p = px([x, ys]); ctx.globalAlpha = 0.35; ctx.beginPath();
      ctx.moveTo(p[0], T); ctx.lineTo(p[0], view.H - B); ctx.stroke(); ctx.globalAlpha = 1;
      ctx.fillText((Math.abs(x) < 1e-9 ? 0 : x).toFixed(dec), p[0], view.H - B + 4); }
    ctx.textAlign = 'right'; ctx.textBaseline = 'middle';
    for (let y = Math.ceil(ys / st) * st; y <= ye + 1e-9; y += st) {
      const p = px([xs, y]); ctx.globalAlpha = 0.35; ctx.beginPath();
      ctx.moveTo(L, p[1]); ctx.lineTo(W - R, p[1]); ctx.stroke(); ctx.globalAlpha = 1;
      ctx.fillText((Math.abs(y) < 1e-9 ? 0 : y).toFixed(dec), L - 5, p[1]); }
    ctx.strokeStyle = c.muted; ctx.strokeRect(L, T, W - L - R, view.H - T - B);
    ctx.textAlign = 'center'; ctx.textBaseline = 'bottom';
    ctx.fillText('x [m]', L + (W - L - R) / 2, view.H - 2);
    ctx.save(); ctx.translate(12, T + (view.H - T - B) / 2); ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = 'middle'; ctx.fillText('y [m]', 0, 0); ctx.restore();
  }
  function draw(){
    const c = colours();
    ctx.clearRect(0, 0, W, view.H);
    axes(c);
    ctx.save(); ctx.beginPath(); ctx.rect(L, T, W - L - R, view.H - T - B); ctx.clip();
    if (run.target) {           // the set point: a cross
      const q = px(run.target); ctx.strokeStyle = c.fg; ctx.lineWidth = 2; ctx.beginPath();
      ctx.moveTo(q[0] - 9, q[1]); ctx.lineTo(q[0] + 9, q[1]);
      ctx.moveTo(q[0], q[1] - 9); ctx.lineTo(q[0], q[1] + 9); ctx.stroke();
      ctx.fillStyle = c.fg; ctx.font = '12px system-ui, sans-serif'; ctx.textAlign = 'left';
      ctx.textBaseline = 'middle'; ctx.fillText('set point', q[0] + 12, q[1]);
    } else {                    // the reference path: dashed
      ctx.strokeStyle = c.muted; ctx.setLineDash([5, 4]); ctx.lineWidth = 1.2; ctx.beginPath();
      run.ref.forEach((p, i) => {
        const q = px(p); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
      ctx.stroke(); ctx.setLineDash([]);
    }
    ctx.strokeStyle = '#ff7f0e'; ctx.lineWidth = 2; ctx.beginPath();   // the trail
    for (let k = 0; k <= frame; k++) { const e = px(run.joints[k][run.joints[k].length - 1]);
      k ? ctx.lineTo(e[0], e[1]) : ctx.moveTo(e[0], e[1]); }
    ctx.stroke();
    const pts = run.joints[frame].map(px);
    const b = px([0, 0]);                                              // the base
    ctx.fillStyle = c.muted; ctx.beginPath(); ctx.moveTo(b[0], b[1]);
    ctx.lineTo(b[0] - 11, b[1] + 14); ctx.lineTo(b[0] + 11, b[1] + 14); ctx.closePath(); ctx.fill();
    ctx.strokeStyle = '#1f77b4'; ctx.lineWidth = 7; ctx.lineCap = 'round'; ctx.beginPath();
    pts.forEach((q, i) => i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1])); ctx.stroke();
    ctx.fillStyle = c.bg; ctx.strokeStyle = c.fg; ctx.lineWidth = 2;   // the joints
    pts.slice(0, -1).forEach(q => { ctx.beginPath(); ctx.arc(q[0], q[1], 5, 0, 2 * Math.PI);
      ctx.fill(); ctx.stroke(); });
    const e = pts[pts.length - 1];                                     // the end effector
    ctx.fillStyle = '#ff7f0e'; ctx.beginPath(); ctx.arc(e[0], e[1], 6, 0, 2 * Math.PI);
    ctx.fill(); ctx.stroke();
    ctx.restore();
    ctx.fillStyle = c.fg; ctx.font = '13px system-ui, sans-serif'; ctx.textAlign = 'left';
    ctx.textBaseline = 'top'; ctx.fillText('t = ' + run.t[frame].toFixed(2) + ' s', L + 6, T + 6);
    const t = 't = ' + run.t[frame].toFixed(2) + ' s';
    label.textContent = t;
    torques.textContent = run.tau[frame].map((v, i) =>
      '\u03c4' + String.fromCharCode(0x2081 + i) + ' = ' + v.toFixed(2)).join(', ') + ' N m';
    scrub.value = frame; scrub.setAttribute('aria-valuetext', t);
    canvas.dataset.frame = frame;
    canvas.setAttribute('aria-label', 'The arm, ' + run.label + ', at ' + t +
      (run.target ? '; the cross is the set point' : '; the dashed line is the reference path'));
  }
  function setPlaying(on){ playing = on; play.textContent = on ? 'Pause' : 'Play';
    play.setAttribute('aria-pressed', String(on)); }
  function select(i){ run = runs[i]; frame = 0; clock = 0; scrub.max = run.t.length - 1;
    layout(); draw(); }
  function tick(ts){
    if (!playing) return;
    if (last !== null) { clock += (ts - last) / 1000 * parseFloat(speed.value); }
    last = ts;
    while (frame < run.t.length - 1 && run.t[frame + 1] - run.t[0] <= clock) frame++;
    if (frame >= run.t.length - 1) { setPlaying(false); }
    draw();
    if (playing) requestAnimationFrame(tick);
  }
  function toggle(){
    setPlaying(!playing);
    if (playing) { if (frame >= run.t.length - 1) { frame = 0; }
      clock = run.t[frame] - run.t[0]; last = null; requestAnimationFrame(tick); }
  }
  function step(d){ setPlaying(false);
    frame = Math.max(0, Math.min(run.t.length - 1, frame + d));
    clock = run.t[frame] - run.t[0]; draw(); }
  play.addEventListener('click', toggle);
  scrub.addEventListener('input', () => { setPlaying(false); frame = parseInt(scrub.value);
    clock = run.t[frame] - run.t[0]; draw(); });
  sel.addEventListener('change', () => { setPlaying(false); select(parseInt(sel.value)); });
  box.addEventListener('keydown', ev => {
    const tag = ev.target.tagName;
    if (tag === 'SELECT' || tag === 'INPUT' || (tag === 'BUTTON' && ev.key === ' ')) return;
    const n = ev.shiftKey ? 10 : 1;
    if (ev.key === ' ') toggle();
    else if (ev.key === 'ArrowRight') step(n);
    else if (ev.key === 'ArrowLeft') step(-n);
    else if (ev.key === 'Home') step(-run.t.length);
    else if (ev.key === 'End') step(run.t.length);
    else return;
    ev.preventDefault();
  });
  let resizing = null;
  window.addEventListener('resize', () => { clearTimeout(resizing);
    resizing = setTimeout(() => { layout(); draw(); }, 100); });
  if (window.matchMedia) { window.matchMedia('(prefers-color-scheme: dark)')
    .addEventListener('change', draw); }
  select(0);
})();
"""


def _esc(s: str) -> str:
    return html.escape(s, quote=True)


# -- MathML -------------------------------------------------------------------------
def _mi(s: str) -> str:
    return f"<mi>{s}</mi>"


def _mn(s: str) -> str:
    return f"<mn>{s}</mn>"


def _mo(s: str) -> str:
    if s in "()":   # brackets keep their size around sub- and superscripts
        return f'<mo stretchy="false">{s}</mo>'
    return f"<mo>{s}</mo>"


def _sub(base: str, sub: str) -> str:
    return f"<msub>{base}{sub}</msub>"


def _sup(base: str, sup: str) -> str:
    return f"<msup>{base}{sup}</msup>"


def _row(*parts: str) -> str:
    return "<mrow>" + "".join(parts) + "</mrow>"


def _frac(a: str, b: str) -> str:
    return f"<mfrac>{a}{b}</mfrac>"


def _sqrt(a: str) -> str:
    return f"<msqrt>{a}</msqrt>"


def _call(f: str, *args: str) -> str:
    inner = _mo(",").join(args)
    return f"{f}{_mo('(')}{inner}{_mo(')')}"


def _k(sym: str, idx: str) -> str:
    """K_p, M_33, ...: a letter with a subscript."""
    return _sub(_mi(sym), _mi(idx) if idx.isalpha() else _mn(idx))


_Q = _mi("q")
_QD = f'<mover accent="true">{_mi("q")}{_mo("˙")}</mover>'
_KP, _KV, _KD = _k("K", "p"), _k("K", "v"), _k("K", "d")
_WN, _ZETA = _sub(_mi("ω"), _mi("n")), _mi("ζ")
_MMAX = _sub(_mi("M"), _row(_mi("ii"), _mo(","), _mi("max")))
_G_Q = _call(_mi("G"), _Q)


def _cos(*args: str) -> str:
    return _row(_mi("cos"), _mo("⁡"), _mo("("), _mo("+").join(args), _mo(")")) if len(args) > 1 \
        else _row(_mi("cos"), _mo("⁡"), args[0])


def _qi(i: int) -> str:
    return _sub(_mi("q"), _mn(str(i)))


#: MathML: one string, or a tuple of strings (a line may break between them)
Formula = str | tuple[str, ...]

#: ASCII formulas as they appear in the page's text, and their MathML; longest first
MATHS: list[tuple[str, Formula]] = [
    # several <math> elements: a line may break between them (MathML Core does not
    # break inside one)
    ("M33 = I3 + m3 r3^2 = 1.0*0.8^2/12 + 1.0*0.4^2 = 0.2133",
     (_row(_k("M", "33"), _mo("="), _k("I", "3"), _mo("+"), _k("m", "3"),
           _sup(_k("r", "3"), _mn("2"))),
      _row(_mo("="), _frac(_row(_mn("1.0"), _mo("·"), _sup(_mn("0.8"), _mn("2"))), _mn("12")),
           _mo("+"), _mn("1.0"), _mo("·"), _sup(_mn("0.4"), _mn("2"))),
      _row(_mo("="), _mn("0.2133")))),
    ("M33 = I3 + m3 r3^2", _row(_k("M", "33"), _mo("="), _k("I", "3"), _mo("+"),
                                _k("m", "3"), _sup(_k("r", "3"), _mn("2")))),
    ("I = m l^2/12", _row(_mi("I"), _mo("="), _frac(_row(_mi("m"), _sup(_mi("l"), _mn("2"))),
                                                     _mn("12")))),
    ("Kd = 2 zeta wn M_ii,max", _row(_KD, _mo("="), _mn("2"), _ZETA, _WN, _MMAX)),
    ("Kp = wn^2 M_ii,max", _row(_KP, _mo("="), _sup(_WN, _mn("2")), _MMAX)),
    ("Kp (q_d - q) = G(q)", _row(_KP, _mo("("), _sub(_Q, _mi("d")), _mo("−"), _Q, _mo(")"),
                                  _mo("="), _G_Q)),
    ("Kp^-1 G(q)", _row(f'<msubsup>{_mi("K")}{_mi("p")}{_row(_mo("−"), _mn("1"))}</msubsup>',
                        _G_Q)),
    ("wn = sqrt(Kp_i)", _row(_WN, _mo("="), _sqrt(_sub(_mi("K"), _row(_mi("p"), _mo(","),
                                                                      _mi("i")))))),
    ("zeta = Kv_i / (2 sqrt(Kp_i))",
     _row(_ZETA, _mo("="), _frac(_sub(_mi("K"), _row(_mi("v"), _mo(","), _mi("i"))),
                                 _row(_mn("2"), _sqrt(_sub(_mi("K"), _row(_mi("p"), _mo(","),
                                                                          _mi("i")))))))),
    ("e&#x27;&#x27; + Kv e&#x27; + Kp e = 0",
     _row(f'<mover accent="true">{_mi("e")}{_mo("¨")}</mover>', _mo("+"), _KV,
          f'<mover accent="true">{_mi("e")}{_mo("˙")}</mover>', _mo("+"), _KP, _mi("e"),
          _mo("="), _mn("0"))),
    ("cos(q1 + q2)", _cos(_qi(1), _qi(2))),
    ("cos(q1+q2)", _cos(_qi(1), _qi(2))),
    ("cos(q2) cos(q1)", _row(_cos(_qi(2)), _cos(_qi(1)))),
    ("cos q2 cos q1", _row(_cos(_qi(2)), _cos(_qi(1)))),
    ("dM/dt - 2C", _row(_frac(_row(_mi("d"), _mi("M")), _row(_mi("d"), _mi("t"))), _mo("−"),
                        _mn("2"), _mi("C"))),
    ("G = dV/dq", _row(_mi("G"), _mo("="), _frac(_row(_mi("∂"), _mi("V")),
                                                 _row(_mi("∂"), _Q)))),
    ("C(q, qd) qd", _row(_call(_mi("C"), _Q, _QD), _QD)),
    ("qd0 = 0", _row(_sub(_QD, _mn("0")), _mo("="), _mn("0"))),
    ("M_ii,max", _MMAX),
    ("M_ii", _sub(_mi("M"), _mi("ii"))),
    ("ω_n = sqrt(K_p)", _row(_WN, _mo("="), _sqrt(_KP))),
    ("ζ = K_d / (2 sqrt(K_p))", _row(_ZETA, _mo("="), _frac(_KD, _row(_mn("2"), _sqrt(_KP))))),
    ("λ = 2 ζ ω_n", _row(_mi("λ"), _mo("="), _mn("2"), _ZETA, _WN)),
]


def mathml(formula: Formula, ascii_text: str = "") -> str:
    """A formula for the page: ``<span class="formula" data-ascii="...">`` holding one
    inline ``<math>`` element per part of ``formula`` (a MathML string, or a tuple of
    them: a line can break between two parts, not inside one). ``ascii_text`` (escaped
    HTML) is the formula as it was written."""
    parts = formula if isinstance(formula, tuple) else (formula,)
    inner = " ".join(f"<math>{f}</math>" for f in parts)
    return f'<span class="formula" data-ascii="{ascii_text}">{inner}</span>'


_MATH_RE = re.compile("|".join(re.escape(a) for a, _ in MATHS))
_MATH_OF = {a: m for a, m in MATHS}


def _maths_in_text(fragment: str) -> str:
    """Replace the ASCII formulas of :data:`MATHS` in the text of an HTML fragment by
    MathML: not in tags, attributes, scripts, ``<code>`` or tables (whose headers are
    the column names of the CSV and Markdown files)."""
    out: list[str] = []
    skip = 0
    for part in re.split(r"(<[^>]+>)", fragment):
        if part.startswith("<"):
            name = re.match(r"</?\s*([a-zA-Z0-9]+)", part)
            if name and name.group(1).lower() in ("script", "code", "pre", "style", "math",
                                                  "table"):
                skip += -1 if part.startswith("</") else 1
            out.append(part)
        elif skip or not part:
            out.append(part)
        else:
            out.append(_MATH_RE.sub(lambda m: mathml(_MATH_OF[m.group(0)], m.group(0)), part))
    return "".join(out)


# -- tables -------------------------------------------------------------------------
#: a Δ larger than this fraction of the report's value is "major" (else "minor")
MINOR = 0.1


def _number(text: str) -> float | None:
    t = html.unescape(re.sub(r"<[^>]+>", "", text)).strip().replace("−", "-")
    try:
        v = float(t)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _decimals(text: str) -> int | None:
    """The decimals a printed number has (``0.0721`` -> 4; ``1.37e-05`` -> 7)."""
    t = html.unescape(re.sub(r"<[^>]+>", "", text)).strip()
    m = re.fullmatch(r"-?\d+(?:\.(\d+))?(?:[eE]([-+]?\d+))?", t)
    if not m:
        return None
    d = len(m.group(1) or "")
    return max(0, d - int(m.group(2) or 0))


def delta_class(delta: float | None, report: float | None, tol: float) -> tuple[str, str]:
    """The significance of a Δ cell and a title saying why: ``same`` when
    ``|Δ| <= tol`` (within the table's tolerance), ``minor`` when ``|Δ|`` is at most
    :data:`MINOR` of the report's value, else ``major``; ``none`` when there is no Δ."""
    if delta is None:
        return "none", ""
    if abs(delta) <= tol:
        return "same", f"within the tolerance {tol:g}"
    if report is not None and report != 0 and abs(delta) <= MINOR * abs(report):
        return "minor", f"{100 * abs(delta / report):.1f} % of the report's value"
    rel = f"{100 * abs(delta / report):.0f} % of the report's value" if report else \
        "the report's value is 0"
    return "major", rel


_CELL = re.compile(r"<(td|th)(\s[^>]*)?>(.*?)</\1>", re.S)


def _classes(attrs: str) -> list[str]:
    m = re.search(r'class="([^"]*)"', attrs)
    return m.group(1).split() if m else []


def _table(tab: str) -> str:
    """One ``<table>``: columns aligned, Δ cells marked (:func:`delta_class`).

    Attributes are added, the table's own (``class`` included) kept: ``data-num`` on
    the cells of a column of numbers (and its header), ``data-group`` on a header cell
    that spans columns, ``data-sig`` and a ``title`` on a Δ cell (a cell of class
    ``diff``). The tolerance of a Δ cell is its own ``data-tol`` attribute, else its
    table's, else half a unit in the last decimal of the report's printed number (the
    nearest cell of class ``rep`` before it in the row): a difference the printed
    number cannot resolve."""
    m = re.match(r"<table([^>]*)>", tab)
    table_tol = re.search(r'data-tol="([^"]+)"', m.group(1)) if m else None
    head, sep, body = tab.partition("<tbody>")
    if not sep:
        return tab
    rows = re.findall(r"<tr[^>]*>.*?</tr>", body, re.S)
    # which columns hold numbers (every body cell a number, '—', 'n/a' or empty)
    numeric: dict[int, bool] = {}
    for r in rows:
        for j, (_, _, text) in enumerate(_CELL.findall(r)):
            t = html.unescape(re.sub(r"<[^>]+>", "", text)).strip()
            ok = t in ("", "—", "n/a") or _number(t) is not None
            numeric[j] = numeric.get(j, True) and ok

    def fix_row(r: str, header: bool) -> str:
        if 'colspan="' in r:
            return re.sub(r"<th(\s[^>]*)?>", lambda e: f"<th{e.group(1) or ''} data-group>", r)
        report: tuple[float | None, int | None] | None = None
        out: list[str] = []
        pos = 0
        for j, c in enumerate(_CELL.finditer(r)):
            tag, attrs, text = c.group(1), c.group(2) or "", c.group(3)
            cls = _classes(attrs)
            extra = " data-num" if numeric.get(j) else ""
            if not header and "rep" in cls:
                report = (_number(text), _decimals(text))
            if not header and "diff" in cls:
                own = re.search(r'data-tol="([^"]+)"', attrs) or table_tol
                if own:
                    tol = float(own.group(1))
                elif report is not None and report[1] is not None:
                    tol = 0.5 * 10.0 ** -report[1]
                else:
                    tol = 0.0
                sig, title = delta_class(_number(text), report[0] if report else None, tol)
                # the study's own verdict on the cell (report.reasons) wins: within its
                # table's stated tolerance is grey, a cell with a reason never is
                if "within" in cls:
                    sig, title = "same", "within the table's stated tolerance"
                elif "differs" in cls and sig == "same":
                    sig = "minor"
                extra += f' data-sig="{sig}"' + (f' title="{_esc(title)}"' if title else "")
            out.append(r[pos:c.start()])
            out.append(f"<{tag}{attrs}{extra}>{text}</{tag}>")
            pos = c.end()
        out.append(r[pos:])
        return "".join(out)

    head = re.sub(r"<tr[^>]*>.*?</tr>", lambda e: fix_row(e.group(0), True), head, flags=re.S)
    body = re.sub(r"<tr[^>]*>.*?</tr>", lambda e: fix_row(e.group(0), False), body, flags=re.S)
    return head + sep + body


def _tables(fragment: str) -> str:
    """Every table: aligned and marked (:func:`_table`), and made a focusable region
    (the table is its own box, which scrolls sideways when it is wider than the page)."""
    def one(m: re.Match[str]) -> str:
        tab = _table(m.group(0))
        cap = re.search(r"<caption>(.*?)</caption>", tab, re.S)
        label = html.unescape(re.sub(r"<[^>]+>", "", cap.group(1))) if cap else "table"
        return re.sub(r"^<table([^>]*)>", lambda e: f'<table{e.group(1)} tabindex="0" '
                      f'aria-label="{_esc(label)}">', tab)
    return re.sub(r"<table\b.*?</table>", one, fragment, flags=re.S)


KEY = ('<p class="note key">In the three-column tables, Δ = planarm - report: '
       '<span data-sig="same">grey</span> within the tolerance (stated under the table; '
       'else half a unit in the last digit the report printed), '
       f'<span data-sig="minor">amber</span> at most {MINOR:.0%} of the report\'s value, '
       '<span data-sig="major">red</span> more. Each figure links its PNG, SVG, PDF and the '
       'data drawn (CSV).</p>')


def _short(heading: str) -> str:
    """A section's name in the navigation bar: its heading up to a parenthesis or colon."""
    return re.split(r" \(|: ", heading, maxsplit=1)[0]


def page(*, title: str, subtitle: str, sections: Sequence[tuple[str, str, str]],
         runs: Sequence[dict[str, Any]], footer: str) -> str:
    """Assemble the page. ``sections`` is a list of (id, heading, html body)."""
    nav = "".join(f'<a href="#{sid}" title="{_esc(head)}">{_esc(_short(head))}</a>'
                  for sid, head, _ in sections)
    body = "\n".join(f'<section id="{sid}"><h2>{_esc(head)}</h2>\n{content}</section>'
                     for sid, head, content in sections)
    body = _maths_in_text(_tables(body))
    data = json.dumps(runs, separators=(",", ":")).replace("</", "<\\/")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="color-scheme" content="light dark">
<title>{_esc(title)}</title>
<link rel="icon" href="data:,">
<style>{CSS}</style></head>
<body>
<header><h1>{_esc(title)}</h1><p>{_esc(subtitle)}</p></header>
<nav aria-label="Sections"><button id="nav-toggle" type="button" aria-expanded="false"
aria-controls="nav-links">Sections ☰</button><div id="nav-links">{nav}</div></nav>
<script>{NAV_JS}</script>
<main>
{KEY}
{body}
</main>
<footer>{_esc(footer)}</footer>
<script id="anim-data" type="application/json">{data}</script>
<script>{PLAYER_JS}</script>
</body></html>
"""


def player_html() -> str:
    """The animation player's markup (canvas, controls, readout); :data:`PLAYER_JS`
    fills it from the page's ``anim-data`` (:func:`planarm.report.animation.player_data`)."""
    return """<div id="player" tabindex="0" role="group" aria-label="Animation player"
 aria-keyshortcuts="Space ArrowLeft ArrowRight Home End">
<canvas id="arm-canvas" width="640" height="480" data-frame="0" role="img"
 aria-label="The arm"></canvas>
<div class="controls">
<label>run <select id="run"></select></label>
<button id="play" type="button" aria-pressed="false">Play</button>
<input id="scrub" type="range" min="0" max="0" value="0" aria-label="time (frame)">
<label>speed <select id="speed"><option value="0.5">0.5x</option>
<option value="1" selected>1x</option><option value="2">2x</option>
<option value="4">4x</option></select></label>
</div>
<p class="readout"><output id="time">t = 0.00 s</output> · joint torques
 <output id="torques"></output></p>
<p class="help">Keys (click the player first): space plays and pauses, ← and → step one
frame (with shift, ten), Home and End go to the start and the end.</p>
</div>"""


def figure_html(fig_file: str, caption: str, report_figure: str = "", svg: str = "") -> str:
    """A figure with its caption and links to its files: ``fig_file`` is the PNG; the
    SVG (``svg``, or beside the PNG), the PDF and the data (CSV) are beside it."""
    ref = f" (the report's {report_figure})" if report_figure else ""
    stem = fig_file[:-4] if fig_file.endswith(".png") else fig_file
    files = [("PNG", fig_file), ("SVG", svg or f"{stem}.svg"), ("PDF", f"{stem}.pdf"),
             ("data", f"{stem}.csv")]
    links = "".join(f'<a href="{_esc(p)}">{k}</a>' for k, p in files)
    return (f'<figure><img src="{_esc(fig_file)}" alt="{_esc(caption)}" loading="eager">'
            f'<figcaption>{_esc(caption)}{_esc(ref)} <span class="files">{links}</span>'
            f"</figcaption></figure>")
