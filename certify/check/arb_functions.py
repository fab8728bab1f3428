"""Ball arithmetic of the checker's programs: each operation's range over an arb ball.

Monotone functions (exp, log, sqrt, tanh, atan, sinh, and cosh on each side of 0) are
evaluated at the ball's end points, which gives their range; the others (sin, cos) by arb.
A square root or logarithm of a ball that reaches below zero, a division by a ball that
contains zero, a pole of ``tan`` inside a ball, give an indeterminate (non-finite) ball, and
every later operation on it stays non-finite. ``sign`` (the derivative of ``abs``) is
enclosed by its generalised gradient ``[-1, 1]`` on a ball that contains zero; ``DiracDelta``
(a derivative of ``sign``) is zero off its kink and non-finite on a ball that meets it.
The interval side of the same operations is :mod:`certify.check.interval_batch`.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from typing import Any

import flint
import numpy as np
import sympy

__all__ = [
    "UNARY",
    "ArbArray",
    "apply",
    "arb_real_power",
    "delta",
    "finite_mask",
    "interval_product",
    "inverse_power_op",
    "map_arb",
    "multiply",
    "power",
    "power_op",
    "rational_power",
]

#: A NumPy object array whose elements are ``flint.arb`` balls.
ArbArray = np.ndarray


def map_arb(fn: Callable[[Any], Any], values: ArbArray) -> ArbArray:
    """Apply ``fn`` to every ball of ``values`` (an object array of any shape)."""
    flat = values.ravel()
    out = np.empty(flat.shape[0], dtype=object)
    out[:] = [fn(v) for v in flat]
    return out.reshape(values.shape)


def finite_mask(values: ArbArray) -> np.ndarray:
    """Boolean array: which balls are finite (not indeterminate, not infinite)."""
    flat = values.ravel()
    return np.fromiter((v.is_finite() for v in flat), dtype=bool, count=flat.shape[0]).reshape(
        values.shape
    )


def delta(x: flint.arb) -> flint.arb:
    """DiracDelta: zero off the kink, indeterminate on a ball that contains 0."""
    return flint.arb.nan() if x.contains(0) else flint.arb(0)


def rational_power(p: int, q: int) -> Callable[[flint.arb], flint.arb]:
    """x ** (p/q) for x >= 0 (the real principal branch); indeterminate below zero."""

    def fn(x: flint.arb) -> flint.arb:
        if not x >= 0:
            return flint.arb.nan()
        ends = [x.lower(), x.upper()]
        root = [e.sqrt() if q == 2 else e.root(q) for e in ends]
        r = root[0].union(root[1])
        return power(r, p) if p >= 0 else 1 / power(r, -p)

    return fn


def _monotone(name: str) -> Callable[[flint.arb], flint.arb]:
    """A monotone function by its values at the ball's end points.

    arb evaluates a function on a wide ball from its midpoint and a derivative bound, which
    for exp, tanh or cosh can be far wider than the range (tanh on [-2, 2] comes out as
    [-52.7, 52.7]); the end points give the range itself.
    """
    method = operator.methodcaller(name)

    def fn(x: flint.arb) -> flint.arb:
        if not x.is_finite():
            return flint.arb.nan()
        low: flint.arb = method(x.lower())
        return low.union(method(x.upper()))

    return fn


def _log(x: flint.arb) -> flint.arb:
    if not x > 0:
        return flint.arb.nan()
    return x.lower().log().union(x.upper().log())


def _sqrt(x: flint.arb) -> flint.arb:
    if not x >= 0:
        return flint.arb.nan()
    return x.lower().sqrt().union(x.upper().sqrt())


def _cosh(x: flint.arb) -> flint.arb:
    if not x.is_finite():
        return flint.arb.nan()
    a, b = x.lower(), x.upper()
    ends = a.cosh().union(b.cosh())
    return ends.union(flint.arb(1)) if x.contains(0) else ends


def _tan(x: flint.arb) -> flint.arb:
    # arb's tan of the whole ball is not finite when it contains a pole; otherwise tan is
    # increasing on the ball and its end points give the range.
    if not x.tan().is_finite():
        return flint.arb.nan()
    return x.lower().tan().union(x.upper().tan())


def _abs(x: flint.arb) -> flint.arb:
    return abs(x).nonnegative_part()


UNARY: dict[type, Callable[[flint.arb], flint.arb]] = {
    sympy.sin: operator.methodcaller("sin"),
    sympy.cos: operator.methodcaller("cos"),
    sympy.tan: _tan,
    sympy.exp: _monotone("exp"),
    sympy.log: _log,
    sympy.tanh: _monotone("tanh"),
    sympy.atan: _monotone("atan"),
    sympy.sinh: _monotone("sinh"),
    sympy.cosh: _cosh,
    sympy.Abs: _abs,
    sympy.sign: operator.methodcaller("sgn"),
}


def _point_power(x: flint.arb, k: int) -> flint.arb:
    out = flint.arb(1)
    for _ in range(k):
        out = out * x
    return out


def power(x: flint.arb, k: int) -> flint.arb:
    """x ** k for an integer k >= 0, from the powers of the ball's end points.

    x^k is monotone on each side of 0, so its range over the ball is spanned by the end
    points' powers (and 0 for an even power of a ball that contains 0). python-flint's own
    ``**`` is not used: it returns an indeterminate ball when the midpoint is exactly 0.
    """
    if k == 0:
        return flint.arb(1)
    if not x.is_finite():
        return flint.arb.nan()
    a, b = x.lower(), x.upper()
    if k % 2 == 1:
        return _point_power(a, k).union(_point_power(b, k))
    small, large = abs(a).min(abs(b)), abs(a).max(abs(b))
    low = flint.arb(0) if x.contains(0) else _point_power(small, k)
    return low.union(_point_power(large, k)).nonnegative_part()


def interval_product(x: flint.arb, y: flint.arb) -> flint.arb:
    """x * y from the products of the end points (the hull of the four corners).

    A ball product is m1 m2 +- (|m1| r2 + |m2| r1 + r1 r2): for wide balls its lower end
    falls far below the true range ([1, 20] * [1, 20] gives about [-180, 400]), which would
    make a positive denominator appear to contain 0.
    """
    a, b, c, d = x.lower(), x.upper(), y.lower(), y.upper()
    return (a * c).union(a * d).union(b * c).union(b * d)


def power_op(k: int) -> Callable[[flint.arb], flint.arb]:
    def fn(x: flint.arb) -> flint.arb:
        return power(x, k)

    return fn


def inverse_power_op(k: int) -> Callable[[flint.arb], flint.arb]:
    def fn(x: flint.arb) -> flint.arb:
        p = power(x, k)
        if p.contains(0) or not p.is_finite():
            return flint.arb.nan()
        # 1/p is monotone on a ball that excludes 0: its end points give the range.
        return (1 / p.lower()).union(1 / p.upper())

    return fn


def multiply(x: Any, y: Any) -> Any:
    """Products of balls: by a constant (a point, to working precision) arb's own product,
    which is then as tight as it gets; of two varying balls the product of end points."""
    if isinstance(x, np.ndarray) and isinstance(y, np.ndarray):
        out = np.empty(x.shape, dtype=object)
        out[:] = [interval_product(a, b) for a, b in zip(x, y, strict=True)]
        return out
    return x * y


def _real_power(x: flint.arb, e: flint.arb) -> flint.arb:
    """x ** e = exp(e log x) for x > 0 (a constant, irrational e); indeterminate otherwise.

    For x > 0 the power is monotone in x and in e separately, so the values at the ball's
    end points (each with the whole ball e) span its range.
    """
    if not x > 0 or not e.is_finite():
        return flint.arb.nan()
    ends = [(e * end.log()).exp() for end in (x.lower(), x.upper())]
    return ends[0].union(ends[1])


def _binary(fn: Callable[[Any, Any], Any], x: Any, y: Any) -> Any:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        xs, ys = np.broadcast_arrays(np.asarray(x, dtype=object), np.asarray(y, dtype=object))
        out = np.empty(xs.shape, dtype=object)
        out[:] = [fn(a, b) for a, b in zip(xs.ravel(), ys.ravel(), strict=True)]
        return out.reshape(xs.shape)
    return fn(x, y)


def apply(fn: Callable[[Any], Any], value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return map_arb(fn, value)
    return fn(value)


def arb_real_power(x: Any, e: Any) -> Any:
    return _binary(_real_power, x, e)
