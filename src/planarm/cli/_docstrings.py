r"""The API reference's docstrings from reST markup to Markdown, for ``planarm docs``.

planarm's docstrings are numpydoc, written in reST: ``:func:`name```, ``:math:`x```,
double-backquoted literals and ``.. math::`` blocks. mkdocstrings renders docstrings
as Markdown, where all of these show raw. :class:`RestToMarkdown` is a griffe
extension (loaded by the mkdocstrings configuration that :mod:`.docs` writes) that
rewrites every docstring of the package before it is rendered:

* a cross-reference role (``:func:``, ``:class:``, ``:mod:``, ``:meth:``, ``:attr:``,
  ``:data:``, ``:exc:``, ...) becomes inline code of its target, shortened to the
  last name with ``~`` as in Sphinx (``:func:`~planarm.simulate.simulate``` ->
  ``simulate``), its text with ``text <target>``;
* ``:math:`...``` and ``.. math::`` blocks become MathML (by ``latex2mathml``, part of
  the docs extra), which browsers render without scripts or network; a formula it
  cannot convert is kept as inline code of its LaTeX;
* ````literal```` becomes ```literal```;
* ``.. note::`` and ``.. warning::`` become admonitions.

Examples (lines of ``>>>`` and their output) are left as they are.

Examples
--------
>>> print(rest_to_markdown("See :func:`~planarm.simulate.simulate` and ``q0``."))
See `simulate` and `q0`.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from typing import Any

__all__ = ["rest_to_markdown", "mathml"]

_ROLE = re.compile(r":(?:py:)?([a-z]+):`([^`]+)`")
_LITERAL = re.compile(r"``(.+?)``", re.S)
_DIRECTIVE = re.compile(r"^(\s*)\.\. ([a-z]+)::\s*(.*)$")
_ADMONITIONS = {"note": "note", "warning": "warning", "seealso": "info", "tip": "tip",
                "important": "important", "caution": "warning", "attention": "warning"}


def mathml(latex: str, *, block: bool = False, failed: list[str] | None = None) -> str:
    """LaTeX to MathML; inline code of the LaTeX when it cannot be converted (an
    unknown command), which is appended to ``failed`` if given. A formula of several
    lines (``\\\\``, aligned at ``&``) becomes one element per line."""
    latex = " ".join(latex.split())
    if ("\\\\" in latex or "&" in latex) and "\\begin" not in latex:
        rows = [r.replace("&", " ") for r in latex.split("\\\\") if r.strip()]
        return " ".join(mathml(r, block=block, failed=failed) for r in rows)
    try:
        from latex2mathml.converter import convert

        out = convert(latex, display="block" if block else "inline")
        ET.fromstring(out)
        if re.search(r"<mi>\\[a-zA-Z]", out):
            raise ValueError("an unknown command")
    except Exception:   # noqa: BLE001  not convertible: show the source
        if failed is not None:
            failed.append(latex)
        return f"`{latex}`"
    return out


def _target(body: str) -> str:
    text = re.match(r"^(.*?)\s*<([^>]+)>$", body, re.S)
    if text:
        return f"`{text.group(1)}`"
    short = body.startswith("~")
    body = body.lstrip("~").lstrip(".")
    if short:
        body = body.rsplit(".", 1)[-1]
    return f"`{body}`"


def _inline(chunk: str, failed: list[str] | None) -> str:
    """Roles and literals of a run of lines (a role or literal may span lines)."""
    def role(m: re.Match) -> str:
        if m.group(1) == "math":
            return mathml(m.group(2), failed=failed)
        return _target(m.group(2))

    chunk = _ROLE.sub(role, chunk)
    return _LITERAL.sub(lambda m: f"`{m.group(1)}`", chunk)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def rest_to_markdown(text: str, *, failed: list[str] | None = None) -> str:
    """A docstring's reST markup as Markdown (see the module's docstring); formulas
    that could not be converted are appended to ``failed``."""
    lines = text.splitlines()
    out: list[tuple[bool, str]] = []    # (verbatim, line)
    i = 0
    in_example = False
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith(">>>"):
            in_example = True
        elif not stripped:
            in_example = False
        m = None if in_example else _DIRECTIVE.match(line)
        if m is None:
            out.append((in_example, line))
            i += 1
            continue
        pad, name, rest = m.group(1), m.group(2), m.group(3)
        body = [rest] if rest else []
        i += 1
        while i < len(lines) and (not lines[i].strip() or _indent(lines[i]) > len(pad)):
            body.append(lines[i])
            i += 1
        while body and not body[-1].strip():
            body.pop()
        if name == "math":
            for formula in "\n".join(body).split("\n\n"):
                if formula.strip():
                    out += [(True, pad + mathml(formula, block=True, failed=failed)),
                            (True, "")]
        elif name in _ADMONITIONS:
            out.append((True, f"{pad}!!! {_ADMONITIONS[name]}"))
            out += [(False, f"{pad}    {b.strip()}" if b.strip() else "") for b in body]
            out.append((True, ""))
        else:   # another directive: its content as text
            out += [(False, pad + b.strip()) for b in body]
        if i >= len(lines) and out and not out[-1][1].strip():
            out.pop()
    result: list[str] = []
    run: list[str] = []
    for verbatim, line in out + [(True, None)]:
        if not verbatim:
            run.append(line)
            continue
        if run:
            result += _inline("\n".join(run), failed).split("\n")
            run = []
        if line is not None:
            result.append(line)
    return "\n".join(result)


try:
    import griffe

    class RestToMarkdown(griffe.Extension):
        """A griffe extension: every docstring of a loaded package through
        :func:`rest_to_markdown`."""

        def on_package(self, *, pkg: Any, **kwargs: Any) -> None:
            seen: set[int] = set()

            def walk(obj: Any) -> None:
                if id(obj) in seen or getattr(obj, "is_alias", False):
                    return
                seen.add(id(obj))
                if obj.docstring is not None:
                    obj.docstring.value = rest_to_markdown(obj.docstring.value)
                for member in obj.members.values():
                    walk(member)

            walk(pkg)
except ImportError:   # the docs tools are not installed: nothing loads this extension
    pass
