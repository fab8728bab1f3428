"""Rigorous bounds M(i), L_1(i), L_2(i) with attained lower values, and their reach sets.

Each bound is reported as an interval [lower, upper]: ``upper`` from the branch and bound of
:mod:`certify.bounds.search` (outward-rounded interval arithmetic over a recorded cover),
``lower`` the rigorously enclosed value at an actual point of the set (the witness).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from certify.bounds.affine import (
    AffineNetwork,
    affine_network,
    affine_reach_sets,
    lipschitz_bounds,
)
from certify.bounds.batch import (
    AGENT_BATCH,
    BoundsContext,
    ball_domain,
    bound_all,
    confirm_task,
    confirmed,
    every,
    sqrt_down,
    with_status,
)
from certify.bounds.bound import Bound
from certify.bounds.confirmation import CheckerConfirmation, CoverClaim
from certify.bounds.domain_failure import is_domain_fault, undefined_message
from certify.bounds.parts import part_bounds
from certify.bounds.reach import ReachSets, SubsetBound, construct_reach_sets
from certify.bounds.search import SearchSettings, attained
from certify.bounds.sharing import SearchMemory
from certify.cluster import Executor, InProcess
from certify.errors import NotCertifiableError
from certify.kernel.local_problem import LocalProblem, Quantity, group_agents
from certify.kernel.sets import Ball
from certify.numbers import binary64_above
from dynamics import Network

#: A reach step's rate is taken this factor above the bound its search found (rounded up),
#: so that the checker's confirmation proves it as claimed: its enclosures of the cover's
#: boxes differ from the search's by roundings (by an ulp or so, and differently for a
#: translated neighbourhood), which would otherwise raise the rate by an ulp here and there,
#: make congruent agents' rates differ and their later searches no longer shared.
RATE_SLACK = 1 + 2.0**-40

#: The last reach step's search runs to this fraction of tol: M's stated gap adds to the
#: search's the change of |f_i| between the balls a round is proven over and the sets it
#: builds (about 0.05-0.1 tol), so at 0.7 tol one round usually states M within tol and
#: within 0.8 tol at the median; at 0.8 tol more networks needed a second, costlier round.
POLISH_TOL = 0.7

#: A warm start's guesses are the previous horizon's rates raised by this fraction: its
#: balls moved by about their radius, and a guess a little above a rate is a post-fixed point
#: that one tight round lowers onto the new sets.
WARM_RAISE = Fraction(1, 8)

__all__ = [
    "AgentBounds",
    "Bound",
    "BoundSettings",
    "BoundsResult",
    "bounds_to_json",
    "compute_bounds",
]


@dataclass(frozen=True)
class BoundSettings:
    """Settings of a bounds run.

    Attributes
    ----------
    tol
        Target relative gap: stop when upper / lower <= 1 + tol.
    max_boxes
        Branch-and-bound budget per agent and quantity.
    steps
        Steps of [0, T] for the reach sets; ``None`` chooses them: the steps double while
        the reach sets still shrink (:func:`certify.bounds.reach.choose_steps`).
    deadline
        Seconds the searches may take from the start of the run: when they are up, no box
        is split any more (each bound keeps the rigorous upper end it has, and says it
        stopped at the deadline) and the choice of steps tries no finer count.
    steps_hint
        With ``steps`` None, the count to try first (a warm start: an earlier horizon's
        choice); the choice runs only when it gives no enclosure.
    congruent
        Agents whose neighbourhoods are congruent (:mod:`certify.bounds.sharing`) share one
        search per bound; False searches every agent on its own.
    """

    tol: float = 0.01
    max_boxes: int = 20_000
    steps: int | None = None
    deadline: float | None = None
    steps_hint: int | None = None
    congruent: bool = True


@dataclass(frozen=True)
class AgentBounds:
    """The three bounds of one agent and the sets they are taken over."""

    name: str
    M: Bound
    L1: Bound
    L2: Bound
    reach: Ball
    inflated: Ball


@dataclass(frozen=True)
class BoundsResult:
    """Everything a bounds run produced."""

    network: Network
    agents: tuple[AgentBounds, ...]
    reach: ReachSets
    settings: BoundSettings
    seconds: float
    stats: dict[str, float] = field(default_factory=dict)
    #: The checker's confirmation the covers went through, with what it proved (in this
    #: process; covers confirmed on other workers are not recorded in it).
    confirmation: CheckerConfirmation | None = None
    #: Whether the searches ran into ``settings.deadline`` (some bound is then looser).
    deadline_hit: bool = False


def compute_bounds(
    network: Network,
    settings: BoundSettings | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    executor: Executor | None = None,
    memory: SearchMemory | None = None,
) -> BoundsResult:
    """Reach sets and rigorous bounds M(i), L_1(i), L_2(i) for every agent.

    M(i) bounds |f_i| over R_i([0,T]) x prod_j R_j([0,T]) (dynamics:bound); L_1(i), L_2(i)
    bound the spectral norms of D_{x_N} f_i and D_{x_i} f_i over
    R_i^{c_i(tau)}([0,T-tau]) x prod_j R_j([0,T]) (dynamics:bound1), (dynamics:bound2).

    Raises
    ------
    NotCertifiableError
        When no reach-set enclosure exists or a bound is infinite; the message names the
        agent and the subexpression and says what would help.

    The searches of every round of the reach sets' fixed point and of L_1 and L_2 run as
    tasks of ``executor`` (default: in this process), one per batch of agents. With
    ``settings.congruent``, agents with congruent neighbourhoods share one search
    (:mod:`certify.bounds.sharing`), and so do the searches found again in ``memory``
    (an earlier run's, for example the previous online horizon's; it then holds this run's).
    """
    settings = settings or BoundSettings()
    start, start_cpu = time.perf_counter(), time.process_time()
    groups = group_agents(network)
    until = None if settings.deadline is None else time.time() + settings.deadline
    if settings.congruent:
        memory = memory if memory is not None else SearchMemory()
        memory.begin()
    else:
        memory = None
    confirm = CheckerConfirmation(network)
    searches = _Searches(
        BoundsContext(network, groups, confirm, memory), executor or InProcess(), progress
    )
    model = affine_network(network, groups)
    reach = _reach(network, settings, until, searches, model, memory, groups)
    t_reach = time.perf_counter() - start
    cpu_reach = time.process_time() - start_cpu
    total = len(network)
    balls = [reach.over(i, network.T) for i in range(total)]
    m_bounds = _m_bounds(network, groups, reach, balls, confirm)
    _check_finite(network, "M", m_bounds)
    m_bounds = [with_status(b, settings.tol, settings.max_boxes, until) for b in m_bounds]
    inflated = [reach.inflated(i, network.tau, Fraction(m_bounds[i].upper)) for i in range(total)]
    fine = SearchSettings(tol=settings.tol, max_boxes=settings.max_boxes, deadline=until)
    l1, l2 = _lipschitz(network, model, searches, confirm, balls, inflated, fine)
    _check_finite(network, "L_1", l1)
    _check_finite(network, "L_2", l2)
    l1 = [with_status(b, settings.tol, settings.max_boxes, until) for b in l1]
    l2 = [with_status(b, settings.tol, settings.max_boxes, until) for b in l2]
    agents = tuple(
        AgentBounds(a.name, m_bounds[i], l1[i], l2[i], balls[i], inflated[i])
        for i, a in enumerate(network.agents)
    )
    seconds = time.perf_counter() - start
    stats = {
        "reach_seconds": t_reach,
        "reach_cpu_seconds": cpu_reach,
        "boxes": float(sum(b.boxes for ag in agents for b in (ag.M, ag.L1, ag.L2))),
        "steps": float(reach.steps),
        "shared_searches": float(memory.hits if memory is not None else 0),
    }
    # A closed form has no search to cut short: its bounds are exact at any deadline.
    hit = until is not None and model is None and time.time() >= until
    return BoundsResult(network, agents, reach, settings, seconds, stats, confirm, hit)


class _Searches:
    """The run's searches of M over balls, and the confirmation of their covers, on the
    executor, with progress per label."""

    def __init__(
        self,
        context: BoundsContext,
        executor: Executor,
        progress: Callable[[str, int, int], None] | None,
    ) -> None:
        self.context, self.executor, self.progress = context, executor, progress
        self.centers = [a.x0 for a in context.network.agents]
        self.total = len(context.network)

    def tick(self, label: str) -> Callable[[int], None]:
        done = [0]
        if self.progress:
            self.progress(label, 0, self.total)  # each search starts at 0, not at 100%

        def step(k: int) -> None:
            done[0] += k
            if self.progress:
                self.progress(label, done[0], self.total)

        return step

    def m_over(
        self,
        radii: list[Fraction],
        search: SearchSettings,
        label: str | None = None,
        agents: list[int] | None = None,
    ) -> tuple[np.ndarray, list[str | None], list[Any]]:
        """Every (or ``agents``') step rate over balls of ``radii``: the rates, the faults,
        the bounds."""
        balls = [Ball(c, r) for c, r in zip(self.centers, radii, strict=True)]
        found = bound_all(
            self.context,
            self.executor,
            Quantity.M,
            balls,
            None,
            search,
            self.tick(label) if label else None,
            only=None if agents is None else set(agents),
        )
        bounds = every(found) if agents is None else found
        upper = np.array([math.inf if b is None else b.upper for b in bounds])
        rates = np.nextafter(upper * RATE_SLACK, np.inf)
        return rates, [None if b is None else b.fault for b in bounds], list(bounds)

    def confirm_rates(
        self, agents: list[int], proofs: list[Any], rates: list[Fraction]
    ) -> list[tuple[float, Any]]:
        """The rates' covers confirmed by the checker's arithmetic: (upper, bound) each."""
        claims = [
            CoverClaim(i, "M", p.radii, p.tree, float(binary64_above(r)))
            for i, p, r in zip(agents, proofs, rates, strict=True)
        ]
        batches = [claims[k : k + AGENT_BATCH] for k in range(0, len(claims), AGENT_BATCH)]
        step = self.tick("M: confirming covers")
        confirmed = [
            c
            for part in self.executor.map(
                confirm_task, self.context, batches, [len(b) for b in batches], step
            )
            for c in part
        ]
        return [
            (c.upper, Bound(p.lower, c.upper, p.witness, p.boxes, c.tree, p.fault, p.radii))
            for p, c in zip(proofs, confirmed, strict=True)
        ]


def _reach(
    network: Network,
    settings: BoundSettings,
    until: float | None,
    searches: _Searches,
    model: AffineNetwork | None,
    memory: SearchMemory | None,
    groups: list[LocalProblem],
) -> ReachSets:
    """The reach sets: in closed form where f is affine, else by the growth balls' fixed
    point with the searches at the precisions below."""
    coarse = SearchSettings(tol=0.05, max_boxes=min(settings.max_boxes, 1000), deadline=until)
    # Each step's rate is searched to 2 tol over the balls of the coarse post-fixed point:
    # a rate 1% looser moves a radius by 1% of M h, which changes the sets (and the states)
    # far less than the cover's size changes the cost of confirming it.
    step = SearchSettings(tol=2 * settings.tol, max_boxes=settings.max_boxes, deadline=until)
    # M(i) is the largest step rate, proven over balls containing the final sets, and its
    # lower end is attained inside them: the last step is searched tighter, over balls
    # brought onto the final sets, so that M's stated gap stays within tol.
    final = SearchSettings(
        tol=POLISH_TOL * settings.tol, max_boxes=settings.max_boxes, deadline=until
    )
    warm = None
    if memory is not None and settings.steps_hint is not None:
        warm = memory.rate_guesses(network.names, settings.steps_hint, WARM_RAISE)
    progress = searches.progress

    def announce(s: int) -> None:
        if progress:
            progress(f"reach sets: trying {s} step(s)", 0, 0)

    reach = None
    if model is not None:
        reach = affine_reach_sets(
            network, model, searches.confirm_rates, settings.steps, announce,
            settings.steps_hint,
        )  # fmt: skip
    try:
        reach = reach or construct_reach_sets(
            network,
            lambda radii: searches.m_over(radii, coarse),
            settings.steps,
            refine=SubsetBound(
                lambda radii, agents: searches.m_over(radii, step, "M (reach steps)", agents)
            ),
            close=0.05,
            polish=lambda radii: searches.m_over(radii, final, "M (last step, polished)"),
            settle=settings.tol / 10,
            confirm=searches.confirm_rates,
            announce=announce,
            until=until,
            hint=settings.steps_hint,
            settled=_SettledM(network, groups, settings.tol, final.max_boxes),
            warm=warm,
        )
    except NotCertifiableError as exc:
        if "no reach-set enclosure" in str(exc) and settings.max_boxes < 1000:
            # With a small budget the speed bounds are loose, so the balls grow faster.
            raise NotCertifiableError(
                f"{str(exc).rstrip('.')}; the bounds were searched with at most "
                f"{settings.max_boxes} boxes, and a larger --max-boxes may help."
            ) from None
        raise
    if memory is not None:
        memory.remember_rates(network.names, reach.rates, reach.guesses)
    return reach


def _lipschitz(
    network: Network,
    model: AffineNetwork | None,
    searches: _Searches,
    confirm: CheckerConfirmation,
    balls: list[Ball],
    inflated: list[Ball],
    fine: SearchSettings,
) -> tuple[list[Bound], list[Bound]]:
    """L_1 and L_2 of every agent: in closed form where f is affine, else searched."""
    if model is not None:
        own = [b.radius for b in inflated]
        closed = lipschitz_bounds(network, model, own, [b.radius for b in balls])
        rows = list(range(len(network)))
        return (
            confirmed(confirm, Quantity.L1.value, rows, closed[0]),
            confirmed(confirm, Quantity.L2.value, rows, closed[1]),
        )
    context, executor, tick = searches.context, searches.executor, searches.tick
    l1 = every(bound_all(context, executor, Quantity.L1, balls, inflated, fine, tick("L1"), True))
    l1 = part_bounds(context, executor, Quantity.L1, balls, inflated, fine, l1, tick)
    l2 = every(bound_all(context, executor, Quantity.L2, balls, inflated, fine, tick("L2"), True))
    l2 = part_bounds(context, executor, Quantity.L2, balls, inflated, fine, l2, tick)
    return l1, l2


def _m_bounds(
    network: Network,
    groups: list[LocalProblem],
    reach: ReachSets,
    balls: list[Ball],
    confirm: CheckerConfirmation,
) -> list[Bound]:
    """M(i) = the largest verified step rate (constant:ci), proven by the last step's cover.

    The last step's cover bounds |f_i| over balls containing R_i([0,T]) and the neighbours'
    R_j([0,T]) (dynamics:bound); the lower end is re-attained inside the final sets.
    """
    out: list[Bound | None] = [None] * len(network)
    for group in groups:
        rows = group.agents
        proofs = [reach.proofs[i][-1] for i in rows]
        upper = [float(max(reach.rates[i])) for i in rows]
        if group.is_trivial(Quantity.M) or any(p is None for p in proofs):
            for i, u in zip(rows, upper, strict=True):
                out[i] = Bound(0.0, u, (), 0, "", None, ())
            continue
        domain = ball_domain(network, group, balls, None)
        points = np.array([p.witness for p in proofs], dtype=float)
        values, moved = attained(group, Quantity.M, domain, points)
        lower = sqrt_down(np.maximum(values, 0.0))
        for row, i in enumerate(rows):
            p = proofs[row]
            low = confirm.lower(i, "M", tuple(float(v) for v in moved[row]), float(lower[row]))
            out[i] = Bound(
                float(min(low, upper[row])),
                upper[row],
                tuple(float(v) for v in moved[row]),
                p.boxes,
                p.tree,
                p.fault,
                p.radii,
            )
    return [b for b in out if b is not None]


@dataclass(frozen=True)
class _SettledM:
    """Whether the last reach step's bounds are M's bounds within tol as they stand (see
    :class:`certify.bounds.reach.Settled`): each upper end against the value attained at
    its witness moved into the sets the step builds, as :func:`_m_bounds` states M."""

    network: Network
    groups: list[LocalProblem]
    tol: float
    max_boxes: int

    #: A bound counts as within tol only this far inside it: the checker's lower end at
    #: the moved witness may differ from this enclosure's by roundings.
    MARGIN = 1e-6

    def reached(self, proof: Any) -> bool:
        return isinstance(proof, Bound) and proof.boxes < self.max_boxes

    def __call__(self, final_radii: list[Fraction], proofs: list[Any]) -> bool:
        balls = [Ball(a.x0, r) for a, r in zip(self.network.agents, final_radii, strict=True)]
        limit = (1 + self.tol) * (1 - self.MARGIN)
        for group in self.groups:
            rows = [i for i in group.agents if self.reached(proofs[i]) and proofs[i].witness]
            if group.is_trivial(Quantity.M) or not rows:
                continue
            domain = ball_domain(self.network, group, balls, None, rows)
            points = np.array([proofs[i].witness for i in rows], dtype=float)
            values, _ = attained(group, Quantity.M, domain, points)
            lower = sqrt_down(np.maximum(values, 0.0))
            for i, low in zip(rows, lower, strict=True):
                if not proofs[i].upper <= float(low) * limit:
                    return False
        return True


def _check_finite(network: Network, label: str, bounds: list[Bound]) -> None:
    for index, (agent, b) in enumerate(zip(network.agents, bounds, strict=True)):
        if not math.isfinite(b.upper) and is_domain_fault(b.fault):
            where = "its reach set" if label == "M" else f"the set {label} is taken over"
            raise NotCertifiableError(
                undefined_message(network, index, b.radii, str(b.fault), where)
            )
        if not math.isfinite(b.upper):
            raise NotCertifiableError(
                f"Agent {agent.name!r}: {label} is unbounded on its reach set because "
                f"{b.fault or 'a subexpression'} is singular there; shorten the horizon T or "
                "lower v_max so that the reach sets avoid the singularity."
            )


def _bound_json(b: Bound) -> dict[str, object]:
    gap = b.gap
    return {
        "lower": b.lower,
        "upper": b.upper,
        "gap": gap if math.isfinite(gap) else None,
        "witness": list(b.witness),
        "domain_radii": [str(r) for r in b.radii],
        "boxes": b.boxes,
        "stopped": b.stopped,
        "tree": b.tree,
        "form": b.form,
        "blocks": [
            {"upper": r.upper, "domain_radii": [str(x) for x in r.radii], "tree": r.tree}
            for r in b.blocks
        ],
    }


def bounds_to_json(result: BoundsResult) -> dict[str, object]:
    """The bounds run as JSON data: per agent the sets, each bound and its cover.

    Floats are binary64 values spelled exactly by JSON numbers; exact set data are ints or
    strings read by :class:`fractions.Fraction`. ``tree`` encodes the bisection tree of the
    cover in preorder (``L`` leaf, ``P`` pruned, ``<d>.`` a split of variable d at the
    midpoint of the box, left half first), starting from the bounding box of the balls.
    """
    reach = result.reach
    return {
        "format": "certify-bounds/1",
        "network": result.network.name,
        "tol": result.settings.tol,
        "max_boxes": result.settings.max_boxes,
        **(
            {"deadline_s": result.settings.deadline, "deadline_hit": result.deadline_hit}
            if result.settings.deadline is not None
            else {}
        ),
        "reach": {
            "construction": "growth-balls",
            "steps": reach.steps,
            "steps_choice": reach.choice,
            "epsilon": str(reach.epsilon),
        },
        "seconds": round(result.seconds, 3),
        "agents": [
            {
                "name": a.name,
                "reach": a.reach.to_json(),
                "inflated": a.inflated.to_json(),
                "step_rates": [str(m) for m in reach.rates[i]],
                "step_proof_radii": [str(r) for r in reach.proof_radii[i]],
                "M": _bound_json(a.M),
                "L1": _bound_json(a.L1),
                "L2": _bound_json(a.L2),
            }
            for i, a in enumerate(result.agents)
        ],
    }
