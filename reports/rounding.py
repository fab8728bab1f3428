"""Directed decimal spellings of numbers, so that a printed bound is still a bound.

An upper bound printed with six digits is rounded up, a lower bound or a slack down; a
value that is merely informative is rounded to nearest. The conversion goes through the
exact decimal expansion of the binary64 value (:class:`decimal.Decimal`), so the direction
is honoured exactly.
"""

from __future__ import annotations

import math
from decimal import ROUND_CEILING, ROUND_FLOOR, ROUND_HALF_EVEN, Decimal
from fractions import Fraction

__all__ = ["down", "exact_text", "near", "percent_up", "up"]


def _spell(x: float | Fraction, digits: int, rounding: str) -> str:
    if isinstance(x, float) and not math.isfinite(x):
        return "inf" if x > 0 else ("-inf" if x < 0 else "nan")
    if x == 0:
        return "0"
    if isinstance(x, Fraction):
        value = Decimal(x.numerator) / Decimal(x.denominator)  # 28 digits, then directed
        if Fraction(value) != x and rounding != ROUND_HALF_EVEN:
            # Decimal division rounds to nearest; nudge by one unit in its last place.
            ulp = Decimal(1).scaleb(value.adjusted() - 27)
            value = value + ulp if rounding == ROUND_CEILING else value - ulp
    else:
        value = Decimal(x)
    exponent = value.adjusted() - digits + 1
    q = value.quantize(Decimal(1).scaleb(exponent), rounding=rounding)
    if q.adjusted() < -4 or q.adjusted() >= digits + 2:
        mantissa = q.scaleb(-q.adjusted())
        text = f"{mantissa.normalize():f}e{q.adjusted():+d}"
        return text.replace("e+", "e")
    text = f"{q:f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def up(x: float | Fraction, digits: int = 6) -> str:
    """``x`` rounded up to ``digits`` significant digits (for upper bounds)."""
    return _spell(x, digits, ROUND_CEILING)


def down(x: float | Fraction, digits: int = 6) -> str:
    """``x`` rounded down to ``digits`` significant digits (for lower bounds and slacks)."""
    return _spell(x, digits, ROUND_FLOOR)


def near(x: float | Fraction, digits: int = 6) -> str:
    """``x`` rounded to nearest (for values that are not claims, e.g. estimates)."""
    return _spell(x, digits, ROUND_HALF_EVEN)


def percent_up(gap: float, digits: int = 2) -> str:
    """A relative gap as a percentage, rounded up."""
    if not math.isfinite(gap):
        return "inf"
    return up(100 * gap, digits) + "%"


def exact_text(q: Fraction, digits: int = 6) -> str:
    """An exact number: ``0.25``, ``1/6 = 0.166667``, ``3``."""
    if q.denominator == 1:
        return str(q.numerator)
    decimal = near(q, digits)
    if Fraction(decimal) == q:
        return decimal
    if len(str(q.denominator)) <= 6:
        return f"{q.numerator}/{q.denominator} ≈ {decimal}"
    return f"≈ {decimal}"
