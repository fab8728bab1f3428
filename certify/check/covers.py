"""Replay of recorded covers: every leaf box proven, every pruned box shown to miss the set.

A cover is a bisection tree in preorder over the bounding box of a product of balls (one
ball per variable block: the agent's, then each neighbour's), times the box of the agent's
uncertain parameters when it has any (their ranges, in the order of their names): ``L`` is
a leaf, ``P`` a pruned box, ``<d>.`` a split of variable d at the midpoint of the box (left
half first).
The root box is the checker's own: each exact ball end rounded outward to binary64.

:func:`prove_covers` verifies many covers at once. Covers of agents with the same canonical
f_i and quantity are batched: their leaves are enclosed together, cheapest form first
(:data:`certify.check.enclosures.FORMS`), and only the leaves a form did not prove are
passed to the next. A cover proves a claim c when every leaf has a form with phi <= c^2
(or, failing that, when each of the leaf's 8 parts has: the checker may bisect a leaf for
its own proof).
For a claim that is not proven, the outcome carries the largest phi upper bound over the
leaves no form proved (each leaf taking its best form), so that :func:`proven_claim` gives
the smallest binary64 claim the same cover does prove.
"""

from __future__ import annotations

import functools
import math
import re
import sys
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import flint
import ival
import numpy as np

from certify.check import interval_batch as ib
from certify.check.congruence import congruence_key, neighbourhood_shape
from certify.check.enclosures import FORMS, BoxBatch, form_upper
from certify.check.quantities import AgentPrograms, QuantityPrograms
from dynamics import Network

__all__ = [
    "CoverOutcome",
    "CoverTask",
    "MalformedCoverError",
    "leaves_of",
    "prove_covers",
    "proven_claim",
    "repaired_tree",
    "root_box",
]

#: Leaves enclosed per vectorised evaluation (bounds the memory of one batch).
CHUNK = 4096

#: A leaf no form proves whole is bisected this many times (into 8 parts) and proven in parts.
PARTS_DEPTH = 3

_TOKEN = re.compile(r"L|P|(\d+)\.")
_TOKENS = re.compile(r"L|P|\d+\.")
_TREE_TEXT = re.compile(r"(?:L|P|\d+\.)*")


class MalformedCoverError(ValueError):
    """A cover tree that is not a complete binary tree over the stated variables."""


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


def root_box(
    centers: Sequence[Sequence[Fraction]],
    radii: Sequence[Fraction],
    parameters: Sequence[tuple[Fraction, Fraction]] = (),
) -> tuple[list[float], list[float]]:
    """The bounding box of the product of balls times the parameter box, each end rounded
    outward to binary64."""
    lo, hi = [], []
    for c, r in zip(centers, radii, strict=True):
        for x in c:
            down, up = _outward(x, r)
            lo.append(down)
            hi.append(up)
    for p_lo, p_hi in parameters:
        lo.append(math.nextafter(float(p_lo), -math.inf))
        hi.append(math.nextafter(float(p_hi), math.inf))
    return lo, hi


@functools.lru_cache(maxsize=1 << 16)
def _outward(x: Fraction, r: Fraction) -> tuple[float, float]:
    """The ends of [x - r, x + r], each rounded outward (kept: the covers of one horizon
    share their balls, and a certificate's check meets the confirmation's)."""
    return math.nextafter(float(x - r), -math.inf), math.nextafter(float(x + r), math.inf)


@functools.lru_cache(maxsize=1 << 16)
def _enclosure(q: Fraction) -> tuple[float, float]:
    """The binary64 numbers just below and above q (both float(q) when it is one):
    ``float`` of a Fraction divides two integers, correctly rounded."""
    try:
        f = float(q)
    except OverflowError:
        return (sys.float_info.max, math.inf) if q > 0 else (-math.inf, -sys.float_info.max)
    exact = Fraction(f)
    if exact == q:
        return f, f
    return (f, math.nextafter(f, math.inf)) if exact < q else (math.nextafter(f, -math.inf), f)


def leaves_of(
    tree: str, lo0: list[float], hi0: list[float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The leaves of a preorder bisection tree: (lo, hi, pruned) arrays, one row per leaf.

    One walk down the tree with the current node's box kept in two lists: a split saves the
    ends of its variable and halves the box there (left half first); a leaf records the box
    and hands over to the right half of the innermost split still in its left half, undoing
    the splits whose right halves are done. Each split halves the box of its own node at
    the midpoint, computed once for both halves, so the leaves tile the root box.

    Raises
    ------
    MalformedCoverError
        When the text is not a complete binary tree over ``len(lo0)`` variables.
    """
    m = len(lo0)
    prefix = _TREE_TEXT.match(tree)
    end = prefix.end() if prefix is not None else 0  # the text is tokens up to here
    lo, hi = list(lo0), list(hi0)
    los: list[tuple[float, ...]] = []
    his: list[tuple[float, ...]] = []
    pruned: list[bool] = []
    # The splits on the path to the current node: [variable, its lower end, its upper end,
    # the midpoint, whether the current node lies in the right half].
    path: list[list[Any]] = []
    complete = False
    for token in _TOKENS.findall(tree, 0, end):
        if complete:
            raise MalformedCoverError("the cover tree has more nodes than a binary tree allows.")
        if token in ("L", "P"):
            los.append(tuple(lo))
            his.append(tuple(hi))
            pruned.append(token == "P")  # noqa: S105 - a tree token
            while path and path[-1][4]:
                d, lo_d, hi_d, _, _ = path.pop()
                lo[d], hi[d] = lo_d, hi_d
            if not path:
                complete = True
                continue
            top = path[-1]
            top[4] = True
            lo[top[0]], hi[top[0]] = top[3], top[2]
            continue
        d = int(token[:-1])
        if d >= m:
            raise MalformedCoverError(f"the cover tree splits variable {d} of {m}.")
        mid = 0.5 * (lo[d] + hi[d])
        path.append([d, lo[d], hi[d], mid, False])
        hi[d] = mid
    if end != len(tree):
        raise MalformedCoverError(f"unexpected text at position {end} of the cover tree.")
    if not complete:
        raise MalformedCoverError("the cover tree is incomplete.")
    shape = (len(los), m)
    return (
        np.array(los, dtype=float).reshape(shape),
        np.array(his, dtype=float).reshape(shape),
        np.array(pruned, dtype=bool),
    )


def _misses(
    lo: np.ndarray,
    hi: np.ndarray,
    centers: Sequence[Sequence[Fraction]],
    radii: Sequence[Fraction],
    n: int,
) -> np.ndarray:
    """Which boxes (rows of lo, hi) provably miss the product of balls.

    A box misses when, for some block b, the distance from the ball's centre to the box,
    sqrt(sum_k max(0, lo_k - c_k, c_k - hi_k)^2), exceeds the radius R_b: here a lower
    bound of the squared distance (interval arithmetic) exceeds an upper bound of R_b^2.
    """
    count = lo.shape[0]
    out = np.zeros(count, dtype=bool)
    for b, (c, r) in enumerate(zip(centers, radii, strict=True)):
        limit = _square_above(r)
        dist2 = ival.Interval(np.zeros(count), np.zeros(count))
        for k in range(n):
            ck = ival.Interval(c[k])
            below = np.asarray((ib.point(lo[:, b * n + k]) - ck).lo)
            above = np.asarray((ck - ib.point(hi[:, b * n + k])).lo)
            gap = np.maximum(np.maximum(below, above), 0.0)
            dist2 = dist2 + ival.sqr(ib.point(gap))
        out |= np.asarray(dist2.lo) > limit
    return out


def _square_above(q: Fraction) -> float:
    """The smallest binary64 number >= q^2 (inf beyond the largest)."""
    square = q * q
    try:
        f = float(square)  # correctly rounded (a quotient of two integers)
    except OverflowError:
        return math.inf
    return f if Fraction(f) >= square else math.nextafter(f, math.inf)


def _square_below(q: Fraction) -> float:
    """The largest binary64 number <= q^2 (the largest finite one beyond it)."""
    square = q * q
    try:
        f = float(square)
    except OverflowError:
        return sys.float_info.max
    if math.isinf(f):
        return sys.float_info.max
    return f if Fraction(f) <= square else math.nextafter(f, -math.inf)


def repaired_tree(
    tree: str, lo0: list[float], hi0: list[float], bad: Sequence[int]
) -> tuple[str, frozenset[int]]:
    """``tree`` with its leaves at the positions ``bad`` made provable, if they can be.

    A pruned box becomes a leaf (it is then enclosed instead); a leaf becomes a split of its
    widest variable into two leaves. Returns the new tree and the positions of the changed
    leaves in it.
    """
    lo, hi, _ = leaves_of(tree, lo0, hi0)
    wanted = set(bad)
    parts: list[str] = []
    changed: set[int] = set()
    k = new = 0
    for match in _TOKEN.finditer(tree):
        token = match.group(0)
        if token in ("L", "P"):
            if k in wanted and token == "P":  # noqa: S105
                token = "L"  # noqa: S105
                changed.add(new)
                new += 1
            elif k in wanted:
                token = f"{int(np.argmax(hi[k] - lo[k]))}.LL"
                changed.update((new, new + 1))
                new += 2
            else:
                new += 1
            k += 1
        parts.append(token)
    return "".join(parts), frozenset(changed)


def proven_claim(worst: flint.arb) -> float:
    """The smallest binary64 c >= 0 with c^2 >= worst (so a cover bounded by worst proves c).

    ``worst`` is an exact point (a phi upper bound); the comparison is exact.
    """
    if not worst > 0:
        return 0.0
    man, exp = worst.upper().mid().man_exp()
    target = Fraction(int(man)) * Fraction(2) ** int(exp)
    c = math.sqrt(float(target))
    while Fraction(c) ** 2 < target:
        c = math.nextafter(c, math.inf)
    while c > 0 and Fraction(math.nextafter(c, -math.inf)) ** 2 >= target:
        c = math.nextafter(c, -math.inf)
    return c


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
    pairs = [_enclosure(v) for v in values]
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
        if task.only is not None:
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
        agent = network.agents[task.agent]
        blocks = [task.agent, *(network.index(j) for j in agent.neighbors)]
        centers = [list(network.agents[b].x0) for b in blocks]
        if len(task.radii) != len(blocks) or any(r < 0 for r in task.radii):
            outcomes[t].problem = "the cover's domain radii do not match the agent's blocks."
            continue
        key = (*compiled.key(task.agent), task.kind)
        if key not in programs:
            programs[key] = compiled.programs(task.agent, task.kind)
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
            missing = _misses(lo[marked], hi[marked], centers, task.radii, n)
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


def _domain_holds(q: QuantityPrograms, batch: BoxBatch) -> np.ndarray:
    """Index of the first domain condition not proven on each box, -1 where all hold."""
    failed = np.full(batch.lo.shape[0], -1, dtype=np.int64)
    if q.domain is None:
        return failed
    values = q.domain.values.evaluate_intervals(batch.box)
    for k, (condition, v) in enumerate(zip(q.domain.conditions, values, strict=True)):
        low, high = np.asarray(v.lo), np.asarray(v.hi)
        if condition.relation == ">":
            test = low > 0
        elif condition.relation == ">=":
            test = low >= 0
        else:
            test = (low > 0) | (high < 0)
        bad = ~test & (failed < 0)
        failed[bad] = k
    return failed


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
    targets = np.array([_square_below(tasks[mb.task].claim) for mb in members], dtype=float)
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
        undefined = _domain_holds(q, batch)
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
