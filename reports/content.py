"""The report's content, composed once from a certificate and rendered as Markdown and PDF.

Sections: verdict and summary, failures (rejected certificates), the theorem, per-agent
tables, proof data for the tightest agent (and any named agent), the cycle condition, and
what the certificate does not claim. Figures are referenced by file name; see
:mod:`reports.figures`.
"""

from __future__ import annotations

import itertools
import math
import re
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import flint
import networkx as nx

from certify.certificate.record import AgentRecord, CertificateRecord
from certify.numbers import to_arb
from reports.document import (
    CellValue,
    Code,
    Document,
    Figure,
    Inline,
    Math,
    Paragraph,
    Strong,
    Table,
    Text,
)
from reports.rounding import down, exact_text, near, percent_up, up

__all__ = [
    "FULL_TABLE_LIMIT",
    "ReportFigures",
    "agent_rows",
    "build_document",
]

#: Networks with at most this many agents get every agent in the report's tables; larger
#: ones get the tightest agents, a min/median/max summary and the full table as CSV.
FULL_TABLE_LIMIT = 40

#: Agents listed in full in a large network's tables.
TIGHTEST_SHOWN = 20

#: Cycles are listed for graphs with at most this many agents (and at most _MAX_CYCLES).
_CYCLE_AGENTS = 16
_MAX_CYCLES = 30

_CONDITION_TEXT = {
    "dt_interval": "(deltat:interval) Δt < (1 − λ) v_max / (L₁ M + L₂ λ v_max)",
    "d_max_B1": "(dmax:interval) d_max < B₁",
    "d_max_B2": "(dmax:interval) d_max < B₂",
}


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
_SYMBOLS: dict[str, tuple[str, str]] = {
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
_SYMBOL_RE = re.compile("|".join(re.escape(k) for k in sorted(_SYMBOLS, key=len, reverse=True)))


def rich(*parts: str | Inline) -> tuple[Inline, ...]:
    """Inline content in which the plain spellings of ``_SYMBOLS`` become formulas."""
    out: list[Inline] = []
    for part in parts:
        if not isinstance(part, str):
            out.append(part)
            continue
        pos = 0
        for m in _SYMBOL_RE.finditer(part):
            if m.start() > pos:
                out.append(Text(part[pos : m.start()]))
            out.append(Math(*_SYMBOLS[m.group()]))
            pos = m.end()
        if pos < len(part):
            out.append(Text(part[pos:]))
    return tuple(out)


def _p(doc: Document, *parts: str | Inline) -> None:
    doc.add(Paragraph(rich(*parts)))


def power10(x: float, digits: int = 3) -> Math:
    """10^x as a formula."""
    e = near(x, digits)
    return Math(f"10^{{{e}}}", f"10^({e})")


def _mid(x: flint.arb) -> float:
    return float(x.mid())


def _x0(a: AgentRecord) -> str:
    return "(" + ", ".join(near(v, 5) for v in a.x0) + ")"


def _bound_cell(b: object) -> str:
    from certify.certificate.record import BoundRecord

    assert isinstance(b, BoundRecord)  # noqa: S101 - internal
    return f"{up(b.upper, 5)} ({percent_up(b.gap)})"


def _slack_cell(a: AgentRecord, name: str) -> str:
    c = a.condition(name)
    if c.slack is None:
        return "–"
    return down(c.slack, 3) if c.holds else f"FAILS ({up(c.slack, 3)})"


def agent_rows(view: CertificateRecord) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the full per-agent table (the CSV beside the report)."""
    header = [
        "agent", "x0", "v_max", "lambda", "reach_radius",
        "M_upper", "M_lower", "M_gap", "L1_upper", "L1_lower", "L1_gap",
        "L2_upper", "L2_lower", "L2_gap", "M_bold", "mu_bold", "d_max", "r",
        "log10_cells", "slack_dt_interval", "slack_d_max_B1", "slack_d_max_B2",
    ]  # fmt: skip
    rows = []
    for a in view.agents:
        slacks = [a.condition(n).slack for n in ("dt_interval", "d_max_B1", "d_max_B2")]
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
            ]
        )  # fmt: skip
    return header, rows


def _summary(doc: Document, view: CertificateRecord, figs: ReportFigures) -> None:
    n_agents = len(view.agents)
    verdict = "CERTIFIED" if view.certified else "REJECTED"
    if view.certified:
        _p(
            doc,
            Strong(f"Verdict: {verdict}."),
            f" Every condition of the theorem below holds for the {n_agents} agents of network "
            f"“{view.name}” with the design stated here, each strict inequality with a "
            "positive slack computed in rigorous arithmetic. Re-verify independently with ",
            Code("certify check certificate.json"),
            ".",
        )
    else:
        _p(
            doc,
            Strong(f"Verdict: {verdict}."),
            f" The design stated here does NOT satisfy the theorem for network “{view.name}”: "
            f"{len(view.failed)} condition(s) fail (listed in the next section). Nothing below "
            "is a guarantee about this network.",
        )
    doc.heading(1, "Summary")
    cells = [view.log10_cells(a) for a in view.agents]
    rows: list[tuple[str, str | tuple[Inline, ...]]] = [
        ("network", view.name),
        ("agents, edges", f"{n_agents} agents, {len(view.edges)} edges (i reads j)"),
        ("state", f"dimension n = {view.n}: ({', '.join(view.state)})"),
        ("horizon", f"T = {exact_text(view.T)}, τ = {exact_text(view.tau)}"),
        ("time step", f"Δt = T/ℓ = {exact_text(view.dt)} with ℓ = {view.ell}"),
        ("objective", _objective_text(view.objective)),
        (
            "cells per agent",
            (
                power10(min(cells)),
                Text(" (min), "),
                power10(statistics.median(cells)),
                Text(" (median), "),
                power10(max(cells)),
                Text(" (max)"),
            ),
        ),
        (
            "product system",
            (Text("about "), power10(view.product_log10_states, 4), Text(" states")),
        ),
    ]
    if view.default_d_max is not None and view.default_log10_states is not None:
        ratio = view.default_log10_ratio or 0.0
        default_cells = [view.log10_cells(a, view.default_d_max) for a in view.agents]
        rows.append(
            (
                "paper's default",
                rich(
                    f"μ = 1 and one common d_max = {down(view.default_d_max, 5)} at ℓ = "
                    f"{view.default_ell}: about ",
                    power10(view.default_log10_states, 4),
                    " states, ",
                    *_as_many(ratio),
                    "; cells per agent ",
                    power10(min(default_cells)),
                    " (min), ",
                    power10(statistics.median(default_cells)),
                    " (median), ",
                    power10(max(default_cells)),
                    " (max)",
                ),
            )
        )
    rows += [
        (
            "reach sets",
            f"growth balls, {view.steps} step(s), ε = {near(view.epsilon, 4)}",
        ),
        ("bounds", f"branch and bound to gap {view.tol:g}, at most {view.max_boxes} boxes each"),
        ("spec SHA-256", (Code(view.spec_sha256),)),
        ("created", view.created or "–"),
        ("reproduce", (Code(view.command or "certify run SPEC -o DIR"),)),
        ("tool versions", ", ".join(f"{k} {v}" for k, v in view.tool.items())),
        (
            "informative only",
            "the paper's default, the bounds settings, created, reproduce and tool versions "
            "describe the run and are not checked; certify check re-verifies every other number",
        ),
    ]
    doc.add(
        Table.of(
            ["item", "value"],
            [[k, rich(v) if isinstance(v, str) else v] for k, v in rows],
            "ll",
        )
    )
    if figs.graph:
        doc.add(
            Figure(figs.graph, "Communication graph: an arrow j → i means agent i reads j.", 70)
        )
    if figs.objective:
        doc.add(
            Figure(
                figs.objective,
                f"Design objective for each ℓ tried ({view.solves} convex solves); the "
                "circled point is the certified design.",
                75,
            )
        )


def _as_many(log10_ratio: float) -> tuple[Inline, ...]:
    if log10_ratio >= 0:
        return (Text(f"{near(10**log10_ratio, 3)} times as many as this design"),)
    return (
        power10(-log10_ratio),
        Text(
            " times fewer than this design, whose reach balls must hold the requested number "
            "of cells (--rho)"
        ),
    )


def _objective_text(objective: str) -> str:
    return {
        "product": "product: maximise Σ log d_max(i), i.e. fewest states of the product system",
        "cells": "cells: fewest cells in total, Σ vol(R_i) / (d_max(i)/√n)ⁿ",
        "minmax": "minmax: maximise the smallest d_max(i)",
        "given": "given: the design was supplied (check mode), not optimised",
    }.get(objective, objective)


def _failures(doc: Document, view: CertificateRecord) -> None:
    doc.heading(1, "Failed conditions")
    _p(
        doc,
        "Each row is a condition that does not hold, with the amount by which its left-hand "
        "side exceeds its right-hand side (a rigorous lower bound, rounded down).",
    )
    rows: list[list[CellValue]] = []
    for f in view.failed:
        text = _CONDITION_TEXT.get(f.condition, f.condition)
        if f.condition == "edges":
            text = "(diameters:restrictions) d_max(j) ≤ μ(j,i) d_max(i) on some edge"
        elif f.condition == "dt < tau":
            text = f"Δt < τ = {exact_text(view.tau)}"
        rel = "–"
        amount = "–" if f.slack is None else down(-f.slack, 4)
        if f.agent:
            try:
                c = view.agent(f.agent).condition(f.condition)
            except KeyError:
                c = None
            if c is not None and c.bound and f.slack is not None:
                rel = percent_up(-f.slack / abs(c.bound)).replace("inf", "–")
        rows.append([f.agent or "(network)", rich(text), amount, rel])
    doc.add(
        Table.of(
            ["agent", "condition", "fails by at least", "relative to the right-hand side"],
            rows,
            "llrr",
        )
    )
    _p(
        doc,
        "What usually helps: a smaller time step (larger ℓ), smaller d_max, a smaller λ, a "
        "larger v_max, or a shorter horizon T. ",
        Code("certify run"),
        " without ",
        Code("--design"),
        " searches all of these and finds the coarsest admissible design when one exists.",
    )


def _theorem(doc: Document) -> None:
    doc.heading(1, "The theorem being certified")
    _p(
        doc,
        "Theorem (discretizations:for:planning) of Boskos and Dimarogonas, “Online "
        "Abstractions for Interconnected Multi-Agent Control Systems”. Each agent i follows ",
        Math(r"\dot x_i = f_i(x_i, x_{j(i)}) + v_i", "dot(x)_i = f_i (x_i, x_(j(i))) + v_i"),
        " (single:integrator) with free inputs ",
        Math(r"\|v_i(t)\| \le v_{\max}(i)", "norm(v_i (t)) <= v_max (i)"),
        " (input:bound). R_i are open reach sets containing every trajectory over [0, T] "
        "(here growth balls, verified), and the bounds are taken over them:",
    )
    doc.bullets(
        [
            rich(
                Math(r"M(i) \ge \sup |f_i|", "M(i) >= sup abs(f_i)"),
                " over R_i([0,T]) and the neighbours' R_j([0,T]) (dynamics:bound);",
            ),
            rich(
                Math(r"L_1(i)", "L_1 (i)"),
                ", ",
                Math(r"L_2(i)", "L_2 (i)"),
                ": Lipschitz constants of f_i in the stacked neighbour states and in the own "
                "state, over the inflated set ",
                Math(r"R_i^{c_i(\tau)}([0,T-\tau])", "R_i^(c_i (tau)) ([0, T - tau])"),
                " and the neighbours' R_j([0,T]) (dynamics:bound1), (dynamics:bound2); "
                "certified as suprema of the spectral norms of the Jacobian blocks;",
            ),
            rich(
                Math(
                    r"\mathbf{M}(i) = \big(\sum_{j \in N_i} (M(j) + v_{\max}(j))^2\big)^{1/2}",
                    "bold(M)(i) = (sum_(j in N_i) (M(j) + v_max (j))^2)^(1\\/2)",
                ),
                " and ",
                Math(
                    r"\boldsymbol{\mu}(i) = \big(\sum_{j \in N_i} \mu(j,i)^2\big)^{1/2}",
                    "bold(mu)(i) = (sum_(j in N_i) mu(j,i)^2)^(1\\/2)",
                ),
                ".",
            ),
        ]
    )
    _p(doc, "Let λ(i) ∈ (0, 1), T = ℓ Δt and Δt < τ. If for every agent i and every edge (j, i):")
    doc.equation(
        r"d_{\max}(j) \le \mu(j,i)\, d_{\max}(i)",
        "d_max (j) <= mu(j,i) thin d_max (i)",
        "diameters:restrictions",
    )
    doc.equation(
        r"\prod_{(j,i) \in C} \mu(j,i) \ge 1 \text{ for every cycle } C",
        'product_((j,i) in C) mu(j,i) >= 1 "  for every cycle " C',
        "diameters:restrictions:consistency",
    )
    doc.equation(
        r"0 < \Delta t < \frac{(1-\lambda(i))\, v_{\max}(i)}"
        r"{L_1(i)\, \mathbf{M}(i) + L_2(i)\, \lambda(i)\, v_{\max}(i)}",
        "0 < Delta t < ((1 - lambda(i)) v_max (i)) / "
        "(L_1 (i) bold(M)(i) + L_2 (i) lambda(i) v_max (i))",
        "deltat:interval",
    )
    doc.equation(
        r"0 < d_{\max}(i) < \min\{B_1(i), B_2(i)\}",
        "0 < d_max (i) < min{B_1 (i), B_2 (i)}",
        "dmax:interval",
    )
    _p(doc, "where")
    doc.equation(
        r"B_1(i) = \frac{2(1-\lambda(i))\, v_{\max}(i)\, \Delta t}"
        r"{1 + (L_1(i)\, \boldsymbol{\mu}(i) + L_2(i))\, \Delta t}",
        "B_1 (i) = (2 (1 - lambda(i)) v_max (i) Delta t) / "
        "(1 + (L_1 (i) bold(mu)(i) + L_2 (i)) Delta t)",
    )
    doc.equation(
        r"B_2(i) = \frac{2(1-\lambda(i))\, v_{\max}(i)\, \Delta t - 2(L_1(i)\, \mathbf{M}(i) + "
        r"L_2(i)\, \lambda(i)\, v_{\max}(i))\, \Delta t^2}{1 + L_1(i)\, \boldsymbol{\mu}(i)\, "
        r"\Delta t}",
        "B_2 (i) = (2 (1 - lambda(i)) v_max (i) Delta t - 2 (L_1 (i) bold(M)(i) + "
        "L_2 (i) lambda(i) v_max (i)) Delta t^2) / (1 + L_1 (i) bold(mu)(i) Delta t)",
    )
    _p(
        doc,
        "then the space-time discretization with cells of diameter at most d_max(i) and time "
        "step Δt is well posed, and from every cell configuration agent i can move in one "
        "step to every cell that meets the ball ",
        Math(r"B(\chi_i(\Delta t); r_i)", "B(chi_i (Delta t); r_i)"),
        " with ",
        Math(r"r_i = \lambda(i)\, \Delta t\, v_{\max}(i)", "r_i = lambda(i) Delta t v_max (i)"),
        " (planning:condition). (B₁ uses the bold μ(i), as the paper's proof does; its "
        "statement prints a plain μ.)",
    )


def _median_row(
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


def _agent_tables(doc: Document, view: CertificateRecord, figs: ReportFigures) -> None:
    doc.heading(1, "Per-agent bounds and design")
    large = len(view.agents) > FULL_TABLE_LIMIT
    ranked = sorted(view.agents, key=lambda a: (a.min_relative_slack, a.index))
    shown = ranked[:TIGHTEST_SHOWN] if large else list(view.agents)
    if large:
        _p(
            doc,
            f"The {len(shown)} agents with the smallest relative slack are listed in full, "
            f"tightest first; the min / median / max rows summarise all {len(view.agents)} "
            "agents. The full table is in ",
            Code(figs.csv or "agents.csv"),
            " beside this report.",
        )
    _p(
        doc,
        "Upper bounds are rounded up and slacks down, so every printed number is still a valid "
        "claim; the percentage after a bound is its gap to a value attained at a point of the "
        "set (how tight it is). R is the radius of the reach ball R_i([0,T]) around x0.",
    )
    if view.objective != "given":
        _p(
            doc,
            "The design is optimal, so for every agent one inequality is nearly tight by "
            "construction: d_max is as large as the conditions allow, less a rounding margin "
            "of about one part in a million. A small slack here is expected, not a warning.",
        )
    bounds_rows: list[list[CellValue]] = [
        [
            a.name, _x0(a), exact_text(a.v_max, 4), exact_text(a.lam, 4),
            up(a.reach_radius, 5), _bound_cell(a.M), _bound_cell(a.L1), _bound_cell(a.L2),
        ]
        for a in shown
    ]  # fmt: skip
    design_rows: list[list[CellValue]] = [
        [
            a.name, up(a.M_bold, 5), up(a.mu_bold, 5), down(a.d_max, 6),
            near(a.r, 4), power10(view.log10_cells(a)),
            _slack_cell(a, "dt_interval"), _slack_cell(a, "d_max_B1"),
            _slack_cell(a, "d_max_B2"),
        ]
        for a in shown
    ]  # fmt: skip
    if large:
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
        ]
        for label, agg in (("min", min), ("median", statistics.median), ("max", max)):
            b = _median_row(label, agg, bcols, ["up"] * 4)
            bounds_rows.append([b[0], "", "", "", *b[1:]])
            d = _median_row(label, agg, dcols, ["up", "up", "down", "near", "near"] + ["down"] * 3)
            cells_cell: str | Math = d[5] if d[5] == "–" else power10(float(d[5]))
            design_rows.append([*d[:5], cells_cell, *d[6:]])
    doc.add(
        Table.of(
            ["agent", "x0", rich("v_max"), "λ", "R", "M (gap)", rich("L₁ (gap)"), rich("L₂ (gap)")],
            bounds_rows,
            "llrrrrrr",
            caption="Bounds: rigorous upper ends with the gap to the attained lower ends.",
        )
    )
    doc.add(
        Table.of(
            ["agent", Math(r"\mathbf{M}", "bold(M)"), Math(r"\boldsymbol{\mu}", "bold(mu)"),
             rich("d_max"), rich("r_i"), "cells", "slack Δt", rich("slack B₁"), rich("slack B₂")],
            design_rows,
            "lrrrrrrrr",
            caption="Design: network terms, cell diameter, planning-ball radius r = λ Δt v, "
            "cell count, and the slack of each strict inequality.",
        )
    )  # fmt: skip
    if figs.reach:
        doc.add(
            Figure(
                figs.reach,
                "Reach sets R([0,T]) around each x0; for the detailed agents, the cells of "
                "the chosen diameter that meet the set.",
            )
        )
    if figs.slacks:
        doc.add(Figure(figs.slacks, "Relative slack of each strict inequality, per agent."))
    if figs.gaps:
        doc.add(Figure(figs.gaps, "Gap of each bound to an attained value, per agent."))


def _proof(doc: Document, view: CertificateRecord, agent: AgentRecord, tightest: bool) -> None:
    why = "the agent with the smallest relative slack" if tightest else "named by the user"
    doc.heading(2, f"Agent {agent.name} ({why})")
    nbrs = [view.agent(j) for j in agent.neighbors]
    lam, v, dt = to_arb(agent.lam), to_arb(agent.v_max), to_arb(view.dt)
    l1, l2 = to_arb(agent.L1.upper), to_arb(agent.L2.upper)
    terms = [(to_arb(b.M.upper) + to_arb(b.v_max)) ** 2 for b in nbrs]
    m_bold = sum(terms, flint.arb(0)).sqrt()
    mus = [to_arb(view.mu[(b.name, agent.name)]) for b in nbrs]
    mu_bold = sum((m**2 for m in mus), flint.arb(0)).sqrt()
    dt_rhs = (1 - lam) * v / (l1 * m_bold + l2 * lam * v)
    b1 = 2 * (1 - lam) * v * dt / (1 + (l1 * mu_bold + l2) * dt)
    b2 = (2 * (1 - lam) * v * dt - 2 * (l1 * m_bold + l2 * lam * v) * dt**2) / (
        1 + l1 * mu_bold * dt
    )

    def n6(x: flint.arb | float | Fraction) -> str:
        return near(_mid(x) if isinstance(x, flint.arb) else x, 6)

    _p(
        doc,
        f"Read from the certificate: λ = {exact_text(agent.lam)}, v_max = "
        f"{exact_text(agent.v_max)}, Δt = {exact_text(view.dt)}, M = {up(agent.M.upper)}, "
        f"L₁ = {up(agent.L1.upper)}, L₂ = {up(agent.L2.upper)}, d_max = {down(agent.d_max)}; "
        f"neighbours {', '.join(agent.neighbors) or 'none'}. Numbers are rounded to six "
        "digits; the certificate holds them exactly and the checker re-verifies each "
        "inequality exactly.",
    )
    shown = nbrs[:8]
    more_l = r" + \cdots" if len(nbrs) > 8 else ""
    more_t = " + dots.c" if len(nbrs) > 8 else ""
    sq_l = " + ".join(f"({up(b.M.upper)} + {exact_text(b.v_max)})^2" for b in shown) or "0"
    sq_t = " + ".join(f"({up(b.M.upper)} + {exact_text(b.v_max)})^2" for b in shown) or "0"
    doc.equation(
        rf"\mathbf{{M}} = \sqrt{{{sq_l}{more_l}}} = {n6(m_bold)}",
        f"bold(M) = sqrt({sq_t}{more_t}) = {n6(m_bold)}",
    )
    mu_terms = " + ".join(f"{n6(m)}^2" for m in mus[:8]) or "0"
    doc.equation(
        rf"\boldsymbol{{\mu}} = \sqrt{{{mu_terms}{more_l}}} = {n6(mu_bold)}",
        f"bold(mu) = sqrt({mu_terms}{more_t}) = {n6(mu_bold)}",
    )
    lam_s, v_s = n6(agent.lam), n6(agent.v_max)
    dt_s, dt_rhs_s = _separated(view.dt, _lower_q(dt_rhs.lower()))
    l1_s, l2_s, mb_s, mub_s = up(agent.L1.upper), up(agent.L2.upper), n6(m_bold), n6(mu_bold)
    c = agent.condition("dt_interval")
    doc.equation(
        rf"\Delta t = {dt_s} < \frac{{(1 - {lam_s}) \cdot {v_s}}}{{{l1_s} \cdot {mb_s} + "
        rf"{l2_s} \cdot {lam_s} \cdot {v_s}}} = {dt_rhs_s}",
        f"Delta t = {dt_s} < ((1 - {lam_s}) dot {v_s}) / ({l1_s} dot {mb_s} + {l2_s} dot "
        f"{lam_s} dot {v_s}) = {dt_rhs_s}",
        "deltat:interval",
    )
    _p(doc, _slack_sentence(c.slack, c.holds, "Δt"))
    doc.equation(
        rf"B_1 = \frac{{2 (1 - {lam_s}) \cdot {v_s} \cdot {dt_s}}}{{1 + ({l1_s} \cdot {mub_s} "
        rf"+ {l2_s}) \cdot {dt_s}}} = {n6(b1)}",
        f"B_1 = (2 (1 - {lam_s}) dot {v_s} dot {dt_s}) / (1 + ({l1_s} dot {mub_s} + {l2_s}) "
        f"dot {dt_s}) = {n6(b1)}",
    )
    doc.equation(
        rf"B_2 = \frac{{2 (1 - {lam_s}) \cdot {v_s} \cdot {dt_s} - 2 ({l1_s} \cdot {mb_s} + "
        rf"{l2_s} \cdot {lam_s} \cdot {v_s}) \cdot {dt_s}^2}}{{1 + {l1_s} \cdot {mub_s} \cdot "
        rf"{dt_s}}} = {n6(b2)}",
        f"B_2 = (2 (1 - {lam_s}) dot {v_s} dot {dt_s} - 2 ({l1_s} dot {mb_s} + {l2_s} dot "
        f"{lam_s} dot {v_s}) dot {dt_s}^2) / (1 + {l1_s} dot {mub_s} dot {dt_s}) = {n6(b2)}",
    )
    lowest = min(b1.lower(), b2.lower())
    d_s, low_s = _separated(Fraction(agent.d_max), _lower_q(lowest))
    doc.equation(
        rf"d_{{\max}} = {d_s} < \min\{{B_1, B_2\}} = {low_s}",
        f"d_max = {d_s} < min{{B_1, B_2}} = {low_s}",
        "dmax:interval",
    )
    c1, c2 = agent.condition("d_max_B1"), agent.condition("d_max_B2")
    _p(
        doc,
        _slack_sentence(c1.slack, c1.holds, "B₁"),
        " ",
        _slack_sentence(c2.slack, c2.holds, "B₂"),
    )
    if nbrs:
        rows = []
        for b, m in zip(nbrs, mus, strict=True):
            mu_q = view.mu[(b.name, agent.name)]
            lhs, rhs = Fraction(b.d_max), mu_q * Fraction(agent.d_max)
            rows.append(
                [
                    b.name,
                    down(b.d_max),
                    exact_text(mu_q, 6) if mu_q.denominator < 10**6 else n6(m),
                    near(rhs, 6),
                    "yes (equal)" if lhs == rhs else ("yes" if lhs <= rhs else "NO"),
                ]
            )
        doc.add(
            Table.of(
                ["neighbour j", rich("d_max(j)"), rich("μ(j,i)"), rich("μ(j,i) d_max(i)"), "holds"],
                rows,
                "lrrrl",
                caption=f"(diameters:restrictions) on the edges into {agent.name}, decided "
                "exactly.",
            )
        )


def _lower_q(x: flint.arb) -> Fraction:
    """The arb value (a lower endpoint) as an exact rational."""
    mid, rad = x.mid(), x.rad()
    m, e = mid.man_exp()
    r, f = rad.man_exp()
    return Fraction(int(m)) * Fraction(2) ** int(e) - Fraction(int(r)) * Fraction(2) ** int(f)


def _separated(lhs: Fraction, rhs: Fraction) -> tuple[str, str]:
    """lhs rounded up and rhs rounded down, with the fewest digits (>= 6) that keep lhs < rhs.

    The printed inequality is then itself true, however close the two sides are. When lhs is
    not below rhs (a failing condition) six digits are used.
    """
    for digits in range(6, 18):
        a, b = up(lhs, digits), down(rhs, digits)
        if Fraction(a) < Fraction(b):
            return a, b
    return up(lhs, 6), down(rhs, 6)


def _slack_sentence(slack: float | None, holds: bool, what: str) -> str:
    if slack is None:
        return f"The slack of the {what} condition is not recorded."
    if holds:
        return f"Slack of the {what} condition: at least {down(slack, 4)} (rigorous)."
    return f"The {what} condition FAILS: slack at most {up(slack, 4)}."


def _cycles(doc: Document, view: CertificateRecord) -> None:
    doc.heading(1, "Cycle condition")
    g = nx.DiGraph(view.edges)
    g.add_nodes_from(a.name for a in view.agents)
    d = {a.name: Fraction(a.d_max) for a in view.agents}
    bad = [(j, i) for j, i in view.edges if not d[j] <= view.mu[(j, i)] * d[i]]
    _p(doc,
        "The product of μ along every cycle of the graph must be at least 1 "
        "(diameters:restrictions:consistency). It is certified without enumerating cycles: "
        "with potentials p_i = d_max(i) > 0, the inequality p_j ≤ μ(j,i) p_i on every edge "
        "(j, i) multiplies out, along any cycle, to p ≤ (∏ μ) p, so every cycle product is at "
        f"least 1. Here the potential inequality holds exactly on {len(view.edges) - len(bad)} "
        f"of the {len(view.edges)} edges."
        + (" The design takes μ(j,i) = d_max(j)/d_max(i), so every product is exactly 1." if
           all(view.mu[(j, i)] == d[j] / d[i] for j, i in view.edges) and view.edges else "")
    )  # fmt: skip
    if bad:
        _p(doc, f"It FAILS on: {', '.join(f'{j} → {i}' for j, i in bad[:20])}.")
    if len(view.agents) > _CYCLE_AGENTS:
        _p(
            doc,
            f"The graph has {len(view.agents)} agents; its cycles are not listed "
            f"(listed for at most {_CYCLE_AGENTS} agents).",
        )
        return
    rows: list[list[CellValue]] = []
    # The shortest cycles first; enumeration is capped, as a graph can have exponentially many.
    found = sorted(itertools.islice(nx.simple_cycles(g), 5000), key=lambda c: (len(c), c))
    for cycle in found[:_MAX_CYCLES]:
        ring = [*cycle, cycle[0]]
        product = Fraction(1)
        for j, i in itertools.pairwise(ring):
            product *= view.mu[(j, i)]
        rows.append(
            [" → ".join(ring), "exactly 1" if product == 1 else exact_text(product, 8),
             "yes" if product >= 1 else "NO"]
        )  # fmt: skip
    first = f" (the {_MAX_CYCLES} shortest)" if len(found) > _MAX_CYCLES else ""
    if not rows:
        _p(doc, "The graph has no cycles.")
        return
    doc.add(
        Table.of(
            ["cycle (j → i: i reads j)", "∏ μ", "≥ 1"],
            rows,
            "lrl",
            caption=f"The graph's cycles{first}, with their μ products in exact arithmetic.",
        )
    )


def _not_claimed(doc: Document, view: CertificateRecord) -> None:
    doc.heading(1, "What this certificate does not claim")
    items = [
        "It holds only for the dynamics in the embedded spec (hash above). A change to any "
        "f_i, neighbour list, x0 or v_max needs a new certificate.",
        f"It covers the horizon [0, T] with T = {exact_text(view.T)} from the stated initial "
        "states. The scheme is online: beyond T, re-certify from the states reached.",
        "The free inputs must stay within the bounds |v_i(t)| ≤ v_max(i) at all times; the "
        "guarantee says nothing about agents that exceed them or that are disturbed by "
        "forces missing from f_i (no noise, delay or model error is accounted for).",
        "The agents are single integrators with exactly the coupling stated: each agent "
        "reads the exact current states of its neighbours.",
        "It claims the existence of the well-posed transitions; it does not plan, and it "
        "does not say which transitions a planner should take or that a task is feasible.",
        "Cell counts are estimates (ball volume over cell volume); the certified quantities "
        "are d_max, Δt, λ and μ.",
        "The reach sets are over-approximations: an agent is guaranteed to stay inside its "
        "R_i, not to use all of it.",
    ]
    doc.bullets([rich(i) for i in items])


def build_document(
    view: CertificateRecord, figs: ReportFigures, agents: Sequence[str] = ()
) -> Document:
    """The whole report for ``view``; ``agents`` adds proof data for those agents."""
    doc = Document(f"Certificate report: {view.name}")
    _summary(doc, view, figs)
    if not view.certified:
        _failures(doc, view)
    _theorem(doc)
    _agent_tables(doc, view, figs)
    doc.heading(1, "Proof data")
    _p(
        doc,
        "Each inequality of the theorem instantiated with the certificate's numbers, so that "
        "it can be followed by hand.",
    )
    from reports.figures import spotlight_agents

    for k, a in enumerate(spotlight_agents(view, agents)):
        _proof(doc, view, a, tightest=k == 0)
    _cycles(doc, view)
    _not_claimed(doc, view)
    return doc
