"""Upper bounds of phi over boxes met with products of balls, in three forms (batch intervals).

For a batch of boxes X (one per element of the object arrays) inside the bounding box of
the product of balls B(C_b; R_b) (one ball per variable block), each form encloses every
entry e of phi (:mod:`certify.check.quantities`) over X meet the balls:

- **natural**: the entries evaluated on the box;
- **mean value**: with c the box's midpoint and G the gradient over the box split as its
  midpoint g plus a remainder of radius delta,
  e(x) <= e(c) + sum_b max g_b.(x_b - c_b) + sum_v delta_v |x_v - c_v|, where the maximum of
  the linear term over block b is the smaller of its maxima over the box (sum |g_v| rad_v)
  and over the ball (g_b.(C_b - c_b) + R_b |g_b|); likewise from below;
- **Taylor** (M only): phi(x) <= phi(c) + max grad phi(c).(x - c) + 1/2 (x - c)^T H(X) (x - c),
  the linear term as above and the quadratic one from |x_v - c_v| <= rad_v;
- **norm** (M only, without parameters): |f(x)| <= |f(c)| + sum_b s_b rho_b, with s_b an
  upper bound of the spectral norm of the block J_b = D_{x_b} f over the box (from the
  entries of J_b J_b^T) and rho_b an upper bound of |x_b - c_b| over box_b meet ball_b (the
  smaller of the box's half-diagonal and |C_b - c_b| + R_b). For x in the box,
  f(x) - f(c) = integral over t in [0, 1] of sum_b J_b(c + t (x - c)) (x_b - c_b) dt, the
  segment lies in the box, and |J_b(z) u| <= s_b |u|. For an affine f with blocks that are
  multiples of the identity (consensus couplings) it is the exact supremum over the balls
  on a box around them, so such covers are one leaf.

Uncertain parameters are variables after the states with no ball: their part of the linear
term is taken over the box alone.

phi's upper bound then follows from the entries (:func:`certify.check.spectral.lambda_max_upper`).
A form that needs a quantity which is not finite on a box (a derivative that does not exist
at a kink of ``abs``, a singular expression) gives no bound there; the others still may.

A batch is enclosed at once: every quantity is an interval array with one element per box
(:mod:`certify.check.interval_batch`), and each sum or product of enclosures is an interval
operation, so every stated upper end is rounded upward.
"""

from __future__ import annotations

from dataclasses import dataclass

import ival
import numpy as np

from certify.check import interval_batch as ib
from certify.check.quantities import QuantityPrograms
from certify.check.spectral import lambda_max_upper

__all__ = ["FORMS", "BoxBatch", "domain_holds", "form_upper"]

#: The forms, cheapest first; a box is proven by the first one that bounds it low enough
#: (the norm form, two short programs, before the mean-value and Taylor forms, which need
#: phi's gradient and Hessian).
FORMS = ("natural", "norm", "mean_value", "taylor")


@dataclass
class BoxBatch:
    """Boxes with the balls of their domain, one row per box.

    Parameters
    ----------
    lo, hi
        Float arrays (B, m): the boxes.
    centers_lo, centers_hi
        Float arrays (B, m): binary64 ends around the exact centre C of the ball of each
        variable's block (0 for the parameters, which have no ball).
    radii_lo, radii_hi
        Float arrays (B, blocks): binary64 ends around the ball radii R_b.
    """

    lo: np.ndarray
    hi: np.ndarray
    centers_lo: np.ndarray
    centers_hi: np.ndarray
    radii_lo: np.ndarray
    radii_hi: np.ndarray

    def __post_init__(self) -> None:
        m = self.lo.shape[1]
        mid = np.minimum(np.maximum(0.5 * (self.lo + self.hi), self.lo), self.hi)
        self.box = [ival.Interval(self.lo[:, v], self.hi[:, v]) for v in range(m)]
        self.point = [ib.point(mid[:, v]) for v in range(m)]
        self.dx = [self.box[v] - self.point[v] for v in range(m)]
        # Upper bounds of |x_v - c_v| as point intervals (so that products round outward).
        self.dx_mag = [ib.point(d.mag) for d in self.dx]
        self.offset = [
            ival.Interval(self.centers_lo[:, v], self.centers_hi[:, v]) - self.point[v]
            for v in range(m)
        ]
        self.radius = [
            ival.Interval(self.radii_lo[:, b], self.radii_hi[:, b])
            for b in range(self.radii_lo.shape[1])
        ]

    def subset(self, keep: np.ndarray) -> BoxBatch:
        """The boxes selected by the boolean mask ``keep``."""
        return BoxBatch(
            self.lo[keep],
            self.hi[keep],
            self.centers_lo[keep],
            self.centers_hi[keep],
            self.radii_lo[keep],
            self.radii_hi[keep],
        )


def _linear_max(
    g: list[ib.Intervals], batch: BoxBatch, n: int, blocks: int, upper: bool
) -> ib.Intervals:
    """sum_b of max (or min) of g_b.(x_b - c_b) over box_b meet ball_b, per box.

    Each block's term is the better of the box's and the ball's bound (a bound that is not
    finite loses), returned as point intervals whose sum is then rounded outward.
    """
    total: ib.Intervals | None = None
    for b in range(blocks):
        idx = range(b * n, (b + 1) * n)
        box_term = ib.total([g[v] * batch.dx[v] for v in idx])
        shift = ib.total([g[v] * batch.offset[v] for v in idx])
        norm = ival.sqrt(ib.total([ival.sqr(g[v]) for v in idx]))
        if upper:
            ball_end = np.asarray((shift + batch.radius[b] * norm).hi)
            best = np.fmin(np.asarray(box_term.hi), ball_end)
        else:
            ball_end = np.asarray((shift - batch.radius[b] * norm).lo)
            best = np.fmax(np.asarray(box_term.lo), ball_end)
        term = ib.point(best)
        total = term if total is None else total + term
    assert total is not None  # noqa: S101 - at least one block
    # The parameters' sides: the linear term over the box only.
    for v in range(blocks * n, len(g)):
        lin = g[v] * batch.dx[v]
        total = total + ib.point(np.asarray(lin.hi if upper else lin.lo))
    return total


def _entry_ends_natural(
    q: QuantityPrograms, batch: BoxBatch
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    values = q.entries.evaluate_intervals(batch.box)
    return [np.asarray(v.lo) for v in values], [np.asarray(v.hi) for v in values]


def _entry_ends_mean_value(
    q: QuantityPrograms, batch: BoxBatch
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    m = q.m
    at_c = q.entries.evaluate_intervals(batch.point)
    grads = q.gradients.evaluate_intervals(batch.box)
    lows, ups = [], []
    for e, centre in enumerate(at_c):
        g = grads[e * m : (e + 1) * m]
        # G = g_mid + a remainder whose magnitude is at most delta (rounded up).
        g_mid = [ib.point(np.asarray(gv.mid)) for gv in g]
        delta = [ib.point((gv - gm).mag) for gv, gm in zip(g, g_mid, strict=True)]
        rem = ib.total([delta[v] * batch.dx_mag[v] for v in range(m)])
        up = centre + _linear_max(g_mid, batch, q.n, q.blocks, True) + rem
        lo = centre + _linear_max(g_mid, batch, q.n, q.blocks, False) - rem
        bad = ~(np.isfinite(np.asarray(lo.lo)) & np.isfinite(np.asarray(up.hi)))
        lows.append(np.where(bad, np.nan, np.asarray(lo.lo)))
        ups.append(np.where(bad, np.nan, np.asarray(up.hi)))
    return lows, ups


def _taylor_upper(q: QuantityPrograms, batch: BoxBatch) -> np.ndarray:
    if q.hessian is None or q.phi_and_gradient is None:  # pragma: no cover - M only
        raise ValueError("The Taylor form applies to M only.")
    m = q.m
    at_c = q.phi_and_gradient.evaluate_intervals(batch.point)
    hess = q.hessian.evaluate_intervals(batch.box)
    bad = np.zeros(batch.lo.shape[0], dtype=bool)
    for v in [*at_c, *hess]:
        bad |= ~ib.finite(v)
    total = at_c[0] + _linear_max(at_c[1:], batch, q.n, q.blocks, True)
    k = 0
    for u in range(m):
        for v in range(u, m):
            h = hess[k]
            k += 1
            if u == v:
                coeff = ib.point(np.maximum(np.asarray(h.hi), 0.0)) / 2
                total = total + coeff * ival.sqr(batch.dx_mag[u])
            else:
                total = total + ib.point(h.mag) * batch.dx_mag[u] * batch.dx_mag[v]
    return np.where(bad, np.nan, np.asarray(total.hi))


def _norm_upper(q: QuantityPrograms, batch: BoxBatch) -> np.ndarray:
    if q.values is None or q.block_grams is None:  # pragma: no cover - M only
        raise ValueError("The norm form applies to M only.")
    n, blocks = q.n, q.blocks
    at_c = q.values.evaluate_intervals(batch.point)
    total = ival.sqrt(ib.total([ival.sqr(v) for v in at_c]))
    grams = q.block_grams.evaluate_intervals(batch.box)
    bad = ~ib.finite(total)
    width = n * (n + 1) // 2
    for b in range(blocks):
        entries = grams[b * width : (b + 1) * width]
        for v in entries:
            bad |= ~ib.finite(v)
        lam = lambda_max_upper(
            n, [np.asarray(v.lo) for v in entries], [np.asarray(v.hi) for v in entries]
        )
        scale = ival.sqrt(ib.point(np.where(np.isfinite(lam), np.maximum(lam, 0.0), 0.0)))
        bad |= ~np.isfinite(lam)
        idx = range(b * n, (b + 1) * n)
        half_diagonal = ival.sqrt(ib.total([ival.sqr(batch.dx_mag[v]) for v in idx]))
        to_ball = ival.sqrt(ib.total([ival.sqr(batch.offset[v]) for v in idx])) + batch.radius[b]
        reach = ib.point(np.fmin(np.asarray(half_diagonal.hi), np.asarray(to_ball.hi)))
        total = total + scale * reach
    out = np.asarray(ival.sqr(total).hi)
    return np.where(bad, np.nan, out)


def form_upper(q: QuantityPrograms, form: str, batch: BoxBatch) -> np.ndarray:
    """Upper bounds of phi on each box (float64, rounded up; NaN where the form gives none)."""
    if form == "norm":
        if q.values is None or q.parameters:
            return np.full(batch.lo.shape[0], np.nan)
        out = _norm_upper(q, batch)
    elif form == "taylor":
        if q.hessian is None:
            return np.full(batch.lo.shape[0], np.nan)
        out = _taylor_upper(q, batch)
    else:
        lows, ups = (_entry_ends_natural if form == "natural" else _entry_ends_mean_value)(q, batch)
        out = ups[0] if q.kind == "M" else lambda_max_upper(q.n, lows, ups)
    out = np.asarray(out, dtype=float)
    return np.where(np.isfinite(out), out, np.nan)


def domain_holds(q: QuantityPrograms, batch: BoxBatch) -> np.ndarray:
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
