"""The report page in a real headless browser (Playwright driving Debian's Chromium).

The page is built once from a study, opened from its file:// URL at a phone's
(390x844), a tablet's (768x1024) and a desktop's (1400x900) viewport, and checked the
way a reader uses it: no sideways page scroll, no console errors, every image loaded
and described, tables in their own scrolling boxes with aligned columns and coloured
Δ cells, formulas as MathML, a navigation bar that collapses on the phone and never
covers the player, print and dark styles, and the canvas player playing, scrubbing
and answering the keyboard. A full-page screenshot is saved to
``test-artifacts/report.png``.

Playwright's own browser download (``playwright install``) is not used: the tests
launch ``/usr/bin/chromium``. When it or the Python package is missing the tests
fail if the environment variable ``CI`` is set (``.ci/run`` installs both) and are
skipped otherwise.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

import planarm.report as report
from planarm.report.printed import NAMES

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
VIEWPORTS = {"phone": (390, 844), "tablet": (768, 1024), "desktop": (1400, 900)}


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


def _open(browser, site, width, height, **options):
    ctx = browser.new_context(viewport={"width": width, "height": height}, **options)
    pg = ctx.new_page()
    errors = []
    pg.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}")
          if m.type in ("error", "warning") else None)
    pg.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    pg.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    pg.goto(site["index"].as_uri(), wait_until="load")
    pg.errors = errors
    return ctx, pg


@pytest.fixture(scope="module", params=list(VIEWPORTS), ids=list(VIEWPORTS))
def page(request, browser, site):
    """The loaded page at each viewport, with the console errors and page errors
    recorded since."""
    ctx, pg = _open(browser, site, *VIEWPORTS[request.param])
    pg.viewport_name = request.param
    yield pg
    ctx.close()


@pytest.fixture(scope="module")
def desktop(browser, site):
    ctx, pg = _open(browser, site, *VIEWPORTS["desktop"])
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


def pause(pg):
    if pg.text_content("#play") == "Pause":
        pg.click("#play")


def test_page_loads_without_errors(page):
    assert page.title() == "planarm: the RRR report, reproduced"
    assert page.errors == []


def test_no_sideways_page_scroll(page):
    width, inner = page.evaluate(
        "() => [document.documentElement.scrollWidth, window.innerWidth]")
    assert width <= inner, page.viewport_name


def test_no_sideways_scroll_at_360_px(browser, site):
    ctx, pg = _open(browser, site, 360, 740)
    try:
        assert pg.evaluate("() => document.documentElement.scrollWidth <= innerWidth")
        assert pg.errors == []
    finally:
        ctx.close()


def test_wide_tables_scroll_in_their_own_box(page):
    boxes = page.evaluate("""() => [...document.querySelectorAll('table.cmp')].map(t =>
        ({id: t.id, fits: t.getBoundingClientRect().right <= innerWidth + 0.5,
          scrolls: t.scrollWidth > t.clientWidth + 1, focusable: t.tabIndex === 0,
          overflow: getComputedStyle(t).overflowX}))""")
    assert boxes and all(b["fits"] and b["focusable"] and b["overflow"] == "auto"
                         for b in boxes)
    wide = {b["id"] for b in boxes if b["scrolls"]}
    if page.viewport_name == "phone":
        assert {"table9", "table10"} <= wide  # wider than a phone: they scroll in the box
    if page.viewport_name == "desktop":
        assert "table9" not in wide


def test_canvas_scales_to_its_column(page):
    w = page.evaluate("""() => { const c = document.getElementById('arm-canvas');
        const p = document.getElementById('player');
        return [c.getBoundingClientRect().right, p.getBoundingClientRect().right,
                window.innerWidth, c.width / c.getBoundingClientRect().width]; }""")
    assert w[0] <= w[1] <= w[2]
    assert w[3] == pytest.approx(page.evaluate("devicePixelRatio"), rel=0.02)


def test_every_image_loaded_and_described(page, site):
    imgs = page.evaluate("""() => [...document.images].map(i =>
        ({src: i.getAttribute('src'), ok: i.complete && i.naturalWidth > 0,
          alt: (i.getAttribute('alt') || '').trim()}))""")
    n_figs = len(list((site["index"].parent / "figures").glob("*.png")))
    n_gifs = len(list((site["index"].parent / "animations").glob("*.gif")))
    assert len(imgs) == n_figs + n_gifs
    assert [i["src"] for i in imgs if not i["ok"]] == []
    assert [i["src"] for i in imgs if len(i["alt"]) < 10] == []


def test_every_figure_links_its_files(desktop, site):
    out = site["index"].parent
    links = desktop.evaluate("""() => [...document.querySelectorAll('figure')]
        .filter(f => f.querySelector('img[src^="figures/"]'))
        .map(f => [...f.querySelectorAll('figcaption a')].map(a =>
             [a.textContent, a.getAttribute('href')]))""")
    assert len(links) == len(list((out / "figures").glob("*.png")))
    for fig in links:
        assert [k for k, _ in fig] == ["PNG", "SVG", "PDF", "data"]
        for _, href in fig:
            assert (out / href).is_file(), href


@pytest.mark.parametrize("tid,experiment", [("table9", "setpoint"), ("table11", "circle")])
def test_tables_have_a_row_per_controller(desktop, site, tid, experiment):
    study = site["study"]
    first = desktop.eval_on_selector_all(f"#{tid} tbody tr",
                                         "rows => rows.map(r => r.cells[0].textContent)")
    assert len(first) == len(study.controllers(experiment))
    for cell, c in zip(first, study.controllers(experiment)):
        assert cell.startswith(NAMES[c])
    assert desktop.is_visible(f"#{tid}")


def test_header_cells_are_aligned_with_their_columns(desktop):
    bad = desktop.evaluate("""() => { const bad = [];
      for (const t of document.querySelectorAll('table.cmp')) {
        const head = t.tHead.rows[t.tHead.rows.length - 1], body = t.tBodies[0].rows;
        if (!body.length) continue;
        [...head.cells].forEach((th, j) => {
          const td = body[0].cells[j];
          if (td && getComputedStyle(th).textAlign !== getComputedStyle(td).textAlign)
            bad.push(t.id + ' ' + th.textContent); });
      } return bad; }""")
    assert bad == []


def test_delta_cells_are_coloured_by_significance(desktop):
    cells = desktop.eval_on_selector_all(
        "#table9 td.diff, #table11 td.diff, #section3 td.diff",
        """cs => cs.map(c => ({text: c.textContent, sig: c.dataset.sig,
            bg: getComputedStyle(c).backgroundColor,
            plain: getComputedStyle(c.previousElementSibling).backgroundColor,
            rep: c.previousElementSibling.previousElementSibling.textContent}))""")
    assert cells
    colours = {}
    for c in cells:
        kind = c["sig"]
        colours.setdefault(kind, set()).add(c["bg"] == c["plain"])  # coloured or not
        if c["text"] == "—":
            assert kind == "none"
            continue
        delta, rep = float(c["text"]), float(c["rep"])
        decimals = len(c["rep"].split(".")[1]) if "." in c["rep"] else 0
        tol = 0.5 * 10.0 ** -decimals
        expected = ("same" if abs(delta) <= tol else
                    "minor" if rep != 0 and abs(delta) <= 0.1 * abs(rep) else "major")
        assert kind == expected, c
    assert {"same", "major"} <= set(colours)  # both occur in these tables
    # within the tolerance: the background of the planarm cell beside it; beyond: another
    assert colours["same"] == {True} and colours["major"] == {False}
    assert colours.get("minor", {False}) == {False}


def test_formulas_are_mathml(desktop):
    info = desktop.evaluate("""() => ({
        n: document.querySelectorAll('main math').length,
        empty: [...document.querySelectorAll('main math')].filter(m =>
            m.getBoundingClientRect().width === 0 &&
            m.closest('section').getBoundingClientRect().width > 0).length,
        text: document.querySelector('main').innerText})""")
    assert info["n"] >= 8 and info["empty"] == 0
    for ascii_formula in ("Kp^-1", "sqrt(", "r3^2", "q_d - q", "wn^2", "dM/dt"):
        assert ascii_formula not in info["text"]


def test_navigation_collapses_on_a_phone(browser, site):
    ctx, pg = _open(browser, site, *VIEWPORTS["phone"])
    try:
        assert not pg.is_visible("#nav-links a") and pg.is_visible("#nav-toggle")
        assert pg.eval_on_selector("nav", "n => n.getBoundingClientRect().height") < 0.1 * 844
        pg.click("#nav-toggle")
        assert pg.get_attribute("#nav-toggle", "aria-expanded") == "true"
        pg.click('#nav-links a[href="#comparison"]')
        assert not pg.is_visible("#nav-links a")  # closed again after choosing
        top = pg.eval_on_selector("#comparison", "e => e.getBoundingClientRect().top")
        assert abs(top) < 2
        assert pg.errors == []
    finally:
        ctx.close()


def test_navigation_never_covers_the_player(page):
    page.evaluate("() => { location.hash = ''; location.hash = '#animation'; }")
    page.wait_for_timeout(100)
    nav, play, canvas = (page.eval_on_selector(s, """e => { const r = e.getBoundingClientRect();
        return [r.top, r.bottom]; }""") for s in ("nav", "#play", "#arm-canvas"))
    assert 0 <= canvas[0] < page.viewport_size["height"]
    # the bar is either above the page's top or ends above the canvas and the button
    assert nav[1] <= 0 or (nav[1] <= canvas[0] and nav[1] <= play[0])
    page.evaluate("() => window.scrollTo(0, 0)")


def test_print_hides_the_navigation_and_the_player(browser, site):
    ctx, pg = _open(browser, site, *VIEWPORTS["desktop"])
    try:
        assert pg.eval_on_selector("nav", "n => getComputedStyle(n).display") != "none"
        pg.emulate_media(media="print")
        shown = pg.evaluate("""() => ['nav', '#player', 'main', 'table.cmp', 'figure img']
            .map(s => getComputedStyle(document.querySelector(s)).display)""")
        assert shown[:2] == ["none", "none"] and "none" not in shown[2:]
        assert pg.evaluate("getComputedStyle(document.body).backgroundColor") == \
            "rgb(255, 255, 255)"
        assert pg.errors == []
    finally:
        ctx.close()


def test_dark_mode_colours(browser, site):
    def luminance(pg, selector, prop):
        rgb = pg.eval_on_selector(selector, f"e => getComputedStyle(e).{prop}")
        r, g, b = (float(v) for v in re.findall(r"[\d.]+", rgb)[:3])
        return 0.2126 * r + 0.7152 * g + 0.0722 * b

    for scheme, dark in (("light", False), ("dark", True)):
        ctx, pg = _open(browser, site, 1400, 900, color_scheme=scheme)
        try:
            bg = luminance(pg, "body", "backgroundColor")
            fg = luminance(pg, "body", "color")
            cell = luminance(pg, "#table9 td.ours", "backgroundColor")
            assert (bg < 60 and fg > 180 and cell < 60) if dark else \
                (bg > 200 and fg < 60 and cell > 200)
            assert pg.errors == []
        finally:
            ctx.close()


def test_player_plays(page):
    page.select_option("#run", "0")
    assert frame(page) == 0
    before = ink(page)
    assert before[0] > 0  # the arm is drawn before playing
    page.click("#play")
    assert page.text_content("#play") == "Pause"
    assert page.get_attribute("#play", "aria-pressed") == "true"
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
    pause(page)
    page.select_option("#run", "0")
    n0 = len(data[0]["t"])
    assert page.get_attribute("#scrub", "max") == str(n0 - 1)
    target = n0 // 2
    page.eval_on_selector("#scrub", """(el, v) => { el.value = v;
        el.dispatchEvent(new Event('input', {bubbles: true})); }""", target)
    assert frame(page) == target
    assert page.text_content("#time") == f"t = {data[0]['t'][target]:.2f} s"
    tau = data[0]["tau"][target]
    assert page.text_content("#torques") == ", ".join(
        f"τ{chr(0x2081 + i)} = {v:.2f}" for i, v in enumerate(tau)) + " N m"
    assert f"{data[0]['t'][target]:.2f} s" in page.get_attribute("#arm-canvas", "aria-label")
    # another run: back to its first frame, with its own length
    k = next(i for i, r in enumerate(data) if r["label"].startswith("circle"))
    page.select_option("#run", str(k))
    assert frame(page) == 0
    assert page.get_attribute("#scrub", "max") == str(len(data[k]["t"]) - 1)
    assert page.eval_on_selector("#scrub", "el => el.value") == "0"
    assert page.text_content("#time") == "t = 0.00 s"
    assert page.text_content("#play") == "Play"
    assert "reference path" in page.get_attribute("#arm-canvas", "aria-label")
    # every run is selectable
    assert page.eval_on_selector_all("#run option", "o => o.length") == len(data)
    assert page.errors == []


def test_player_keyboard(page):
    data = runs(page)
    pause(page)
    page.select_option("#run", "0")
    n = len(data[0]["t"])
    page.focus("#player")
    page.keyboard.press("ArrowRight")
    assert frame(page) == 1
    page.keyboard.press("Shift+ArrowRight")
    assert frame(page) == 11
    page.keyboard.press("ArrowLeft")
    assert frame(page) == 10
    page.keyboard.press("End")
    assert frame(page) == n - 1
    page.keyboard.press("Home")
    assert frame(page) == 0
    page.keyboard.press("ArrowLeft")  # stays at the first frame
    assert frame(page) == 0
    assert page.eval_on_selector("#scrub", "el => el.value") == "0"
    y = page.evaluate("window.scrollY")
    page.keyboard.press("Space")
    assert page.text_content("#play") == "Pause"
    page.wait_for_function(
        "() => Number(document.getElementById('arm-canvas').dataset.frame) > 0", timeout=3000)
    page.keyboard.press("Space")
    assert page.text_content("#play") == "Play"
    assert page.evaluate("window.scrollY") == y  # space did not scroll the page
    stopped = frame(page)
    page.wait_for_timeout(200)
    assert frame(page) == stopped
    # the button itself: space presses it once (not twice, through the player's keys)
    page.focus("#play")
    page.keyboard.press("Space")
    assert page.text_content("#play") == "Pause"
    page.keyboard.press("Space")
    assert page.text_content("#play") == "Play"
    assert page.errors == []


def test_controls_have_accessible_names(desktop):
    names = desktop.evaluate("""() => [...document.querySelectorAll(
        '#player button, #player input, #player select, #nav-toggle')].map(e =>
        e.getAttribute('aria-label') || (e.labels && e.labels[0] && e.labels[0].textContent)
        || e.textContent)""")
    assert len(names) == 5 and all(n and n.strip() for n in names)
    assert desktop.get_attribute("#arm-canvas", "role") == "img"
    assert desktop.get_attribute("#player", "aria-keyshortcuts")


def test_screenshot_artifact(desktop):
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / "report.png"
    desktop.evaluate("() => window.scrollTo(0, 0)")
    desktop.screenshot(path=str(path), full_page=True)
    from PIL import Image

    with Image.open(path) as im:
        assert im.width == 1400 and im.height > 3000
    assert desktop.errors == []
