"""L_1 by block rows and L_2 by term sums: one search per neighbour, over the agent's and
that neighbour's sets (or their difference) alone.

D_{x_N} f_i = [A_1 ... A_K] with A_k = D_{x_k} f_i, and
||[A_1 ... A_K]||^2 = lambda_max(sum_k A_k A_k^T) <= sum_k ||A_k||^2. When every block A_k
depends on the own state, neighbour k's and the parameters only (every pairwise coupling,
and any f whose terms separate so; decided symbolically by
:meth:`certify.kernel.local_problem.LocalProblem.block_rows`), sup ||A_k|| is a supremum
over the 2n dimensions of (x_i, x_k) instead of the (K + 1) n of the whole neighbourhood,
and L_1 <= (sum_k sup ||A_k||^2)^(1/2). The bound is exact when the blocks' maximisers
align (diagonal couplings) and looser otherwise, so it is tried only where the joint search
stopped above its target, and kept only where it is the smaller: the certificate then states
``form: block_rows`` with each block's upper end and cover, and the joint search's lower end
and witness (a value attained by the whole quantity).

L_2 likewise: D_{x_i} f_i = sum_k P_k with P_k = J_0 / K + J_k, the terms of its entries that
read neighbour k (J_k) or none (J_0), so L_2 <= sum_k sup ||P_k||
(:meth:`~certify.kernel.local_problem.LocalProblem.term_sums`, ``form: term_sums``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from fractions import Fraction
from typing import Any

import numpy as np

from certify.bounds.batch import BoundsContext, ball_domain, bound_all, sqrt_down
from certify.bounds.bound import Bound
from certify.bounds.confirmation import CheckerConfirmation
from certify.bounds.polish import polish
from certify.bounds.search import SearchSettings, attained
from certify.cluster import Executor, tune_worker_memory
from certify.kernel.local_problem import LocalProblem, Quantity, group_agents
from certify.kernel.sets import Ball
from dynamics import Network

__all__ = ["part_bounds", "root_of_squares", "sum_above"]

#: The fewest boxes a part's search may use, however many neighbours share the budget.
PART_BOXES = 1000

#: Per quantity: the certificate's form, how the parts' upper ends combine.
FORMS = {Quantity.L1: "block_rows", Quantity.L2: "term_sums"}


def root_of_squares(values: list[float]) -> float:
    """A binary64 c with c^2 >= sum of the values' squares, exactly (the nearest above)."""
    total = sum((Fraction(v) ** 2 for v in values), Fraction(0))
    c = math.sqrt(float(total))
    while Fraction(c) ** 2 < total:
        c = math.nextafter(c, math.inf)
    return c


def sum_above(values: list[float]) -> float:
    """A binary64 c >= the exact sum of the values (the nearest above)."""
    total = sum((Fraction(v) for v in values), Fraction(0))
    c = float(total)
    while Fraction(c) < total:
        c = math.nextafter(c, math.inf)
    return c


def _combined(quantity: Quantity, uppers: list[float]) -> float:
    return root_of_squares(uppers) if quantity is Quantity.L1 else sum_above(uppers)


def parts_of(groups: list[LocalProblem], quantity: Quantity, k: int) -> list[LocalProblem]:
    """Neighbour k's part problems of ``groups``, in their order (those with a k-th part)."""
    out = []
    for group in groups:
        parts = group.block_rows() if quantity is Quantity.L1 else group.term_sums()
        if parts is not None and k < len(parts):
            out.append(parts[k])
    return out


class PartsContext(BoundsContext):
    """The context of neighbour k's part searches: it travels as (network, quantity, k) and
    derives its groups again wherever it is unpickled, in the same order; where it is made,
    from the run's own groups (``parents``), whose parts are derived once for every k."""

    def __init__(
        self, network: Network, quantity: Quantity, k: int,
        confirm: CheckerConfirmation | None = None, parents: list[LocalProblem] | None = None,
    ) -> None:  # fmt: skip
        super().__init__(network, None, confirm)
        self.quantity, self.k, self._parents = quantity, k, parents

    def __getstate__(self) -> dict[str, object]:
        return {"network": self.network, "quantity": self.quantity.value, "k": self.k}

    def __setstate__(self, state: dict[str, Any]) -> None:
        tune_worker_memory()
        self.__init__(state["network"], Quantity(state["quantity"]), state["k"])  # type: ignore[misc]

    @property
    def groups(self) -> list[LocalProblem]:
        """Neighbour k's part problems of every group of the network."""
        if self._groups is None:
            parents = self._parents if self._parents is not None else group_agents(self.network)
            self._groups = parts_of(parents, self.quantity, self.k)
        return self._groups


def _candidates(network: Network, i: int, whole: Bound, blocks: list[Bound], n: int) -> np.ndarray:
    """Points of the whole neighbourhood built from the joint witness and each part's: the
    part's own state and neighbour (or, in the difference, the neighbour at the joint
    witness's own state plus the part's d), the rest from the joint witness."""
    base = np.array(whole.witness, dtype=float)
    states = n * (1 + len(network.agents[i].neighbors))
    out = [base]
    for k, b in enumerate(blocks):
        if not b.witness:
            continue
        w = np.array(b.witness, dtype=float)
        point = base.copy()
        at = slice(n * (1 + k), n * (2 + k))
        if "~" in b.form:
            point[at] = base[:n] + w[:n]
            point[states:] = w[n:]
        else:
            point[:n], point[at], point[states:] = w[:n], w[n : 2 * n], w[2 * n :]
        out.append(point)
    return np.array(out)


def _lower_from_parts(
    context: BoundsContext, quantity: Quantity, balls: list[Ball], inflated: list[Ball],
    i: int, whole: Bound, blocks: list[Bound],
) -> tuple[float, tuple[float, ...]]:  # fmt: skip
    """The joint lower end, raised where a point built from the parts' witnesses (moved into
    the balls, then polished by gradient ascent) attains more: a value of the whole quantity
    at a point of the whole set, as the checker evaluates it."""
    if not whole.witness:
        return whole.lower, whole.witness
    (group,) = [g for g in context.groups if i in g.agents]
    network = context.network
    starts = _candidates(network, i, whole, blocks, network.n)
    rows = [i] * starts.shape[0]
    domain = ball_domain(network, group, balls, inflated, rows)
    with np.errstate(all="ignore"):
        _, moved = attained(group, quantity, domain, starts)
        centers = 0.5 * (domain.center_lo + domain.center_hi)
        _, _, p_lo, p_hi = domain.parameter_box()
        polished = polish(group, quantity, centers, domain.radius_lo, moved, (p_lo, p_hi))
        twice = ball_domain(network, group, balls, inflated, rows + rows)
        values, points = attained(group, quantity, twice, np.vstack([moved, polished]))
    best = int(np.argmax(values))
    if not math.isfinite(values[best]):
        return whole.lower, whole.witness
    found = float(sqrt_down(np.array([values[best]]))[0])
    if not found > whole.lower:
        return whole.lower, whole.witness
    witness = tuple(float(v) for v in points[best])
    confirmed = context.confirm.lower(i, quantity.value, witness, found)
    if not confirmed > whole.lower:
        return whole.lower, whole.witness
    return confirmed, witness


def part_bounds(
    context: BoundsContext, executor: Executor, quantity: Quantity, balls: list[Ball],
    inflated: list[Ball], settings: SearchSettings, joint: list[Bound],
    tick: Callable[[str], Callable[[int], None]],
) -> list[Bound]:  # fmt: skip
    """``joint`` (every agent's L_1 or L_2) with the bound by parts wherever it is the
    smaller (each part confirmed by the checker's replay of its cover), over the agents whose
    joint search stopped above tol."""
    network = context.network
    need = {i for i, b in enumerate(joint) if b.gap > settings.tol and math.isfinite(b.upper)}
    most = max((len(network.agents[i].neighbors) for i in need), default=0)
    # The parts of an agent share one joint search's budget, so that a bound by parts costs
    # at most about one more search of the quantity.
    share = replace(settings, max_boxes=max(PART_BOXES, settings.max_boxes // max(most, 1)))
    found: dict[int, list[Bound]] = {}
    for k in range(most):
        sub = PartsContext(network, quantity, k, context.confirm, context.groups)
        if not any(need.intersection(p.agents) for p in sub.groups):
            continue
        label = tick(f"{quantity.value} by parts, neighbour {k + 1}")
        kind = {i: p.cover_kind(quantity) for p in sub.groups for i in p.agents}
        for i, b in enumerate(
            bound_all(sub, executor, quantity, balls, inflated, share, label, True, need)
        ):
            if b is not None:  # each block keeps, as its form, the quantity its cover proves
                found.setdefault(i, []).append(replace(b, form=kind[i]))
    out = list(joint)
    for i, blocks in found.items():
        if len(blocks) != len(network.agents[i].neighbors):
            continue
        if not all(math.isfinite(b.upper) for b in blocks):
            continue
        upper, whole = _combined(quantity, [b.upper for b in blocks]), joint[i]
        if not upper < whole.upper:
            continue
        lower, witness = _lower_from_parts(context, quantity, balls, inflated, i, whole, blocks)
        whole = replace(whole, lower=lower, witness=witness)
        if upper <= whole.lower * (1 + settings.tol):
            stopped = "tol"
        else:  # the parts' combination is above the joint supremum, or a search ran out
            stopped = "budget" if any(b.stopped == "budget" for b in blocks) else "widened"
        out[i] = replace(
            whole, upper=upper, tree="", boxes=sum(b.boxes for b in blocks), stopped=stopped,
            form=FORMS[quantity], blocks=tuple(blocks),
        )  # fmt: skip
    return out
