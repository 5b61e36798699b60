"""The page's HTML post-processing (:mod:`planarm.report.html`), without a browser:
Δ cells classed by significance, columns aligned, tables boxed, formulas as MathML."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import pytest

from planarm import validation
from planarm.report import html as H
from planarm.report import printed
from planarm.report.tables import Table


def sig(fragment):
    """The data-sig of every Δ cell (class diff), in order."""
    return re.findall(r'<td class="diff" data-num data-sig="(\w+)"', fragment)


def cells(fragment, tag):
    return re.findall(rf"<{tag}(?=[\s>])([^>]*)>", fragment)


@pytest.mark.parametrize("delta, report, tol, expected", [
    (0.0, 0.1322, 5e-5, "same"),
    (-7.11e-15, 1.5, 5e-5, "same"),
    (5e-5, 0.1, 5e-5, "same"),          # on the tolerance: within it
    (6e-5, 0.1, 5e-5, "minor"),
    (0.01, 0.1, 5e-5, "minor"),         # exactly MINOR of the report's value
    (-0.0101, 0.1, 5e-5, "major"),
    (0.4476, 0.0, 5e-5, "major"),       # the report printed 0
    (None, None, 5e-5, "none"),
])
def test_delta_class(delta, report, tol, expected):
    assert H.MINOR == 0.1
    assert H.delta_class(delta, report, tol)[0] == expected


def cmp_table(**kw):
    return Table("t", "a table", ["controller", "report", "planarm", "Δ (planarm - report)"],
                 [["PD", 0.0721, 0.2435, 0.2435 - 0.0721],
                  ["CTC", 0.1322, 0.1322, 0.0],
                  ["VSC", 0.0573, 0.0580, 0.0580 - 0.0573],
                  ["PID (not in the report)", None, 0.1248, None],
                  ["tiny", 1.5, 1.5 - 7.11e-15, -7.11e-15]], **kw)


def test_delta_cells_are_classed_from_the_printed_precision():
    t = cmp_table()
    out = H._tables(t.to_html())
    assert sig(out) == ["major", "same", "minor", "none", "same"]
    assert 'title="within the tolerance 5e-05"' in out
    # the table's own markup is kept: only attributes are added
    assert re.sub(r' (data-\w+(="[^"]*")?|title="[^"]*"|tabindex="0"|aria-label="[^"]*")', "",
                  out) == t.to_html()


def test_a_stated_tolerance_wins():
    html = cmp_table().to_html().replace('<table id="t"', '<table id="t" data-tol="0.001"', 1)
    assert sig(H._tables(html))[2] == "same"  # 0.0007 <= 0.001


def test_columns_are_aligned_and_headers_like_their_columns():
    t = Table("t", "mixed", ["parameter", "report", "planarm"],
              [["solver", "ode45", "Dormand-Prince"], ["T [s]", "5", "5"]])
    out = H._tables(t.to_html() + cmp_table(groups=[("", 1), ("RMS", 3)]).to_html())
    first, second = out.split("</table>")[:2]
    assert "data-num" not in first  # a column of words: left
    heads = cells(second, "th")
    assert 'colspan="1"' in heads[0] and 'colspan="3"' in heads[1]
    assert all("data-group" in h for h in heads[:2])
    assert ["data-num" in h for h in heads[2:]] == [False, True, True, True]
    row = re.search(r"<tbody>\s*<tr>(.*?)</tr>", second, re.S).group(1)
    assert ["data-num" in c for c in cells(row, "td")] == [False, True, True, True]


def test_every_table_is_a_focusable_region():
    out = H._tables("<p>x</p>" + cmp_table().to_html() + cmp_table().to_html())
    assert out.count('<table id="t" class="cmp" tabindex="0" aria-label="a table">') == 2


def test_every_formula_is_well_formed_mathml():
    for ascii_text, formula in H.MATHS:
        frag = H.mathml(formula, ascii_text)
        root = ET.fromstring(frag.replace("&#x27;", "'"))
        assert root.tag == "span" and root.get("data-ascii") is not None
        maths = root.findall("math")
        assert maths and all(len(m) == 1 for m in maths), ascii_text


def test_the_page_texts_have_no_ascii_maths_left():
    texts = list(printed.ERRATA.values()) + list(validation.REASONS.values())
    body = "".join(f"<p>{H._esc(t)}</p>" for t in texts)
    out = H._maths_in_text(body)
    visible = re.sub(r'<span class="formula".*?</span>', "", out, flags=re.S)
    visible = re.sub(r"<[^>]+>", "", visible)
    for pattern in (r"\^", r"sqrt\(", r"_d\b", r"_ii", r"dM/dt", r"dV/dq", r"\be''"):
        assert not re.search(pattern, visible), pattern
    assert out.count('class="formula"') >= 12


def test_formulas_only_in_text():
    frag = ('<img alt="Kp^-1 G(q)"><code>Kp^-1 G(q)</code> and Kp^-1 G(q)'
            '<script>"Kp^-1 G(q)"</script><table><tr><th>Kp^-1 G(q)</th></tr></table>')
    out = H._maths_in_text(frag)
    assert out.count("<math>") == 1
    assert "<th>Kp^-1 G(q)</th>" in out
    assert '<img alt="Kp^-1 G(q)">' in out and "<code>Kp^-1 G(q)</code>" in out
    assert '<script>"Kp^-1 G(q)"</script>' in out


def test_figure_links_every_file():
    out = H.figure_html("figures/a.png", "A caption", "Figure 2", "figures/a.svg")
    assert re.findall(r'<a href="([^"]+)">(\w+)</a>', out) == [
        ("figures/a.png", "PNG"), ("figures/a.svg", "SVG"), ("figures/a.pdf", "PDF"),
        ("figures/a.csv", "data")]
    assert 'alt="A caption"' in out and "(the report&#x27;s Figure 2)" in out


def test_navigation_names_are_short():
    out = H.page(title="t", subtitle="s", sections=[
        ("a", "Set-point regulation (section 4.1, Figures 2-11)", ""),
        ("b", "Beyond the report: interaction, task-space and adaptive control", ""),
        ("c", "Beyond RMS", "")], runs=[], footer="f")
    assert re.findall(r'<a href="#\w" title="[^"]+">([^<]+)</a>', out) == [
        "Set-point regulation", "Beyond the report", "Beyond RMS"]
