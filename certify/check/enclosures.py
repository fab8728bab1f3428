"""Upper bounds of phi over boxes met with products of balls, in three forms (arb).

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
  the linear term as above and the quadratic one from |x_v - c_v| <= rad_v.

Uncertain parameters are variables after the states with no ball: their part of the linear
term is taken over the box alone.

phi's upper bound then follows from the entries (:func:`certify.check.spectral.lambda_max_upper`).
A form that needs a quantity which is not finite on a box (a derivative that does not exist
at a kink of ``abs``, a singular expression) gives no bound there; the others still may.
"""

from __future__ import annotations

from dataclasses import dataclass

import flint
import numpy as np

from certify.check.arb_program import ArbArray, finite_mask, map_arb
from certify.check.quantities import QuantityPrograms
from certify.check.spectral import lambda_max_upper, smaller

__all__ = ["FORMS", "BoxBatch", "form_upper"]

#: The forms, cheapest first; a box is proven by the first one that bounds it low enough.
FORMS = ("natural", "mean_value", "taylor")


def _upper(x: flint.arb) -> flint.arb:
    return x.upper()


def _lower(x: flint.arb) -> flint.arb:
    return x.lower()


def _column(values: np.ndarray) -> ArbArray:
    out = np.empty(values.shape[0], dtype=object)
    out[:] = [flint.arb(float(v)) for v in values]
    return out


@dataclass
class BoxBatch:
    """Boxes with the balls of their domain, as arb object arrays (one element per box).

    Parameters
    ----------
    lo, hi
        Float arrays (B, m): the boxes.
    centers
        Object array (B, m): the exact centre C of the ball of each variable's block (0 for
        the parameters, which have no ball).
    radii
        Object array (B, blocks): the ball radii R_b.
    """

    lo: np.ndarray
    hi: np.ndarray
    centers: np.ndarray
    radii: np.ndarray

    def __post_init__(self) -> None:
        m = self.lo.shape[1]
        mid = np.minimum(np.maximum(0.5 * (self.lo + self.hi), self.lo), self.hi)
        self.box = [self._ball(v) for v in range(m)]
        self.point = [_column(mid[:, v]) for v in range(m)]
        self.dx = [self.box[v] - self.point[v] for v in range(m)]
        self.dx_mag = [map_arb(lambda x: x.abs_upper(), d) for d in self.dx]
        self.offset = [self.centers[:, v] - self.point[v] for v in range(m)]

    def _ball(self, v: int) -> ArbArray:
        out = np.empty(self.lo.shape[0], dtype=object)
        out[:] = [
            flint.arb(a).union(flint.arb(b))
            for a, b in zip(self.lo[:, v].tolist(), self.hi[:, v].tolist(), strict=True)
        ]
        return out

    def subset(self, keep: np.ndarray) -> BoxBatch:
        """The boxes selected by the boolean mask ``keep``."""
        return BoxBatch(self.lo[keep], self.hi[keep], self.centers[keep], self.radii[keep])


def _total(terms: list[ArbArray]) -> ArbArray:
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _linear_max(g: list[ArbArray], batch: BoxBatch, n: int, blocks: int, upper: bool) -> ArbArray:
    """sum_b of max (or min) of g_b.(x_b - c_b) over box_b meet ball_b, per box."""
    total: ArbArray | None = None
    for b in range(blocks):
        idx = range(b * n, (b + 1) * n)
        box_term: ArbArray = _total([g[v] * batch.dx[v] for v in idx])
        shift = _total([g[v] * batch.offset[v] for v in idx])
        norm = map_arb(lambda x: x.sqrt(), _total([g[v] * g[v] for v in idx]))
        if upper:
            ball_term = map_arb(_upper, shift + batch.radii[:, b] * norm)
            term = np.empty(box_term.shape[0], dtype=object)
            term[:] = [smaller(x.upper(), y) for x, y in zip(box_term, ball_term, strict=True)]
        else:
            ball_term = map_arb(_lower, shift - batch.radii[:, b] * norm)
            term = np.empty(box_term.shape[0], dtype=object)
            term[:] = [-smaller(-x.lower(), -y) for x, y in zip(box_term, ball_term, strict=True)]
        total = term if total is None else total + term
    assert total is not None  # noqa: S101 - at least one block
    # The parameters' sides: the linear term over the box only.
    for v in range(blocks * n, len(g)):
        lin = g[v] * batch.dx[v]
        total = total + map_arb(_upper if upper else _lower, lin)
    return total


def _entry_ends_natural(
    q: QuantityPrograms, batch: BoxBatch
) -> tuple[list[ArbArray], list[ArbArray]]:
    values = q.entries.evaluate(batch.box)
    return [map_arb(_lower, v) for v in values], [map_arb(_upper, v) for v in values]


def _entry_ends_mean_value(
    q: QuantityPrograms, batch: BoxBatch
) -> tuple[list[ArbArray], list[ArbArray]]:
    m = q.m
    at_c = q.entries.evaluate(batch.point)
    grads = q.gradients.evaluate(batch.box)
    lows, ups = [], []
    for e, centre in enumerate(at_c):
        g = grads[e * m : (e + 1) * m]
        g_mid = [map_arb(lambda x: flint.arb(x.mid()), gv) for gv in g]
        g_rad = [map_arb(lambda x: flint.arb(x.rad()), gv) for gv in g]
        rem = sum((g_rad[v] * batch.dx_mag[v] for v in range(m)), flint.arb(0))
        up = centre + _linear_max(g_mid, batch, q.n, q.blocks, True) + rem
        lo = centre + _linear_max(g_mid, batch, q.n, q.blocks, False) - rem
        lows.append(map_arb(_lower, lo))
        ups.append(map_arb(_upper, up))
    return lows, ups


def _taylor_upper(q: QuantityPrograms, batch: BoxBatch) -> ArbArray:
    if q.hessian is None or q.phi_and_gradient is None:  # pragma: no cover - M only
        raise ValueError("The Taylor form applies to M only.")
    m = q.m
    at_c = q.phi_and_gradient.evaluate(batch.point)
    hess = q.hessian.evaluate(batch.box)
    total = at_c[0] + _linear_max(at_c[1:], batch, q.n, q.blocks, True)
    k = 0
    for u in range(m):
        for v in range(u, m):
            h = hess[k]
            k += 1
            if u == v:
                coeff = map_arb(lambda x: (x.upper() / 2).nonnegative_part().upper(), h)
                total = total + coeff * batch.dx_mag[u] * batch.dx_mag[u]
            else:
                total = (
                    total
                    + map_arb(lambda x: x.abs_upper(), h) * batch.dx_mag[u] * (batch.dx_mag[v])
                )
    return map_arb(_upper, total)


def form_upper(q: QuantityPrograms, form: str, batch: BoxBatch) -> ArbArray:
    """Upper bounds (exact points, NaN where the form gives none) of phi on each box."""
    if form == "taylor":
        if q.hessian is None:
            return np.full(batch.lo.shape[0], flint.arb.nan(), dtype=object)
        out = _taylor_upper(q, batch)
    else:
        lows, ups = (_entry_ends_natural if form == "natural" else _entry_ends_mean_value)(q, batch)
        out = ups[0] if q.kind == "M" else lambda_max_upper(q.n, lows, ups)
    ok = finite_mask(out)
    if not ok.all():
        out = out.copy()
        out[~ok] = flint.arb.nan()
    return out
