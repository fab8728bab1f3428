"""Directed rounding of printed numbers: an upper bound printed is still an upper bound."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from reports.rounding import down, exact_text, near, up

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)


@given(finite, st.integers(1, 8))
def test_up_and_down_bracket_floats(x: float, digits: int) -> None:
    assert Fraction(up(x, digits)) >= Fraction(x)
    assert Fraction(down(x, digits)) <= Fraction(x)


@given(st.fractions(min_value=-(10**6), max_value=10**6), st.integers(1, 8))
def test_up_and_down_bracket_fractions(q: Fraction, digits: int) -> None:
    assert Fraction(up(q, digits)) >= q
    assert Fraction(down(q, digits)) <= q


def test_spellings() -> None:
    assert up(0.1) == "0.100001"  # binary 0.1 is slightly above 1/10
    assert down(0.1) == "0.1"
    assert near(2.0) == "2"
    assert up(1.8e-7, 3) == "1.8e-7"
    assert exact_text(Fraction(1, 6)) == "1/6 ≈ 0.166667"
    assert exact_text(Fraction(1, 4)) == "0.25"
    assert up(float("inf")) == "inf"
