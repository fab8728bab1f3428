"""Every agent's search of one quantity, batched: the tasks an executor runs, and their order.

Agents whose neighbourhoods are congruent share one search (:mod:`certify.bounds.sharing`):
the first of each shape is searched (:func:`_search_task`, in vectorised batches of
AGENT_BATCH agents), the others follow it by translation (:func:`_follow_task`); every
stated upper end is confirmed by the checker's own replay of its cover before it is stated
(:func:`_confirmed`).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Any

import ival
import numpy as np

from certify.bounds.bound import Bound
from certify.bounds.confirmation import CheckerConfirmation, ConfirmedCover, CoverClaim
from certify.bounds.search import BallDomain, SearchSettings, attained, maximise
from certify.bounds.sharing import SearchMemory, Shape, Shared, neighbourhood_shapes, shift_of
from certify.cluster import Executor, SharedNetwork
from certify.kernel.local_problem import LocalProblem, Quantity, group_agents
from certify.kernel.sets import Ball
from certify.numbers import binary64_enclosure
from dynamics import Network
from dynamics.symbols import symbol_name

__all__ = [
    "AGENT_BATCH",
    "BoundsContext",
    "ball_domain",
    "bound_all",
    "confirm_task",
    "confirmed",
    "every",
    "sqrt_down",
    "with_status",
]

#: Most agents searched in one vectorised branch and bound.
AGENT_BATCH = 1024


def _sqrt_up(x: np.ndarray) -> np.ndarray:
    return np.asarray(ival.sqrt(ival.Interval(np.maximum(x, 0.0))).hi)


def sqrt_down(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0, np.asarray(ival.sqrt(ival.Interval(np.maximum(x, 0.0))).lo), 0.0)


def ball_domain(
    network: Network,
    group: LocalProblem,
    balls: list[Ball],
    own: list[Ball] | None,
    rows: list[int] | None = None,
) -> BallDomain:
    """The balls of ``rows`` (default: all the group's agents) and of their neighbours."""
    rows = group.agents if rows is None else rows
    n = network.n
    a = len(rows)
    blocks = group.degree + 1
    c_lo = np.empty((a, blocks, n))
    c_hi = np.empty((a, blocks, n))
    r_lo = np.empty((a, blocks))
    r_hi = np.empty((a, blocks))
    for row, index in enumerate(rows):
        for b, ball in enumerate(group.block_balls(index, balls, own)):
            for d, value in enumerate(ball.center):
                c_lo[row, b, d], c_hi[row, b, d] = binary64_enclosure(value)
            r_lo[row, b], r_hi[row, b] = binary64_enclosure(ball.radius)
    if not group.parameters:
        return BallDomain(c_lo, c_hi, r_lo, r_hi)
    boxes = np.empty((4, a, group.parameters))
    for row, index in enumerate(rows):
        for k, name in enumerate(group.parameter_names[index]):
            lo, hi = network.ranges[name]
            (boxes[0, row, k], boxes[2, row, k]), (boxes[3, row, k], boxes[1, row, k]) = (
                binary64_enclosure(lo),
                binary64_enclosure(hi),
            )
    return BallDomain(c_lo, c_hi, r_lo, r_hi, *boxes)


def _agent_names(network: Network, index: int, label: str) -> str:
    """Spell a subexpression in the agent's own symbol names instead of canonical ones."""
    agent = network.agents[index]
    state = agent.state

    def name(match: re.Match[str]) -> str:
        if match.group(1) is not None:
            return state[int(match.group(1))]
        return f"{state[int(match.group(3))]}_{symbol_name(agent.neighbors[int(match.group(2))])}"

    return re.sub(r"_o(\d+)|_n(\d+)_(\d+)", name, label)


@dataclass(frozen=True)
class _SearchTask:
    """One batch of a group's agents: their balls, the quantity and the search settings."""

    group: int
    quantity: Quantity
    rows: tuple[int, ...]
    domain: BallDomain
    radii: tuple[tuple[Fraction, ...], ...]
    settings: SearchSettings
    confirm: bool


class BoundsContext(SharedNetwork):
    """What a bounds task needs besides its own data: the network and what is compiled from it.

    Sent to each worker once; the interval programs of the groups and the checker's view
    (for the confirmation) are compiled on a worker's first task and kept for the others.
    """

    network: Network

    def __init__(
        self,
        network: Network,
        groups: list[LocalProblem] | None = None,
        confirm: CheckerConfirmation | None = None,
        memory: SearchMemory | None = None,
    ) -> None:
        super().__init__(network)
        self._groups = groups
        self._confirm = confirm
        #: Shared searches (:mod:`certify.bounds.sharing`); None searches every agent. Like
        #: everything but the network, it stays in the process that builds the tasks.
        self.memory = memory
        self._shapes: list[dict[int, Shape] | None] | None = None

    def shapes(self, g: int) -> dict[int, Shape] | None:
        """The neighbourhood shapes of group ``g``'s agents (None: no sharing for it)."""
        if self.memory is None:
            return None
        if self._shapes is None:
            self._shapes = [neighbourhood_shapes(self.network, gr) for gr in self.groups]
        return self._shapes[g]

    @property
    def groups(self) -> list[LocalProblem]:
        """The groups of agents sharing a canonical f, with their interval programs."""
        if self._groups is None:
            self._groups = group_agents(self.network)
        return self._groups

    @property
    def confirm(self) -> CheckerConfirmation:
        """The checker's confirmation of the covers."""
        if self._confirm is None:
            self._confirm = CheckerConfirmation(self.network)
        return self._confirm


def _search_task(context: BoundsContext, task: _SearchTask) -> list[Bound]:
    """The bounds of one batch of agents (searched together), confirmed if asked."""
    network = context.network
    group = context.groups[task.group]
    result = maximise(group, task.quantity, task.domain, task.settings)
    upper = _sqrt_up(result.phi_upper)
    lower = sqrt_down(result.phi_lower)
    full, _, _ = group.programs(task.quantity)
    rows = list(task.rows)
    batch = [
        Bound(
            float(lower[row]),
            float(upper[row]),
            tuple(float(v) for v in result.witness[row]),
            int(result.boxes[row]),
            result.tree[row],
            _agent_names(network, index, full.labels[f]) if (f := result.fault[row]) >= 0 else None,
            task.radii[row],
        )
        for row, index in enumerate(rows)
    ]
    if task.confirm:
        batch = confirmed(context.confirm, group.cover_kind(task.quantity), rows, batch)
    return batch


def confirm_task(context: BoundsContext, claims: list[CoverClaim]) -> list[ConfirmedCover]:
    """The checker's confirmation of a batch of covers."""
    return context.confirm.covers(claims)


@dataclass(frozen=True)
class _FollowTask:
    """Agents whose bounds come from a congruent neighbourhood's search (``sources``): each
    witness is translated by ``shifts`` into the agent's balls and evaluated there."""

    group: int
    quantity: Quantity
    rows: tuple[int, ...]
    domain: BallDomain
    radii: tuple[tuple[Fraction, ...], ...]
    sources: tuple[Bound, ...]
    shifts: tuple[tuple[float, ...], ...]
    confirm: bool


def _rows_of(domain: BallDomain, rows: list[int]) -> BallDomain:
    """The part of ``domain`` of the given rows."""
    p_lo, p_hi, in_lo, in_hi = domain.parameter_box()
    return BallDomain(
        domain.center_lo[rows],
        domain.center_hi[rows],
        domain.radius_lo[rows],
        domain.radius_hi[rows],
        p_lo[rows] if domain.param_lo is not None else None,
        p_hi[rows] if domain.param_hi is not None else None,
        in_lo[rows] if domain.inner_lo is not None else None,
        in_hi[rows] if domain.inner_hi is not None else None,
    )


def _follow_task(context: BoundsContext, task: _FollowTask) -> list[Bound]:
    """The bounds of agents sharing a congruent neighbourhood's search (see
    :mod:`certify.bounds.sharing`): its upper end and tree, a lower end of their own."""
    network = context.network
    group = context.groups[task.group]
    rows = list(task.rows)
    lower = [0.0] * len(rows)
    witness: list[tuple[float, ...]] = [()] * len(rows)
    have = [k for k, b in enumerate(task.sources) if b.witness and b.lower > 0]
    if have:
        n, blocks = network.n, group.degree + 1
        points = np.array([task.sources[k].witness for k in have], dtype=float)
        shift = np.array([task.shifts[k] for k in have], dtype=float)
        points[:, : n * blocks] += np.tile(shift, blocks)
        values, moved = attained(group, task.quantity, _rows_of(task.domain, have), points)
        found = sqrt_down(np.maximum(values, 0.0))
        for pos, k in enumerate(have):
            lower[k] = min(float(found[pos]), task.sources[k].upper)
            witness[k] = tuple(float(v) for v in moved[pos])
    batch = [
        Bound(lower[k], b.upper, witness[k], b.boxes, b.tree, b.fault, task.radii[k])
        for k, b in enumerate(task.sources)
    ]
    if task.confirm:
        batch = confirmed(context.confirm, group.cover_kind(task.quantity), rows, batch)
    return batch


def bound_all(
    context: BoundsContext,
    executor: Executor,
    quantity: Quantity,
    balls: list[Ball],
    own: list[Ball] | None,
    settings: SearchSettings,
    progress: Callable[[int], None] | None = None,
    confirm: bool = False,
    only: set[int] | None = None,
) -> list[Bound | None]:
    """Every agent's bound of ``quantity`` (with ``only``, those agents' alone; the others
    are None); with ``confirm``, as the checker confirms it.

    Large groups are searched in batches of AGENT_BATCH agents (one vectorised search per
    batch keeps the open boxes of a round, which every round copies, proportional to the
    batch); the batches are the executor's tasks. They are cut the same way whatever the
    executor, so the results do not depend on where they were computed. With the context's
    memory, an agent whose neighbourhood is congruent to one searched before (in this call,
    or stored by an earlier one) is not searched: its bound follows that search
    (:mod:`certify.bounds.sharing`).
    """
    network = context.network
    out: list[Bound | None] = [None] * len(network)
    memory = context.memory

    def radii_of(group: LocalProblem, index: int) -> tuple[Fraction, ...]:
        return tuple(b.radius for b in _blocks(group, index, balls, own))

    tasks: list[_SearchTask] = []
    # Per agent following a search: (the key of the search, the agent's offset).
    following: dict[int, tuple[Any, tuple[Fraction, ...]]] = {}
    keys: dict[int, Any] = {}
    found: dict[Any, Shared] = {}
    for g, group in enumerate(context.groups):
        members = [i for i in group.agents if only is None or i in only]
        if not members:
            continue
        if group.is_trivial(quantity):
            for index in members:
                out[index] = Bound(0.0, 0.0, (), 0, "", None, radii_of(group, index))
            if progress:
                progress(len(members))
            continue
        shapes = context.shapes(g)
        searched = members
        if shapes is not None:
            head = (group.key, quantity.value, settings.tol, settings.max_boxes, settings.chunk)
            radii = {index: radii_of(group, index) for index in members}
            searched = _first_of_each_shape(
                members, shapes, head, radii, memory, following, keys, found
            )
        for start in range(0, len(searched), AGENT_BATCH):
            rows = searched[start : start + AGENT_BATCH]
            tasks.append(
                _SearchTask(
                    g,
                    quantity,
                    tuple(rows),
                    ball_domain(network, group, balls, own, rows),
                    tuple(radii_of(group, index) for index in rows),
                    settings,
                    confirm,
                )
            )
    results = executor.map(_search_task, context, tasks, [len(t.rows) for t in tasks], progress)
    cut = settings.deadline is not None and time.time() >= settings.deadline
    for task, batch in zip(tasks, results, strict=True):
        shapes = context.shapes(task.group)
        for index, b in zip(task.rows, batch, strict=True):
            out[index] = b
            if shapes is not None and index in keys:
                found[keys[index]] = shared = Shared(b, shapes[index].offset)
                if memory is not None and not cut and math.isfinite(b.upper):
                    memory.put(keys[index], shared)
    if following:
        follow = {i: (found[key], offset) for i, (key, offset) in following.items()}
        _follow(context, executor, quantity, balls, own, follow, out, progress, confirm)
    return out


def _first_of_each_shape(
    members: list[int],
    shapes: dict[int, Shape],
    head: tuple[Any, ...],
    radii: dict[int, tuple[Fraction, ...]],
    memory: SearchMemory | None,
    following: dict[int, tuple[Any, tuple[Fraction, ...]]],
    keys: dict[int, Any],
    found: dict[Any, Shared],
) -> list[int]:
    """The members to search: the first of each congruent neighbourhood not found in
    ``memory``; the others follow a search (``following``), each searched one's key in
    ``keys``, each search found in memory in ``found``."""
    searched = []
    first: set[Any] = set()
    for index in members:
        shape = shapes[index]
        key = (*head, radii[index], shape.key)
        hit = None if key in first or memory is None else memory.get(key)
        if hit is not None:
            found[key] = hit
        if key in first or hit is not None:
            following[index] = (key, shape.offset)
        else:
            first.add(key)
            keys[index] = key
            searched.append(index)
    return searched


def _follow(
    context: BoundsContext,
    executor: Executor,
    quantity: Quantity,
    balls: list[Ball],
    own: list[Ball] | None,
    following: dict[int, tuple[Shared, tuple[Fraction, ...]]],
    out: list[Bound | None],
    progress: Callable[[int], None] | None,
    confirm: bool,
) -> None:
    """Fill ``out`` for the agents following a shared search, in batches per group."""
    if context.memory is not None:
        context.memory.hits += len(following)
    tasks: list[_FollowTask] = []
    for g, group in enumerate(context.groups):
        rows = [i for i in group.agents if i in following]
        for start in range(0, len(rows), AGENT_BATCH):
            part = rows[start : start + AGENT_BATCH]
            sources = []
            shifts = []
            for index in part:
                shared, offset = following[index]
                sources.append(shared.bound)
                shifts.append(shift_of(offset, shared.offset))
            tasks.append(
                _FollowTask(
                    g,
                    quantity,
                    tuple(part),
                    ball_domain(context.network, group, balls, own, part),
                    tuple(tuple(b.radius for b in _blocks(group, i, balls, own)) for i in part),
                    tuple(sources),
                    tuple(shifts),
                    confirm,
                )
            )
    results = executor.map(_follow_task, context, tasks, [len(t.rows) for t in tasks], progress)
    for task, batch in zip(tasks, results, strict=True):
        for index, b in zip(task.rows, batch, strict=True):
            out[index] = b


def _blocks(
    group: LocalProblem, index: int, balls: list[Ball], own: list[Ball] | None
) -> list[Ball]:
    """The balls of agent ``index``'s blocks (its own, then its neighbours')."""
    return group.block_balls(index, balls, own)


def every(bounds: list[Bound | None]) -> list[Bound]:
    """The bounds of every agent (a search over all of them leaves none out)."""
    assert all(b is not None for b in bounds)  # noqa: S101
    return [b for b in bounds if b is not None]


def with_status(b: Bound, tol: float, max_boxes: int, until: float | None = None) -> Bound:
    """``b`` with the reason its search stopped (see :attr:`Bound.stopped`)."""
    if Fraction(b.upper) <= Fraction(b.lower) * (1 + Fraction(tol)):  # exactly, as checked
        stopped = "tol"
    elif b.boxes >= max_boxes:
        stopped = "budget"
    elif until is not None and time.time() >= until:
        stopped = "deadline"
    else:
        stopped = "widened"
    return replace(b, stopped=stopped)


def confirmed(
    confirm: CheckerConfirmation, kind: str, rows: list[int], bounds: list[Bound]
) -> list[Bound]:
    """The bounds as the independent checker confirms them (upper raised, lower lowered);
    ``kind`` is the quantity as a cover names it (``L1``, ``L1#k`` for a block row)."""
    finite = [k for k, b in enumerate(bounds) if math.isfinite(b.upper)]
    claims = [
        CoverClaim(rows[k], kind, bounds[k].radii, bounds[k].tree, bounds[k].upper) for k in finite
    ]
    out = list(bounds)
    for k, c in zip(finite, confirm.covers(claims), strict=True):
        b = bounds[k]
        fault = b.fault if math.isfinite(c.upper) else "the checker's enclosure of a box"
        lower = confirm.lower(rows[k], kind, b.witness, b.lower)
        out[k] = Bound(lower, c.upper, b.witness, b.boxes + c.repaired, c.tree, fault, b.radii)
    return out
