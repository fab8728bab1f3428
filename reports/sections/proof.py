"""Proof data: each inequality of the theorem instantiated with one agent's numbers."""

from __future__ import annotations

from fractions import Fraction

import flint

from certify.certificate.record import AgentRecord, CertificateRecord
from certify.numbers import to_arb
from certify.theorem import INEQUALITIES, Terms
from reports.document import (
    Document,
    Table,
)
from reports.rounding import down, exact_text, near, up
from reports.sections.common import (
    midpoint,
    paragraph,
    rich,
)

__all__ = ["lower_q", "margin_sentence", "proof", "separated", "slack_sentence"]


def proof(doc: Document, view: CertificateRecord, agent: AgentRecord, tightest: bool) -> None:
    why = "the agent with the smallest relative slack" if tightest else "named by the user"
    doc.heading(2, f"Agent {agent.name} ({why})")
    nbrs = [view.agent(j) for j in agent.neighbors]
    mus = [to_arb(view.mu[(b.name, agent.name)]) for b in nbrs]
    terms = _terms(view, agent, nbrs)
    m_bold, mu_bold = terms.mb, terms.mub
    dt_rhs, b1, b2 = (c.limit(terms) for c in INEQUALITIES)

    def n6(x: flint.arb | float | Fraction) -> str:
        return near(midpoint(x) if isinstance(x, flint.arb) else x, 6)

    paragraph(
        doc,
        f"Read from the certificate: λ = {exact_text(agent.lam)}, v_max = "
        f"{exact_text(agent.v_max)}, Δt = {exact_text(view.dt)}, M = {up(agent.M.upper)}, "
        f"L₁ = {up(agent.L1.upper)}, L₂ = {up(agent.L2.upper)}, d_max = {down(agent.d_max)}; "
        f"neighbours {', '.join(agent.neighbors) or 'none'}. Numbers are rounded to six "
        "digits; the certificate holds them exactly and the checker re-verifies each "
        "inequality exactly.",
    )
    _bold_equations(doc, nbrs, mus, m_bold, mu_bold)
    lam_s, v_s = n6(agent.lam), n6(agent.v_max)
    if dt_rhs.is_finite():
        dt_s, dt_rhs_s = separated(view.dt, lower_q(dt_rhs.lower()))
    else:  # L_1 M_bold + L_2 lambda v_max = 0 (f constant): no upper limit on dt
        dt_s, dt_rhs_s = exact_text(view.dt), "∞"
    l1_s, l2_s, mb_s, mub_s = up(agent.L1.upper), up(agent.L2.upper), n6(m_bold), n6(mu_bold)
    c = agent.condition("dt_interval")
    doc.equation(
        rf"\Delta t = {dt_s} < \frac{{(1 - {lam_s}) \cdot {v_s}}}{{{l1_s} \cdot {mb_s} + "
        rf"{l2_s} \cdot {lam_s} \cdot {v_s}}} = {dt_rhs_s}",
        f"Delta t = {dt_s} < ((1 - {lam_s}) dot {v_s}) / ({l1_s} dot {mb_s} + {l2_s} dot "
        f"{lam_s} dot {v_s}) = {dt_rhs_s}",
        "deltat:interval",
    )
    paragraph(
        doc,
        slack_sentence(c.slack, c.holds, "Δt"),
        margin_sentence(
            view.achieved_margin(agent, "dt_interval"), view.margin, "Δt", "right-hand side"
        ),
    )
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
    d_s, low_s = separated(Fraction(agent.d_max), lower_q(lowest))
    doc.equation(
        rf"d_{{\max}} = {d_s} < \min\{{B_1, B_2\}} = {low_s}",
        f"d_max = {d_s} < min{{B_1, B_2}} = {low_s}",
        "dmax:interval",
    )
    c1, c2 = agent.condition("d_max_B1"), agent.condition("d_max_B2")
    paragraph(
        doc,
        slack_sentence(c1.slack, c1.holds, "B₁"),
        " ",
        slack_sentence(c2.slack, c2.holds, "B₂"),
        margin_sentence(view.d_max_margin(agent), view.margin, "d_max", "min{B₁, B₂}"),
    )
    if nbrs:
        _edge_table(doc, view, agent, nbrs, mus)


def _terms(view: CertificateRecord, agent: AgentRecord, nbrs: list[AgentRecord]) -> Terms:
    """The agent's exact quantities of the theorem, read from the certificate."""

    def q(x: Fraction | float) -> flint.fmpq:
        f = Fraction(x)
        return flint.fmpq(f.numerator, f.denominator)

    mb2 = sum((q(b.M.upper) + q(b.v_max)) ** 2 for b in nbrs) if nbrs else q(0)
    mub2 = sum(q(view.mu[(b.name, agent.name)]) ** 2 for b in nbrs) if nbrs else q(0)
    return Terms(
        q(agent.L1.upper), q(agent.L2.upper), q(agent.lam), q(agent.v_max), q(view.dt), mb2, mub2
    )


def _bold_equations(
    doc: Document,
    nbrs: list[AgentRecord],
    mus: list[flint.arb],
    m_bold: flint.arb,
    mu_bold: flint.arb,
) -> None:
    """The equations of M_bold and mu_bold with the neighbours' numbers (the first eight)."""

    def n6(x: flint.arb) -> str:
        return near(midpoint(x), 6)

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


def _edge_table(
    doc: Document,
    view: CertificateRecord,
    agent: AgentRecord,
    nbrs: list[AgentRecord],
    mus: list[flint.arb],
) -> None:
    """(diameters:restrictions) on the edges into ``agent``, decided exactly."""
    rows = []
    for b, m in zip(nbrs, mus, strict=True):
        mu_q = view.mu[(b.name, agent.name)]
        lhs, rhs = Fraction(b.d_max), mu_q * Fraction(agent.d_max)
        rows.append(
            [
                b.name,
                down(b.d_max),
                exact_text(mu_q, 6) if mu_q.denominator < 10**6 else near(midpoint(m), 6),
                near(rhs, 6),
                "yes (equal)" if lhs == rhs else ("yes" if lhs <= rhs else "NO"),
            ]
        )
    doc.add(
        Table.of(
            ["neighbour j", rich("d_max(j)"), rich("μ(j,i)"), rich("μ(j,i) d_max(i)"), "holds"],
            rows,
            "lrrrl",
            caption=f"(eq. 5.1, the diameter ratios) on the edges into {agent.name}, decided "
            "exactly.",
        )
    )


def lower_q(x: flint.arb) -> Fraction:
    """The arb value (a lower endpoint) as an exact rational."""
    mid, rad = x.mid(), x.rad()
    m, e = mid.man_exp()
    r, f = rad.man_exp()
    return Fraction(int(m)) * Fraction(2) ** int(e) - Fraction(int(r)) * Fraction(2) ** int(f)


def separated(lhs: Fraction, rhs: Fraction) -> tuple[str, str]:
    """lhs rounded up and rhs rounded down, with the fewest digits (>= 6) that keep lhs < rhs.

    The printed inequality is then itself true, however close the two sides are. When lhs is
    not below rhs (a failing condition) six digits are used.
    """
    for digits in range(6, 18):
        a, b = up(lhs, digits), down(rhs, digits)
        if Fraction(a) < Fraction(b):
            return a, b
    return up(lhs, 6), down(rhs, 6)


def margin_sentence(achieved: Fraction | None, required: Fraction, what: str, limit: str) -> str:
    """The relative slack (limit - value) / limit of ``what``, against the safety margin."""
    if achieved is None:
        return ""
    asked = f" (the safety margin asks for at least m = {exact_text(required)})" if required else ""
    return f" Relative slack ({limit} − {what}) / {limit}: at least {down(achieved, 4)}{asked}."


def slack_sentence(slack: float | None, holds: bool, what: str) -> str:
    if slack is None:
        return f"The slack of the {what} condition is not recorded."
    if holds:
        return f"Slack of the {what} condition: at least {down(slack, 4)} (rigorous)."
    return f"The {what} condition FAILS: slack at most {up(slack, 4)}."
