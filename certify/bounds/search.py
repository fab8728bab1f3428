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

from certify.kernel.interval_program import IntervalBatch
from certify.kernel.local_problem import LocalProblem, Quantity
from certify.kernel.outward import Iv, down, sum_down, sum_up, up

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


def _iv(lo: np.ndarray, hi: np.ndarray | None = None) -> Iv:
    """The intervals [lo, hi] of binary64 arrays (points when ``hi`` is None), as they are
    (every array wrapped here holds binary64 ends with lo <= hi by construction: box ends,
    enclosures already computed, exact points)."""
    lo = np.asarray(lo, dtype=float)
    return Iv(lo, lo if hi is None else np.asarray(hi, dtype=float))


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


def _entry_enclosures(
    problem: LocalProblem,
    quantity: Quantity,
    lo: np.ndarray,
    hi: np.ndarray,
    owner: np.ndarray,
    domain: BallDomain,
) -> tuple[Iv, np.ndarray, np.ndarray, np.ndarray]:
    """Entry enclosures over box meet balls, shape (B, E); invalid mask; fault; smear.

    The smear of variable v, sum over entries of |de/dv(X)| wid(X_v), estimates how much
    of the enclosure's width that variable causes; boxes are split where it is largest.

    Each entry e is enclosed by the natural extension met with the mean-value form
    e(x) in e(c) + G . (x - c) with G the interval gradient over the box. Splitting
    G = g + D with g its midpoint (a point) and |D_v| <= delta_v,

        e(x) <= e(c) + sum_b max_{x_b in box_b, ball_b} g_b.(x_b - c_b) + sum_v delta_v |x_v - c_v|,

    and the maximum of the fixed linear function over box_b meet ball_b is at most the smaller
    of its maxima over the box (sum |g_v| rad_v) and over the ball (g_b . (C_b - c_b) +
    R_b |g_b|). The last sum is second order in the box width, and near a maximiser on a
    sphere the ball term is too, so boxes straddling the boundary of the set are enclosed
    with second-order accuracy (likewise for the lower end).
    """
    full, values, n_entries = problem.programs(quantity)
    m = lo.shape[1]
    sm = domain.state_variables
    blocks, n = domain.center_lo.shape[1], domain.center_lo.shape[2]
    nat = full.evaluate(lo, hi)
    c = 0.5 * (lo + hi)
    c = np.minimum(np.maximum(c, lo), hi)
    at_c = values.evaluate(c, c)
    dx = _iv(lo, hi) - _iv(c)
    centre = _iv(domain.center_lo[owner].reshape(-1, sm), domain.center_hi[owner].reshape(-1, sm))
    offset = centre - _iv(c[:, :sm])  # C_b - c_b, per state variable
    radius_hi = domain.radius_hi[owner]
    e_lo = nat.lo[:, :n_entries].copy()  # box program: entries, gradients, (Hessian)
    e_hi = nat.hi[:, :n_entries].copy()
    # The box is invalid where an entry is; the mean-value form also needs the entries at the
    # centre and the gradients over the box (not defined at a kink of abs, say).
    invalid = np.asarray(nat.output_invalid[:, :n_entries].any(axis=1))
    ok = ~(
        invalid
        | at_c.output_invalid[:, :n_entries].any(axis=1)
        | nat.output_invalid[:, n_entries : n_entries + n_entries * m].any(axis=1)
    )
    lower, upper, smear = _mean_value(
        nat, at_c, ok, n_entries, dx, offset, radius_hi, sm, blocks, n
    )
    e_lo = np.where(ok[:, None], np.fmax(e_lo, lower), e_lo)
    e_hi = np.where(ok[:, None], np.fmin(e_hi, upper), e_hi)
    if quantity is Quantity.M:
        with np.errstate(invalid="ignore", over="ignore"):
            taylor = _taylor_upper(nat, at_c, n_entries, dx, offset, radius_hi, blocks, n)
        e_hi[:, 0] = np.where(ok, np.fmin(e_hi[:, 0], taylor), e_hi[:, 0])
    width = hi - lo
    smear = np.where(ok[:, None] & np.isfinite(smear), smear, width)
    smear = np.where((smear.max(axis=1) > 0)[:, None], smear, width)
    fault = np.where(invalid, nat.fault, -1)
    return _iv(e_lo, e_hi), invalid, fault, smear


def _mean_value(
    nat: IntervalBatch, at_c: IntervalBatch, ok: np.ndarray, n_entries: int, dx: Iv, offset: Iv,
    radius_hi: np.ndarray, sm: int, blocks: int, n: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The mean-value form's lower and upper ends of every entry (B, E) and the smear of
    every variable (B, m), from the box program ``nat`` and the entries ``at_c`` at the
    centre (see :func:`_entry_enclosures`)."""
    m = dx.lo.shape[1]
    dx_mag = np.maximum(np.abs(dx.lo), np.abs(dx.hi))
    # Gradients of sinh or cosh over wide boxes can be near the top of binary64: a product
    # that overflows is inf (the rigorous parts round outward through it, and smear is only a
    # splitting heuristic), so the overflow is not an error. An enclosure that comes out NaN
    # gives no information: fmin/fmax keep the natural one. All entries at once: arrays of
    # shape (boxes, entries, variables).
    with np.errstate(invalid="ignore", over="ignore"):
        columns = slice(n_entries, n_entries + n_entries * m)
        shape = (dx.lo.shape[0], n_entries, m)
        grad_lo, grad_hi = nat.lo[:, columns].reshape(shape), nat.hi[:, columns].reshape(shape)
        live = ok[:, None, None]
        g_mid = np.where(live, 0.5 * (grad_lo + grad_hi), 0.0)
        smear = np.where(
            live, np.maximum(np.abs(grad_lo), np.abs(grad_hi)) * dx_mag[:, None, :], 0.0
        ).sum(axis=1)
        spread = np.where(live, np.maximum(up(grad_hi - g_mid), up(g_mid - grad_lo)), 0.0)
        rem = sum_up(up(spread * dx_mag[:, None, :]), axis=2)
        g_iv = _iv(g_mid)
        box_up, box_down, ball_up, ball_down = _linear_terms(g_iv, dx, offset, radius_hi, blocks, n)
        up_terms = [at_c.hi[:, :n_entries, None], rem[..., None], np.minimum(box_up, ball_up)]
        down_terms = [
            at_c.lo[:, :n_entries, None],
            -rem[..., None],
            np.maximum(box_down, ball_down),
        ]
        if m > sm:  # the parameters' part of the linear term, over the box only
            up_terms.append(_parameter_term(g_iv, dx, sm, True)[..., None])
            down_terms.append(_parameter_term(g_iv, dx, sm, False)[..., None])
        upper = sum_up(np.concatenate(up_terms, axis=2), axis=2)
        lower = sum_down(np.concatenate(down_terms, axis=2), axis=2)
    return lower, upper, smear


def _parameter_term(g: Iv, dx: Iv, sm: int, upper: bool) -> np.ndarray:
    """Bound of sum_v g_v (x_v - c_v) over the box's parameter sides (variables sm..), per
    box and entry: ``g`` has shape (B, E, m), ``dx`` (B, m)."""
    lin = g[:, :, sm:] * dx[:, None, sm:]
    if upper:
        return sum_up(np.asarray(lin.hi), axis=2)
    return sum_down(np.asarray(lin.lo), axis=2)


def _linear_terms(
    g: Iv,
    dx: Iv,
    offset: Iv,
    radius_hi: np.ndarray,
    blocks: int,
    n: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per entry and block: bounds of g.(x_b - c_b) over the box and over the ball, each of
    shape (B, E, blocks), for gradients ``g`` of shape (B, E, m).

    Over the box: the interval sum of g_v dx_v. Over the ball B(C_b; R_b):
    g_b.(C_b - c_b) +- R_b |g_b|. Only the state variables (the first blocks * n) count.
    """
    batch, entries = g.lo.shape[0], g.lo.shape[1]
    sm = blocks * n
    g = g[:, :, :sm]
    lin_box = g * dx[:, None, :sm]
    lin_off = g * offset[:, None, :]
    shape = (batch, entries, blocks, n)
    box_up = sum_up(np.asarray(lin_box.hi).reshape(shape), axis=3)
    box_down = sum_down(np.asarray(lin_box.lo).reshape(shape), axis=3)
    shift_up = sum_up(np.asarray(lin_off.hi).reshape(shape), axis=3)
    shift_down = sum_down(np.asarray(lin_off.lo).reshape(shape), axis=3)
    norm2 = sum_up(np.asarray(g.sqr().hi).reshape(shape), axis=3)
    reach = up(up(np.sqrt(norm2)) * radius_hi[:, None, :])
    return box_up, box_down, up(shift_up + reach), down(shift_down - reach)


def _taylor_upper(
    nat: IntervalBatch,
    at_c: IntervalBatch,
    n_entries: int,
    dx: Iv,
    offset: Iv,
    radius_hi: np.ndarray,
    blocks: int,
    n: int,
) -> np.ndarray:
    """Second-order Taylor upper bound of phi = |f|^2 over box meet balls (M only).

    phi(x) <= phi(c) + max_{box, balls} grad phi(c).(x - c) + 1/2 max (x-c)^T H(X) (x-c),
    the linear term per block as in the mean-value form (box or ball, whichever is smaller),
    the quadratic one with dx_u^2 in [0, r_u^2] and dx_u dx_v in [-r_u r_v, r_u r_v]. Boxes
    where the Hessian is not defined get +inf (the other forms then decide).
    """
    m = dx.lo.shape[1]
    start = n_entries + n_entries * m
    h_lo, h_hi = nat.lo[:, start:], nat.hi[:, start:]
    r = np.maximum(np.abs(np.asarray(dx.lo)), np.abs(np.asarray(dx.hi)))
    g = _iv(at_c.lo[:, None, 1 : 1 + m], at_c.hi[:, None, 1 : 1 + m])
    box_up, _, ball_up, _ = _linear_terms(g, dx, offset, radius_hi, blocks, n)
    box_up, ball_up = box_up[:, 0], ball_up[:, 0]
    params = [_parameter_term(g, dx, blocks * n, True)] if m > blocks * n else []
    pairs_u, pairs_v = np.triu_indices(m)
    rr = np.asarray((_iv(r[:, pairs_u]) * _iv(r[:, pairs_v])).hi)
    diagonal = pairs_u == pairs_v
    h_mag = np.maximum(np.abs(h_lo), np.abs(h_hi))
    coeff = np.where(diagonal[None, :], 0.5 * np.maximum(h_hi, 0.0), h_mag)  # 0.5 x is exact
    quad = np.asarray((_iv(coeff) * _iv(rr)).hi)
    total = sum_up(
        np.concatenate([at_c.hi[:, :1], np.minimum(box_up, ball_up), *params, quad], axis=1),
        axis=1,
    )
    bad = nat.output_invalid[:, start:].any(axis=1) | at_c.invalid | np.isnan(total)
    return np.where(bad, np.inf, total)


def _lambda_max_upper(n: int, entries: Iv) -> np.ndarray:
    """Upper bound of lambda_max(G) over every symmetric G in the interval matrix.

    lambda_max(G) <= lambda_max(H) with H_aa = sup G_aa and H_ab = sup |G_ab| (for a unit u,
    u^T G u <= |u|^T H |u|), and lambda_max(H) is nondecreasing in every entry of H. For
    n = 2 this is exact: the closed form at the corner (sup a, sup |b|, sup c). For n >= 3 it
    is the smallest of three rigorous bounds: Gershgorin on H, a verified lambda_max(H), and
    Weyl's lambda_max(mid G) + ||rad G||_F, which converges to the supremum as boxes shrink.
    """

    def index(a: int, b: int) -> int:
        a, b = min(a, b), max(a, b)
        return a * n - a * (a - 1) // 2 + (b - a)

    hi = np.asarray(entries.hi)
    mag = np.maximum(np.abs(np.asarray(entries.lo)), np.abs(hi))
    if n == 1:
        return np.asarray(hi[:, 0])
    if n == 2:
        top, corner, bottom = _iv(hi[:, 0]), _iv(mag[:, 1]), _iv(hi[:, 2])
        mean, half_gap = (top + bottom).scale(0.5), (top - bottom).scale(0.5)
        lam = mean + (half_gap.sqr() + corner.sqr()).sqrt()
        return np.asarray(lam.hi)
    H = np.empty((hi.shape[0], n, n))
    for a in range(n):
        for b in range(n):
            H[:, a, b] = hi[:, index(a, a)] if a == b else mag[:, index(a, b)]
    row = _iv(H[:, :, 0])
    for b in range(1, n):
        row = row + _iv(H[:, :, b])
    gersh: np.ndarray = np.asarray(row.hi).max(axis=1)
    best = np.minimum(gersh, _verified_lambda_max(H))
    return np.asarray(np.minimum(best, _weyl_upper(entries, n)))


def _verified_lambda_max(S: np.ndarray) -> np.ndarray:
    """A verified upper bound of lambda_max of each symmetric point matrix S[k] (any n).

    A float estimate is raised slightly to s, and s I - S is shown positive definite by an
    LDL^T elimination in interval arithmetic whose every pivot is positive.
    """
    batch, n, _ = S.shape
    finite = np.isfinite(S).all(axis=(1, 2))
    safe = np.where(finite[:, None, None], S, 0.0)
    est = np.linalg.eigvalsh(safe)[:, -1]
    scale = np.abs(safe).max(axis=(1, 2)) + 1e-300
    shift = est + 1e-12 * scale
    ok = np.zeros(batch, dtype=bool)
    for _ in range(4):
        a = [
            [(_iv(shift) - _iv(safe[:, r, c])) if r == c else -_iv(safe[:, r, c]) for c in range(n)]
            for r in range(n)
        ]
        ok = np.ones(batch, dtype=bool)
        for k in range(n):
            pivot = a[k][k]
            ok &= np.asarray(pivot.lo) > 0
            safe_pivot = _iv(
                np.where(np.asarray(pivot.lo) > 0, pivot.lo, 1.0),
                np.where(np.asarray(pivot.lo) > 0, pivot.hi, 1.0),
            )
            for r in range(k + 1, n):
                factor = a[r][k] / safe_pivot
                for c in range(k + 1, n):
                    a[r][c] = a[r][c] - factor * a[k][c]
        if ok.all():
            break
        shift = np.where(ok, shift, shift + 1e-9 * scale)
    return np.where(ok & finite, shift, np.inf)


def _weyl_upper(entries: Iv, n: int) -> np.ndarray:
    """lambda_max over the interval matrix <= lambda_max(mid G) + ||rad G||_F (Weyl).

    Converges to the true supremum as the entry widths shrink, for every n.
    """
    batch = entries.lo.shape[0]
    mid = np.empty((batch, n, n))
    rad2 = _iv(np.zeros(batch))
    k = 0
    for a in range(n):
        for b in range(a, n):
            lo_ab, hi_ab = np.asarray(entries.lo[:, k]), np.asarray(entries.hi[:, k])
            m = 0.5 * (lo_ab + hi_ab)
            mid[:, a, b] = mid[:, b, a] = m
            r = _iv(np.maximum((_iv(hi_ab) - _iv(m)).hi, (_iv(m) - _iv(lo_ab)).hi))
            rad2 = rad2 + (r * r if a == b else (r * r).scale(2.0))
            k += 1
    return np.asarray((_iv(_verified_lambda_max(mid)) + rad2.sqrt()).hi)


def _phi_upper(problem: LocalProblem, quantity: Quantity, entries: Iv) -> np.ndarray:
    if quantity is Quantity.M:
        return np.asarray(entries.hi[:, 0])
    return _lambda_max_upper(problem.n, entries)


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
        entries, invalid, box_fault, smear = _entry_enclosures(
            self.problem, self.quantity, lo, hi, owner, self.domain
        )
        upper = np.where(invalid, np.inf, _phi_upper(self.problem, self.quantity, entries))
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
