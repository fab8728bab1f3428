"""Rigorous bounds of lambda_max(G) for G = A A^T, from enclosures of G's entries.

Given, per box, lower and upper ends of the entries of the symmetric n x n matrix G (its
upper triangle, row by row), :func:`lambda_max_upper` bounds lambda_max over every symmetric
matrix in that interval matrix, and :func:`lambda_max_lower` bounds lambda_max of a matrix
enclosed by balls from below (at a witness point). The upper bounds are interval arithmetic
on arrays (one element per box, :mod:`certify.check.interval_batch`), the lower bound arb
ball arithmetic; floats are used only to choose test vectors and shifts, and any choice
gives a valid bound. Those floats come from elementwise IEEE operations in a fixed order
(no library eigensolver), so the bounds are the same on every machine.

- n = 1: the entry itself; n = 2: the closed form at the corner (sup a, sup |b|, sup c),
  which is exact (lambda_max is nondecreasing in a, c and |b|).
- n >= 3: the smallest of Gershgorin's bound on H (H_aa = sup G_aa, H_ab = sup |G_ab|;
  lambda_max(G) <= lambda_max(H)), the Collatz-Wielandt bound max_a (H x)_a / x_a for a
  positive x, and Weyl's lambda_max(mid G) + ||rad G||_F with lambda_max(mid G) <= s shown by
  a positive LDL^T factorisation of s I - mid G.
"""

from __future__ import annotations

from collections.abc import Sequence

import flint
import ival
import numpy as np

from certify.check import interval_batch as ib
from certify.check.arb_functions import power

__all__ = ["entry_index", "lambda_max_lower", "lambda_max_upper", "smaller"]


def entry_index(n: int, a: int, b: int) -> int:
    """Position of G[a, b] in the upper triangle, row by row."""
    a, b = min(a, b), max(a, b)
    return a * n - a * (a - 1) // 2 + (b - a)


def smaller(x: flint.arb, y: flint.arb) -> flint.arb:
    """The smaller of two upper bounds (exact points); a non-finite one loses."""
    if not x.is_finite():
        return y
    if not y.is_finite():
        return x
    return x if x <= y else y


def _power_vector(H: list[list[np.ndarray]], iterations: int = 40) -> list[np.ndarray]:
    """An approximate leading eigenvector of each symmetric float matrix (power iteration).

    The matrices are shifted by their Gershgorin radius so that the leading eigenvalue is
    the largest in magnitude. Elementwise IEEE operations in a fixed order: reproducible
    (each row of the product is summed over the columns in order, every row and matrix of
    the batch at once).
    """
    n = len(H)
    if H[0][0].shape[0] == 1:  # one matrix (a witness): the same operations on Python floats
        return [
            np.array([v])
            for v in _power_vector_one([[float(h[0]) for h in row] for row in H], iterations)
        ]
    M = np.stack([np.stack(row, axis=-1) for row in H], axis=-2)  # (batch, n, n): M[k, a, b]
    shift = np.abs(M[:, :, 0])
    for b in range(1, n):
        shift = shift + np.abs(M[:, :, b])
    shift = shift.max(axis=1)[:, None]
    x = np.ones((M.shape[0], n))
    for _ in range(iterations):
        y = shift * x
        for b in range(n):
            y = y + M[:, :, b] * x[:, b : b + 1]
        norm = np.abs(y).max(axis=1)[:, None]
        x = y / np.where(norm > 0, norm, 1.0)
    return [x[:, a] for a in range(n)]


def _power_vector_one(H: list[list[float]], iterations: int) -> list[float]:
    """:func:`_power_vector` of one matrix: the same IEEE operations in the same order."""
    n = len(H)
    shift = max(sum((abs(H[a][b]) for b in range(1, n)), abs(H[a][0])) for a in range(n))
    x = [1.0] * n
    for _ in range(iterations):
        y = []
        for a in range(n):
            acc = shift * x[a]
            for b in range(n):
                acc = acc + H[a][b] * x[b]
            y.append(acc)
        norm = max(abs(v) for v in y)
        norm = norm if norm > 0 else 1.0
        x = [v / norm for v in y]
    return x


def lambda_max_upper(n: int, lo: Sequence[np.ndarray], up: Sequence[np.ndarray]) -> np.ndarray:
    """Upper bounds (float64, rounded up) of lambda_max over each box's interval matrix.

    ``lo[k]``, ``up[k]`` are float arrays of exact lower and upper ends of entry k of the
    upper triangle (one element per box). A non-finite entry gives NaN.
    """
    lo = [np.asarray(v, dtype=float) for v in lo]
    up = [np.asarray(v, dtype=float) for v in up]
    batch = lo[0].shape[0]
    finite = np.ones(batch, dtype=bool)
    for k in range(len(lo)):
        finite &= np.isfinite(lo[k]) & np.isfinite(up[k])
    if n == 1:
        return np.where(finite, up[0], np.nan)
    if n == 2:
        g00, g11 = ib.point(up[0]), ib.point(up[2])
        g01 = ib.point(np.maximum(np.abs(lo[1]), np.abs(up[1])))
        lam = (g00 + g11) / 2 + ival.sqrt(ival.sqr((g00 - g11) / 2) + ival.sqr(g01))
        return np.where(finite, np.asarray(lam.hi), np.nan)
    safe_lo = [np.where(finite, v, 0.0) for v in lo]
    safe_up = [np.where(finite, v, 0.0) for v in up]
    # H: the entrywise upper bounds (diagonal) and magnitudes (off the diagonal), exact.
    Hf = [
        [
            safe_up[entry_index(n, a, a)]
            if a == b
            else np.maximum(
                np.abs(safe_lo[entry_index(n, a, b)]), np.abs(safe_up[entry_index(n, a, b)])
            )
            for b in range(n)
        ]
        for a in range(n)
    ]
    H = [[ib.point(h) for h in row] for row in Hf]
    # Gershgorin on H.
    gersh = np.full(batch, -np.inf)
    for a in range(n):
        gersh = np.maximum(gersh, np.asarray(ib.total(H[a]).hi))
    best = gersh
    # Collatz-Wielandt on H + s I (nonnegative off-diagonal): lambda_max <= max (H x)_a / x_a.
    x = [ib.point(np.maximum(v, 2.0**-20)) for v in _power_vector(Hf)]
    cw = np.full(batch, -np.inf)
    for a in range(n):
        acc = ib.total([H[a][b] * x[b] for b in range(n)])
        cw = np.maximum(cw, np.asarray((acc / x[a]).hi))
    best = np.fmin(best, cw)
    best = np.fmin(best, _weyl_upper(n, safe_lo, safe_up, finite))
    return np.where(finite, best, np.nan)


def _weyl_upper(
    n: int, lo: Sequence[np.ndarray], up: Sequence[np.ndarray], finite: np.ndarray
) -> np.ndarray:
    """lambda_max(mid G) + ||rad G||_F, lambda_max(mid G) verified by LDL^T of s I - mid G.

    ``mid`` and ``rad`` are enclosed as intervals, so the interval matrix [mid - rad,
    mid + rad] holds [lo, up] and the bound covers every matrix in it.
    """
    batch = lo[0].shape[0]
    mid = [
        [
            (ib.point(lo[entry_index(n, a, b)]) + ib.point(up[entry_index(n, a, b)])) / 2
            for b in range(n)
        ]
        for a in range(n)
    ]
    rad2: ib.Intervals | None = None
    for a in range(n):
        for b in range(a, n):
            k = entry_index(n, a, b)
            r = (ib.point(up[k]) - ib.point(lo[k])) / 2
            term = ival.sqr(r) if a == b else 2 * ival.sqr(r)
            rad2 = term if rad2 is None else rad2 + term
    assert rad2 is not None  # noqa: S101
    mf = [
        [
            np.where(finite, 0.5 * (lo[entry_index(n, a, b)] + up[entry_index(n, a, b)]), 0.0)
            for b in range(n)
        ]
        for a in range(n)
    ]
    x = _power_vector(mf)
    num = np.zeros(batch)
    den = np.zeros(batch)
    for a in range(n):
        den = den + x[a] * x[a]
        for b in range(n):
            num = num + x[a] * mf[a][b] * x[b]
    estimate = num / np.where(den > 0, den, 1.0)
    scale = np.zeros(batch)
    for a in range(n):
        for b in range(n):
            scale = np.maximum(scale, np.abs(mf[a][b]))
    verified = np.full(batch, np.nan)
    pending = finite.copy()
    for relative in (1e-12, 1e-9, 1e-6, 1e-3, 1e-1, 1.0):
        if not pending.any():
            break
        shift = np.where(pending, estimate + relative * (scale + 1e-300), 0.0)
        ok = _positive_definite(n, shift, mid) & pending
        verified[ok] = shift[ok]
        pending &= ~ok
    root = ival.sqrt(rad2)
    return np.asarray((ib.point(verified) + root).hi)


def _positive_definite(n: int, shift: np.ndarray, mid: list[list[ib.Intervals]]) -> np.ndarray:
    """Whether s I - M is positive definite for every matrix M in the intervals (LDL^T
    pivots > 0, in interval arithmetic)."""
    s = ib.point(shift)
    a = [[(s - mid[r][c]) if r == c else -mid[r][c] for c in range(n)] for r in range(n)]
    batch = shift.shape[0]
    ok = np.ones(batch, dtype=bool)
    for k in range(n):
        pivot = a[k][k]
        positive = np.asarray(pivot.lo) > 0
        ok &= positive
        safe = ival.Interval(np.where(positive, pivot.lo, 1.0), np.where(positive, pivot.hi, 1.0))
        for r in range(k + 1, n):
            factor = a[r][k] / safe
            for c in range(k + 1, n):
                a[r][c] = a[r][c] - factor * a[k][c]
    return ok


def lambda_max_lower(n: int, entries: Sequence[flint.arb]) -> flint.arb:
    """A lower bound (exact point) of lambda_max(G) for every G in the entry balls.

    n = 1, 2: the closed form; n >= 3: the Rayleigh quotient at a power-iteration vector.
    """
    if n == 1:
        return entries[0].lower()
    if n == 2:
        e00, e01, e11 = entries
        radicand = power((e00 - e11) / 2, 2) + e01 * e01
        return ((e00 + e11) / 2 + radicand.nonnegative_part().sqrt()).lower()
    G = [[entries[entry_index(n, r, c)] for c in range(n)] for r in range(n)]
    Gf = [[np.array([float(G[r][c].mid())]) for c in range(n)] for r in range(n)]
    u = [flint.arb(float(v[0])) for v in _power_vector(Gf)]
    num = flint.arb(0)
    den = flint.arb(0)
    for r in range(n):
        den = den + u[r] * u[r]
        for c in range(n):
            num = num + u[r] * G[r][c] * u[c]
    if not den > 0:
        return flint.arb(0)
    return (num / den).lower()
