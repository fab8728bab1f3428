"""A small document model that both the Markdown and the PDF (typst) renderers read.

Building the report once as a list of blocks and rendering it twice is what keeps the two
formats' content identical. Formulas carry two spellings, LaTeX for Markdown renderers and
typst math for the PDF, written side by side where the formula is composed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = [
    "Block",
    "Bullets",
    "CellValue",
    "Code",
    "Document",
    "Equation",
    "Figure",
    "Heading",
    "Inline",
    "Math",
    "Paragraph",
    "Strong",
    "Table",
    "Text",
    "para",
]


@dataclass(frozen=True)
class Text:
    """Plain text (escaped by each renderer)."""

    text: str


@dataclass(frozen=True)
class Strong:
    """Bold text."""

    text: str


@dataclass(frozen=True)
class Code:
    """Monospaced text: commands, hashes, file names."""

    text: str


@dataclass(frozen=True)
class Math:
    """A formula in LaTeX (Markdown) and typst math (PDF) spelling."""

    latex: str
    typst: str


Inline = Text | Strong | Code | Math
Cell = tuple[Inline, ...]
#: What :meth:`Table.of` accepts for one cell.
CellValue = str | Inline | tuple[Inline, ...]


def para(*parts: str | Inline) -> tuple[Inline, ...]:
    """Inline content from strings (as :class:`Text`) and inline elements."""
    return tuple(Text(p) if isinstance(p, str) else p for p in parts)


@dataclass(frozen=True)
class Heading:
    """A section heading (level 1 is the title)."""

    level: int
    text: str


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of inline content."""

    parts: tuple[Inline, ...]


@dataclass(frozen=True)
class Bullets:
    """A bullet list."""

    items: tuple[tuple[Inline, ...], ...]


@dataclass(frozen=True)
class Equation:
    """A displayed formula, optionally tagged with the paper's equation label."""

    math: Math
    label: str = ""


@dataclass(frozen=True)
class Table:
    """A table; ``align`` has one letter per column, ``l`` or ``r``."""

    header: tuple[Cell, ...]
    rows: tuple[tuple[Cell, ...], ...]
    align: str
    caption: str = ""

    @classmethod
    def of(
        cls,
        header: Sequence[CellValue],
        rows: Sequence[Sequence[CellValue]],
        align: str,
        caption: str = "",
    ) -> Table:
        """A table from plain strings and inline elements."""

        def cell(value: CellValue) -> Cell:
            if isinstance(value, tuple):
                return value
            return para(value)

        if len(align) != len(header):
            raise ValueError(f"align {align!r} does not match {len(header)} columns.")
        return cls(
            tuple(cell(h) for h in header),
            tuple(tuple(cell(v) for v in row) for row in rows),
            align,
            caption,
        )


@dataclass(frozen=True)
class Figure:
    """An image file (path relative to the report) with a caption."""

    path: str
    caption: str
    width: int = 92


Block = Heading | Paragraph | Bullets | Equation | Table | Figure


@dataclass
class Document:
    """A report: a title and its blocks in reading order."""

    title: str
    blocks: list[Block] = field(default_factory=list)

    def heading(self, level: int, text: str) -> None:
        """Append a heading."""
        self.blocks.append(Heading(level, text))

    def paragraph(self, *parts: str | Inline) -> None:
        """Append a paragraph."""
        self.blocks.append(Paragraph(para(*parts)))

    def bullets(self, items: Sequence[tuple[Inline, ...] | str]) -> None:
        """Append a bullet list."""
        self.blocks.append(Bullets(tuple(para(i) if isinstance(i, str) else i for i in items)))

    def equation(self, latex: str, typst: str, label: str = "") -> None:
        """Append a displayed formula; a paper label (``deltat:interval``) is shown as the
        paper's equation number (``5.5``)."""
        from certify.paper import REFERENCES

        shown = REFERENCES[label][0] if label in REFERENCES else label
        self.blocks.append(Equation(Math(latex, typst), shown))

    def add(self, block: Block) -> None:
        """Append any block."""
        self.blocks.append(block)

    def text(self) -> str:
        """All plain text of the document (for tests and search)."""
        out: list[str] = [self.title]
        for b in self.blocks:
            if isinstance(b, Heading):
                out.append(b.text)
            elif isinstance(b, Paragraph):
                out.append(_plain(b.parts))
            elif isinstance(b, Bullets):
                out.extend(_plain(i) for i in b.items)
            elif isinstance(b, Table):
                for row in (b.header, *b.rows):
                    out.append(" ".join(_plain(c) for c in row))
            elif isinstance(b, Figure):
                out.append(b.caption)
        return "\n".join(out)


def _plain(parts: Sequence[Inline]) -> str:
    return "".join(p.latex if isinstance(p, Math) else p.text for p in parts)
