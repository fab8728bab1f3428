"""The search's outward-rounded interval arithmetic, against exact rational arithmetic."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

from certify.kernel.outward import Iv, down, up

FINITE = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e150, max_value=1e150)
TINY = st.floats(min_value=-1e-300, max_value=1e-300, allow_nan=False)
NUMBERS = FINITE | TINY


def _interval(a: float, b: float) -> Iv:
    lo, hi = min(a, b), max(a, b)
    return Iv(np.array([lo]), np.array([hi]))


def _inside(value: Fraction, x: Iv) -> bool:
    """Whether x encloses value; a NaN end (an overflow) is no bound, never a wrong one."""
    lo, hi = float(x.lo[0]), float(x.hi[0])
    if math.isnan(lo) or math.isnan(hi):
        return True
    return (lo == -math.inf or Fraction(lo) <= value) and (hi == math.inf or value <= Fraction(hi))


def _point(x: Iv, t: float) -> Fraction:
    """The point a fraction t of the way across x, exactly."""
    lo, hi = Fraction(float(x.lo[0])), Fraction(float(x.hi[0]))
    return lo + (hi - lo) * Fraction(t)


@given(NUMBERS)
def test_a_step_up_and_down_lie_beyond_every_number_within_half_a_step(x: float) -> None:
    half = Fraction(math.ulp(x)) / 2
    assert Fraction(float(up(np.array([x]))[0])) >= Fraction(x) + half
    assert Fraction(float(down(np.array([x]))[0])) <= Fraction(x) - half


@given(NUMBERS, NUMBERS, NUMBERS, NUMBERS, st.floats(0, 1), st.floats(0, 1))
def test_every_operation_encloses_its_exact_results(
    a: float, b: float, c: float, d: float, s: float, t: float
) -> None:
    x, y = _interval(a, b), _interval(c, d)
    p, q = _point(x, s), _point(y, t)
    assert _inside(p + q, x + y)
    assert _inside(p - q, x - y)
    assert _inside(p * q, x * y)
    assert _inside(-p, -x)
    assert _inside(p * p, x.sqr())
    assert _inside(p * Fraction(0.5), x.scale(0.5))
    if q != 0:
        quotient = x / y
        assert _inside(p / q, quotient) or float(quotient.hi[0]) == math.inf


@given(st.floats(0, 1e300), st.floats(0, 1e300), st.floats(0, 1))
def test_square_roots_enclose_the_exact_root(a: float, b: float, t: float) -> None:
    x = _interval(a, b)
    value = _point(x, t)
    root = x.sqrt()
    assume(math.isfinite(float(root.hi[0])))
    lo, hi = Fraction(float(root.lo[0])), Fraction(float(root.hi[0]))
    assert lo * lo <= value <= hi * hi


def test_overflowed_ends_give_no_bound_rather_than_a_wrong_one() -> None:
    big = np.array([1e308])
    total = Iv(big, big) + Iv(big, big)
    assert not float(total.lo[0]) > 1e308 or np.isnan(total.lo[0])
    assert float(total.hi[0]) == np.inf
    assert np.isnan(up(np.array([-np.inf]))[0])
    assert np.isnan(up(np.array([np.nan]))[0])
