"""The HTML page: one self-contained file, figures beside it, scripts inline."""

from __future__ import annotations

import html
import json

__all__ = ["page"]

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#222;
 line-height:1.45;background:#fafafa}
header{background:#1f4e79;color:#fff;padding:1.2em 2em}
header h1{margin:0 0 .2em;font-size:1.6em}
header p{margin:0;opacity:.9}
nav{background:#e8eef5;padding:.5em 2em;position:sticky;top:0;z-index:2;font-size:.9em}
nav a{margin-right:1em;color:#1f4e79;text-decoration:none}
main{max-width:1100px;margin:0 auto;padding:1em 2em 4em}
h2{border-bottom:2px solid #1f4e79;padding-bottom:.2em;margin-top:2em}
figure{display:inline-block;margin:.5em;vertical-align:top;max-width:520px}
figure img{max-width:100%;border:1px solid #ddd;background:#fff}
figcaption{font-size:.85em;color:#444}
table.cmp{border-collapse:collapse;margin:1em 0;font-size:.85em;background:#fff}
table.cmp caption{font-weight:bold;text-align:left;padding:.3em 0}
table.cmp th,table.cmp td{border:1px solid #ccc;padding:.25em .5em;text-align:right}
table.cmp th{background:#e8eef5}
table.cmp td:first-child{text-align:left}
td.rep{color:#666}
td.ours{font-weight:600}
td.diff{color:#a33}
p.note{font-size:.85em;color:#555;max-width:900px}
p.verdict{background:#eef6ee;border-left:4px solid #3a7d44;padding:.5em .8em;max-width:900px}
.errata li{margin-bottom:.6em}
#player{background:#fff;border:1px solid #ccc;padding:1em;display:inline-block}
#player canvas{border:1px solid #eee;display:block;margin-bottom:.5em}
#player .controls{display:flex;gap:.6em;align-items:center;flex-wrap:wrap}
code{background:#eee;padding:0 .2em}
"""

PLAYER_JS = r"""
(function(){
  const runs = JSON.parse(document.getElementById('anim-data').textContent);
  const canvas = document.getElementById('arm-canvas');
  const ctx = canvas.getContext('2d');
  const sel = document.getElementById('run');
  const play = document.getElementById('play');
  const scrub = document.getElementById('scrub');
  const speed = document.getElementById('speed');
  const label = document.getElementById('time');
  let run = runs[0], frame = 0, playing = false, last = null, clock = 0;
  runs.forEach((r, i) => { const o = document.createElement('option');
    o.value = i; o.textContent = r.label; sel.appendChild(o); });
  function px(p){ const s = canvas.width / (2.1 * run.reach);
    return [canvas.width / 2 + p[0] * s, canvas.height / 2 - p[1] * s]; }
  function draw(){
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.strokeStyle = '#999'; ctx.setLineDash([4, 4]); ctx.lineWidth = 1; ctx.beginPath();
    run.ref.forEach((p, i) => { const q = px(p); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
    ctx.stroke(); ctx.setLineDash([]);
    ctx.strokeStyle = '#ff7f0e'; ctx.lineWidth = 2; ctx.beginPath();
    for (let k = 0; k <= frame; k++) { const e = px(run.joints[k][run.joints[k].length - 1]);
      k ? ctx.lineTo(e[0], e[1]) : ctx.moveTo(e[0], e[1]); }
    ctx.stroke();
    const pts = run.joints[frame].map(px);
    ctx.strokeStyle = '#1f77b4'; ctx.lineWidth = 6; ctx.lineCap = 'round'; ctx.beginPath();
    pts.forEach((q, i) => i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1])); ctx.stroke();
    ctx.fillStyle = '#222';
    pts.forEach(q => { ctx.beginPath(); ctx.arc(q[0], q[1], 4, 0, 2 * Math.PI); ctx.fill(); });
    label.textContent = 't = ' + run.t[frame].toFixed(2) + ' s';
    scrub.value = frame; canvas.dataset.frame = frame;
  }
  function select(i){ run = runs[i]; frame = 0; clock = 0; scrub.max = run.t.length - 1; draw(); }
  function tick(ts){
    if (!playing) return;
    if (last !== null) { clock += (ts - last) / 1000 * parseFloat(speed.value); }
    last = ts;
    while (frame < run.t.length - 1 && run.t[frame + 1] - run.t[0] <= clock) frame++;
    if (frame >= run.t.length - 1) { playing = false; play.textContent = 'Play'; }
    draw();
    if (playing) requestAnimationFrame(tick);
  }
  play.addEventListener('click', () => {
    playing = !playing; play.textContent = playing ? 'Pause' : 'Play';
    if (playing) { if (frame >= run.t.length - 1) { frame = 0; }
      clock = run.t[frame] - run.t[0]; last = null; requestAnimationFrame(tick); }
  });
  scrub.addEventListener('input', () => { frame = parseInt(scrub.value); clock = run.t[frame] - run.t[0]; draw(); });
  sel.addEventListener('change', () => { playing = false; play.textContent = 'Play'; select(parseInt(sel.value)); });
  select(0);
})();
"""


def _esc(s: str) -> str:
    return html.escape(s, quote=True)


def page(*, title: str, subtitle: str, sections: list, runs: list, footer: str) -> str:
    """Assemble the page. ``sections`` is a list of (id, heading, html body)."""
    nav = "".join(f'<a href="#{sid}">{_esc(head)}</a>' for sid, head, _ in sections)
    body = "\n".join(f'<section id="{sid}"><h2>{_esc(head)}</h2>\n{content}</section>'
                     for sid, head, content in sections)
    data = json.dumps(runs, separators=(",", ":")).replace("</", "<\\/")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{_esc(title)}</title>
<link rel="icon" href="data:,">
<style>{CSS}</style></head>
<body>
<header><h1>{_esc(title)}</h1><p>{_esc(subtitle)}</p></header>
<nav>{nav}</nav>
<main>
{body}
</main>
<footer style="text-align:center;font-size:.8em;color:#666;padding:1em">{_esc(footer)}</footer>
<script id="anim-data" type="application/json">{data}</script>
<script>{PLAYER_JS}</script>
</body></html>
"""


def player_html() -> str:
    return """<div id="player">
<canvas id="arm-canvas" width="480" height="480" data-frame="0"></canvas>
<div class="controls">
<label>run <select id="run"></select></label>
<button id="play" type="button">Play</button>
<input id="scrub" type="range" min="0" max="0" value="0" style="width:200px">
<label>speed <select id="speed"><option value="0.5">0.5x</option>
<option value="1" selected>1x</option><option value="2">2x</option>
<option value="4">4x</option></select></label>
<span id="time">t = 0.00 s</span>
</div></div>"""


def figure_html(fig_file: str, caption: str, report_figure: str = "", svg: str = "") -> str:
    ref = f" (the report's {report_figure})" if report_figure else ""
    link = f' <a href="{_esc(svg)}">SVG</a>' if svg else ""
    return (f'<figure><img src="{_esc(fig_file)}" alt="{_esc(caption)}" loading="eager">'
            f"<figcaption>{_esc(caption)}{_esc(ref)}{link}</figcaption></figure>")
