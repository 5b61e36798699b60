"""The API reference's docstrings: reST markup rewritten as Markdown and MathML
(src/planarm/cli/_docstrings.py), checked on the package's own docstrings and on
cases with known output. The built pages are checked in tests/test_docs_site.py."""

from __future__ import annotations

import importlib
import pkgutil
import re
import xml.etree.ElementTree as ET

import pytest

import planarm
from planarm.cli._docstrings import mathml, rest_to_markdown

pytest.importorskip("latex2mathml")

MML = "{http://www.w3.org/1998/Math/MathML}"


@pytest.mark.parametrize("rest, md", [
    (":func:`~planarm.simulate.simulate`", "`simulate`"),
    (":class:`planarm.Result`", "`planarm.Result`"),
    (":mod:`.fn`", "`fn`"),
    (":meth:`Result.plot`", "`Result.plot`"),
    (":py:func:`ik`", "`ik`"),
    (":func:`the loop <planarm.simulate.simulate>`", "`the loop`"),
    ("``q0`` and ``qd0``", "`q0` and `qd0`"),
    (">>> x = ``y``", ">>> x = ``y``"),          # examples are left alone
])
def test_roles_and_literals_become_code(rest, md):
    assert rest_to_markdown(rest) == md


def test_inline_math_is_mathml_of_the_formula():
    out = rest_to_markdown(r"torque :math:`\tau_i` here")
    assert out.startswith("torque <math") and out.endswith("</math> here")
    el = ET.fromstring(out[len("torque "):-len(" here")])
    assert el.tag == MML + "math" and el.get("display") == "inline"
    assert "\u03c4" in "".join(el.itertext())


def test_a_math_block_with_continuation_lines_is_one_display_formula():
    text = "Intro\n\n    .. math:: a = b\n              + c\n\n    After."
    out = rest_to_markdown(text).splitlines()
    assert out[0] == "Intro" and out[-1] == "    After."
    blocks = [line for line in out if "<math" in line]
    assert len(blocks) == 1 and blocks[0].startswith("    <math")
    el = ET.fromstring(blocks[0].strip())
    assert el.get("display") == "block"
    assert [t for t in el.itertext() if t.strip()] == ["a", "=", "b", "+", "c"]


def test_an_unconvertible_formula_stays_as_its_latex_in_code():
    failed = []
    assert mathml(r"\notacommand{x}", failed=failed) == r"`\notacommand{x}`"
    assert failed == [r"\notacommand{x}"]


def test_aligned_lines_and_a_role_across_lines():
    text = "x :math:`a\n   + b` and ``c\n d``\n\n.. math:: a &= b \\\\\n   c &= d"
    assert text.endswith("b \\\\\n   c &= d")
    out = rest_to_markdown(text)
    assert "`c\n d`" in out
    maths = [ET.fromstring(m) for m in re.findall(r"<math.*?</math>", out, re.S)]
    assert [m.get("display") for m in maths] == ["inline", "block", "block"]
    assert ["".join(m.itertext()) for m in maths] == ["a+b", "a=b", "c=d"]


def test_a_note_becomes_an_admonition():
    out = rest_to_markdown("Text.\n\n.. note::\n   Mind ``x``.\n\nMore.")
    assert out.splitlines() == ["Text.", "", "!!! note", "    Mind `x`.", "", "More."]


def _docstrings():
    for info in pkgutil.walk_packages(planarm.__path__, "planarm."):
        if ".cli" in info.name or "_generate" in info.name:
            continue
        mod = importlib.import_module(info.name)
        yield info.name, mod.__doc__ or ""
        for name, obj in vars(mod).items():
            if getattr(obj, "__module__", None) == info.name and getattr(obj, "__doc__", None):
                yield f"{info.name}.{name}", obj.__doc__


def test_no_rest_markup_is_left_in_any_docstring_of_the_package():
    """Every role, literal and math directive the package's docstrings use is
    converted, and every formula is valid MathML (none falls back to its LaTeX)."""
    left, fallback = [], []
    n_math = 0
    for where, doc in _docstrings():
        out = rest_to_markdown(doc, failed=fallback)
        body = "\n".join(line for line in out.splitlines()
                         if not line.lstrip().startswith((">>>", "...")))
        if re.search(r":[a-z]+:`|\.\. [a-z]+::|``", body):
            left.append(where)
        for m in re.finditer(r"<math.*?</math>", out, re.S):
            ET.fromstring(m.group(0))
            n_math += 1
    assert left == []
    assert fallback == []
    assert n_math > 50
