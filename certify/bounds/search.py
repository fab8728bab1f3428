"""Vectorised branch and bound for sup phi over a product of balls, for a group of agents.

Each box of the cover is enclosed by the intersection of two interval forms of every entry
(``certify.kernel.local_problem``): the natural interval extension and the mean-value (centred)
form e(c) + sum_v de/dv(X) (X_v - c_v), whose overestimation shrinks quadratically with the
box width. phi's upper bound on the box follows from the entry enclosures (closed forms for
n <= 2, Weyl's inequality with a verified shift for n = 3, Gershgorin beyond). Boxes that miss
a ball are pruned. Lower bounds are values of phi at actual points of the set, enclosed
rigorously, so lower <= sup phi <= upper always holds.

All boxes of all agents of a group are evaluated together: one interval-program call per
round, whatever the number of agents.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from certify.bounds.forms import as_intervals as _iv
from certify.bounds.forms import entry_enclosures, phi_upper
from certify.kernel.local_problem import LocalProblem, Quantity

__all__ = ["BallDomain", "SearchResult", "SearchSettings", "attained", "maximise"]


@dataclass(frozen=True)
class SearchSettings:
    """Settings of one branch and bound run.

    Attributes
    ----------
    tol
        Stop refining once upper/lower <= 1 + tol for the square-rooted bound.
    max_boxes
        Budget: boxes evaluated per agent.
    chunk
        Most boxes split per round (bounds the memory of one vectorised evaluation).
    deadline
        Wall-clock time (``time.time()``) after which no box is split: every open box
        becomes a leaf with its own upper bound, so the bound stated is looser, never wrong.
    """

    tol: float = 0.01
    max_boxes: int = 20_000
    chunk: int = 32_768
    deadline: float | None = None


@dataclass(frozen=True)
class BallDomain:
    """Products of closed balls, one product per agent of a group, times a parameter box.

    ``center_lo/center_hi`` have shape (A, blocks, n) and enclose the exact centres;
    ``radius_lo/radius_hi`` have shape (A, blocks) and enclose the exact radii.
    ``param_lo/param_hi`` (shape (A, P)) enclose the box P of the agents' uncertain
    parameters from outside, ``inner_lo/inner_hi`` are the binary64 numbers nearest to
    its ends inside it (where points of the set are taken). Without parameters P = 0.
    """

    center_lo: np.ndarray
    center_hi: np.ndarray
    radius_lo: np.ndarray
    radius_hi: np.ndarray
    param_lo: np.ndarray | None = None
    param_hi: np.ndarray | None = None
    inner_lo: np.ndarray | None = None
    inner_hi: np.ndarray | None = None

    @property
    def state_variables(self) -> int:
        """Number of state variables, blocks * n (the parameters follow them)."""
        return int(self.center_lo.shape[1] * self.center_lo.shape[2])

    def parameter_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(outer lo, outer hi, inner lo, inner hi), each of shape (A, P)."""
        if self.param_lo is None:
            empty = np.zeros((self.center_lo.shape[0], 0))
            return empty, empty, empty, empty
        assert self.param_hi is not None  # noqa: S101 - all four are given together
        assert self.inner_lo is not None  # noqa: S101
        assert self.inner_hi is not None  # noqa: S101
        return self.param_lo, self.param_hi, self.inner_lo, self.inner_hi


@dataclass
class SearchResult:
    """Per-agent outcome of :func:`maximise` (arrays over the group's agents)."""

    phi_lower: np.ndarray
    phi_upper: np.ndarray
    witness: np.ndarray
    boxes: np.ndarray
    tree: list[str]
    fault: list[int]


def initial_boxes(domain: BallDomain) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of each agent's product of balls, rounded outward."""
    c = _iv(domain.center_lo, domain.center_hi)
    r = _iv(domain.radius_lo, domain.radius_hi)
    rr = _iv(r.lo[..., None] * np.ones_like(c.lo), r.hi[..., None] * np.ones_like(c.hi))
    lo = (c - rr).lo
    hi = (c + rr).hi
    a = lo.shape[0]
    p_lo, p_hi, _, _ = domain.parameter_box()
    return (
        np.concatenate([lo.reshape(a, -1), p_lo], axis=1),
        np.concatenate([hi.reshape(a, -1), p_hi], axis=1),
    )


def _misses(lo: np.ndarray, hi: np.ndarray, owner: np.ndarray, d: BallDomain) -> np.ndarray:
    """Boxes that provably miss the product of balls of their agent (boxes lie in P)."""
    a_blocks, n = d.center_lo.shape[1], d.center_lo.shape[2]
    sm = d.state_variables
    blo = lo[:, :sm].reshape(-1, a_blocks, n)
    bhi = hi[:, :sm].reshape(-1, a_blocks, n)
    c = _iv(d.center_lo[owner], d.center_hi[owner])
    below = (_iv(blo) - c).lo  # box entirely above the centre by at least this
    above = (c - _iv(bhi)).lo
    gap = np.maximum(0.0, np.maximum(below, above))
    g = _iv(gap)
    sq = g * g
    s = _iv(sq.lo[..., 0], sq.hi[..., 0])
    for k in range(1, n):
        s = s + _iv(sq.lo[..., k], sq.hi[..., k])
    r = _iv(d.radius_lo[owner], d.radius_hi[owner])
    r2 = r * r
    return np.asarray((s.lo > r2.hi).any(axis=1))


def _project(points: np.ndarray, owner: np.ndarray, d: BallDomain) -> np.ndarray:
    """Points moved radially into their agent's balls and into P (verified later)."""
    a_blocks, n = d.center_lo.shape[1], d.center_lo.shape[2]
    sm = d.state_variables
    _, _, in_lo, in_hi = d.parameter_box()
    params = np.minimum(np.maximum(points[:, sm:], in_lo[owner]), in_hi[owner])
    p = points[:, :sm].reshape(-1, a_blocks, n).copy()
    c = 0.5 * (d.center_lo[owner] + d.center_hi[owner])
    r = d.radius_lo[owner] * (1 - 1e-9)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        v = p - c  # huge balls overflow here; such points are never verified
        norm = np.sqrt((v * v).sum(axis=-1))
        scale = np.where(norm > r, r / np.maximum(norm, 1e-300), 1.0)
    p = c + v * scale[..., None]
    return np.concatenate([p.reshape(points.shape[0], sm), params], axis=1)


def _inside(points: np.ndarray, owner: np.ndarray, d: BallDomain) -> np.ndarray:
    """Rigorous test that each point lies in the closed product of balls of its agent and
    its parameters in P (binary64 numbers between the inner ends lie in P)."""
    a_blocks, n = d.center_lo.shape[1], d.center_lo.shape[2]
    sm = d.state_variables
    _, _, in_lo, in_hi = d.parameter_box()
    in_box = ((points[:, sm:] >= in_lo[owner]) & (points[:, sm:] <= in_hi[owner])).all(axis=1)
    p = points[:, :sm].reshape(-1, a_blocks, n)
    diff = _iv(p) - _iv(d.center_lo[owner], d.center_hi[owner])
    sq = diff * diff
    s = _iv(sq.lo[..., 0], sq.hi[..., 0])
    for k in range(1, n):
        s = s + _iv(sq.lo[..., k], sq.hi[..., k])
    r = _iv(d.radius_lo[owner], d.radius_hi[owner])
    return np.asarray((s.hi <= (r * r).lo).all(axis=1) & in_box)


def _phi_lower_at(problem: LocalProblem, quantity: Quantity, points: np.ndarray) -> np.ndarray:
    """Rigorous lower bounds of phi at the given points (Rayleigh quotients for L)."""
    values, _n_entries = problem.point_program(quantity)
    out = values.evaluate(points, points)
    undefined = out.output_invalid[:, :_n_entries].any(axis=1)
    lower = np.where(undefined, -np.inf, 0.0)
    if quantity is Quantity.M:
        return np.where(undefined, -np.inf, out.lo[:, 0])
    n = problem.n
    mid = np.zeros((points.shape[0], n, n))
    k = 0
    for a in range(n):
        for b in range(a, n):
            mid[:, a, b] = mid[:, b, a] = 0.5 * (out.lo[:, k] + out.hi[:, k])
            k += 1
    safe = np.where(np.isfinite(mid), mid, 0.0)
    _, vecs = np.linalg.eigh(safe)
    u = vecs[:, :, -1]
    num = _iv(np.zeros(points.shape[0]))
    den = _iv(np.zeros(points.shape[0]))
    k = 0
    for a in range(n):
        ua = _iv(u[:, a])
        den = den + ua * ua
        for b in range(a, n):
            gab = _iv(out.lo[:, k], out.hi[:, k])
            term = ua * _iv(u[:, b]) * gab
            num = num + (term if a == b else term.scale(2.0))
            k += 1
    q = num / den
    return np.where(undefined, -np.inf, np.maximum(lower, np.asarray(q.lo)))


def _select(mask: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The rows of every array that ``mask`` selects."""
    return tuple(a[mask] for a in arrays)


def _best_first(upper: np.ndarray, target: np.ndarray, chunk: int) -> np.ndarray:
    """The boxes to split this round: those farthest above their agent's target.

    At least ``chunk`` and at least half of the open boxes (at most 8 chunks), so that the
    number of rounds (each of which copies the open boxes) stays logarithmic in large groups.
    """
    excess = np.where(np.isfinite(upper), upper - target, np.inf)
    count = upper.shape[0]
    take = max(chunk, min(8 * chunk, count // 2))
    chosen = np.ones(count, dtype=bool)
    if count > take:
        chosen[:] = False
        chosen[np.argpartition(-excess, take)[:take]] = True
    return chosen


def _halves(lo: np.ndarray, hi: np.ndarray, dim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both halves of each box split at the midpoint of side ``dim``: left ones first."""
    rows = np.arange(lo.shape[0])
    mid = 0.5 * (lo[rows, dim] + hi[rows, dim])
    left_hi = hi.copy()
    left_hi[rows, dim] = mid
    right_lo = lo.copy()
    right_lo[rows, dim] = mid
    return np.concatenate([lo, right_lo]), np.concatenate([left_hi, hi])


class _Search:
    """The state of one search: per agent its best lower end, witness, counts and tree."""

    def __init__(
        self, problem: LocalProblem, quantity: Quantity, domain: BallDomain, witness: np.ndarray
    ) -> None:
        self.problem, self.quantity, self.domain = problem, quantity, domain
        self.n_agents = domain.center_lo.shape[0]
        self.phi_lower = np.full(self.n_agents, -np.inf)
        self.witness = witness
        self.leaf_upper = np.full(self.n_agents, -np.inf)
        self.boxes = np.zeros(self.n_agents, dtype=np.int64)
        self.fault = np.full(self.n_agents, -1, dtype=np.int64)
        self.tree = _Tree(self.n_agents)

    def evaluate(
        self, lo: np.ndarray, hi: np.ndarray, owner: np.ndarray, node: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Prune, enclose and sample a batch; returns the surviving boxes with uppers."""
        np.add.at(self.boxes, owner, 1)
        missed = _misses(lo, hi, owner, self.domain)
        self.tree.mark(node[missed], _PRUNED)
        keep = ~missed
        lo, hi, owner, node = lo[keep], hi[keep], owner[keep], node[keep]
        if not lo.shape[0]:
            return lo, hi, owner, node, np.empty(0), np.empty((0, lo.shape[1]))
        entries, invalid, box_fault, smear = entry_enclosures(
            self.problem, self.quantity, lo, hi, owner, self.domain
        )
        upper = np.where(invalid, np.inf, phi_upper(self.problem, self.quantity, entries))
        self.tree.upper[node] = upper
        bad = invalid & (self.fault[owner] < 0)
        self.fault[owner[bad]] = box_fault[bad]
        cand = _project(0.5 * (lo + hi), owner, self.domain)
        self.offer(cand, owner)
        return lo, hi, owner, node, upper, smear

    def offer(self, cand: np.ndarray, owner: np.ndarray) -> None:
        """Candidate points: each agent keeps the best phi value attained inside its set."""
        inside = _inside(cand, owner, self.domain)
        if not inside.any():
            return
        cand, owner = cand[inside], owner[inside]
        values = _phi_lower_at(self.problem, self.quantity, cand)
        order = np.argsort(values)
        best_of = np.full(self.n_agents, -1)
        best_of[owner[order]] = order
        has = best_of >= 0
        idx = best_of[has]
        better = values[idx] > self.phi_lower[has]
        agents = np.flatnonzero(has)[better]
        self.phi_lower[agents] = values[idx[better]]
        self.witness[agents] = cand[idx[better]]


def maximise(
    problem: LocalProblem,
    quantity: Quantity,
    domain: BallDomain,
    settings: SearchSettings,
) -> SearchResult:
    """Rigorous enclosure of sup phi over each agent's product of balls.

    Best-first branch and bound: every round splits, at the midpoint of its widest side, the
    boxes whose upper bounds exceed their agent's target (best lower bound times
    (1 + tol)^2) by the most (``settings.chunk`` of them, or half the open boxes in large
    groups, at most 8 chunks), and evaluates the halves.
    The best candidates are polished with CasADi once the search has narrowed them down.

    Returns, per agent of the group, ``phi_lower <= sup phi <= phi_upper`` with a witness
    point attaining ``phi_lower``, the number of boxes evaluated, and the bisection tree in
    preorder: ``L`` a leaf, ``P`` a pruned box, ``<d>.`` a split of variable d at the
    midpoint (left half first).
    """
    lo0, hi0 = initial_boxes(domain)
    ratio = (1.0 + settings.tol) ** 2
    search = _Search(problem, quantity, domain, 0.5 * (lo0 + hi0))
    phi_lower, leaf_upper, boxes, tree = (
        search.phi_lower,
        search.leaf_upper,
        search.boxes,
        search.tree,
    )
    evaluate, offer = search.evaluate, search.offer
    lo, hi, owner, node, upper, smear = evaluate(lo0, hi0, np.arange(search.n_agents), tree.roots)
    polished = False
    rounds = 0
    while lo.shape[0]:
        rounds += 1
        target = np.where(phi_lower > 0, phi_lower * ratio, phi_lower)[owner]
        done = (upper <= target) | (upper <= 0) | (boxes[owner] >= settings.max_boxes)
        if settings.deadline is not None and time.time() >= settings.deadline:
            done[:] = True  # time is up: the open boxes are leaves, their bounds stand
        if done.any():
            tree.mark(node[done], _LEAF)
            np.maximum.at(leaf_upper, owner[done], upper[done])
            lo, hi, owner, node, upper, target, smear = _select(
                ~done, lo, hi, owner, node, upper, target, smear
            )
        if not lo.shape[0]:
            break
        if not polished and (rounds >= 4 or lo.shape[0] > settings.chunk):
            polished = True
            _polish_witnesses(problem, quantity, domain, search.witness, offer)
            continue
        chosen = _best_first(upper, target, settings.chunk)
        slo, shi, sown, snode = _select(chosen, lo, hi, owner, node)
        dim = np.argmax(smear[chosen], axis=1)
        lo, hi, owner, node, upper, smear = _select(~chosen, lo, hi, owner, node, upper, smear)
        first = tree.split(snode, dim)
        c_lo, c_hi = _halves(slo, shi, dim)
        c_own = np.concatenate([sown, sown])
        c_node = np.concatenate([first, first + 1])
        c_lo, c_hi, c_own, c_node, c_up, c_smear = evaluate(c_lo, c_hi, c_own, c_node)
        lo = np.concatenate([lo, c_lo])
        hi = np.concatenate([hi, c_hi])
        owner = np.concatenate([owner, c_own])
        node = np.concatenate([node, c_node])
        upper = np.concatenate([upper, c_up])
        smear = np.concatenate([smear, c_smear])
    return SearchResult(
        phi_lower, leaf_upper, search.witness, boxes, tree.encode(leaf_upper), search.fault.tolist()
    )


def attained(
    problem: LocalProblem, quantity: Quantity, domain: BallDomain, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rigorous lower bounds of phi at ``points`` moved into each agent's balls.

    Returns (values, points); a value is -inf where the moved point could not be shown to
    lie in the set.
    """
    owner = np.arange(points.shape[0])
    moved = _project(points, owner, domain)
    inside = _inside(moved, owner, domain)
    values = np.full(points.shape[0], -np.inf)
    if inside.any():
        values[inside] = _phi_lower_at(problem, quantity, moved[inside])
    return values, moved


def _polish_witnesses(
    problem: LocalProblem,
    quantity: Quantity,
    domain: BallDomain,
    witness: np.ndarray,
    offer: Callable[[np.ndarray, np.ndarray], None],
) -> None:
    from certify.bounds.polish import polish

    centers = 0.5 * (domain.center_lo + domain.center_hi)
    _, _, in_lo, in_hi = domain.parameter_box()
    points = polish(
        problem, quantity, centers, domain.radius_lo, witness, parameter_box=(in_lo, in_hi)
    )
    owner = np.arange(points.shape[0])
    offer(_project(points, owner, domain), owner)


_UNKNOWN, _LEAF, _PRUNED, _SPLIT = 0, 1, 2, 3

#: A split box is stated as a leaf when its own bound is below its agent's claim by this
#: factor: then the checker's enclosure (other forms, in arb) proves it too, without the
#: confirmation having to split it again.
COLLAPSE = 1 - 2.0**-10


class _Tree:
    """The bisection trees of all agents of a group, as flat arrays of nodes."""

    def __init__(self, roots: int) -> None:
        self.kind = np.zeros(max(1024, 4 * roots), dtype=np.int8)
        self.dim = np.zeros_like(self.kind, dtype=np.int16)
        self.child = np.zeros_like(self.kind, dtype=np.int64)
        #: The upper bound of phi over each evaluated node's box (inf where undefined).
        self.upper = np.full(self.kind.shape[0], np.inf)
        self.owner = np.zeros_like(self.kind, dtype=np.int64)
        self.owner[:roots] = np.arange(roots)
        self.size = roots
        self.roots = np.arange(roots)

    def _grow(self, extra: int) -> None:
        need = self.size + extra
        if need <= self.kind.shape[0]:
            return
        cap = max(need, 2 * self.kind.shape[0])
        for name in ("kind", "dim", "child", "upper", "owner"):
            old = getattr(self, name)
            new = np.full(cap, np.inf) if name == "upper" else np.zeros(cap, dtype=old.dtype)
            new[: old.shape[0]] = old
            setattr(self, name, new)

    def mark(self, nodes: np.ndarray, kind: int) -> None:
        self.kind[nodes] = kind

    def split(self, nodes: np.ndarray, dims: np.ndarray) -> np.ndarray:
        """Record splits; returns each node's left child (the right one is left + 1)."""
        self._grow(2 * nodes.shape[0])
        first = self.size + 2 * np.arange(nodes.shape[0])
        self.size += 2 * nodes.shape[0]
        self.kind[nodes] = _SPLIT
        self.dim[nodes] = dims
        self.child[nodes] = first
        self.owner[first] = self.owner[nodes]
        self.owner[first + 1] = self.owner[nodes]
        return first

    def encode(self, claim: np.ndarray) -> list[str]:
        """Each root's tree in preorder, as small as ``claim`` (per root) allows.

        A split box whose own upper bound is at most its agent's claim proves the claim by
        itself: it is stated as a leaf, and its subtree (split because the bound was then
        above the search's target, which lies below the claim) is left out, so that whoever
        replays the cover encloses fewer boxes.
        """
        kind = self.kind.tolist()
        dim = self.dim.tolist()
        child = self.child.tolist()
        size = self.size
        enough = (self.upper[:size] <= COLLAPSE * claim[self.owner[:size]]).tolist()
        marks = {_LEAF: "L", _PRUNED: "P", _UNKNOWN: "L"}
        out = []
        for root in self.roots.tolist():
            parts: list[str] = []
            stack = [root]
            while stack:
                nd = stack.pop()
                if kind[nd] == _SPLIT and enough[nd]:
                    parts.append("L")
                elif kind[nd] == _SPLIT:
                    parts.append(f"{dim[nd]}.")
                    stack.append(child[nd] + 1)
                    stack.append(child[nd])
                else:
                    parts.append(marks[kind[nd]])
            out.append("".join(parts))
        return out
