"""The tutorials (docs/tutorials/*.py, jupytext) executed in fresh Jupyter kernels, and
planarm's rich output in a fresh kernel.

Each tutorial runs with nbclient + ipykernel; every cell must run without an error and
each tutorial must show figures (image outputs). The executed notebooks are kept in
``test-artifacts/notebooks`` (keyed by a hash of the tutorial and planarm's sources),
where tests/test_docs_site.py picks them up instead of executing them again.

The fresh-kernel checks: a ``Result`` shows HTML with its metrics and a player,
``res.plot()`` an image (no ``%matplotlib inline``, no pyplot), ``res.animate()`` an
animation, and a sweep with ``progress=True`` a widget progress bar.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
CACHE = ROOT / "test-artifacts" / "notebooks"
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.py"))
WIDGET = "application/vnd.jupyter.widget-view+json"


def _need_tools():
    missing = []
    for mod in ("nbclient", "nbformat", "ipykernel", "jupytext", "ipywidgets"):
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing:
        msg = (f"missing {', '.join(missing)} (in the 'test' extra: pip install -e "
               f"'.[test]')")
        if os.environ.get("CI"):
            pytest.fail(msg, pytrace=False)
        pytest.skip(msg)


def outputs(nb):
    """(cell index, output) for every output of every code cell."""
    return [(i, o) for i, c in enumerate(nb.cells) if c.cell_type == "code"
            for o in c.get("outputs", [])]


def test_the_tutorials_are_there():
    names = [p.stem for p in TUTORIALS]
    assert names == sorted(["report-in-15-minutes", "why-the-numbers-differ", "robustness",
                            "custom-controller", "interaction", "another-arm",
                            "linear-control", "learning-control"])


@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs_and_shows_figures(path):
    _need_tools()
    from planarm.cli.docs import executed_tutorial

    nb = executed_tutorial(path, CACHE)
    outs = outputs(nb)
    errors = [o for _, o in outs if o.output_type == "error"]
    assert errors == [], f"{path.name}: {errors[0].ename}: {errors[0].evalue}"
    images = [i for i, o in outs if "image/png" in o.get("data", {})]
    assert len(images) >= 1, f"{path.name} shows no figure"
    # every figure a cell draws is shown, not left as '<Figure size ...>' text
    texts = [o["data"]["text/plain"] for _, o in outs
             if "text/plain" in o.get("data", {}) and "image/png" not in o["data"]]
    assert not [t for t in texts if t.startswith("<Figure size")], path.name
    # the sources are plain-text jupytext files that a reader opens as notebooks
    assert path.read_text().startswith("# ---\n# jupyter:")


# -- a fresh kernel -------------------------------------------------------------------
FRESH = [
    "import sys, planarm\n"
    "res = planarm.experiments.get('setpoint').replace(t_final=1.0).run("
    "'ctc', method='rk4', control_dt=1e-3, dt_out=0.02)\n"
    "res",
    "res.plot()",
    "res.animate(max_frames=6)",
    "print('matplotlib.pyplot' in sys.modules)",
    "import pathlib, tempfile\n"
    "import planarm.sweep as sw\n"
    "toml = pathlib.Path({toml!r})\n"
    "s = sw.load_sweep(toml, samples=1, overrides={{'t_final': 0.05}})\n"
    "sw.run_sweep(s, pathlib.Path(tempfile.mkdtemp()) / 'r.sqlite', progress=True)",
    "planarm.experiments.get('setpoint')",
    "planarm.PlanarArm.seed()",
    "planarm.controllers.make('smc', planarm.PlanarArm.seed())",
    "res.metrics()",
    "from planarm.uncertainty import Variation\n"
    "planarm.simulate_batch(planarm.PlanarArm.seed(), planarm.controllers.make('ctc', "
    "planarm.PlanarArm.seed()), res_ref := planarm.experiments.get('circle').reference, "
    "0.05, variations=[Variation(payload=p) for p in (0.0, 0.5)])",
]


@pytest.fixture(scope="module")
def fresh():
    """A notebook of the cells above, executed in a fresh kernel (no %matplotlib)."""
    _need_tools()
    import nbformat
    from nbclient import NotebookClient

    toml = str(ROOT / "examples" / "robustness.toml")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(src.format(toml=toml) if "{toml" in src else src)
                for src in FRESH]
    env_mpl = os.environ.pop("MPLBACKEND", None)
    try:
        NotebookClient(nb, timeout=600, kernel_name="python3").execute()
    finally:
        if env_mpl is not None:
            os.environ["MPLBACKEND"] = env_mpl
    return nb


def _data(nb, cell):
    out = {}
    for o in nb.cells[cell].get("outputs", []):
        out.update(o.get("data", {}))
    return out


def test_a_result_shows_html_with_its_metrics_and_a_player(fresh):
    html = _data(fresh, 0)["text/html"]
    assert "RMS error [rad]" in html and "effort" in html
    assert "<canvas" in html and "planarm-player" in html and "<script>" in html
    assert 'src="data:image/png;base64,' in html          # the small plot, inline
    assert "http://" not in html and "https://" not in html   # nothing from the network
    text = _data(fresh, 0)["text/plain"]
    assert text.startswith("Result('setpoint', controller='ctc'") and "\n" not in text
    assert len(text) < 300                                  # no arrays dumped


def test_plot_shows_an_image_without_matplotlib_inline(fresh):
    data = _data(fresh, 1)
    assert "image/png" in data
    import base64

    assert base64.b64decode(data["image/png"])[:8] == b"\x89PNG\r\n\x1a\n"
    # planarm's figures did not go through pyplot
    assert "".join(o.get("text", "") for o in fresh.cells[3].outputs).strip() == "False"


def test_animate_shows_an_animation_player(fresh):
    html = _data(fresh, 2)["text/html"]
    assert "Animation" in html and html.count("data:image/png;base64") >= 1
    assert "https://" not in html                         # the CDN stylesheet is dropped


def test_a_sweep_shows_a_widget_progress_bar(fresh):
    kinds = [o.get("data", {}) for o in fresh.cells[4].outputs]
    assert any(WIDGET in d for d in kinds), kinds


@pytest.mark.parametrize("cell,start,html_has", [
    (5, "Experiment('setpoint'", "t_final"),
    (6, "PlanarArm(lengths=[1, 1, 0.8]", "inertia [kg m²]"),
    (7, "SlidingMode(", "ks"),
    (8, "Metrics(rms_joint=[", "RMS task error [m]"),
    (9, "BatchResult(2 scenarios, 0 diverged", "median"),
])
def test_objects_show_short_text_and_html(fresh, cell, start, html_has):
    data = _data(fresh, cell)
    assert data["text/plain"].startswith(start), data["text/plain"]
    assert len(data["text/plain"]) < 400
    assert html_has in data["text/html"]


def test_plot_and_animate_never_block_or_show_in_a_script(tmp_path):
    """In a plain script (no display), plot() and animate() return at once and
    nothing is shown; the animation saves as a GIF with Pillow."""
    script = tmp_path / "s.py"
    gif = tmp_path / "arm.gif"
    script.write_text(
        "import sys, planarm\n"
        "res = planarm.experiments.get('hold').run('gravity', dt_out=0.1)\n"
        "fig = res.plot()\n"
        f"res.animate(max_frames=4).save({str(gif)!r}, writer='pillow')\n"
        "print(type(fig).__name__, 'matplotlib.pyplot' in sys.modules, 'IPython' in sys.modules)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MPLBACKEND")}
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=600, env=env)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["Figure", "False", "False"]   # no pyplot, no IPython
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 4


def test_animate_refuses_bad_options():
    import planarm

    res = planarm.experiments.get("hold").run("gravity", dt_out=0.5)
    with pytest.raises(planarm.ConfigError, match="animate: max_frames must be an integer "
                                                  ">= 2, got 1"):
        res.animate(max_frames=1)
    with pytest.raises(planarm.ConfigError, match=r"animate: fps must be a number > 0, "
                                                  r"got -1"):
        res.animate(fps=-1)
    with pytest.raises(planarm.ConfigError, match=r"animate: dpi must be a number > 0, "
                                                  r"got 'x'"):
        res.animate(dpi="x")
