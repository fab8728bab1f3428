"""Vectorised branch and bound for sup phi over a product of balls, for a group of agents.

Each box of the cover is enclosed by the intersection of two interval forms of every entry
(``certify.local_problem``): the natural interval extension and the mean-value (centred)
form e(c) + sum_v de/dv(X) (X_v - c_v), whose overestimation shrinks quadratically with the
box width. phi's upper bound on the box follows from the entry enclosures (closed forms for
n <= 2, Weyl's inequality with a verified shift for n = 3, Gershgorin beyond). Boxes that miss
a ball are pruned. Lower bounds are values of phi at actual points of the set, enclosed
rigorously, so lower <= sup phi <= upper always holds.

All boxes of all agents of a group are evaluated together: one interval-program call per
round, whatever the number of agents.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import ival
import numpy as np

from certify.local_problem import LocalProblem, Quantity

__all__ = ["BallDomain", "SearchResult", "SearchSettings", "maximise"]


@dataclass(frozen=True)
class SearchSettings:
    """Settings of one branch and bound run.

    Attributes
    ----------
    tol
        Stop refining once upper/lower <= 1 + tol for the square-rooted bound.
    max_boxes
        Budget: boxes evaluated per agent.
    """

    tol: float = 0.01
    max_boxes: int = 20_000


@dataclass(frozen=True)
class BallDomain:
    """Products of closed balls, one product per agent of a group.

    ``center_lo/center_hi`` have shape (A, blocks, n) and enclose the exact centres;
    ``radius_lo/radius_hi`` have shape (A, blocks) and enclose the exact radii.
    """

    center_lo: np.ndarray
    center_hi: np.ndarray
    radius_lo: np.ndarray
    radius_hi: np.ndarray


@dataclass
class SearchResult:
    """Per-agent outcome of :func:`maximise` (arrays over the group's agents)."""

    phi_lower: np.ndarray
    phi_upper: np.ndarray
    witness: np.ndarray
    boxes: np.ndarray
    tree: list[str]
    fault: list[int]


def _iv(lo: np.ndarray, hi: np.ndarray | None = None) -> ival.Interval:
    return ival.Interval(lo, lo if hi is None else hi)


def initial_boxes(domain: BallDomain) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of each agent's product of balls, rounded outward."""
    c = _iv(domain.center_lo, domain.center_hi)
    r = _iv(domain.radius_lo, domain.radius_hi)
    rr = ival.Interval(r.lo[..., None] * np.ones_like(c.lo), r.hi[..., None] * np.ones_like(c.hi))
    lo = (c - rr).lo
    hi = (c + rr).hi
    a = lo.shape[0]
    return lo.reshape(a, -1), hi.reshape(a, -1)


def _misses(lo: np.ndarray, hi: np.ndarray, owner: np.ndarray, d: BallDomain) -> np.ndarray:
    """Boxes that provably miss the product of balls of their agent."""
    a_blocks, n = d.center_lo.shape[1], d.center_lo.shape[2]
    blo = lo.reshape(-1, a_blocks, n)
    bhi = hi.reshape(-1, a_blocks, n)
    c = _iv(d.center_lo[owner], d.center_hi[owner])
    below = (_iv(blo) - c).lo  # box entirely above the centre by at least this
    above = (c - _iv(bhi)).lo
    gap = np.maximum(0.0, np.maximum(below, above))
    g = _iv(gap)
    sq = g * g
    s = ival.Interval(sq.lo[..., 0], sq.hi[..., 0])
    for k in range(1, n):
        s = s + ival.Interval(sq.lo[..., k], sq.hi[..., k])
    r = _iv(d.radius_lo[owner], d.radius_hi[owner])
    r2 = r * r
    return np.asarray((s.lo > r2.hi).any(axis=1))


def _project(points: np.ndarray, owner: np.ndarray, d: BallDomain) -> np.ndarray:
    """Points moved radially into their agent's balls (approximately; verified later)."""
    a_blocks, n = d.center_lo.shape[1], d.center_lo.shape[2]
    p = points.reshape(-1, a_blocks, n).copy()
    c = 0.5 * (d.center_lo[owner] + d.center_hi[owner])
    r = d.radius_lo[owner] * (1 - 1e-9)
    v = p - c
    norm = np.sqrt((v * v).sum(axis=-1))
    scale = np.where(norm > r, r / np.maximum(norm, 1e-300), 1.0)
    p = c + v * scale[..., None]
    return np.asarray(p.reshape(points.shape))


def _inside(points: np.ndarray, owner: np.ndarray, d: BallDomain) -> np.ndarray:
    """Rigorous test that each point lies in the closed product of balls of its agent."""
    a_blocks, n = d.center_lo.shape[1], d.center_lo.shape[2]
    p = points.reshape(-1, a_blocks, n)
    diff = _iv(p) - _iv(d.center_lo[owner], d.center_hi[owner])
    sq = diff * diff
    s = ival.Interval(sq.lo[..., 0], sq.hi[..., 0])
    for k in range(1, n):
        s = s + ival.Interval(sq.lo[..., k], sq.hi[..., k])
    r = _iv(d.radius_lo[owner], d.radius_hi[owner])
    return np.asarray((s.hi <= (r * r).lo).all(axis=1))


def _entry_enclosures(
    problem: LocalProblem,
    quantity: Quantity,
    lo: np.ndarray,
    hi: np.ndarray,
    owner: np.ndarray,
    domain: BallDomain,
) -> tuple[ival.Interval, np.ndarray, np.ndarray]:
    """Entry enclosures over box meet balls, shape (B, E); invalid mask; fault index.

    Each entry e is enclosed by the natural extension met with the mean-value form
    e(c) + sum_b min(box term_b, ball term_b): the linear term of block b ranges over the
    box, and also over the ball B(C_b; R_b) it must lie in, where it is at most
    grad_b . (C_b - c_b) + R_b |grad_b|. On boxes straddling a sphere the ball term removes
    the corners outside the set, so the overestimation stays second order there too.
    """
    full, values, n_entries = problem.programs(quantity)
    m = lo.shape[1]
    blocks, n = domain.center_lo.shape[1], domain.center_lo.shape[2]
    nat = full.evaluate(lo, hi)
    c = 0.5 * (lo + hi)
    c = np.minimum(np.maximum(c, lo), hi)
    at_c = values.evaluate(c, c)
    dx = _iv(lo, hi) - _iv(c)
    centre = _iv(domain.center_lo[owner].reshape(-1, m), domain.center_hi[owner].reshape(-1, m))
    offset = centre - _iv(c)  # C_b - c_b, per variable
    radius_hi = domain.radius_hi[owner]
    e_lo = nat.lo[:, :n_entries].copy()
    e_hi = nat.hi[:, :n_entries].copy()
    ok = ~(nat.invalid | at_c.invalid)
    for e in range(n_entries):
        up = ival.Interval(at_c.hi[:, e])
        down = ival.Interval(at_c.lo[:, e])
        for b in range(blocks):
            box_term = ival.Interval(np.zeros(lo.shape[0]))
            shift = ival.Interval(np.zeros(lo.shape[0]))
            mag2 = ival.Interval(np.zeros(lo.shape[0]))
            for v in range(b * n, (b + 1) * n):
                k = n_entries + e * m + v
                g = ival.Interval(nat.lo[:, k], nat.hi[:, k])
                box_term = box_term + g * ival.Interval(dx.lo[:, v], dx.hi[:, v])
                shift = shift + g * ival.Interval(offset.lo[:, v], offset.hi[:, v])
                mag = np.maximum(np.abs(nat.lo[:, k]), np.abs(nat.hi[:, k]))
                mag2 = mag2 + ival.sqr(ival.Interval(mag))
            reach = ival.sqrt(mag2) * ival.Interval(radius_hi[:, b])
            reach_hi = ival.Interval(np.asarray(reach.hi))
            ball_up = (ival.Interval(np.asarray(shift.hi)) + reach_hi).hi
            ball_down = (ival.Interval(np.asarray(shift.lo)) - reach_hi).lo
            up = up + ival.Interval(np.minimum(box_term.hi, ball_up))
            down = down + ival.Interval(np.maximum(box_term.lo, ball_down))
        e_lo[:, e] = np.where(ok, np.maximum(e_lo[:, e], down.lo), e_lo[:, e])
        e_hi[:, e] = np.where(ok, np.minimum(e_hi[:, e], up.hi), e_hi[:, e])
    return ival.Interval(e_lo, e_hi), nat.invalid, nat.fault


def _lambda_max_upper(n: int, entries: ival.Interval) -> np.ndarray:
    """Upper bound of lambda_max(G) over every symmetric G in the interval matrix."""

    def g(a: int, b: int) -> ival.Interval:
        a, b = min(a, b), max(a, b)
        k = a * n - a * (a - 1) // 2 + (b - a)
        return ival.Interval(entries.lo[:, k], entries.hi[:, k])

    if n == 1:
        return np.asarray(g(0, 0).hi)
    if n == 2:
        a, b, c = g(0, 0), g(0, 1), g(1, 1)
        half = ival.Interval(0.5)
        lam = (a + c) * half + ival.sqrt(ival.sqr((a - c) * half) + ival.sqr(b))
        return np.asarray(lam.hi)
    # Gershgorin over the interval matrix: rigorous for every n, tight when G is diagonal.
    bound = np.full(entries.lo.shape[0], -np.inf)
    for a in range(n):
        row = g(a, a)
        for b in range(n):
            if b != a:
                mag = np.maximum(np.abs(g(a, b).lo), np.abs(g(a, b).hi))
                row = row + ival.Interval(mag, mag)
        bound = np.maximum(bound, row.hi)
    if n == 3:
        bound = np.minimum(bound, _weyl_upper(entries, g))
    return bound


def _weyl_upper(entries: ival.Interval, get: Callable[[int, int], ival.Interval]) -> np.ndarray:
    """lambda_max <= lambda_max(mid G) + ||rad G||_F, lambda_max(mid G) verified by Sylvester."""
    n = 3
    batch = entries.lo.shape[0]
    mid = np.empty((batch, n, n))
    rad2 = ival.Interval(np.zeros(batch))
    for a in range(n):
        for b in range(n):
            e = get(a, b)
            mid[:, a, b] = 0.5 * (e.lo + e.hi)
            above = (_iv(e.hi) - _iv(mid[:, a, b])).hi
            below = (_iv(mid[:, a, b]) - _iv(e.lo)).hi
            rr = ival.Interval(np.maximum(above, below))
            rad2 = rad2 + rr * rr
    finite = np.asarray(np.isfinite(mid).all(axis=(1, 2)))
    safe = np.where(finite[:, None, None], mid, 0.0)
    est = np.linalg.eigvalsh(safe)[:, -1]
    shift = est + 1e-12 * np.abs(est) + 1e-300
    for _ in range(3):
        s = [
            [
                _iv(shift * (a == b) - mid[:, a, b]) if a != b else _iv(shift) - _iv(mid[:, a, a])
                for b in range(n)
            ]
            for a in range(n)
        ]
        d1 = s[0][0]
        d2 = s[0][0] * s[1][1] - s[0][1] * s[1][0]
        d3 = (
            s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1])
            - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
            + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0])
        )
        ok = (d1.lo > 0) & (d2.lo > 0) & (d3.lo > 0)
        if ok.all():
            break
        shift = np.where(ok, shift, shift + 1e-9 * np.abs(shift) + 1e-200)
    upper = (_iv(shift) + ival.sqrt(rad2)).hi
    return np.where(ok & finite, upper, np.inf)


def _phi_upper(problem: LocalProblem, quantity: Quantity, entries: ival.Interval) -> np.ndarray:
    if quantity is Quantity.M:
        return np.asarray(entries.hi[:, 0])
    return _lambda_max_upper(problem.n, entries)


def _phi_lower_at(problem: LocalProblem, quantity: Quantity, points: np.ndarray) -> np.ndarray:
    """Rigorous lower bounds of phi at the given points (Rayleigh quotients for L)."""
    _, values, _n_entries = problem.programs(quantity)
    out = values.evaluate(points, points)
    lower = np.where(out.invalid, -np.inf, 0.0)
    if quantity is Quantity.M:
        return np.where(out.invalid, -np.inf, out.lo[:, 0])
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
    num = ival.Interval(np.zeros(points.shape[0]))
    den = ival.Interval(np.zeros(points.shape[0]))
    k = 0
    for a in range(n):
        ua = _iv(u[:, a])
        den = den + ua * ua
        for b in range(a, n):
            gab = ival.Interval(out.lo[:, k], out.hi[:, k])
            term = ua * _iv(u[:, b]) * gab
            num = num + (term if a == b else term * ival.Interval(2.0))
            k += 1
    q = num / den
    return np.where(out.invalid, -np.inf, np.maximum(lower, np.asarray(q.lo)))


def maximise(
    problem: LocalProblem,
    quantity: Quantity,
    domain: BallDomain,
    settings: SearchSettings,
) -> SearchResult:
    """Rigorous enclosure of sup phi over each agent's product of balls.

    Returns, per agent of the group, ``phi_lower <= sup phi <= phi_upper`` with a witness
    point attaining ``phi_lower``, the number of boxes evaluated, and the bisection tree in
    preorder: ``L`` a leaf, ``P`` a pruned box, ``<d>.`` a split of dimension d at the
    midpoint (left half first).
    """
    n_agents = domain.center_lo.shape[0]
    lo0, hi0 = initial_boxes(domain)
    lo0.shape[1]
    ratio = (1.0 + settings.tol) ** 2
    phi_lower = np.full(n_agents, -np.inf)
    witness = 0.5 * (lo0 + hi0)
    leaf_upper = np.full(n_agents, -np.inf)
    boxes = np.zeros(n_agents, dtype=np.int64)
    fault = np.full(n_agents, -1, dtype=np.int64)
    # The tree, as node records: children or a leaf mark, built as boxes are processed.
    split_dim: list[int] = []
    children: list[tuple[int, int]] = []
    kind: list[str] = []

    def new_nodes(count: int) -> np.ndarray:
        start = len(kind)
        kind.extend(["?"] * count)
        split_dim.extend([-1] * count)
        children.extend([(-1, -1)] * count)
        return np.arange(start, start + count)

    lo, hi = lo0, hi0
    owner = np.arange(n_agents)
    node = new_nodes(n_agents)
    roots = node.copy()
    while lo.shape[0]:
        np.add.at(boxes, owner, 1)
        missed = _misses(lo, hi, owner, domain)
        for nd in node[missed]:
            kind[nd] = "P"
        keep = ~missed
        lo, hi, owner, node = lo[keep], hi[keep], owner[keep], node[keep]
        if not lo.shape[0]:
            break
        entries, invalid, box_fault = _entry_enclosures(problem, quantity, lo, hi, owner, domain)
        upper = _phi_upper(problem, quantity, entries)
        upper = np.where(invalid, np.inf, upper)
        # Candidate points: the centres, moved into the balls, verified to lie in the set.
        cand = _project(0.5 * (lo + hi), owner, domain)
        inside = _inside(cand, owner, domain)
        values = np.full(lo.shape[0], -np.inf)
        if inside.any():
            values[inside] = _phi_lower_at(problem, quantity, cand[inside])
        order = np.argsort(values)
        best_of = np.full(n_agents, -1)
        best_of[owner[order]] = order  # the last write per agent is its best candidate
        has = best_of >= 0
        improved = has & (values[np.maximum(best_of, 0)] > phi_lower)
        idx = best_of[improved]
        phi_lower[improved] = values[idx]
        witness[improved] = cand[idx]
        # Which boxes are done: upper within tolerance of the agent's best lower bound.
        target = np.where(phi_lower > 0, phi_lower * ratio, phi_lower)[owner]
        done = (upper <= target) | (upper <= 0)
        over = boxes[owner] >= settings.max_boxes
        stop = done | over
        for nd in node[stop]:
            kind[nd] = "L"
        np.maximum.at(leaf_upper, owner[stop], upper[stop])
        bad = stop & invalid
        if bad.any():
            fault[owner[bad]] = np.where(fault[owner[bad]] < 0, box_fault[bad], fault[owner[bad]])
        split = ~stop
        if not split.any():
            break
        slo, shi, sown, snode = lo[split], hi[split], owner[split], node[split]
        width = shi - slo
        dim = np.argmax(width, axis=1)
        rows = np.arange(slo.shape[0])
        mid = 0.5 * (slo[rows, dim] + shi[rows, dim])
        left_hi = shi.copy()
        left_hi[rows, dim] = mid
        right_lo = slo.copy()
        right_lo[rows, dim] = mid
        left_nodes = new_nodes(len(rows))
        right_nodes = new_nodes(len(rows))
        for k, nd in enumerate(snode):
            kind[nd] = "S"
            split_dim[nd] = int(dim[k])
            children[nd] = (int(left_nodes[k]), int(right_nodes[k]))
        lo = np.concatenate([slo, right_lo])
        hi = np.concatenate([left_hi, shi])
        owner = np.concatenate([sown, sown])
        node = np.concatenate([left_nodes, right_nodes])
    trees = [_encode(int(r), kind, split_dim, children) for r in roots]
    return SearchResult(phi_lower, leaf_upper, witness, boxes, trees, fault.tolist())


def _encode(
    root: int, kind: list[str], split_dim: list[int], children: list[tuple[int, int]]
) -> str:
    out: list[str] = []
    stack = [root]
    while stack:
        nd = stack.pop()
        if kind[nd] == "S":
            out.append(f"{split_dim[nd]}.")
            left, right = children[nd]
            stack.append(right)
            stack.append(left)
        else:
            out.append(kind[nd])
    return "".join(out)
