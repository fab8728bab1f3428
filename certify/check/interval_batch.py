"""The checker's batch arithmetic: intervals over NumPy arrays, with the checker's domain rules.

A cover has thousands of leaf boxes; enclosing them one arb ball at a time costs a Python
call per operation and box. Here a batch of boxes is one pair of float64 arrays (lower and
upper ends), and every operation is one call of ``ival`` (crnumerics' IEEE 1788.1 interval
library over NumPy arrays, whose functions are CORE-MATH's, correctly rounded; the ``acc_``
forms used for the elementary functions enclose the exact range within one ulp of the
tightest), so each result encloses the exact range of the operation over the operands'
intervals. Nothing here rounds by hand.

The checker's rules for leaving a function's domain, which IEEE 1788 does not apply by
itself (its ``sqrt([-1, 4])`` is ``[0, 2]``, the square root restricted to its domain): a
square root, an even-denominator power or a logarithm of an interval reaching below its
domain, a division by (a negative power of) an interval that contains 0, a pole of ``tan``
inside an interval, a real power of an interval that reaches 0, give the empty interval
(both ends NaN), and every later operation on it stays empty, so the box is recognised at the
outputs (:func:`finite`). ``sign`` (the derivative of ``abs``) is enclosed by its generalised
gradient ``[-1, 1]`` on an interval that contains 0; ``DiracDelta`` (a derivative of
``sign``) is zero off its kink and empty on an interval that meets it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any, TypeAlias

import flint
import ival
import numpy as np

__all__ = [
    "UNARY",
    "Intervals",
    "delta",
    "empty_where",
    "finite",
    "interval_of_arb",
    "inverse_power",
    "point",
    "power",
    "rational_power",
    "real_power",
    "total",
]

#: An ``ival.Interval``, one interval per box: ``lo`` and ``hi`` are float64 arrays of one
#: shape (or two floats). (ival has no type information; the alias names the intent.)
Intervals: TypeAlias = Any


def finite(x: Intervals) -> np.ndarray:
    """Which intervals have two finite ends (not empty, not unbounded)."""
    ok: np.ndarray = np.isfinite(np.asarray(x.lo)) & np.isfinite(np.asarray(x.hi))
    return ok


def point(values: np.ndarray) -> Intervals:
    """The point intervals at the float64 ``values``."""
    v = np.asarray(values, dtype=float)
    return ival.Interval(v, v)


def empty_where(x: Intervals, bad: np.ndarray | bool) -> Intervals:
    """``x`` with the intervals selected by ``bad`` made empty."""
    if not np.any(bad):
        return x
    lo = np.where(bad, np.nan, x.lo)
    hi = np.where(bad, np.nan, x.hi)
    return ival.Interval(lo, hi) if np.ndim(lo) else ival.Interval.empty()


def interval_of_arb(x: flint.arb) -> Intervals:
    """The smallest binary64 interval holding the ball ``x`` (empty when it is not finite).

    For a constant, enclose it at a fixed precision first, so that the interval is the same
    whatever precision the caller works at.
    """
    if not x.is_finite():
        return ival.Interval.empty()
    ends = []
    for end in (x.lower(), x.upper()):
        man, exp = end.mid().man_exp()
        ends.append(Fraction(int(man)) * Fraction(2) ** int(exp))
    return ival.Interval(ends[0], ends[1])


def _lo(x: Intervals) -> np.ndarray:
    return np.asarray(x.lo)


def _hi(x: Intervals) -> np.ndarray:
    return np.asarray(x.hi)


def _contains_zero(x: Intervals) -> np.ndarray:
    return ~(_lo(x) > 0) & ~(_hi(x) < 0)


def power(x: Intervals, k: int) -> Intervals:
    """x ** k for an integer k >= 0 (tight: ``pown``)."""
    if k == 0:
        return empty_where(ival.Interval(1.0, 1.0) + 0.0 * x, ~finite(x))
    return ival.pown(x, k)


def inverse_power(x: Intervals, k: int) -> Intervals:
    """x ** -k for an integer k > 0; empty where x may be 0."""
    return empty_where(ival.pown(x, -k), _contains_zero(x))


def rational_power(p: int, q: int) -> Callable[[Intervals], Intervals]:
    """x ** (p/q) for x >= 0 (the real principal branch); empty where x may be below 0, and
    for p < 0 where it may be 0."""

    def fn(x: Intervals) -> Intervals:
        bad = ~(_lo(x) >= 0) if p >= 0 else ~(_lo(x) > 0)
        root = ival.sqrt(x) if q == 2 else ival.rootn(x, q)
        return empty_where(ival.pown(root, p), bad)

    return fn


def real_power(x: Intervals, e: Intervals) -> Intervals:
    """x ** e for x > 0 and a constant e (an irrational exponent); empty where x may be <= 0."""
    return empty_where(ival.acc_pow(x, e), ~(_lo(x) > 0) | ~finite(e))


def _sqrt(x: Intervals) -> Intervals:
    return empty_where(ival.sqrt(x), ~(_lo(x) >= 0))


def _log(x: Intervals) -> Intervals:
    return empty_where(ival.acc_log(x), ~(_lo(x) > 0))


def _tan(x: Intervals) -> Intervals:
    # 1788's tan over an interval holding a pole is unbounded: that box leaves the domain.
    out = ival.acc_tan(x)
    return empty_where(out, ~finite(out))


def _sign(x: Intervals) -> Intervals:
    lo = np.where(_lo(x) > 0, 1.0, -1.0)
    hi = np.where(_hi(x) < 0, -1.0, 1.0)
    return empty_where(ival.Interval(lo, hi), ~finite(x))


def delta(x: Intervals) -> Intervals:
    """DiracDelta: zero off the kink, empty on an interval that contains 0."""
    zero = 0.0 * x
    return empty_where(zero, _contains_zero(x) | ~finite(x))


def total(terms: Sequence[Intervals]) -> Intervals:
    """The interval sum of ``terms`` (each end rounded outward)."""
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _abs(x: Intervals) -> Intervals:
    return abs(x)


#: The elementary functions by name (SymPy's class names), each with the rules above.
UNARY: dict[str, Callable[[Intervals], Intervals]] = {
    "sin": ival.acc_sin,
    "cos": ival.acc_cos,
    "tan": _tan,
    "exp": ival.acc_exp,
    "log": _log,
    "tanh": ival.acc_tanh,
    "atan": ival.acc_atan,
    "sinh": ival.acc_sinh,
    "cosh": ival.acc_cosh,
    "Abs": _abs,
    "sign": _sign,
    "sqrt": _sqrt,
}
