"""Interval arithmetic on binary64 arrays, every end rounded outward by one step.

IEEE 754 rounds each +, -, *, / and square root to the nearest binary64 number, so the
exact result of one operation on binary64 operands lies within half a step of the rounded
result: moving a lower end at least one step down and an upper end at least one step up
(:func:`down`, :func:`up`) makes every result a rigorous enclosure. Overflow gives an infinite end
(still an enclosure), and a NaN end (inf - inf, 0 * inf) gives no information: the
branch and bound treats such a bound as missing, never as a bound.

Why not ival's classes, which the interval programs use through their C functions
(:mod:`certify.kernel.ival_rows`): each operation of ``ival.Interval`` on an array costs 30
to 60 microseconds of checks, broadcasting and pointer lookups before its C loop runs, and
the forms of the search (mean-value, Taylor, lambda_max bounds) take a few hundred of them
per evaluation of a few dozen boxes. Here an operation is two to eight NumPy calls (one to
five microseconds on such batches), at the price of two steps of width per operation, far
below the search's tolerances. The elementary functions stay CORE-MATH's, in the programs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Iv", "down", "point", "sum_down", "sum_up", "up"]

_INF = np.inf

#: The unit roundoff of binary64.
_UNIT = 2.0**-53


#: 2^-52 and the smallest subnormal: x + |x| 2^-52 + 2^-1074 is at least one step above x.
_EPS, _TINY = 2.0**-52, 5e-324


def up(x: np.ndarray) -> np.ndarray:
    """An upper end of a result rounded to nearest: at least one step above each element.

    For x in a binade [2^e, 2^(e+1)) the step (ulp) is 2^(e-52) <= |x| 2^-52, so
    fl(|x| 2^-52) >= ulp, and x + ulp is a binary64 number at most the sum: rounding to
    nearest is monotone, so the result is >= x + ulp >= the exact value, which lies within
    half a step of x. The 2^-1074 covers subnormals and 0 (an underflowed product). An end
    that overflowed to -inf comes out NaN, which the search reads as no bound. Four
    vectorised passes: ``np.nextafter`` costs about 20 ns an element on large arrays.
    """
    t = np.abs(x)
    t *= _EPS
    t += _TINY
    t += x
    return np.asarray(t)


def down(x: np.ndarray) -> np.ndarray:
    """A lower end of a result rounded to nearest: at least one step below (see :func:`up`)."""
    t = np.abs(x)
    t *= -_EPS
    t -= _TINY
    t += x
    return np.asarray(t)


def sum_up(x: np.ndarray, axis: int) -> np.ndarray:
    """An upper bound of the exact sum of ``x`` along ``axis`` (NaN sums are infinite).

    The recursive sum in binary64 errs by at most gamma_k sum |x| with gamma_k < 2 k u for
    k terms (Higham, Accuracy and Stability of Numerical Algorithms, Theorem 4.4); the bound
    adds twice that, and k + 1 smallest subnormals for underflow, then steps up once more.
    """
    k = x.shape[axis]
    with np.errstate(invalid="ignore", over="ignore"):
        s = np.sum(x, axis=axis)
        err = (4.0 * (k + 1) * _UNIT) * np.sum(np.abs(x), axis=axis) + (k + 1) * 5e-324
        out = up(s + err)
    return np.where(np.isnan(out), _INF, out)


def sum_down(x: np.ndarray, axis: int) -> np.ndarray:
    """A lower bound of the exact sum of ``x`` along ``axis`` (see :func:`sum_up`)."""
    return -sum_up(-x, axis)


@dataclass(frozen=True)
class Iv:
    """Intervals [lo, hi], one per element of two arrays of one shape."""

    lo: np.ndarray
    hi: np.ndarray

    def __add__(self, other: Iv) -> Iv:
        return Iv(down(self.lo + other.lo), up(self.hi + other.hi))

    def __neg__(self) -> Iv:
        return Iv(-self.hi, -self.lo)

    def __sub__(self, other: Iv) -> Iv:
        return Iv(down(self.lo - other.hi), up(self.hi - other.lo))

    def __mul__(self, other: Iv) -> Iv:
        a, b, c, d = self.lo, self.hi, other.lo, other.hi
        if c is d:  # times points (the mean-value form's gradients): two products
            p, q = a * c, b * c
        elif a is b:
            p, q = a * c, a * d
        else:
            p, q, r, s = a * c, a * d, b * c, b * d
            lo = np.minimum(np.minimum(p, q), np.minimum(r, s))
            hi = np.maximum(np.maximum(p, q), np.maximum(r, s))
            return Iv(down(lo), up(hi))
        return Iv(down(np.minimum(p, q)), up(np.maximum(p, q)))

    def __truediv__(self, other: Iv) -> Iv:
        """Quotients by intervals that exclude 0 (others give [-inf, inf])."""
        a, b = self.lo, self.hi
        with np.errstate(divide="ignore", invalid="ignore"):
            c, d = other.lo, other.hi
            p, q, r, s = a / c, a / d, b / c, b / d
            lo = np.minimum(np.minimum(p, q), np.minimum(r, s))
            hi = np.maximum(np.maximum(p, q), np.maximum(r, s))
        zero = (c <= 0) & (d >= 0)
        return Iv(np.where(zero, -_INF, down(lo)), np.where(zero, _INF, up(hi)))

    def scale(self, k: np.ndarray | float) -> Iv:
        """The intervals times the binary64 numbers ``k`` (points)."""
        p, q = self.lo * k, self.hi * k
        return Iv(down(np.minimum(p, q)), up(np.maximum(p, q)))

    @property
    def mag(self) -> np.ndarray:
        """max |x| over each interval (exact)."""
        return np.asarray(np.maximum(np.abs(self.lo), np.abs(self.hi)))

    def sqr(self) -> Iv:
        """x^2 over each interval."""
        low = np.where((self.lo > 0) | (self.hi < 0), np.minimum(self.lo**2, self.hi**2), 0.0)
        return Iv(np.where(low > 0, down(low), 0.0), up(self.mag**2))

    def sqrt(self) -> Iv:
        """The square root of the intervals' nonnegative parts."""
        low = np.maximum(down(np.sqrt(np.maximum(self.lo, 0.0))), 0.0)  # a root is >= 0
        return Iv(low, up(np.sqrt(np.maximum(self.hi, 0.0))))

    def __getitem__(self, key: Any) -> Iv:
        return Iv(self.lo[key], self.hi[key])


def point(x: np.ndarray) -> Iv:
    """The point intervals at the binary64 numbers ``x`` (one array for both ends)."""
    return Iv(x, x)
