"""Render a :class:`~reports.document.Document` as Markdown for code-hosting sites.

Pipe tables, relative image links, and math in ``$...$`` / ``$$...$$`` (rendered by GitHub
and GitLab).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from reports.document import (
    Bullets,
    Code,
    Document,
    Equation,
    Figure,
    Heading,
    Inline,
    Math,
    Paragraph,
    Strong,
    Table,
    Text,
)

__all__ = ["render_markdown"]

_SPECIAL = re.compile(r"([\\`*_\[\]<>|#~$])")


def _escape(text: str) -> str:
    return _SPECIAL.sub(r"\\\1", text)


def _inline(parts: Sequence[Inline]) -> str:
    out = []
    for p in parts:
        if isinstance(p, Text):
            out.append(_escape(p.text))
        elif isinstance(p, Strong):
            out.append(f"**{_escape(p.text)}**")
        elif isinstance(p, Code):
            fence = "``" if "`" in p.text else "`"
            out.append(f"{fence}{p.text}{fence}")
        elif isinstance(p, Math):
            out.append(f"${p.latex}$")
    return "".join(out)


def _table(t: Table) -> list[str]:
    def row(cells: Sequence[Sequence[Inline]]) -> str:
        return "| " + " | ".join(_inline(c).replace("\n", " ") for c in cells) + " |"

    rule = "|" + "|".join(":---" if a == "l" else "---:" for a in t.align) + "|"
    lines = [row(t.header), rule, *(row(r) for r in t.rows)]
    if t.caption:
        lines = [f"*{_escape(t.caption)}*", "", *lines]
    return lines


def render_markdown(doc: Document) -> str:
    """The Markdown text of ``doc``."""
    lines: list[str] = [f"# {_escape(doc.title)}", ""]
    for b in doc.blocks:
        if isinstance(b, Heading):
            lines += [f"{'#' * (b.level + 1)} {_escape(b.text)}", ""]
        elif isinstance(b, Paragraph):
            lines += [_inline(b.parts), ""]
        elif isinstance(b, Bullets):
            lines += [f"- {_inline(i)}" for i in b.items] + [""]
        elif isinstance(b, Equation):
            tag = f" \\tag{{{b.label}}}" if b.label else ""
            lines += ["$$", b.math.latex + tag, "$$", ""]
        elif isinstance(b, Table):
            lines += [*_table(b), ""]
        elif isinstance(b, Figure):
            lines += [f"![{_escape(b.caption)}]({b.path})", "", f"*{_escape(b.caption)}*", ""]
    return "\n".join(lines).rstrip() + "\n"
