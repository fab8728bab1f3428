"""The cycle condition on the graph, and what the certificate does not claim."""

from __future__ import annotations

import itertools
from fractions import Fraction

import networkx as nx

from certify.certificate.record import CertificateRecord
from reports.document import (
    CellValue,
    Code,
    Document,
    Inline,
    Math,
    Table,
)
from reports.rounding import exact_text
from reports.sections.common import (
    CYCLE_AGENTS,
    MAX_CYCLES,
    paragraph,
    ranges_text,
    rich,
)

__all__ = ["claimed", "cycles", "not_claimed"]


def cycles(doc: Document, view: CertificateRecord) -> None:
    doc.heading(1, "Cycle condition")
    g = nx.DiGraph(view.edges)
    g.add_nodes_from(a.name for a in view.agents)
    d = {a.name: Fraction(a.d_max) for a in view.agents}
    bad = [(j, i) for j, i in view.edges if not d[j] <= view.mu[(j, i)] * d[i]]
    paragraph(doc,
        "The product of μ along every cycle of the graph must be at least 1 "
        "(eq. 5.2, the cycle condition on the ratios mu). It is certified without enumerating "
        "cycles: "
        "with potentials p_i = d_max(i) > 0, the inequality p_j ≤ μ(j,i) p_i on every edge "
        "(j, i) multiplies out, along any cycle, to p ≤ (∏ μ) p, so every cycle product is at "
        f"least 1. Here the potential inequality holds exactly on {len(view.edges) - len(bad)} "
        f"of the {len(view.edges)} edges."
        + (" The design takes μ(j,i) = d_max(j)/d_max(i), so every product is exactly 1." if
           all(view.mu[(j, i)] == d[j] / d[i] for j, i in view.edges) and view.edges else "")
    )  # fmt: skip
    if bad:
        paragraph(doc, f"It FAILS on: {', '.join(f'{j} → {i}' for j, i in bad[:20])}.")
    if len(view.agents) > CYCLE_AGENTS:
        paragraph(
            doc,
            f"The graph has {len(view.agents)} agents; its cycles are not listed "
            f"(listed for at most {CYCLE_AGENTS} agents).",
        )
        return
    rows: list[list[CellValue]] = []
    # The shortest cycles first; enumeration is capped, as a graph can have exponentially many.
    order = {a.name: k for k, a in enumerate(view.agents)}

    def canonical(cycle: list[str]) -> list[str]:
        # Each cycle starts at its first agent in certificate order: networkx's own rotation
        # depends on the interpreter's hash seed, and the report must not.
        k = min(range(len(cycle)), key=lambda m: order[cycle[m]])
        return cycle[k:] + cycle[:k]

    found = sorted(
        (canonical(c) for c in itertools.islice(nx.simple_cycles(g), 5000)),
        key=lambda c: (len(c), [order[x] for x in c]),
    )
    for cycle in found[:MAX_CYCLES]:
        ring = [*cycle, cycle[0]]
        product = Fraction(1)
        for j, i in itertools.pairwise(ring):
            product *= view.mu[(j, i)]
        rows.append(
            [" → ".join(ring), "exactly 1" if product == 1 else exact_text(product, 8),
             "yes" if product >= 1 else "NO"]
        )  # fmt: skip
    first = f" (the {MAX_CYCLES} shortest)" if len(found) > MAX_CYCLES else ""
    if not rows:
        paragraph(doc, "The graph has no cycles.")
        return
    doc.add(
        Table.of(
            ["cycle (j → i: i reads j)", "∏ μ", "≥ 1"],
            rows,
            "lrl",
            caption=f"The graph's cycles{first}, with their μ products in exact arithmetic.",
        )
    )


def claimed(doc: Document, view: CertificateRecord) -> None:
    """What the certificate certifies: the theorem's conclusion, for which models and starts."""
    doc.heading(1, "What this certificate certifies")
    family = (
        f"for every parameter point p of the box P: {ranges_text(view)} (each bound is a "
        "supremum over P too; the Lipschitz constants are in the states only)"
        if view.robust
        else "for the dynamics of the embedded spec"
    )
    start = (
        "from every initial state within x0_radius(i) of x0(i)"
        if view.uncertain_start
        else "from the stated initial states x0"
    )
    items: list[tuple[Inline, ...]] = [
        rich(
            f"The space-time discretization with Δt = {exact_text(view.dt)} and the cell "
            f"diameters d_max(i) stated is well posed {family}, over [0, T] {start}: from every "
            "cell configuration, agent i can move in one step Δt to every cell meeting the ball ",
            Math(r"B(\chi_i(\Delta t); r_i)", "B(chi_i (Delta t); r_i)"),
            " (eq. 5.8, the well-posed transitions), under a feedback with |v_i(t)| ≤ v_max(i).",
        ),
        rich(
            "Every trajectory under admissible inputs stays in the stated reach sets R_i "
            "(growth balls, verified by a first-exit-time argument)."
        ),
    ]
    if view.robust:
        items.append(
            rich(
                "Closed-loop validation (",
                Code("certify simulate"),
                ") draws the plant's true parameters per batch of transitions (the corners of "
                "P, then uniform points; ",
                Code("--parameters"),
                " fixes them) and uses the same values in the feedback law and the post sets: "
                "the controller is assumed to know its own plant after calibration. The "
                "certificate guarantees that for every such p the feedback stays within v_max.",
            )
        )
    doc.bullets(items)


def not_claimed(doc: Document, view: CertificateRecord) -> None:
    doc.heading(1, "What this certificate does not claim")
    if view.uncertain_start:
        dynamics = "f_i, neighbour list, x0, x0_radius or v_max"
        start = "from every initial state within x0_radius of X_0 (and from no other)"
    else:
        dynamics, start = "f_i, neighbour list, x0 or v_max", "from the stated initial states"
    family = (
        f" (every model with {ranges_text(view)}, and no parameter outside these ranges)"
        if view.robust
        else ""
    )
    items = [
        f"It holds only for the dynamics in the embedded spec (hash above){family}. A change "
        f"to any {dynamics} needs a new certificate.",
        f"It covers the horizon [0, T] with T = {exact_text(view.T)} {start}. The scheme is "
        "online: beyond T, re-certify from the states reached.",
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
    if view.margin:
        items.append(
            f"The safety margin m = {exact_text(view.margin)} says that the design would still "
            "satisfy the theorem if each of its limits were smaller by less than a fraction m; "
            "it does not prove the design robust to any particular model error."
        )
    doc.bullets([rich(i) for i in items])
