"""The first section: the verdict, the summary table and a rejected certificate's failures."""

from __future__ import annotations

import statistics

from certify.certificate.record import CertificateRecord
from reports.document import (
    CellValue,
    Code,
    Document,
    Figure,
    Inline,
    Math,
    Strong,
    Table,
    Text,
)
from reports.rounding import down, exact_text, near, percent_up
from reports.sections.common import (
    CONDITION_TEXT,
    ReportFigures,
    paragraph,
    power10,
    ranges_text,
    rich,
)

__all__ = ["as_many", "failures", "margin_text", "objective_text", "summary"]


def summary(doc: Document, view: CertificateRecord, figs: ReportFigures) -> None:
    """The verdict, the summary table and the graph and objective figures."""
    _verdict(doc, view)
    doc.heading(1, "Summary")
    rows = _design_rows(view) + _comparison_rows(view) + _run_rows(view)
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


def _verdict(doc: Document, view: CertificateRecord) -> None:
    """What the certificate claims, in one paragraph (and the uncertain parts of the model)."""
    n_agents = len(view.agents)
    verdict = "CERTIFIED" if view.certified else "REJECTED"
    if view.certified:
        kept = (
            f"with relative slack at least the safety margin m = {exact_text(view.margin)}"
            if view.margin
            else "with a positive slack"
        )
        paragraph(
            doc,
            Strong(f"Verdict: {verdict}."),
            f" Every condition of the theorem below holds for the {n_agents} agents of network "
            f"“{view.name}” with the design stated here, each strict inequality {kept} computed "
            "in rigorous arithmetic. Re-verify independently, and that the certificate is of "
            "your own spec file, with ",
            Code("certify check certificate.json --spec SPEC"),
            f"; it names the network, its {n_agents} agents and the spec SHA-256 below.",
        )
        if view.robust:
            paragraph(
                doc,
                "The parameters are uncertain: the certificate holds for the whole family of "
                f"models with {ranges_text(view)}. For every parameter point p in this box P "
                "the discretization below is well posed: every bound is a supremum over the "
                "reach sets and over P, so the theorem holds at each p with the same design.",
            )
        if view.uncertain_start:
            paragraph(
                doc,
                "The initial states are uncertain: the certificate holds for every initial "
                "state within x0_radius of X_0, that is for every agent i starting anywhere in "
                "the closed ball of radius x0_radius(i) around its x0 (the radii are in the "
                "bounds table below). The reach sets are grown from these balls.",
            )
    else:
        paragraph(
            doc,
            Strong(f"Verdict: {verdict}."),
            f" The design stated here does NOT satisfy the theorem for network “{view.name}”: "
            f"{len(view.failed)} condition(s) fail (listed in the next section). Nothing below "
            "is a guarantee about this network.",
        )


def _design_rows(view: CertificateRecord) -> list[tuple[str, str | tuple[Inline, ...]]]:
    """The network and its design: agents, state, horizon, time step, cells, states."""
    cells = [view.log10_cells(a) for a in view.agents]
    return [
        ("network", view.name),
        ("agents, edges", f"{len(view.agents)} agents, {len(view.edges)} edges (i reads j)"),
        ("state", f"dimension n = {view.n}: ({', '.join(view.state)})"),
        ("horizon", f"T = {exact_text(view.T)}, τ = {exact_text(view.tau)}"),
        ("time step", f"Δt = T/ℓ = {exact_text(view.dt)} with ℓ = {view.ell}"),
        ("objective", objective_text(view.objective)),
        *([("safety margin", margin_text(view))] if view.margin else []),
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


def _comparison_rows(view: CertificateRecord) -> list[tuple[str, str | tuple[Inline, ...]]]:
    """The paper's default, the parameter box and the nominal design (informative)."""
    rows: list[tuple[str, str | tuple[Inline, ...]]] = []
    if view.default_d_max is not None and view.default_log10_states is not None:
        ratio = view.default_log10_ratio or 0.0
        default_cells = [view.log10_cells(a, view.default_d_max) for a in view.agents]
        rows.append(
            (
                "paper's default",
                rich(
                    f"μ = 1 and one common d_max = {down(view.default_d_max, 5)} at ℓ = "
                    f"{view.default_ell}{' with the same safety margin' if view.margin else ''}"
                    ": about ",
                    power10(view.default_log10_states, 4),
                    " states, ",
                    *as_many(ratio),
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
    if view.robust:
        rows.append(("uncertain parameters", ranges_text(view)))
    if view.nominal_log10_states is not None and view.nominal_log10_ratio is not None:
        at = ", ".join(f"{k} = {exact_text(v)}" for k, v in view.nominal_parameters.items())
        rows.append(
            (
                "nominal design",
                rich(
                    f"at {at} (the midpoints; same initial sets, margin and objective; "
                    "informative): about ",
                    power10(view.nominal_log10_states, 4),
                    " states; this robust design has ",
                    Math(
                        f"10^{{{view.nominal_log10_ratio:.1f}}}",
                        f"10^({view.nominal_log10_ratio:.1f})",
                    ),
                    " times more states than the nominal one",
                ),
            )
        )
    return rows


def _run_rows(view: CertificateRecord) -> list[tuple[str, str | tuple[Inline, ...]]]:
    """How the certificate was made and what is informative."""
    start = " from B(x0, x0_radius + ε)" if view.uncertain_start else ""
    return [
        (
            "reach sets",
            f"growth balls{start}, {view.steps} step{'' if view.steps == 1 else 's'}, "
            f"ε = {near(view.epsilon, 4)}",
        ),
        ("bounds", f"branch and bound to gap {view.tol:g}, at most {view.max_boxes} boxes each"),
        ("spec SHA-256", (Code(view.spec_sha256),)),
        ("created", view.created or "–"),
        ("reproduce", (Code(view.command or "certify run SPEC -o DIR"),)),
        ("tool versions", ", ".join(f"{k} {v}" for k, v in view.tool.items())),
        (
            "informative only",
            "the paper's default, the nominal design, the objective, each bound's box count, "
            "the bounds settings, created, reproduce and tool versions "
            "describe the run and are not checked; certify check re-verifies every other number",
        ),
    ]


def margin_text(view: CertificateRecord) -> str:
    """The required safety margin, what it asks, and the smallest relative slack achieved."""
    dt, dm = view.smallest_margins()
    achieved = [f"Δt {down(dt, 4)}"] if dt is not None else []
    achieved += [f"d_max {down(dm, 4)}"] if dm is not None else []
    smallest = f"; smallest achieved: {', '.join(achieved)}" if achieved else ""
    return (
        f"m = {exact_text(view.margin)}: every condition holds with relative slack at least m, "
        f"Δt ≤ (1 − m) × its limit and d_max ≤ (1 − m) min{{B₁, B₂}}{smallest}"
    )


#: Ratios up to 10^AS_NUMBER are written as numbers (3 digits), larger ones as powers of 10
#: (a thousand heterogeneous agents reach 10^310, beyond binary64).
AS_NUMBER = 6


def as_many(log10_ratio: float) -> tuple[Inline, ...]:
    if 0 <= log10_ratio < AS_NUMBER:
        return (Text(f"{near(10**log10_ratio, 3)} times as many as this design"),)
    if log10_ratio >= AS_NUMBER:
        return (power10(log10_ratio), Text(" times as many as this design"))
    return (
        power10(-log10_ratio),
        Text(
            " times fewer than this design, whose reach balls must hold the requested number "
            "of cells (--rho)"
        ),
    )


def objective_text(objective: str) -> str:
    return {
        "product": "product: maximise Σ log d_max(i), i.e. fewest states of the product system",
        "cells": "cells: fewest cells in total, Σ vol(R_i) / (d_max(i)/√n)ⁿ",
        "minmax": "minmax: maximise the smallest d_max(i)",
        "given": "given: the design was supplied (check mode), not optimised",
    }.get(objective, objective)


def failures(doc: Document, view: CertificateRecord) -> None:
    doc.heading(1, "Failed conditions")
    with_margin = (
        f" The certificate asks for the safety margin m = {exact_text(view.margin)}, so the "
        "right-hand side of each condition is (1 − m) times the theorem's limit."
        if view.margin
        else ""
    )
    paragraph(
        doc,
        "Each row is a condition that does not hold, with the amount by which its left-hand "
        f"side exceeds its right-hand side (a rigorous lower bound, rounded down).{with_margin}",
    )
    rows: list[list[CellValue]] = []
    for f in view.failed:
        text = CONDITION_TEXT.get(f.condition, f.condition)
        if f.condition == "edges":
            text = "(eq. 5.1, the diameter ratios) d_max(j) ≤ μ(j,i) d_max(i) on some edge"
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
    paragraph(
        doc,
        "What usually helps: a smaller time step (larger ℓ), smaller d_max, a smaller λ, a "
        "larger v_max, or a shorter horizon T. ",
        Code("certify run"),
        " without ",
        Code("--design"),
        " searches all of these and finds the coarsest admissible design when one exists.",
    )
