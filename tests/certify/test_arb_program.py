"""The checker's arb programs enclose what they compile: f(x) in F(X) for x in X."""

from __future__ import annotations

from collections.abc import Iterator

import flint
import numpy as np
import pytest
import sympy
from hypothesis import assume, given
from hypothesis import strategies as st

from certify.check.arb_functions import interval_product, power
from certify.check.arb_program import ArbProgram
from dynamics.errors import ExpressionError
from dynamics.expressions import parse_expression
from tests.strategies import full_expression_text

X, Y = sympy.Symbol("x", real=True), sympy.Symbol("y", real=True)


@pytest.fixture(autouse=True)
def _working_precision() -> Iterator[None]:
    saved = flint.ctx.prec
    flint.ctx.prec = 96
    yield
    flint.ctx.prec = saved


def _ball(lo: float, hi: float) -> np.ndarray:
    out = np.empty(1, dtype=object)
    out[0] = flint.arb(lo).union(flint.arb(hi))
    return out


@given(
    full_expression_text(["x", "y"], 3),
    st.floats(-3, 3),
    st.floats(0, 1.5),
    st.floats(-3, 3),
    st.floats(0, 1.5),
    st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=5),
)
def test_program_encloses_sampled_points(
    text: str, cx: float, rx: float, cy: float, ry: float, samples: list[tuple[float, float]]
) -> None:
    try:
        expr = parse_expression(text, {"x": X, "y": Y}, field="f")
    except ExpressionError:  # refused as input (a constant division by zero, say)
        assume(False)
    program = ArbProgram([expr], [X, Y])  # every accepted expression compiles
    value = program.evaluate([_ball(cx - rx, cx + rx), _ball(cy - ry, cy + ry)])[0][0]
    assume(value.is_finite())
    for u, v in samples:
        px, py = cx - rx + 2 * rx * u, cy - ry + 2 * ry * v
        exact = expr.xreplace({X: sympy.Float(px, 60), Y: sympy.Float(py, 60)}).evalf(50)
        if not exact.is_real or not exact.is_finite:
            continue
        assert value.contains(flint.arb(str(exact))) or abs(
            float(exact) - float(value.mid())
        ) <= float(value.rad()) * (1 + 1e-12), (text, px, py, exact, value)


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_power_of_a_ball_about_zero(k: int) -> None:
    x = flint.arb(0, 1)  # python-flint's own ** returns NaN here
    p = power(x, k)
    assert p.is_finite()
    assert p.contains(1)
    assert p.contains(0)
    assert p.upper() <= 1 + 1e-7  # ball radii carry 30 bits
    if k % 2 == 0:
        assert p.lower() >= 0


def test_interval_product_keeps_positive_factors_positive() -> None:
    x = flint.arb(1).union(flint.arb(20))
    assert interval_product(x, x).lower() > 0
    assert not (x * x).lower() > 0  # the ball product does not


def test_monotone_functions_give_their_range() -> None:
    program = ArbProgram([sympy.tanh(X), sympy.exp(X), sympy.cosh(X)], [X])
    t, e, c = (v[0] for v in program.evaluate([_ball(-2.0, 2.0)]))
    assert t.upper() < 1
    assert t.lower() > -1
    assert e.lower() > 0
    assert c.lower() >= 1 - 1e-8  # a union ball's radius carries 30 bits


def test_domain_errors_are_not_finite() -> None:
    program = ArbProgram([sympy.log(X), sympy.sqrt(X), 1 / X, sympy.tan(X)], [X])
    values = [v[0] for v in program.evaluate([_ball(-0.5, 1.6)])]
    assert not any(v.is_finite() for v in values)
