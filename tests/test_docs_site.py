"""The documentation site: built with ``mkdocs build --strict`` (warnings are errors),
then opened in a real headless browser (Playwright driving Debian's Chromium, as
tests/test_report_browser.py does) from a server on 127.0.0.1.

Checked as a reader uses it: every page loads without console errors or failed
requests, no request leaves the machine, every internal link resolves, search finds
``mass_matrix``, the tutorial pages show their figures, and the API reference has a
section for every public name. Also ``planarm docs`` itself: its errors, and a build
that it prints the path of.

The executed tutorials come from tests/test_notebooks.py's cache when that ran first
(same sources), else they are executed here.
"""

from __future__ import annotations

import functools
import http.server
import importlib
import os
import re
import subprocess
import sys
import threading
from pathlib import Path
from urllib.parse import urljoin, urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "test-artifacts" / "notebooks"
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _not_here(message):
    if os.environ.get("CI"):
        pytest.fail(f"the docs site cannot be tested on CI: {message}", pytrace=False)
    pytest.skip(message)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from planarm.cli import docs

    missing = docs.missing_tools()
    if missing:
        _not_here(f"missing {', '.join(missing)} ({docs.INSTALL})")
    out = tmp_path_factory.mktemp("docs") / "site"
    index = docs.build_site(ROOT, out, cache=CACHE)
    return Path(index).parent


def test_the_site_builds_strict_with_every_page(site):
    pages = {p.relative_to(site).as_posix() for p in site.rglob("*.html")}
    for md in (ROOT / "docs").glob("*.md"):
        assert md.with_suffix(".html").name in pages, md.name
    for tut in (ROOT / "docs" / "tutorials").glob("*.py"):
        assert f"tutorials/{tut.stem}.html" in pages
    from planarm.cli.docs import API_MODULES

    for m in API_MODULES:
        assert f"api/{m.replace('.', '-')}.html" in pages


def test_nothing_is_fetched_from_the_network(site):
    """No script, stylesheet, font or image from another host (links to read are fine)."""
    bad = []
    for page in site.rglob("*.html"):
        text = page.read_text(encoding="utf-8")
        for m in re.finditer(r'<(script|link|img|iframe)\b[^>]*?(src|href)="([^"]*)"', text):
            tag, url = m.group(1), m.group(3)
            if tag == "link" and 'rel="stylesheet"' not in m.group(0) and \
                    "preload" not in m.group(0):
                continue
            if urlparse(url).scheme in ("http", "https") or url.startswith("//") or url == "":
                bad.append(f"{page.relative_to(site)}: <{tag}> {url!r}")
    assert bad == []


def test_every_public_name_has_its_api_section(site):
    from planarm.cli.docs import API_MODULES

    missing = []
    for modname in API_MODULES:
        mod = importlib.import_module(modname)
        text = (site / "api" / f"{modname.replace('.', '-')}.html").read_text()
        for n in getattr(mod, "__all__", []):
            if isinstance(getattr(mod, n), type(sys)):
                continue
            if f"<code>{n}</code>" not in text:
                missing.append(f"{modname}.{n}")
    assert missing == []
    kin = (site / "api" / "planarm-dynamics.html").read_text()
    assert "mass_matrix" in kin and "Examples" in kin


def test_api_pages_show_no_raw_rest_and_render_math(site):
    """Docstrings' reST roles, literals and math are rendered (by the griffe extension
    in planarm.cli._docstrings), not shown as source."""
    raw, maths = [], 0
    for page in sorted((site / "api").glob("*.html")):
        text = re.sub(r"<pre.*?</pre>", "", page.read_text(encoding="utf-8"), flags=re.S)
        raw += [f"{page.name}: {m}" for m in re.findall(r":[a-z]+:`[^`<]{0,40}|``|"
                                                      r"\.\. math::", text)]
        maths += text.count("<math")
    assert raw == []
    assert maths > 50


@pytest.fixture(scope="module")
def server(site):
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    handler = functools.partial(Quiet, directory=str(site))
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}/"
    srv.shutdown()
    srv.server_close()


@pytest.fixture(scope="module")
def browser(server):
    try:
        from playwright.sync_api import Error, sync_playwright
    except ImportError:
        _not_here("the Python package 'playwright' is not installed (pip install -e '.[test]')")
    if not os.access(CHROMIUM, os.X_OK):
        _not_here(f"{CHROMIUM} is missing (apt-get install --no-install-recommends chromium)")
    with sync_playwright() as pw:
        try:
            b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        except Error as exc:
            _not_here(f"{CHROMIUM} did not start: {exc}")
        yield b
        b.close()


@pytest.fixture(scope="module")
def crawl(browser, server, site):
    """Every page of the site opened in the browser: its errors, links and images."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    outside = []

    def route(r):
        if urlparse(r.request.url).hostname not in ("127.0.0.1",):
            outside.append(r.request.url)
            return r.abort()
        return r.continue_()

    ctx.route("**/*", route)
    pg = ctx.new_page()
    errors = []
    pg.on("console", lambda m: errors.append(f"{pg.url}: console.{m.type}: {m.text}")
          if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(f"{pg.url}: pageerror: {e}"))

    def failed(r):
        # going on to the next page aborts what is still loading (under load, the
        # favicon, requested after the page's network went idle): not a page's error
        # when the file is there; a missing one is a 404 (a console error) instead
        u = urlparse(r.url)
        if r.failure == "net::ERR_ABORTED" and u.hostname == "127.0.0.1" and \
                (site / u.path.lstrip("/")).is_file():
            return
        errors.append(f"{pg.url}: request failed: {r.url} ({r.failure})")

    pg.on("requestfailed", failed)
    pages = sorted(p.relative_to(site).as_posix() for p in site.rglob("*.html")
                   if p.name != "404.html")
    links, images = {}, {}
    for rel in pages:
        resp = pg.goto(urljoin(server, rel), wait_until="networkidle")
        assert resp is not None and resp.status == 200, rel
        links[rel] = pg.evaluate("""() => [...document.querySelectorAll('a[href]')]
            .map(a => a.href)""")
        images[rel] = pg.evaluate("""() => [...document.images].map(i =>
            ({src: i.getAttribute('src').slice(0, 60), ok: i.complete && i.naturalWidth > 0}))""")
    yield {"pages": pages, "errors": errors, "outside": outside, "links": links,
           "images": images, "page": pg}
    ctx.close()


def test_every_page_loads_without_errors(crawl):
    assert len(crawl["pages"]) > 30
    assert crawl["errors"] == []
    assert crawl["outside"] == []


def test_every_internal_link_resolves(crawl, server, site):
    broken = []
    for rel, hrefs in crawl["links"].items():
        for href in hrefs:
            u = urlparse(href)
            if not href.startswith(server):
                continue
            target = site / u.path.removeprefix(urlparse(server).path)
            if u.path.endswith("/"):
                target = target / "index.html"
            if not target.is_file():
                broken.append(f"{rel} -> {href}")
                continue
            if u.fragment and target.suffix == ".html":
                text = target.read_text(encoding="utf-8")
                if f'id="{u.fragment}"' not in text:
                    broken.append(f"{rel} -> {href} (no anchor)")
    assert broken == []


def test_tutorial_pages_show_their_figures(crawl):
    for rel, imgs in crawl["images"].items():
        assert [i["src"] for i in imgs if not i["ok"]] == [], rel
        if rel.startswith("tutorials/"):
            figs = [i for i in imgs if i["src"].startswith("data:image/png")]
            assert len(figs) >= 1, f"{rel} shows no figure"


def test_search_finds_mass_matrix(crawl, server):
    pg = crawl["page"]
    pg.goto(urljoin(server, "index.html"), wait_until="networkidle")
    pg.keyboard.press("/")                     # Material's shortcut: focus the search box
    pg.keyboard.type("mass_matrix")
    pg.wait_for_selector(".md-search-result__item", timeout=30_000)
    hits = pg.eval_on_selector_all(".md-search-result__item a",
                                   "els => els.map(e => e.href)")
    assert any("planarm-dynamics" in h for h in hits), hits


def test_a_result_player_plays_on_a_tutorial_page(crawl, server):
    pg = crawl["page"]
    pg.goto(urljoin(server, "tutorials/report-in-15-minutes.html"), wait_until="load")
    player = pg.locator(".planarm-player").first
    assert player.get_attribute("data-frame") == "0"
    player.locator("button").click()
    pg.wait_for_function("""() => +document.querySelector('.planarm-player')
        .dataset.frame > 3""", timeout=20_000)


# -- the command -----------------------------------------------------------------------
def _planarm(*args, env=None):
    return subprocess.run([sys.executable, "-m", "planarm.cli", *args], capture_output=True,
                          text=True, timeout=900, env=env, cwd=str(ROOT))


def test_planarm_docs_refuses_a_bad_port():
    p = _planarm("docs", "--port", "0")
    assert p.returncode == 2
    assert p.stderr.strip() == ("planarm: error: --port: expected a port number in 1..65535, "
                                "got 0")


def test_planarm_docs_says_how_to_install_the_tools(tmp_path):
    """With the tools hidden (a path entry shadowing mkdocs), one line naming the extra."""
    shadow = tmp_path / "shadow"
    (shadow / "mkdocs").mkdir(parents=True)
    (shadow / "mkdocs" / "__init__.py").write_text("raise ImportError('hidden')\n")
    # find_spec finds the shadow package; make it look absent instead
    (shadow / "sitecustomize.py").write_text(
        "import importlib.util, sys\n"
        "_f = importlib.util.find_spec\n"
        "def find_spec(name, *a, **k):\n"
        "    return None if name == 'mkdocs' else _f(name, *a, **k)\n"
        "importlib.util.find_spec = find_spec\n")
    env = dict(os.environ, PYTHONPATH=str(shadow))
    p = _planarm("docs", "--no-serve", env=env)
    assert p.returncode == 2
    assert p.stderr.strip() == (
        "planarm: error: the documentation tools are not installed (mkdocs); install them "
        "with: pip install 'planarm[docs]' (from a checkout: pip install -e '.[docs]')")


def test_planarm_docs_builds_and_prints_where(site, tmp_path):
    """``planarm docs --no-serve --out DIR``: the site built strict into DIR, the path of
    its index.html on stdout (the executed tutorials reused through the cache folder)."""
    import shutil

    cache = tmp_path / "cache"
    shutil.copytree(CACHE, cache / "planarm" / "notebooks")
    out = tmp_path / "out"
    p = _planarm("docs", "--no-serve", "--out", str(out),
                 env=dict(os.environ, XDG_CACHE_HOME=str(cache)))
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == str((out / "index.html").resolve())
    assert (out / "tutorials" / "robustness.html").is_file()
    assert "building the documentation site" in p.stderr
