"""Render a :class:`~reports.document.Document` as typst source and compile it to PDF.

The ``typst`` Python package bundles the compiler and its fonts, so no TeX installation is
needed; system fonts are ignored so that the PDF is the same on every machine. Every piece
of text from the certificate enters the source as a typst string literal (``#"..."``),
never as markup, so names cannot inject typst code.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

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
from reports.errors import ReportError

__all__ = ["compile_pdf", "render_typst"]

_PREAMBLE = """\
#set document(title: {title})
#set page(paper: "a4", margin: (x: 1.8cm, y: 2cm), numbering: "1 / 1",
  header: context {{ if counter(page).get().first() > 1 [
    #set text(size: 8pt, fill: luma(90)); #{title} #h(1fr) #{verdict} ] }})
#set text(font: "New Computer Modern", size: 10pt)
#set par(justify: true)
#set heading(numbering: "1.")
#show heading.where(level: 1): set block(above: 1.4em, below: 0.8em)
#show raw: set text(font: "DejaVu Sans Mono", size: 8pt)
#show figure: set block(breakable: false)
#set table(stroke: (x, y) => if y == 0 {{ (bottom: 0.6pt) }} else {{ (bottom: 0.2pt + luma(200)) }},
  inset: (x: 4pt, y: 3pt))
#show table: set text(size: 8pt)
#show table: it => {{ show raw: set text(size: 7pt); it }}
#show table: set par(justify: false)
"""


def _string(text: str) -> str:
    body = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{body}"'


def _inline(parts: Sequence[Inline]) -> str:
    out = []
    for p in parts:
        if isinstance(p, Text):
            out.append(f"#{_string(p.text)};")
        elif isinstance(p, Strong):
            out.append(f"#strong({_string(p.text)});")
        elif isinstance(p, Code):
            out.append(f"#raw({_string(p.text)});")
        elif isinstance(p, Math):
            out.append(f"${p.typst.strip()}$")
    return "".join(out)


def _table(t: Table) -> str:
    cols = len(t.header)
    align = ", ".join("left" if a == "l" else "right" for a in t.align)
    cells = [f"table.header({', '.join(f'[{_inline(c)}]' for c in t.header)})"]
    for row in t.rows:
        cells.extend(f"[{_inline(c)}]" for c in row)
    body = ",\n  ".join(cells)
    table = f"table(columns: {cols}, align: ({align},),\n  {body})"
    if t.caption:
        return f"#figure({table}, caption: [#{_string(t.caption)};], kind: table)"
    return f"#{table}"


def render_typst(doc: Document, verdict: str = "") -> str:
    """The typst source of ``doc``; image paths are relative to the compile root."""
    parts = [
        _PREAMBLE.format(title=_string(doc.title), verdict=_string(verdict)),
        f'#align(center, text(size: 16pt, weight: "bold", {_string(doc.title)}))',
        "",
    ]
    for b in doc.blocks:
        if isinstance(b, Heading):
            parts.append(f"{'=' * b.level} #{_string(b.text)};")
        elif isinstance(b, Paragraph):
            parts.append(_inline(b.parts))
        elif isinstance(b, Bullets):
            parts.extend(f"- {_inline(i)}" for i in b.items)
        elif isinstance(b, Equation):
            if b.label:
                tag = _string("(" + b.label + ")")
                parts.append(
                    f"#math.equation(block: true, numbering: (..n) => text(size: 7.5pt, {tag}),"
                    f" $ {b.math.typst} $)"
                )
            else:
                parts.append(f"$ {b.math.typst} $")
        elif isinstance(b, Table):
            parts.append(_table(b))
        elif isinstance(b, Figure):
            parts.append(
                f"#figure(image({_string(b.path)}, width: {b.width}%), "
                f"caption: [#{_string(b.caption)};])"
            )
        parts.append("")
    return "\n".join(parts)


def compile_pdf(source: str, root: Path, output: Path) -> None:
    """Compile typst ``source`` (images resolved under ``root``) into ``output``.

    Raises
    ------
    ReportError
        When the compiler rejects the source.
    """
    import typst

    main = root / ".report.typ"
    main.write_text(source, "utf-8")
    try:
        pdf = typst.compile(str(main), root=str(root), ignore_system_fonts=True)
    except Exception as exc:  # typst raises its own error type with the diagnostics
        raise ReportError(f"The PDF compiler failed: {' '.join(str(exc).split())[:500]}") from exc
    finally:
        main.unlink(missing_ok=True)
    if not isinstance(pdf, bytes):
        raise ReportError("The PDF compiler returned no document.")
    output.write_bytes(pdf)
