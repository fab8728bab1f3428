"""Conversions between the producer's number domains, under names that say which.

The producer computes in four domains: exact rationals (:class:`fractions.Fraction`, the
numbers of the model and of the certificate), binary64 floats (solver proposals, stored
bounds), interval arrays (``ival``, the search) and arb balls (python-flint, the exact
conditions and the reports). Every conversion between them that must round in a known
direction is here, once; ``docs/architecture.md`` lists the domains. (The checker keeps its
own conversions: it shares no code with the producer that computes what it verifies.)
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction

import flint
import numpy as np

__all__ = [
    "binary64_above",
    "binary64_below",
    "binary64_enclosure",
    "fraction_above",
    "next_down",
    "next_up",
    "sqrt_above",
    "to_arb",
]


def to_arb(q: Fraction | int | float) -> flint.arb:
    """The arb ball of an exact rational (a float is taken as the exact binary value it is)."""
    exact = Fraction(q)
    return flint.arb(exact.numerator) / exact.denominator


@functools.lru_cache(maxsize=1 << 16)
def binary64_enclosure(q: Fraction) -> tuple[float, float]:
    """The binary64 numbers just below and above ``q`` (both ``float(q)`` when it is one)."""
    f = float(q)  # correctly rounded to nearest
    exact = Fraction(f)
    if exact == q:
        return f, f
    return (f, math.nextafter(f, math.inf)) if exact < q else (math.nextafter(f, -math.inf), f)


def binary64_above(q: Fraction) -> float:
    """The smallest binary64 number >= ``q``."""
    return binary64_enclosure(q)[1]


def binary64_below(x: flint.arb) -> float:
    """The largest binary64 number <= every point of the ball ``x``.

    ``float`` of an arb rounds its midpoint to nearest, which at a working precision above
    53 bits can land above the ball's lower end.
    """
    man, exp = x.lower().mid().man_exp()
    exact = Fraction(int(man)) * Fraction(2) ** int(exp)
    f = float(exact)
    return f if Fraction(f) <= exact else math.nextafter(f, -math.inf)


def fraction_above(x: float) -> Fraction:
    """The binary64 number just above ``x``, as an exact rational (strictly above x)."""
    return Fraction(math.nextafter(x, math.inf))


def next_down(x: np.ndarray) -> np.ndarray:
    """Each element's binary64 predecessor (outward rounding of a lower end)."""
    out: np.ndarray = np.nextafter(x, -np.inf)
    return out


def next_up(x: np.ndarray) -> np.ndarray:
    """Each element's binary64 successor (outward rounding of an upper end)."""
    out: np.ndarray = np.nextafter(x, np.inf)
    return out


def sqrt_above(q: Fraction, bits: int = 40) -> Fraction:
    """A rational >= sqrt(q) within 2^-bits of it (q >= 0), exactly: with m = floor(q 4^bits),
    (isqrt(m) + 1)^2 >= m + 1 > q 4^bits."""
    if q <= 0:
        return Fraction(0)
    scale = 1 << bits
    m = (q.numerator * scale * scale) // q.denominator
    return Fraction(math.isqrt(m) + 1, scale)
