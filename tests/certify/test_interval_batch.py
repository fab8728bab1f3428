"""The checker's batch interval evaluation encloses what it compiles, with its domain rules.

f(x) in F(X) for sampled x in X (against SymPy at 50 digits), on a batch of boxes at once;
and the rules IEEE 1788 leaves out: an operation outside its domain on some point of a box
makes that box's outputs empty, and only that box's.
"""

from __future__ import annotations

import math

import ival
import numpy as np
import pytest
import sympy
from hypothesis import assume, given
from hypothesis import strategies as st

from certify.check import interval_batch as ib
from certify.check.arb_program import ArbProgram
from dynamics.errors import ExpressionError
from dynamics.expressions import parse_expression
from tests.strategies import full_expression_text

X, Y = sympy.Symbol("x", real=True), sympy.Symbol("y", real=True)


def _boxes(rows: list[tuple[float, float, float, float]]) -> list[ib.Intervals]:
    a = np.array(rows, dtype=float)
    return [
        ival.Interval(a[:, 0], a[:, 0] + a[:, 1]),
        ival.Interval(a[:, 2], a[:, 2] + a[:, 3]),
    ]


_BOX = st.tuples(st.floats(-3, 3), st.floats(0, 1.5), st.floats(-3, 3), st.floats(0, 1.5))


@given(
    full_expression_text(["x", "y"], 3),
    st.lists(_BOX, min_size=1, max_size=4),
    st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=4),
)
def test_batch_encloses_sampled_points_of_every_box(
    text: str, rows: list[tuple[float, float, float, float]], samples: list[tuple[float, float]]
) -> None:
    try:
        expr = parse_expression(text, {"x": X, "y": Y}, field="f")
    except ExpressionError:  # refused as input (a constant division by zero, say)
        assume(False)
    program = ArbProgram([expr], [X, Y])
    value = program.evaluate_intervals(_boxes(rows))[0]
    lo, hi = np.asarray(value.lo), np.asarray(value.hi)
    for k, (x0, wx, y0, wy) in enumerate(rows):
        if not (math.isfinite(lo[k]) and math.isfinite(hi[k])):
            continue  # no enclosure on this box: the checker proves nothing there
        for u, v in samples:
            px, py = x0 + wx * u, y0 + wy * v
            if not (x0 <= px <= x0 + wx and y0 <= py <= y0 + wy):
                continue
            exact = expr.xreplace({X: sympy.Float(px, 60), Y: sympy.Float(py, 60)}).evalf(50)
            if not exact.is_real or not exact.is_finite:
                continue
            assert sympy.Float(lo[k], 60) <= exact <= sympy.Float(hi[k], 60), (text, k, px, py)


@pytest.mark.parametrize(
    ("text", "box", "defined"),
    [
        ("sqrt(x)", (-1.0, 4.0), False),  # 1788 alone would give [0, 2]
        ("sqrt(x)", (0.0, 4.0), True),
        ("log(x)", (0.0, 1.0), False),
        ("log(x)", (0.5, 1.0), True),
        ("1/x", (-1.0, 1.0), False),
        ("x**(-2)", (0.0, 1.0), False),
        ("x**(3/2)", (-0.5, 1.0), False),
        ("x**(1/3)", (0.0, 8.0), True),
        ("tan(x)", (1.0, 2.0), False),  # holds the pole pi/2
        ("tan(x)", (-1.0, 1.0), True),
        ("atan(1/x)", (-1.0, 1.0), False),  # stays empty through a bounded function
        ("x**sqrt(2)", (0.0, 1.0), False),
        ("x**sqrt(2)", (0.5, 1.0), True),
    ],
)
def test_leaving_the_domain_empties_only_that_box(
    text: str, box: tuple[float, float], defined: bool
) -> None:
    expr = parse_expression(text, {"x": X, "y": Y}, field="f")
    program = ArbProgram([expr], [X, Y])
    rows = [(box[0], box[1] - box[0], 0.0, 0.0), (0.6, 0.1, 0.0, 0.0)]
    value = program.evaluate_intervals(_boxes(rows))[0]
    ok = ib.finite(value)
    assert bool(ok[0]) is defined
    assert bool(ok[1])  # the other box of the batch is untouched


def test_sign_and_delta_follow_the_generalised_gradient() -> None:
    x = ival.Interval(np.array([-1.0, 0.5, -2.0]), np.array([1.0, 2.0, -1.0]))
    s = ib.UNARY["sign"](x)
    assert np.asarray(s.lo).tolist() == [-1.0, 1.0, -1.0]
    assert np.asarray(s.hi).tolist() == [1.0, 1.0, -1.0]
    d = ib.delta(x)
    assert ib.finite(d).tolist() == [False, True, True]


def test_constants_are_enclosed_outward() -> None:
    program = ArbProgram([sympy.pi + X * 0 + sympy.Rational(1, 3)], [X])
    value = program.evaluate_intervals([ival.Interval(np.zeros(2), np.ones(2))])[0]
    exact = sympy.pi + sympy.Rational(1, 3)
    for lo, hi in zip(np.asarray(value.lo), np.asarray(value.hi), strict=True):
        assert sympy.Float(lo, 60) < exact.evalf(50) < sympy.Float(hi, 60)
