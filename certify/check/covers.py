"""Replay of recorded covers: every leaf box proven, every pruned box shown to miss the set.

The trees are read by :mod:`certify.check.cover_trees`. :func:`prove_covers` verifies many
covers at once. Covers of agents with the same canonical f_i and quantity are batched: their
leaves are enclosed together, cheapest form first (:data:`certify.check.enclosures.FORMS`),
and only the leaves a form did not prove are passed to the next. A cover proves a claim c
when every leaf has a form with phi <= c^2 (or, failing that, when each of the leaf's 8 parts
has: the checker may bisect a leaf for its own proof). For a claim that is not proven, the
outcome carries the largest phi upper bound over the leaves no form proved (each leaf taking
its best form) and those leaves, so that a producer can state the claim the cover does prove.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import flint
import numpy as np

from certify.check.congruence import congruence_key, neighbourhood_shape
from certify.check.cover_trees import (
    MalformedCoverError,
    enclosure,
    leaves_of,
    misses,
    root_box,
    square_below,
)
from certify.check.enclosures import FORMS, BoxBatch, domain_holds, form_upper
from certify.check.parts import cover_centers
from certify.check.quantities import AgentPrograms, QuantityPrograms
from dynamics import Network

__all__ = ["CoverOutcome", "CoverTask", "prove_covers"]

#: Leaves enclosed per vectorised evaluation (bounds the memory of one batch).
CHUNK = 4096

#: A leaf no form proves whole is bisected this many times (into 8 parts) and proven in parts.
PARTS_DEPTH = 3


@dataclass(frozen=True)
class CoverTask:
    """One cover to verify: agent ``agent``'s quantity ``kind`` over balls of ``radii``.

    ``radii`` has one radius per block (the agent, then its neighbours in order), the balls
    centred at their initial states; ``claim`` is the stated upper bound of sqrt(phi).
    ``only`` restricts the enclosures to the leaves at these positions (a producer that
    proved the other leaves before and changed only these); the checker never sets it.
    """

    agent: int
    kind: str
    radii: tuple[Fraction, ...]
    tree: str
    claim: Fraction
    only: frozenset[int] | None = None


@dataclass
class CoverOutcome:
    """The verdict on one cover.

    ``worst`` is the largest phi upper bound among leaves that no form proved below
    claim^2 (None when every leaf is proven); ``problem`` explains a cover that cannot
    prove any claim (malformed, a pruned box that meets the set, a leaf with no finite
    enclosure), and ``bad_leaves`` lists those boxes by their position among the tree's
    leaves (``L`` and ``P`` in preorder); ``unproven`` lists the leaves no form proved, by
    position, with their best phi upper bound.
    """

    boxes: int = 0
    worst: flint.arb | None = None
    problem: str | None = None
    bad_leaves: list[int] = field(default_factory=list)
    unproven: list[tuple[int, flint.arb]] = field(default_factory=list)
    #: Proven by the replay of a congruent neighbourhood's identical cover for a claim at
    #: most this one (:mod:`certify.check.congruence`), not by a replay of its own.
    shared: bool = False

    @property
    def ok(self) -> bool:
        """Whether the cover proves its claim."""
        return self.problem is None and self.worst is None


@dataclass
class _Leaves:
    task: int
    rows: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    #: binary64 ends around the exact centres (per variable) and radii (per block).
    centers: tuple[np.ndarray, np.ndarray]
    radii: tuple[np.ndarray, np.ndarray]


def _ends(values: Sequence[Fraction]) -> tuple[np.ndarray, np.ndarray]:
    pairs = [enclosure(v) for v in values]
    return (
        np.array([p[0] for p in pairs], dtype=float),
        np.array([p[1] for p in pairs], dtype=float),
    )


def prove_covers(
    network: Network, tasks: Sequence[CoverTask], programs: AgentPrograms | None = None
) -> list[CoverOutcome]:
    """Verify every task's cover; one outcome per task, in order.

    Runs at arb precision 96 bits whatever the caller's, so the outcome of every comparison
    is the same wherever it is computed.
    """
    saved = flint.ctx.prec
    flint.ctx.prec = 96
    try:
        return _prove(network, tasks, programs or AgentPrograms(network))
    finally:
        flint.ctx.prec = saved


def _followers(
    network: Network, tasks: Sequence[CoverTask], compiled: AgentPrograms
) -> dict[int, int]:
    """Tasks that need no replay of their own: each maps to the task of a congruent
    neighbourhood with the same tree and the smallest claim (:mod:`certify.check.congruence`)."""
    classes: dict[Hashable, list[int]] = {}
    shapes: dict[int, Hashable] = {}  # per agent: its neighbourhood's shape, found once
    for t, task in enumerate(tasks):
        if task.only is not None or "#" in task.kind or "~" in task.kind:  # block rows
            continue
        agent = network.agents[task.agent]
        blocks = [task.agent, *(network.index(j) for j in agent.neighbors)]
        if len(task.radii) != len(blocks) or any(r < 0 for r in task.radii):
            continue
        invariant = compiled.invariance(task.agent)
        if any(invariant) and task.agent not in shapes:
            shapes[task.agent] = neighbourhood_shape(network, task.agent, blocks, invariant)
        key = congruence_key(
            network,
            task.agent,
            blocks,
            invariant,
            task.radii,
            compiled.parameter_box(task.agent),
            shapes.get(task.agent),
        )
        if key is not None:
            classes.setdefault((compiled.key(task.agent), task.kind, task.tree, key), []).append(t)
    out: dict[int, int] = {}
    for members in classes.values():
        if len(members) > 1:
            first = min(members, key=lambda t: tasks[t].claim)
            out.update((t, first) for t in members if t != first)
    return out


def _prove(
    network: Network, tasks: Sequence[CoverTask], compiled: AgentPrograms, share: bool = True
) -> list[CoverOutcome]:
    follow = _followers(network, tasks, compiled) if share else {}
    if follow:
        own = [t for t in range(len(tasks)) if t not in follow]
        outcomes: list[CoverOutcome] = [CoverOutcome() for _ in tasks]
        mine = _prove(network, [tasks[t] for t in own], compiled, False)
        for t, outcome in zip(own, mine, strict=True):
            outcomes[t] = outcome
        again = [t for t, first in follow.items() if not outcomes[first].ok]
        for t, first in follow.items():
            if outcomes[first].ok:
                outcomes[t] = CoverOutcome(shared=True)
        if again:
            redone = _prove(network, [tasks[t] for t in again], compiled, False)
            for t, outcome in zip(again, redone, strict=True):
                outcomes[t] = outcome
        return outcomes
    outcomes = [CoverOutcome() for _ in tasks]
    groups: dict[tuple[object, ...], list[_Leaves]] = {}
    programs: dict[tuple[object, ...], QuantityPrograms] = {}
    n = network.n
    for t, task in enumerate(tasks):
        key = (*compiled.key(task.agent), task.kind)
        try:
            centers = cover_centers(network, task.agent, task.kind)
            if key not in programs:
                programs[key] = compiled.programs(task.agent, task.kind)
        except (ValueError, IndexError) as exc:
            outcomes[t].problem = f"the cover's quantity {task.kind!r} is not one: {exc}"
            continue
        if len(task.radii) != len(centers) or any(r < 0 for r in task.radii):
            outcomes[t].problem = "the cover's domain radii do not match the agent's blocks."
            continue
        if programs[key].trivial:
            # phi is identically zero: every claim >= 0 holds without a cover.
            if task.claim < 0:
                outcomes[t].problem = "a norm bound is negative."
            continue
        box = compiled.parameter_box(task.agent)
        lo0, hi0 = root_box(centers, task.radii, box)
        try:
            lo, hi, pruned = leaves_of(task.tree, lo0, hi0)
        except MalformedCoverError as exc:
            outcomes[t].problem = f"the recorded cover is invalid: {exc}"
            continue
        outcomes[t].boxes = int(lo.shape[0])
        selected = np.ones(lo.shape[0], dtype=bool)
        if task.only is not None:
            selected[:] = False
            selected[[k for k in task.only if 0 <= k < lo.shape[0]]] = True
        marked = np.flatnonzero(pruned & selected)
        if marked.shape[0]:
            missing = misses(lo[marked], hi[marked], centers, task.radii, n)
            for k in marked[~missing].tolist():
                outcomes[t].problem = "a box marked pruned meets the set."
                outcomes[t].bad_leaves.append(k)
        if outcomes[t].problem is not None:
            continue
        keep = ~pruned & selected
        groups.setdefault(key, []).append(
            _Leaves(
                t,
                np.flatnonzero(keep),
                lo[keep],
                hi[keep],
                _ends([Fraction(x) for c in centers for x in c] + [Fraction(0)] * len(box)),
                _ends(list(task.radii)),
            )
        )
    for group, members in groups.items():
        _prove_group(programs[group], members, tasks, outcomes, network)
    return outcomes


def _bound_in_parts(q: QuantityPrograms, batch: BoxBatch, depth: int) -> np.ndarray:
    """Per box, an upper bound of phi from its 2^depth parts (each box bisected ``depth``
    times, at the midpoint of its widest side): the largest of the parts' bounds, inf when
    some part has none. The parts tile the box exactly (each cut is one binary64 number
    shared by both halves), so the bound holds on the whole box."""
    count = batch.lo.shape[0]
    lo, hi, owner = batch.lo, batch.hi, np.arange(count)
    for _ in range(depth):
        rows = np.arange(lo.shape[0])
        dim = np.argmax(hi - lo, axis=1)
        mid = 0.5 * (lo[rows, dim] + hi[rows, dim])
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[rows, dim] = mid
        right_lo[rows, dim] = mid
        lo, hi = np.concatenate([lo, right_lo]), np.concatenate([left_hi, hi])
        owner = np.concatenate([owner, owner])
    parts = BoxBatch(
        lo,
        hi,
        batch.centers_lo[owner],
        batch.centers_hi[owner],
        batch.radii_lo[owner],
        batch.radii_hi[owner],
    )
    bound = np.full(lo.shape[0], np.nan)
    for form in FORMS:
        bound = np.fmin(bound, form_upper(q, form, parts))
    worst = np.full(count, -np.inf)
    np.maximum.at(worst, owner, np.where(np.isfinite(bound), bound, np.inf))
    return worst


def _prove_group(
    q: QuantityPrograms,
    members: list[_Leaves],
    tasks: Sequence[CoverTask],
    outcomes: list[CoverOutcome],
    network: Network,
) -> None:
    owner = np.concatenate([np.full(mb.lo.shape[0], mb.task) for mb in members])
    member = np.concatenate([np.full(mb.lo.shape[0], k) for k, mb in enumerate(members)])
    leaf = np.concatenate([mb.rows for mb in members])
    lo = np.concatenate([mb.lo for mb in members])
    hi = np.concatenate([mb.hi for mb in members])
    c_lo = np.stack([mb.centers[0] for mb in members])
    c_hi = np.stack([mb.centers[1] for mb in members])
    r_lo = np.stack([mb.radii[0] for mb in members])
    r_hi = np.stack([mb.radii[1] for mb in members])
    # A leaf proves the claim c when its phi bound is at most c^2 (here: at most the largest
    # binary64 number below c^2).
    targets = np.array([square_below(tasks[mb.task].claim) for mb in members], dtype=float)
    for start in range(0, lo.shape[0], CHUNK):
        stop = min(start + CHUNK, lo.shape[0])
        own = owner[start:stop]
        which = member[start:stop]
        batch = BoxBatch(
            lo[start:stop], hi[start:stop], c_lo[which], c_hi[which], r_lo[which], r_hi[which]
        )
        target = targets[which]
        best = np.full(stop - start, np.nan)
        # f must be defined on every box: a box where a domain condition is not proven
        # proves nothing.
        undefined = domain_holds(q, batch)
        for r in np.flatnonzero(undefined >= 0).tolist():
            t = int(own[r])
            out = outcomes[t]
            if out.problem is None:
                condition = network.agents[tasks[t].agent].domain[int(undefined[r])]
                out.problem = (
                    f"f is not shown to be defined on a box of the cover: "
                    f"{condition.source} needs {condition.text()}."
                )
            out.bad_leaves.append(int(leaf[start + r]))
        open_ = undefined < 0
        for form in FORMS:
            if not open_.any():
                break
            rows = np.flatnonzero(open_)
            sub = batch if rows.shape[0] == stop - start else batch.subset(open_)
            up = form_upper(q, form, sub)
            best[rows] = np.fmin(best[rows], up)
            proven = np.isfinite(up) & (up <= target[rows])
            open_[rows[proven]] = False
        if open_.any():
            # A leaf no form proves whole may still be proven in parts: the checker bisects
            # it (its own work; the cover is unchanged) and takes the largest bound of the
            # parts, each by its best form.
            rows = np.flatnonzero(open_)
            parts = _bound_in_parts(q, batch.subset(open_), PARTS_DEPTH)
            best[rows] = np.fmin(best[rows], parts)
            proven = np.isfinite(parts) & (parts <= target[rows])
            open_[rows[proven]] = False
        for r in np.flatnonzero(open_).tolist():
            out = outcomes[int(own[r])]
            if not np.isfinite(best[r]):
                if out.problem is None:
                    out.problem = "no enclosure is finite on a box of the cover."
                out.bad_leaves.append(int(leaf[start + r]))
                continue
            value = flint.arb(float(best[r]))
            out.worst = value if out.worst is None or value > out.worst else out.worst
            out.unproven.append((int(leaf[start + r]), value))
