"""Rigorous bounds of lambda_max(G) for G = A A^T, from enclosures of G's entries.

Given, per box, lower and upper ends of the entries of the symmetric n x n matrix G (its
upper triangle, row by row), :func:`lambda_max_upper` bounds lambda_max over every symmetric
matrix in that interval matrix, and :func:`lambda_max_lower` bounds lambda_max of a matrix
enclosed by balls from below (at a witness point). Everything is arb ball arithmetic on
object arrays (one element per box); floats are used only to choose test vectors and
shifts, and any choice gives a valid bound. Those floats come from elementwise IEEE
operations in a fixed order (no library eigensolver), so the bounds are the same on every
machine.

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
import numpy as np

from certify.check.arb_program import ArbArray, finite_mask, map_arb, power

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


def _smaller(x: ArbArray, y: ArbArray) -> ArbArray:
    out = np.empty(x.shape[0], dtype=object)
    out[:] = [smaller(a, b) for a, b in zip(x, y, strict=True)]
    return out


def _larger_magnitude(lo: ArbArray, up: ArbArray) -> ArbArray:
    out = np.empty(lo.shape[0], dtype=object)
    out[:] = [abs(a).max(abs(b)) for a, b in zip(lo, up, strict=True)]
    return out


def _floats(values: ArbArray) -> np.ndarray:
    return np.array([float(v.mid()) if v.is_finite() else np.inf for v in values], dtype=float)


def _power_vector(H: list[list[np.ndarray]], iterations: int = 40) -> list[np.ndarray]:
    """An approximate leading eigenvector of each symmetric float matrix (power iteration).

    The matrices are shifted by their Gershgorin radius so that the leading eigenvalue is
    the largest in magnitude. Elementwise IEEE operations in a fixed order: reproducible.
    """
    n = len(H)
    batch = H[0][0].shape[0]
    shift = np.zeros(batch)
    for a in range(n):
        row = np.zeros(batch)
        for b in range(n):
            row = row + np.abs(H[a][b])
        shift = np.maximum(shift, row)
    x = [np.ones(batch) for _ in range(n)]
    for _ in range(iterations):
        y = []
        for a in range(n):
            acc = shift * x[a]
            for b in range(n):
                acc = acc + H[a][b] * x[b]
            y.append(acc)
        norm = np.zeros(batch)
        for a in range(n):
            norm = np.maximum(norm, np.abs(y[a]))
        norm = np.where(norm > 0, norm, 1.0)
        x = [ya / norm for ya in y]
    return x


def lambda_max_upper(n: int, lo: Sequence[ArbArray], up: Sequence[ArbArray]) -> ArbArray:
    """Upper bounds (exact points) of lambda_max over each box's interval matrix.

    ``lo[k]``, ``up[k]`` are exact lower and upper ends of entry k of the upper triangle.
    A non-finite entry gives a non-finite bound.
    """
    if n == 1:
        return np.asarray(up[0])
    if n == 2:
        g00, g11 = up[0], up[2]
        g01 = _larger_magnitude(lo[1], up[1])
        lam = (g00 + g11) / 2 + map_arb(
            lambda v: v.nonnegative_part().sqrt(),
            map_arb(lambda v: power(v, 2), (g00 - g11) / 2) + g01 * g01,
        )
        return map_arb(lambda v: v.upper(), lam)
    batch = lo[0].shape[0]
    finite = np.ones(batch, dtype=bool)
    for k in range(len(lo)):
        finite &= finite_mask(lo[k]) & finite_mask(up[k])
    H = [
        [
            up[entry_index(n, a, a)] if a == b else _larger_magnitude(*_pair(lo, up, n, a, b))
            for b in range(n)
        ]
        for a in range(n)
    ]
    # Gershgorin on H.
    gersh: ArbArray | None = None
    for a in range(n):
        row: ArbArray = H[a][0]
        for b in range(1, n):
            row = row + H[a][b]
        row = map_arb(lambda v: v.upper(), row)
        gersh = row if gersh is None else _larger(gersh, row)
    assert gersh is not None  # noqa: S101 - n >= 3
    best = gersh
    # Collatz-Wielandt on H + s I (nonnegative off-diagonal): lambda_max <= max (H x)_a / x_a.
    Hf = [[np.where(finite, _floats(H[a][b]), 0.0) for b in range(n)] for a in range(n)]
    x = [np.maximum(v, 2.0**-20) for v in _power_vector(Hf)]
    xa = [_arbs(v) for v in x]
    cw: ArbArray | None = None
    for a in range(n):
        acc: ArbArray = H[a][0] * xa[0]
        for b in range(1, n):
            acc = acc + H[a][b] * xa[b]
        ratio = map_arb(lambda v: v.upper(), acc / xa[a])
        cw = ratio if cw is None else _larger(cw, ratio)
    assert cw is not None  # noqa: S101 - n >= 3
    best = _smaller(best, cw)
    best = _smaller(best, _weyl_upper(n, lo, up, finite))
    out = np.empty(batch, dtype=object)
    out[:] = [v if ok else flint.arb.nan() for v, ok in zip(best, finite, strict=True)]
    return out


def _pair(
    lo: Sequence[ArbArray], up: Sequence[ArbArray], n: int, a: int, b: int
) -> tuple[ArbArray, ArbArray]:
    k = entry_index(n, a, b)
    return lo[k], up[k]


def _larger(x: ArbArray, y: ArbArray) -> ArbArray:
    out = np.empty(x.shape[0], dtype=object)
    out[:] = [a if a >= b else b for a, b in zip(x, y, strict=True)]
    return out


def _arbs(values: np.ndarray) -> ArbArray:
    out = np.empty(values.shape[0], dtype=object)
    out[:] = [flint.arb(float(v)) for v in values]
    return out


def _weyl_upper(
    n: int, lo: Sequence[ArbArray], up: Sequence[ArbArray], finite: np.ndarray
) -> ArbArray:
    """lambda_max(mid G) + ||rad G||_F, lambda_max(mid G) verified by LDL^T of s I - mid G."""
    batch = lo[0].shape[0]
    mid = [
        [(lo[entry_index(n, a, b)] + up[entry_index(n, a, b)]) / 2 for b in range(n)]
        for a in range(n)
    ]
    rad2 = None
    for a in range(n):
        for b in range(a, n):
            k = entry_index(n, a, b)
            r = (up[k] - lo[k]) / 2
            term = r * r if a == b else 2 * r * r
            rad2 = term if rad2 is None else rad2 + term
    assert rad2 is not None  # noqa: S101
    mf = [[np.where(finite, _floats(mid[a][b]), 0.0) for b in range(n)] for a in range(n)]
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
    verified = np.full(batch, flint.arb.nan(), dtype=object)
    pending = finite.copy()
    for relative in (1e-12, 1e-9, 1e-6, 1e-3, 1e-1, 1.0):
        if not pending.any():
            break
        shift = _arbs(np.where(pending, estimate + relative * (scale + 1e-300), 0.0))
        ok = _positive_definite(n, shift, mid) & pending
        verified[ok] = shift[ok]
        pending &= ~ok
    root = map_arb(lambda v: v.nonnegative_part().sqrt(), rad2)
    return map_arb(lambda v: v.upper(), verified + root)


def _positive_definite(n: int, shift: ArbArray, mid: list[list[ArbArray]]) -> np.ndarray:
    """Whether s I - M is positive definite for every matrix in the balls (LDL^T pivots > 0)."""
    a = [[(shift - mid[r][c]) if r == c else -mid[r][c] for c in range(n)] for r in range(n)]
    batch = shift.shape[0]
    ok = np.ones(batch, dtype=bool)
    for k in range(n):
        pivot = a[k][k]
        positive = np.fromiter((bool(p > 0) for p in pivot), dtype=bool, count=batch)
        ok &= positive
        safe = pivot.copy()
        safe[~positive] = flint.arb(1)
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
