"""The report page in a real headless browser (Playwright driving Debian's Chromium).

The page is built once from a study, opened from its file:// URL, and checked the
way a reader uses it: no console errors, every image loaded, a table row for every
controller, and the canvas player plays, scrubs and resets. A full-page screenshot
is saved to ``test-artifacts/report.png``.

Playwright's own browser download (``playwright install``) is not used: the tests
launch ``/usr/bin/chromium``. When it or the Python package is missing the tests
fail if the environment variable ``CI`` is set (``.ci/run`` installs both) and are
skipped otherwise.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import planarm.report as report
from planarm.report.printed import NAMES

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"


def _unavailable():
    """Why the browser cannot run here ('' when it can)."""
    why = []
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        why.append("the Python package 'playwright' is not installed (it is in the 'test' "
                   "extra: pip install -e '.[test]')")
    if not os.access(CHROMIUM, os.X_OK):
        why.append(f"{CHROMIUM} is missing (apt-get install --no-install-recommends chromium)")
    return "; ".join(why)


def _not_here(message):
    if os.environ.get("CI"):
        pytest.fail(f"browser tests cannot run on CI: {message}", pytrace=False)
    pytest.skip(message)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    why = _unavailable()
    if why:
        _not_here(why)
    study = report.run_study()
    index = report.build(study, tmp_path_factory.mktemp("browser") / "site")
    return {"study": study, "index": Path(index)}


@pytest.fixture(scope="module")
def browser(site):
    from playwright.sync_api import Error, sync_playwright

    with sync_playwright() as pw:
        try:
            b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        except Error as exc:
            _not_here(f"{CHROMIUM} did not start: {exc}")
        yield b
        b.close()


@pytest.fixture(scope="module")
def page(browser, site):
    """The loaded page, with the console errors and page errors recorded since."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = ctx.new_page()
    errors = []
    pg.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}")
          if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    pg.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    pg.goto(site["index"].as_uri(), wait_until="load")
    pg.errors = errors
    yield pg
    ctx.close()


def frame(pg):
    return int(pg.get_attribute("#arm-canvas", "data-frame"))


def ink(pg):
    """A digest of the canvas pixels (how many are not transparent, and their sum)."""
    return pg.evaluate("""() => { const c = document.getElementById('arm-canvas');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0, s = 0;
        for (let i = 3; i < d.length; i += 4) if (d[i]) { n++; s += d[i - 1] + 7 * d[i - 2]; }
        return [n, s]; }""")


def runs(pg):
    return json.loads(pg.text_content("#anim-data"))


def test_page_loads_without_errors(page):
    assert page.title() == "planarm: the RRR report, reproduced"
    assert page.errors == []


def test_every_image_loaded(page, site):
    imgs = page.evaluate("""() => [...document.images].map(i =>
        ({src: i.getAttribute('src'), ok: i.complete && i.naturalWidth > 0}))""")
    n_figs = len(list((site["index"].parent / "figures").glob("*.png")))
    n_gifs = len(list((site["index"].parent / "animations").glob("*.gif")))
    assert len(imgs) == n_figs + n_gifs
    assert [i["src"] for i in imgs if not i["ok"]] == []


@pytest.mark.parametrize("tid,experiment", [("table9", "setpoint"), ("table11", "circle")])
def test_tables_have_a_row_per_controller(page, site, tid, experiment):
    study = site["study"]
    first = page.eval_on_selector_all(f"#{tid} tbody tr",
                                      "rows => rows.map(r => r.cells[0].textContent)")
    assert len(first) == len(study.controllers(experiment))
    for cell, c in zip(first, study.controllers(experiment)):
        assert cell.startswith(NAMES[c])
    assert page.is_visible(f"#{tid}")


def test_player_plays(page):
    page.select_option("#run", "0")
    assert frame(page) == 0
    before = ink(page)
    assert before[0] > 0  # the arm is drawn before playing
    page.click("#play")
    assert page.text_content("#play") == "Pause"
    page.wait_for_function(
        "() => Number(document.getElementById('arm-canvas').dataset.frame) > 0", timeout=3000)
    page.wait_for_timeout(300)
    f1 = frame(page)
    page.wait_for_function(
        f"() => Number(document.getElementById('arm-canvas').dataset.frame) > {f1}",
        timeout=3000)
    page.click("#play")  # pause
    assert page.text_content("#play") == "Play"
    assert ink(page) != before
    assert page.errors == []


def test_player_scrub_and_run_selection(page):
    data = runs(page)
    if page.text_content("#play") == "Pause":
        page.click("#play")
    page.select_option("#run", "0")
    n0 = len(data[0]["t"])
    assert page.get_attribute("#scrub", "max") == str(n0 - 1)
    target = n0 // 2
    page.eval_on_selector("#scrub", """(el, v) => { el.value = v;
        el.dispatchEvent(new Event('input', {bubbles: true})); }""", target)
    assert frame(page) == target
    assert page.text_content("#time") == f"t = {data[0]['t'][target]:.2f} s"
    # another run: back to its first frame, with its own length
    k = next(i for i, r in enumerate(data) if r["label"].startswith("circle"))
    page.select_option("#run", str(k))
    assert frame(page) == 0
    assert page.get_attribute("#scrub", "max") == str(len(data[k]["t"]) - 1)
    assert page.eval_on_selector("#scrub", "el => el.value") == "0"
    assert page.text_content("#time") == "t = 0.00 s"
    assert page.text_content("#play") == "Play"
    # every run is selectable
    assert page.eval_on_selector_all("#run option", "o => o.length") == len(data)
    assert page.errors == []


def test_screenshot_artifact(page):
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / "report.png"
    page.evaluate("() => window.scrollTo(0, 0)")
    page.screenshot(path=str(path), full_page=True)
    from PIL import Image

    with Image.open(path) as im:
        assert im.width == 1280 and im.height > 3000
    assert page.errors == []
