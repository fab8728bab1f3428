"""Section 2: the growth-ball reach sets, replayed exactly, and their step rates claimed.

r_0 = eps + x0_radius with eps > 0 (the open ball of radius r_0 contains the closed ball of
initial states), r_{k+1} = r_k + (rate_k + v_max) h exactly; each rate bounds a norm (>= 0)
and is claimed over proof balls containing the step's sets, by its recorded cover
(sup |f_i| <= rate); M is at least every rate; R_i([0,T]) and the inflated set are the
balls these radii and (constant:ci) give, centred at X_0.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from certify.check.bounds import over_ranges
from certify.check.claims import Claim, Covers
from certify.check.reading import exact
from certify.check.report import CheckReport
from dynamics import Network

__all__ = ["check_reach"]


def check_reach(
    report: CheckReport,
    covers: Covers,
    cert: dict[str, Any],
    network: Network,
    agents: list[dict[str, Any]],
    M: list[Fraction],
) -> tuple[list[Fraction], list[Fraction]]:
    """The growth balls and their step rates (reach sets property 3 and (constant:ci))."""
    construction = cert.get("reach_construction", {})
    steps = int(construction.get("steps", 0))
    eps = exact(construction.get("epsilon"), "epsilon")
    h = network.T / steps if steps > 0 else Fraction(0)
    zero = [Fraction(0)] * len(agents)
    if steps < 1 or eps <= 0:
        report.fail("", "reach sets", "the growth-ball construction needs steps >= 1, eps > 0.")
        return zero, zero
    replayed = _replay_growth(report, network, agents, steps, eps, h, M)
    if replayed is None:
        return zero, zero
    radius_at, rates, proof, trees = replayed
    _claim_step_rates(report, covers, network, steps, rates, proof, trees)
    return _check_reach_radii(report, network, agents, radius_at, rates, M, h, steps)


#: Per agent and step: the growth balls' radii, the rates, the proof radii and the covers.
_Growth = tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[list[Any]]]


def _replay_growth(
    report: CheckReport, network: Network, agents: list[dict[str, Any]], steps: int,
    eps: Fraction, h: Fraction, M: list[Fraction],
) -> _Growth | None:  # fmt: skip
    """Every agent's growth balls replayed from its steps' rates: the radii, rates, proof
    radii and covers per step (None where the steps cannot be replayed)."""
    radius_at: list[list[Fraction]] = []
    rates: list[list[Fraction]] = []
    proof: list[list[Fraction]] = []
    trees: list[list[Any]] = []
    for k, (a, spec_agent) in enumerate(zip(agents, network.agents, strict=True)):
        rows = a.get("reach_steps", [])
        if len(rows) != steps:
            report.fail(
                spec_agent.name, "reach sets", f"{len(rows)} steps recorded, {steps} stated."
            )
            return None
        # The closed ball of initial states B(X_0; x0_radius) lies in the open growth ball.
        r = [eps + spec_agent.x0_radius]
        rr, pr, cv = [], [], []
        for s, row in enumerate(rows):
            if exact(row["radius_start"], "radius_start") != r[-1]:
                start = "eps + x0_radius" if s == 0 else "the end of the previous step"
                report.fail(
                    spec_agent.name,
                    "reach sets",
                    f"step {s} starts at r = {row['radius_start']}, not at {start} = {r[-1]}.",
                )
            rate = exact(row["rate"], "rate")
            if rate < 0:
                # A rate bounds |f_i|, a norm: a negative one would shrink the reach set.
                report.fail(
                    spec_agent.name,
                    f"reach step {s} rate",
                    f"the rate {float(rate):.17g} bounds the norm |f_i| and cannot be negative.",
                )
                return None
            r.append(r[-1] + (rate + spec_agent.v_max) * h)
            p = exact(row["proof_radius"], "proof_radius")
            if p < r[-1]:
                report.fail(
                    spec_agent.name,
                    "reach sets",
                    f"step {s}: the rate is proven over radius {float(p):g} < {float(r[-1]):g}.",
                )
            rr.append(rate)
            pr.append(p)
            cv.append(row.get("cover"))
        if M[k] < max(rr):
            report.fail(
                spec_agent.name,
                "M",
                f"M = {float(M[k]):.17g} is below a step rate {float(max(rr)):.17g} (eq. 3.6, the "
                "growth constant c_i).",
            )
        radius_at.append(r)
        rates.append(rr)
        proof.append(pr)
        trees.append(cv)
    return radius_at, rates, proof, trees


def _claim_step_rates(
    report: CheckReport, covers: Covers, network: Network, steps: int,
    rates: list[list[Fraction]], proof: list[list[Fraction]], trees: list[list[Any]],
) -> None:  # fmt: skip
    """Each step's rate claimed as a bound of |f_i| over the proof balls (proven with the
    other covers)."""
    # Each step's rate is a bound of |f_i| over the proof balls of i and its neighbours.
    for k, spec_agent in enumerate(network.agents):
        blocks = [k, *(network.index(j) for j in spec_agent.neighbors)]
        for s in range(steps):
            cover = trees[k][s]
            radii = tuple(proof[b][s] for b in blocks)
            label = f"reach step {s} rate"
            if cover is None:
                # f_i = 0 on a domain that needs no proof: |f_i| = 0 <= rate, as rate >= 0.
                if covers.programs.programs(k, "M").trivial:
                    continue
                report.fail(spec_agent.name, label, "no cover over the proof balls.")
                continue
            stated = tuple(exact(x, "domain_radii") for x in cover.get("domain_radii", []))
            if stated != radii:
                report.fail(spec_agent.name, label, "the cover is not over the proof balls.")
                continue
            if not over_ranges(report, spec_agent, network, cover, label):
                continue
            covers.add(
                k,
                "M",
                radii,
                str(cover.get("tree", "")),
                Claim(spec_agent.name, label, rates[k][s]),
            )


def _check_reach_radii(
    report: CheckReport, network: Network, agents: list[dict[str, Any]],
    radius_at: list[list[Fraction]], rates: list[list[Fraction]], M: list[Fraction],
    h: Fraction, steps: int,
) -> tuple[list[Fraction], list[Fraction]]:  # fmt: skip
    """R_i([0,T]) and the inflated ball: their centres X_0 and radii as the growth balls and
    (eq. 3.6) give them."""
    T, tau = network.T, network.tau
    radii_R, radii_inf = [], []
    for k, (a, spec_agent) in enumerate(zip(agents, network.agents, strict=True)):
        r_T = radius_at[k][-1]
        j = min(int((T - tau) / h), steps - 1)
        r_before = radius_at[k][j] + (rates[k][j] + spec_agent.v_max) * (T - tau - j * h)
        inflated = r_before + (M[k] + spec_agent.v_max) * tau
        stored_R = exact(a["reach"]["R"]["radius"], "reach.R.radius")
        stored_inf = exact(a["reach"]["inflated"]["radius"], "reach.inflated.radius")
        centre = [exact(c, "center") for c in a["reach"]["R"]["center"]]
        if centre != list(spec_agent.x0):
            report.fail(
                spec_agent.name, "reach R([0,T])", "its centre differs from the agent's X_0."
            )
        centre_inf = [exact(c, "center") for c in a["reach"]["inflated"]["center"]]
        if centre_inf != list(spec_agent.x0):
            report.fail(
                spec_agent.name, "reach inflated", "its centre differs from the agent's X_0."
            )
        if stored_R != r_T:
            report.fail(
                spec_agent.name,
                "reach R([0,T])",
                f"radius {float(stored_R):.17g} but the growth balls give {float(r_T):.17g}.",
            )
        if stored_inf != inflated:
            report.fail(
                spec_agent.name,
                "reach inflated",
                f"radius {float(stored_inf):.17g} but (eq. 3.6, the growth constant c_i) gives "
                f"{float(inflated):.17g}.",
            )
        radii_R.append(r_T)
        radii_inf.append(inflated)
    return radii_R, radii_inf
