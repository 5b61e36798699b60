"""Regenerate the README's screenshot of the report page (``docs/img/report.png``).

Runs the report's study, builds the page into a temporary directory (or takes an
existing one with ``--site``), opens it in headless Chromium (Playwright driving
``/usr/bin/chromium``; ``playwright install`` is not needed) at a desktop viewport and
saves the comparison section, from its heading down to its first figure (Tables 9-12
and the bar chart of the set-point RMS errors), as a PNG.

Usage::

    python scripts/screenshot_report.py                    # writes docs/img/report.png
    python scripts/screenshot_report.py --site planarm-report --out shot.png
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
ROOT = Path(__file__).resolve().parents[1]


def shoot(index: Path, out: Path, *, width: int = 1400, section: str = "comparison",
          max_height: int = 2400) -> tuple[int, int]:
    """Save ``section`` of the page ``index``, from its top to the bottom of its first
    figure (at most ``max_height`` CSS pixels), to ``out``; returns the PNG's size."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM,
                                     args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page(viewport={"width": width, "height": 900},
                                    color_scheme="light")
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(index.resolve().as_uri(), wait_until="load")
            page.wait_for_function("() => [...document.images].every(i => i.complete)")
            if errors:
                raise SystemExit(f"the page has errors: {errors}")
            box = page.evaluate("""(sid) => {
                const s = document.getElementById(sid), f = s.querySelector('figure');
                const top = s.getBoundingClientRect().top + scrollY;
                const end = (f || s).getBoundingClientRect().bottom + scrollY;
                const main = document.querySelector('main').getBoundingClientRect();
                return {x: main.left, y: top - 8, width: main.width,
                        height: end - top + 16}; }""", section)
            box["height"] = min(box["height"], max_height)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out), clip=box, full_page=True)
        finally:
            browser.close()
    from PIL import Image

    with Image.open(out) as im:
        size = im.size
        im.load()
    # fewer colours, same look: a palette PNG of the screenshot is a third of the size
    im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(
        out, optimize=True)
    return size


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", type=Path, help="an existing report directory (default: build "
                    "one from a fresh study in a temporary directory)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "report.png",
                    help="the PNG to write (default docs/img/report.png)")
    ap.add_argument("--width", type=int, default=1400, help="viewport width [CSS px]")
    args = ap.parse_args(argv)
    if not os.access(CHROMIUM, os.X_OK):
        raise SystemExit(f"{CHROMIUM} is missing (apt-get install chromium)")
    with tempfile.TemporaryDirectory() as tmp:
        if args.site is None:
            import planarm.report as report

            index = Path(report.build(report.run_study(), Path(tmp) / "site", gifs=False))
        else:
            index = args.site / "index.html"
            if not index.is_file():
                raise SystemExit(f"--site {args.site}: no index.html in it")
        w, h = shoot(index, args.out, width=args.width)
    print(f"wrote {args.out} ({w}x{h} px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
