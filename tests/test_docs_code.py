"""Every Python code block of the docs (docs/*.md) and the README runs.

The blocks of one page run in order as one script (later blocks use what earlier ones
defined), in a fresh interpreter, in an empty folder holding a link to ``examples/``
(so that the files the blocks write land there, not in the checkout), with
``examples/`` on ``PYTHONPATH``. A block that cannot run here is marked on the line
before its fence with the reason: ``<!-- not-run: needs Drake -->``.

docs/custom-controllers.md is run by tests/test_law_specs.py
(``test_the_custom_controllers_page_runs``, which also checks its result), so it is
only collected here.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
RUN_ELSEWHERE = {"custom-controllers.md": "tests/test_law_specs.py runs it"}
FENCE = re.compile(r"(?:^|\n)(?:<!--\s*not-run:(?P<why>[^\n]*?)-->\n)?```python\n(?P<code>.*?)```",
                   re.S)


def blocks(path: Path) -> list[tuple[str | None, str]]:
    """(reason it is not run or None, code) for each ```python block of ``path``."""
    return [(None if m.group("why") is None else m.group("why").strip(), m.group("code"))
            for m in FENCE.finditer(path.read_text(encoding="utf-8"))]


def test_the_collector_finds_the_blocks_and_the_markers(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("text\n```python\nx = 1\n```\n\n<!-- not-run: needs Drake -->\n"
                    "```python\nimport pydrake\n```\n```bash\nls\n```\n")
    assert blocks(page) == [(None, "x = 1\n"), ("needs Drake", "import pydrake\n")]
    total = sum(len(blocks(p)) for p in PAGES)
    assert total >= 30, total


def test_every_not_run_marker_gives_a_reason():
    for page in PAGES:
        for why, _ in blocks(page):
            assert why is None or len(why) >= 3, f"{page.name}: a not-run marker without reason"


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p)],
                         ids=lambda p: p.name)
def test_the_python_blocks_of_the_page_run(page, tmp_path):
    if page.name in RUN_ELSEWHERE:
        pytest.skip(RUN_ELSEWHERE[page.name])
    code = [c for why, c in blocks(page) if why is None]
    if not code:
        pytest.skip(f"{page.name}: every block is marked not-run")
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    script = tmp_path / f"{page.stem}_blocks.py"
    script.write_text("\n".join(code), encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "examples"), MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=900, env=env)
    assert p.returncode == 0, f"{page.name}:\n{p.stderr[-3000:]}"
