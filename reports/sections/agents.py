"""The per-agent tables: bounds, design and slacks (every agent, or the tightest ones)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence

from certify.certificate.record import CertificateRecord
from reports.document import (
    CellValue,
    Code,
    Document,
    Figure,
    Math,
    Table,
)
from reports.reach_figure import reach_caption
from reports.rounding import down, exact_text, near, percent_up, up
from reports.sections.common import (
    FULL_TABLE_LIMIT,
    TIGHTEST_SHOWN,
    ReportFigures,
    bound_cell,
    margin_cell,
    paragraph,
    power10,
    rich,
    slack_cell,
    with_code,
    x0_radius_text,
    x0_text,
)

__all__ = ["agent_tables", "median_row"]


def median_row(
    label: str, agg: Callable[[Sequence[float]], float], cols: list[list[float]], fmt: list[str]
) -> list[str]:
    out = [label]
    for values, f in zip(cols, fmt, strict=True):
        finite = [v for v in values if math.isfinite(v)]
        if not finite:
            out.append("–")
            continue
        v = agg(finite)
        out.append({"up": up, "down": down, "near": near}[f](v, 4))
    return out


def agent_tables(doc: Document, view: CertificateRecord, figs: ReportFigures) -> None:
    doc.heading(1, "Per-agent bounds and design")
    large = len(view.agents) > FULL_TABLE_LIMIT
    ranked = sorted(view.agents, key=lambda a: (a.min_relative_slack, a.index))
    shown = ranked[:TIGHTEST_SHOWN] if large else list(view.agents)
    _notes(doc, view, figs, len(shown), large)
    # The radius of the initial states gets a column only when some agent has one.
    radius = view.uncertain_start
    m = view.margin
    bounds_rows: list[list[CellValue]] = [
        [
            a.name, x0_text(a), *([x0_radius_text(a)] if radius else []),
            exact_text(a.v_max, 4), exact_text(a.lam, 4),
            up(a.reach_radius, 5), bound_cell(a.M), bound_cell(a.L1), bound_cell(a.L2),
        ]
        for a in shown
    ]  # fmt: skip
    design_rows: list[list[CellValue]] = [
        [
            a.name, up(a.M_bold, 5), up(a.mu_bold, 5), down(a.d_max, 6),
            near(a.r, 4), power10(view.log10_cells(a)),
            slack_cell(a, "dt_interval"), slack_cell(a, "d_max_B1"),
            slack_cell(a, "d_max_B2"),
            margin_cell(view.achieved_margin(a, "dt_interval"), m),
            margin_cell(view.d_max_margin(a), m),
        ]
        for a in shown
    ]  # fmt: skip
    if large:
        _summary_rows(view, bounds_rows, design_rows, radius)
    _tables(doc, bounds_rows, design_rows, radius)
    if figs.reach:
        doc.add(Figure(figs.reach, reach_caption(view)))
    if figs.slacks:
        doc.add(Figure(figs.slacks, "Relative slack of each strict inequality, per agent."))
    if figs.gaps:
        doc.add(Figure(figs.gaps, "Gap of each bound to an attained value, per agent."))


def _notes(
    doc: Document, view: CertificateRecord, figs: ReportFigures, shown: int, large: bool
) -> None:
    """What the tables list, how their numbers are rounded, and what the margin says."""
    m = view.margin
    if large:
        paragraph(
            doc,
            f"The {shown} agents with the smallest relative slack are listed in full, "
            f"tightest first; the min / median / max rows summarise all {len(view.agents)} "
            "agents. The full table is in ",
            Code(figs.csv or "agents.csv"),
            " beside this report.",
        )
    paragraph(
        doc,
        "Upper bounds are rounded up and slacks down, so every printed number is still a valid "
        "claim; the percentage after a bound is its gap to a value attained at a point of the "
        "set (how tight it is). R is the radius of the reach ball R_i([0,T]) around x0.",
        " The column x0 radius is the radius of the closed ball of initial states around x0 "
        "that the certificate covers."
        if view.uncertain_start
        else "",
    )
    _stops(doc, view)
    m = view.margin
    if m:
        paragraph(
            doc,
            f"Safety margin m = {exact_text(m)}: every condition must hold with relative slack "
            f"at least m, i.e. Δt ≤ (1 − m) times its limit and d_max ≤ (1 − m) min{{B₁, B₂}}. "
            "The margin columns give the relative slack each agent actually has, "
            "(limit − value) / limit, as rigorous lower bounds.",
        )
    else:
        paragraph(
            doc,
            "The margin columns give the relative slack of each condition, (limit − value) / "
            "limit, for Δt and for d_max against min{B₁, B₂}, as rigorous lower bounds.",
        )
    if view.objective != "given":
        tight = (
            f"its relative slack is m = {exact_text(m)} plus a rounding margin of about one "
            "part in a million"
            if m
            else "d_max is as large as the conditions allow, less a rounding margin of about "
            "one part in a million"
        )
        paragraph(
            doc,
            "The design is optimal, so for every agent one inequality is nearly tight by "
            f"construction: {tight}. A small slack here is expected, not a warning.",
        )


def _summary_rows(
    view: CertificateRecord,
    bounds_rows: list[list[CellValue]],
    design_rows: list[list[CellValue]],
    radius: bool,
) -> None:
    """The min / median / max rows of every agent, appended to both tables."""
    everyone = view.agents
    bcols = [
        [float(a.reach_radius) for a in everyone],
        [a.M.upper for a in everyone],
        [a.L1.upper for a in everyone],
        [a.L2.upper for a in everyone],
    ]
    dcols = [
        [a.M_bold for a in everyone],
        [a.mu_bold for a in everyone],
        [a.d_max for a in everyone],
        [float(a.r) for a in everyone],
        [view.log10_cells(a) for a in everyone],
        *[
            [s if (s := a.condition(n).slack) is not None else math.nan for a in everyone]
            for n in ("dt_interval", "d_max_B1", "d_max_B2")
        ],
        *[
            [math.nan if q is None else float(q) for q in margins]
            for margins in (
                [view.achieved_margin(a, "dt_interval") for a in everyone],
                [view.d_max_margin(a) for a in everyone],
            )
        ],
    ]
    for label, agg in (("min", min), ("median", statistics.median), ("max", max)):
        b = median_row(label, agg, bcols, ["up"] * 4)
        bounds_rows.append([b[0], *[""] * (4 if radius else 3), *b[1:]])
        d = median_row(label, agg, dcols, ["up", "up", "down", "near", "near"] + ["down"] * 5)
        cells_cell: str | Math = d[5] if d[5] == "–" else power10(float(d[5]))
        design_rows.append([*d[:5], cells_cell, *d[6:]])


def _tables(
    doc: Document,
    bounds_rows: list[list[CellValue]],
    design_rows: list[list[CellValue]],
    radius: bool,
) -> None:
    """The bounds table and the design table."""
    doc.add(
        Table.of(
            [
                "agent",
                "x0",
                *(["x0 radius"] if radius else []),
                rich("v_max"),
                "λ",
                "R",
                "M (gap)",
                rich("L₁ (gap)"),
                rich("L₂ (gap)"),
            ],
            bounds_rows,
            "llrrrrrrr" if radius else "llrrrrrr",
            caption="Bounds: rigorous upper ends with the gap to the attained lower ends.",
        )
    )
    doc.add(
        Table.of(
            ["agent", Math(r"\mathbf{M}", "bold(M)"), Math(r"\boldsymbol{\mu}", "bold(mu)"),
             rich("d_max"), rich("r_i"), "cells", "slack Δt", rich("slack B₁"), rich("slack B₂"),
             "margin Δt", rich("margin d_max")],
            design_rows,
            "lrrrrrrrrrr",
            caption="Design: the network terms, bold M (the neighbours' speed bounds combined, "
            "not the agent's own M of the bounds table) and bold μ (the neighbours' diameter "
            "ratios combined), cell diameter, planning-ball radius r = λ Δt v, "
            "cell count, the slack of each strict inequality, and the relative slack "
            "(limit − value) / limit of Δt and of the cell diameter against min{B₁, B₂}.",
        )
    )  # fmt: skip


def _by_parts(doc: Document, view: CertificateRecord) -> None:
    """Which agents' L_1 and L_2 are proven by parts, one neighbour at a time."""
    rows = [a.name for a in view.agents if a.L1.form == "block_rows"]
    sums = [a.name for a in view.agents if a.L2.form == "term_sums"]
    said = []
    if rows:
        said.append(
            f"L₁ of {_some(rows)} is proven by block rows: one search per neighbour j of the "
            "norm of f_i's Jacobian block in x_j, over the agent's and that neighbour's sets "
            "(or the ball of their difference x_j − x_i), L₁ the root of the sum of their "
            "squares"
        )
    if sums:
        said.append(
            f"L₂ of {_some(sums)} by term sums: the Jacobian in the own state split into the "
            "terms that read each neighbour j, L₂ the sum of their norms' bounds"
        )
    if said:
        paragraph(
            doc,
            "; ".join(said) + ": these were tighter than the search over the whole "
            "neighbourhood, and the checker proves each part on its own.",
        )


def _some(names: list[str]) -> str:
    return ", ".join(names) if len(names) <= 6 else f"{len(names)} agents"


def _stops(doc: Document, view: CertificateRecord) -> None:
    """The reach sets' steps and why, and every bound whose search stopped short of tol."""
    if view.steps_choice:
        paragraph(doc, *with_code(f"Reach sets: {view.steps_choice}."))
    _by_parts(doc, view)
    short = view.short_bounds()
    if not short:
        paragraph(doc, f"Every bound's gap is within the target tol {percent_up(view.tol)}.")
        return
    listed = "; ".join(
        f"{name} {label}: "
        + (
            f"budget of {view.max_boxes:,} boxes reached at gap {percent_up(b.gap)}"
            if b.stopped == "budget"
            else f"the deadline stopped the search at gap {percent_up(b.gap)}"
            if b.stopped == "deadline"
            else f"gap {percent_up(b.gap)}, widened over slightly larger sets or by the "
            "checker's confirmation"
        )
        for name, label, b in short[:12]
    )
    more = f"; and {len(short) - 12} more" if len(short) > 12 else ""
    paragraph(
        doc,
        *with_code(
            f"{len(short)} bound(s) stopped above the target tol {percent_up(view.tol)}: "
            f"{listed}{more}. Their upper ends are as rigorous as the others; a larger "
            "--max-boxes lets their searches reach tol."
        ),
    )
