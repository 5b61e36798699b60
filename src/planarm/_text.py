"""Text from users (sweep labels, names) made safe for the files planarm writes. Private.

* :func:`csv_cell`: a CSV cell a spreadsheet will not run as a formula (OWASP's CSV
  injection advice: a cell starting with ``=``, ``+``, ``-``, ``@``, a tab or a
  carriage return gets a leading ``'``); the CSV writer still quotes it as CSV does;
* :func:`markdown_cell`: a Markdown table cell without raw HTML (``&``, ``<``, ``>``
  become entities, so a ``<script>`` label is shown, not run), column breaks
  (``|`` and ``\\`` escaped) or line breaks (a space).
"""

from __future__ import annotations

__all__ = ["csv_cell", "markdown_cell"]

#: first characters that make a spreadsheet read a cell as a formula
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")

_MARKDOWN = {"\\": "\\\\", "|": "\\|", "&": "&amp;", "<": "&lt;", ">": "&gt;", "\n": " ",
             "\r": " "}


def csv_cell(text: str) -> str:
    """``text`` with a leading ``'`` when a spreadsheet would take it for a formula.

    >>> csv_cell("=1+2"), csv_cell("ctc"), csv_cell("-x")
    ("'=1+2", 'ctc', "'-x")
    """
    return "'" + text if text.startswith(FORMULA_START) else text


def markdown_cell(text: str) -> str:
    """``text`` as a Markdown table cell that shows ``text`` (on one line).

    >>> print(markdown_cell("<b>x</b> | y"))
    &lt;b&gt;x&lt;/b&gt; \\| y
    """
    out = text.replace("\r\n", "\n")
    return "".join(_MARKDOWN.get(ch, ch) for ch in out)
