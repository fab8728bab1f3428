"""Section 3: the bounds M, L_1, L_2 of every agent.

Each end is >= 0 (M bounds |f_i|, L_1 and L_2 operator norms), lower <= upper, the stated gap
is upper / lower - 1, a search said to stop at tol did; the upper end is claimed over every
box of its recorded cover, whose domain must contain the sets (R_i([0,T]) for the
neighbours, and for the agent itself its inflated set for L_1, L_2) and whose parameter box
must be the spec's; the lower end is attained at its witness, a point of the set (its
parameters in P) where phi >= lower^2 in arb.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from certify.check.claims import Claim, Covers
from certify.check.quantities import AgentPrograms
from certify.check.reading import ball, close, exact
from certify.check.report import CheckReport
from certify.check.witness import attained_phi
from dynamics import Agent, Network

__all__ = ["check_bounds", "over_ranges"]


def check_bounds(
    report: CheckReport,
    covers: Covers,
    network: Network,
    agents: list[dict[str, Any]],
    radii_R: list[Fraction],
    radii_inf: list[Fraction],
    tol: Fraction,
) -> None:
    """Every agent's M, L_1 and L_2 (their covers are claimed in ``covers``)."""
    for k, a in enumerate(agents):
        for label in ("M", "L1", "L2"):
            _check_bound(report, covers, network, k, label, a[label], radii_R, radii_inf, tol)


def _check_bound(
    report: CheckReport, covers: Covers, network: Network, k: int, label: str,
    b: dict[str, Any], radii_R: list[Fraction], radii_inf: list[Fraction], tol: Fraction,
) -> None:  # fmt: skip
    """One bound: its ends, gap and stop, the claim of its cover(s), its witness."""
    agent = network.agents[k]
    upper = exact(b["upper"], f"{label}.upper")
    lower = exact(b["lower"], f"{label}.lower")
    if upper < 0 or lower < 0:
        # M bounds |f_i|, L_1 and L_2 bound operator norms: each end is >= 0.
        report.fail(
            agent.name,
            label,
            f"the bounds [{float(lower):.17g}, {float(upper):.17g}] of a norm are not >= 0.",
        )
        return
    if lower > upper:
        report.fail(agent.name, label, f"lower {float(lower):g} exceeds upper {float(upper):g}.")
    _check_gap(report, agent.name, label, b.get("gap"), lower, upper)
    if b.get("stopped") == "tol" and upper > lower * (1 + tol):
        report.fail(
            agent.name,
            label,
            f"it claims to have stopped at tol {float(tol):g}, but upper / lower - 1 = "
            f"{float(upper / lower - 1) if lower > 0 else float('inf'):.6g}.",
        )
    if covers.programs.programs(k, label).trivial:
        return  # phi = 0 everywhere: every upper end >= 0 is proven
    blocks = [k, *(network.index(j) for j in agent.neighbors)]
    needed = [
        radii_inf[k] if (label != "M" and n == 0) else radii_R[bk] for n, bk in enumerate(blocks)
    ]
    form = b.get("form", "joint")
    if form != "joint":
        if _PARTS.get(label) != form:
            report.fail(agent.name, label, f"{label} has no form {form!r}.")
            return
        if not _claim_parts(report, covers, network, k, label, b, upper, needed):
            return
    elif not _claim_cover(report, covers, network, k, label, b.get("cover") or {}, upper, needed):
        return
    centers = [list(network.agents[bk].x0) for bk in blocks]
    _check_witness(report, covers.programs, k, label, lower, b.get("witness", []), centers, needed)


def _claim_cover(
    report: CheckReport, covers: Covers, network: Network, k: int, kind: str,
    cover: dict[str, Any], claim: Fraction, needed: list[Fraction], label: str = "",
) -> bool:  # fmt: skip
    """Claim ``cover`` proves sqrt(phi) <= ``claim`` for agent k's ``kind``, once its domain
    contains the balls of radii ``needed`` and it is over the spec's parameter box."""
    agent = network.agents[k]
    label = label or kind
    radii = tuple(exact(x, "domain_radii") for x in cover.get("domain_radii", []))
    if len(radii) != len(needed) or any(r < nd for r, nd in zip(radii, needed, strict=True)):
        report.fail(agent.name, label, "the cover's domain does not contain the sets.")
        return False
    if not over_ranges(report, agent, network, cover, label):
        return False
    tree = str(cover.get("tree", ""))
    covers.add(k, kind, radii, tree, Claim(agent.name, f"{label} upper", claim))
    return True


#: Why a stated part is not one (over the two states; over their difference).
_NOT_A_PART = {
    False: "depends on another neighbour's state: it has no bound over two sets",
    True: "does not depend on the two states through x_j - x_i alone: it has no bound over "
    "their difference",
}

#: The forms by parts: L_1 by block rows, L_2 by term sums.
_PARTS = {"L1": "block_rows", "L2": "term_sums"}


def _claim_parts(
    report: CheckReport, covers: Covers, network: Network, k: int, label: str,
    b: dict[str, Any], upper: Fraction, needed: list[Fraction],
) -> bool:  # fmt: skip
    """L_1 by block rows or L_2 by term sums: one part per neighbour, in order, each a part
    that depends on the agent's and that neighbour's states alone (decided on the checker's
    own derivative and split, :meth:`~certify.check.quantities.AgentPrograms.part`), each
    claimed over those two sets (or over the ball of their difference, when it depends on
    x_j - x_i alone); and upper^2 >= the sum of their squares for L_1
    (||[A_1 ... A_K]||^2 <= sum_k ||A_k||^2), upper >= their sum for L_2 (the triangle
    inequality over D_{x_i} f_i = sum_k P_k)."""
    agent = network.agents[k]
    rows = b.get("blocks", [])
    if [r.get("neighbor") for r in rows] != list(agent.neighbors):
        report.fail(agent.name, label, "the parts are not one per neighbour, in order.")
        return False
    uppers = []
    for m, (row, j) in enumerate(zip(rows, agent.neighbors, strict=True)):
        u = exact(row["upper"], f"{label}.blocks[{m}].upper")
        if u < 0:
            report.fail(agent.name, label, f"the part of {j} bounds a norm: {float(u):g} < 0.")
            return False
        uppers.append(u)
        difference = row.get("variables") == "difference"
        for over in (False, True) if difference else (False,):  # separate, then d
            if covers.programs.part(k, label, m, over) is None:
                report.fail(agent.name, label, f"the part of {j} {_NOT_A_PART[over]}.")
                return False
        own, other = needed[0], needed[1 + m]
        mark, radii = ("~", [own + other]) if difference else ("#", [own, other])
        _claim_cover(report, covers, network, k, f"{label}{mark}{m}", row["cover"], u, radii,
                     f"{label} part {j}")  # fmt: skip
    enough = upper * upper >= sum(u * u for u in uppers) if label == "L1" else upper >= sum(uppers)
    if not enough:
        rule = "the root of the sum of its parts' squares" if label == "L1" else "its parts' sum"
        report.fail(agent.name, label, f"the upper end {float(upper):.17g} is below {rule}.")
    return True


def over_ranges(
    report: CheckReport, agent: Agent, network: Network, cover: dict[str, Any], label: str
) -> bool:
    """Whether the cover states exactly the spec's ranges of the agent's parameters.

    The checker proves every cover over the spec's parameter box whatever the cover states;
    a cover recorded over another box means the certificate was changed after it was made.
    """
    stated = cover.get("domain_parameters", {})
    expected = {p: network.ranges[p] for p in agent.parameter_names}
    ok = isinstance(stated, dict) and list(stated) == list(expected)
    if ok:
        for p, (lo, hi) in expected.items():
            pair = stated[p]
            if not (
                isinstance(pair, list)
                and len(pair) == 2
                and exact(pair[0], "domain_parameters") == lo
                and exact(pair[1], "domain_parameters") == hi
            ):
                ok = False
    if not ok:
        shown = {p: [float(lo), float(hi)] for p, (lo, hi) in expected.items()}
        report.fail(
            agent.name,
            label,
            f"the cover is over the parameter box {stated!r}, not the spec's ranges {shown}.",
        )
    return ok


def _check_gap(
    report: CheckReport, agent: str, label: str, gap: object, lower: Fraction, upper: Fraction
) -> None:
    """The stated gap is upper / lower - 1 (0 when both are equal, none when lower <= 0)."""
    if upper == lower:
        true: Fraction | None = Fraction(0)
    elif lower <= 0:
        true = None
    else:
        true = upper / lower - 1
    if true is None:
        ok = gap is None
    else:
        ok = close(gap, ball(true)) or (
            isinstance(gap, int | float) and abs(Fraction(gap) - true) <= Fraction(1, 10**15)
        )
    if not ok:
        shown = "none" if true is None else f"{float(true):.17g}"
        report.fail(agent, label, f"the stated gap {gap!r} is not upper / lower - 1 = {shown}.")


def _check_witness(
    report: CheckReport,
    programs: AgentPrograms,
    k: int,
    label: str,
    lower: Fraction,
    witness: list[float],
    centers: list[list[Fraction]],
    radii: list[Fraction],
) -> None:
    """The lower end is attained: the witness lies in the set and phi there >= lower^2."""
    network = programs.network
    n = network.n
    agent = network.agents[k].name
    if lower <= 0:
        return
    box = programs.parameter_box(k)
    if len(witness) != n * len(centers) + len(box):
        report.fail(agent, label, "the lower bound has no witness point.")
        return
    point = [exact(w, f"{label}.witness") for w in witness]
    for b, (c, r) in enumerate(zip(centers, radii, strict=True)):
        if sum((point[b * n + j] - c[j]) ** 2 for j in range(n)) > r * r:
            report.fail(agent, label, "the witness of the lower bound lies outside the set.")
            return
    for p, (p_lo, p_hi) in zip(point[n * len(centers) :], box, strict=True):
        if not p_lo <= p <= p_hi:
            report.fail(
                agent, label, "the witness of the lower bound has a parameter outside its range."
            )
            return
    phi = attained_phi(network, k, label, point, programs)
    if phi is None:
        report.fail(agent, label, "the quantity is undefined at the witness.")
        return
    if not phi >= ball(lower) * ball(lower):
        report.fail(
            agent, label, f"the lower bound {float(lower):.17g} is not attained at its witness."
        )
