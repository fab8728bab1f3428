"""The search's enclosures of phi on a batch of boxes: the natural, mean-value and Taylor
forms of the Jacobian entries, and upper bounds of lambda_max of their Gram matrices."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from certify.kernel.interval_program import IntervalBatch
from certify.kernel.local_problem import LocalProblem, Quantity
from certify.kernel.outward import Iv, down, sum_down, sum_up, up

if TYPE_CHECKING:
    from certify.bounds.search import BallDomain

__all__ = ["as_intervals", "entry_enclosures", "phi_upper"]


def as_intervals(lo: np.ndarray, hi: np.ndarray | None = None) -> Iv:
    """The intervals [lo, hi] of binary64 arrays (points when ``hi`` is None), as they are
    (every array wrapped here holds binary64 ends with lo <= hi by construction: box ends,
    enclosures already computed, exact points)."""
    lo = np.asarray(lo, dtype=float)
    return Iv(lo, lo if hi is None else np.asarray(hi, dtype=float))


_iv = as_intervals


def entry_enclosures(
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
        top, corner, bottom = (
            _iv(hi[:, 0]),
            _iv(mag[:, 1]),
            _iv(hi[:, 2]),
        )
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
            r = _iv(
                np.maximum(
                    (_iv(hi_ab) - _iv(m)).hi,
                    (_iv(m) - _iv(lo_ab)).hi,
                )
            )
            rad2 = rad2 + (r * r if a == b else (r * r).scale(2.0))
            k += 1
    return np.asarray((_iv(_verified_lambda_max(mid)) + rad2.sqrt()).hi)


def phi_upper(problem: LocalProblem, quantity: Quantity, entries: Iv) -> np.ndarray:
    if quantity is Quantity.M:
        return np.asarray(entries.hi[:, 0])
    return _lambda_max_upper(problem.n, entries)
