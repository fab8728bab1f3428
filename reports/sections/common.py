"""Shared pieces of the report's sections: symbols typeset as formulas, table cells, limits."""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction

import flint

from certify.certificate.record import AgentRecord, CertificateRecord
from certify.paper import cite
from certify.theorem import INEQUALITIES
from dynamics import format_exact
from reports.document import (
    Code,
    Document,
    Inline,
    Math,
    Paragraph,
    Text,
)
from reports.rounding import down, exact_text, near, percent_up, up

__all__ = [
    "CONDITION_TEXT",
    "CYCLE_AGENTS",
    "FULL_TABLE_LIMIT",
    "MAX_CYCLES",
    "SYMBOLS",
    "SYMBOL_RE",
    "TIGHTEST_SHOWN",
    "ReportFigures",
    "agent_rows",
    "bound_cell",
    "margin_cell",
    "midpoint",
    "paragraph",
    "power10",
    "ranges_text",
    "rich",
    "slack_cell",
    "with_code",
    "x0_radius_text",
    "x0_text",
]


#: Networks with at most this many agents get every agent in the report's tables; larger
#: ones get the tightest agents, a min/median/max summary and the full table as CSV.
FULL_TABLE_LIMIT = 40


#: Agents listed in full in a large network's tables.
TIGHTEST_SHOWN = 20


#: Cycles are listed for graphs with at most this many agents (and at most MAX_CYCLES).
CYCLE_AGENTS = 16


MAX_CYCLES = 30


CONDITION_TEXT = {c.key: f"({cite(c.label)}) {c.statement}" for c in INEQUALITIES}


@dataclass(frozen=True)
class ReportFigures:
    """File names (relative to the report) of the figures that were drawn, or None."""

    graph: str | None = None
    reach: str | None = None
    slacks: str | None = None
    objective: str | None = None
    gaps: str | None = None
    csv: str | None = None


# Plain spellings in the report's prose that are typeset as formulas in both formats.
SYMBOLS: dict[str, tuple[str, str]] = {
    "d_max(i)": (r"d_{\max}(i)", "d_max (i)"),
    "d_max(j)": (r"d_{\max}(j)", "d_max (j)"),
    "d_max": (r"d_{\max}", "d_max"),
    "v_max(i)": (r"v_{\max}(i)", "v_max (i)"),
    "v_max": (r"v_{\max}", "v_max"),
    "R_i([0,T])": (r"R_i([0,T])", "R_i ([0,T])"),
    "R_j([0,T])": (r"R_j([0,T])", "R_j ([0,T])"),
    "|v_i(t)| ≤ v_max(i)": (r"\|v_i(t)\| \le v_{\max}(i)", "norm(v_i (t)) <= v_max (i)"),
    "R_i": ("R_i", "R_i"),
    "f_i": ("f_i", "f_i"),
    "p_i": ("p_i", "p_i"),
    "p_j": ("p_j", "p_j"),
    "r_i": ("r_i", "r_i"),
    "μ(j,i)": (r"\mu(j,i)", "mu(j,i)"),
    "B₁": ("B_1", "B_1"),
    "B₂": ("B_2", "B_2"),
    "L₁": ("L_1", "L_1"),
    "L₂": ("L_2", "L_2"),
}


SYMBOL_RE = re.compile("|".join(re.escape(k) for k in sorted(SYMBOLS, key=len, reverse=True)))


def rich(*parts: str | Inline) -> tuple[Inline, ...]:
    """Inline content in which the plain spellings of ``SYMBOLS`` become formulas."""
    out: list[Inline] = []
    for part in parts:
        if not isinstance(part, str):
            out.append(part)
            continue
        pos = 0
        for m in SYMBOL_RE.finditer(part):
            if m.start() > pos:
                out.append(Text(part[pos : m.start()]))
            out.append(Math(*SYMBOLS[m.group()]))
            pos = m.end()
        if pos < len(part):
            out.append(Text(part[pos:]))
    return tuple(out)


def paragraph(doc: Document, *parts: str | Inline) -> None:
    doc.add(Paragraph(rich(*parts)))


def power10(x: float, digits: int = 3) -> Math:
    """10^x as a formula."""
    e = near(x, digits)
    return Math(f"10^{{{e}}}", f"10^({e})")


def midpoint(x: flint.arb) -> float:
    return float(x.mid())


def x0_text(a: AgentRecord) -> str:
    return "(" + ", ".join(near(v, 5) for v in a.x0) + ")"


def x0_radius_text(a: AgentRecord) -> str:
    """The radius of the agent's initial states: exact, or rounded down (still covered)."""
    text = exact_text(a.x0_radius, 6)
    return down(a.x0_radius, 6) if text.startswith("≈") else text


def bound_cell(b: object) -> str:
    from certify.certificate.record import BoundRecord

    assert isinstance(b, BoundRecord)  # noqa: S101 - internal
    return f"{up(b.upper, 5)} ({percent_up(b.gap)})"


def slack_cell(a: AgentRecord, name: str) -> str:
    c = a.condition(name)
    if c.slack is None:
        return "–"
    return down(c.slack, 3) if c.holds else f"FAILS ({up(c.slack, 3)})"


def margin_cell(margin: Fraction | None, required: Fraction) -> str:
    """A relative slack achieved (a lower bound, rounded down), flagged when below the
    certificate's safety margin ``required`` > 0."""
    if margin is None:
        return "–"
    text = down(margin, 4)
    return f"BELOW m ({text})" if required and margin < required else text


def agent_rows(view: CertificateRecord) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the full per-agent table (the CSV beside the report).

    The column ``x0_radius`` is there only when some agent has uncertain initial states.
    """
    radius = view.uncertain_start
    header = [
        "agent", "x0", "v_max", "lambda", "reach_radius",
        "M_upper", "M_lower", "M_gap", "L1_upper", "L1_lower", "L1_gap",
        "L2_upper", "L2_lower", "L2_gap", "M_bold", "mu_bold", "d_max", "r",
        "log10_cells", "slack_dt_interval", "slack_d_max_B1", "slack_d_max_B2",
        "margin_dt", "margin_d_max",
    ]  # fmt: skip
    if radius:
        header.insert(2, "x0_radius")
    rows = []
    for a in view.agents:
        slacks = [a.condition(n).slack for n in ("dt_interval", "d_max_B1", "d_max_B2")]
        margins = [view.achieved_margin(a, "dt_interval"), view.d_max_margin(a)]
        rows.append(
            [
                a.name,
                " ".join(str(float(v)) for v in a.x0),
                repr(float(a.v_max)),
                repr(float(a.lam)),
                repr(float(a.reach_radius)),
                repr(a.M.upper), repr(a.M.lower), repr(a.M.gap),
                repr(a.L1.upper), repr(a.L1.lower), repr(a.L1.gap),
                repr(a.L2.upper), repr(a.L2.lower), repr(a.L2.gap),
                repr(a.M_bold), repr(a.mu_bold), repr(a.d_max), repr(float(a.r)),
                f"{view.log10_cells(a):.4f}",
                *("" if s is None else repr(s) for s in slacks),
                *("" if m is None else repr(float(m)) for m in margins),
            ]
        )  # fmt: skip
        if radius:
            rows[-1].insert(2, str(format_exact(a.x0_radius)))
    return header, rows


def ranges_text(view: CertificateRecord) -> str:
    """The parameter box P, as ``k ∈ [0.7, 0.9], c ∈ [1, 2]``."""
    return ", ".join(
        f"{k} ∈ [{exact_text(lo)}, {exact_text(hi)}]"
        for k, (lo, hi) in view.parameter_ranges.items()
    )


_FLAG_OR_POWER = re.compile(r"--[a-z][a-z-]*(?: \d+)?|10\^(-?[0-9.]+)")


def with_code(text: str) -> tuple[Inline, ...]:
    """``text`` with its command-line options (``--steps 4``) set as code and its powers of
    ten (``10^0.73``) as formulas, the rest as :func:`rich` inline content."""
    parts: list[str | Inline] = []
    pos = 0
    for m in _FLAG_OR_POWER.finditer(text):
        parts.append(text[pos : m.start()])
        if m.group(1) is not None:
            parts.append(Math(f"10^{{{m.group(1)}}}", f"10^({m.group(1)})"))
        else:
            parts.append(Code(m.group(0)))
        pos = m.end()
    parts.append(text[pos:])
    return rich(*parts)
