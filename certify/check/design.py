"""Section 4: the design, the ratios mu and the theorem's per-agent conditions.

d_max(i) > 0; one mu(j, i) > 0 per edge and none elsewhere; (diameters:restrictions)
d_max(j) <= mu(j, i) d_max(i) on every edge, hence every cycle product >= 1 (the potentials
p_i = d_max(i)); lambda(i) in (0, 1); r_i = lambda v_max dt exactly; M_bold and mu_bold as
stated; and the three inequalities of :data:`certify.check.conditions.CONDITIONS`, each
with the recorded safety margin m in [0, 1).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import flint

from certify.check.conditions import CONDITIONS, Terms, check_condition
from certify.check.reading import close, exact, fq, show
from certify.check.report import CheckReport
from dynamics import Network

__all__ = ["check_conditions", "check_edges"]


def check_edges(
    report: CheckReport,
    cert: dict[str, Any],
    network: Network,
    d: list[Fraction],
    index: dict[str, int],
) -> dict[tuple[int, int], Fraction]:
    mu: dict[tuple[int, int], Fraction] = {}
    edges = {
        (network.index(j), i) for i, agent in enumerate(network.agents) for j in agent.neighbors
    }
    for k, entry in enumerate(cert["mu"]):
        j, i = index.get(entry.get("from")), index.get(entry.get("to"))
        if j is None or i is None:
            report.fail("", "mu", f"an entry names unknown agents: {entry}.")
            continue
        if (j, i) not in edges:
            report.fail(
                entry["to"],
                "mu",
                f"mu[{k}] is for ({entry['from']}, {entry['to']}), which is not an edge: "
                f"{entry['to']} does not read {entry['from']}.",
            )
            continue
        value = exact(entry.get("value"), f"mu[{k}].value")
        if value <= 0:
            report.fail(
                entry["to"],
                "mu",
                f"mu({entry['from']}, {entry['to']}) = {float(value):.17g} is a ratio of "
                "diameters and must be positive.",
            )
            continue
        mu[(j, i)] = value
    for i, agent in enumerate(network.agents):
        if d[i] <= 0:
            report.fail(
                agent.name, "d_max", f"d_max = {float(d[i]):.17g} is a diameter; it must be > 0."
            )
    for i, agent in enumerate(network.agents):
        for j_name in agent.neighbors:
            j = network.index(j_name)
            if (j, i) not in mu:
                report.fail(
                    agent.name,
                    "diameters:restrictions",
                    f"no mu for edge ({j_name}, {agent.name}).",
                )
                continue
            if d[i] <= 0 or not d[j] <= mu[(j, i)] * d[i]:
                report.fail(
                    agent.name,
                    "diameters:restrictions",
                    f"d_max({j_name}) = {float(d[j]):.6g} > mu = {float(mu[(j, i)]):.6g} "
                    f"times d_max({agent.name}) = {float(d[i]):.6g}.",
                )
    return mu


def check_conditions(
    report: CheckReport, network: Network, agents: list[dict[str, Any]], d: list[Fraction],
    M: list[Fraction], L1: list[Fraction], L2: list[Fraction], lam: list[Fraction],
    mu: dict[tuple[int, int], Fraction], dt: Fraction, margin: Fraction,
) -> None:  # fmt: skip
    """lambda, r, M_bold, mu_bold and the three conditions of every agent."""
    speed = [fq(m + a.v_max) for m, a in zip(M, network.agents, strict=True)]
    zero = flint.fmpq(0)
    for i, (a, agent) in enumerate(zip(agents, network.agents, strict=True)):
        v, lm, name = fq(agent.v_max), fq(lam[i]), agent.name
        if not 0 < lm < 1:
            report.fail(name, "lambda", f"lambda = {float(lm):g} is not in (0, 1).")
            continue
        if fq(exact(a["r"], "r")) != lm * v * fq(dt):
            report.fail(name, "distance:r", f"r = {a['r']} differs from lambda v_max dt.")
        nbrs = [network.index(j) for j in agent.neighbors]
        mb2 = sum((speed[j] ** 2 for j in nbrs), zero)
        mub2 = sum((fq(mu.get((j, i), Fraction(0))) ** 2 for j in nbrs), zero)
        terms = Terms(fq(L1[i]), fq(L2[i]), lm, v, fq(dt), mb2, mub2)
        for field, true in (("M_bold", terms.mb), ("mu_bold", terms.mub)):
            if not close(a.get(field), true):
                report.fail(name, field, f"the stated {a.get(field)!r} is not {show(true)}.")
        stored = a.get("conditions", {})
        for c in CONDITIONS:
            check_condition(report, name, c, terms, fq(d[i]), stored.get(c.key, {}), margin)
