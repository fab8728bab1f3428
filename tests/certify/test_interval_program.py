"""Interval enclosures: f(x) inside F(X) for sampled x, and around python-flint arb values."""

from __future__ import annotations

import math
from fractions import Fraction

import flint
import ival
import numpy as np
import pytest
import sympy
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from certify.kernel.interval_program import IntervalProgram
from dynamics import ExpressionError, parse_expression
from tests.strategies import expression_text

X, Y = sympy.symbols("x y", real=True)
NAMES = {"x": X, "y": Y}

_ARB = {
    sympy.sin: flint.arb.sin,
    sympy.cos: flint.arb.cos,
    sympy.tan: flint.arb.tan,
    sympy.exp: flint.arb.exp,
    sympy.log: flint.arb.log,
    sympy.tanh: flint.arb.tanh,
    sympy.atan: flint.arb.atan,
    sympy.sinh: flint.arb.sinh,
    sympy.cosh: flint.arb.cosh,
}


def _arb(expr: sympy.Expr, env: dict[sympy.Symbol, flint.arb]) -> flint.arb:
    """An arb ball around expr at the point env, computed independently of ival."""
    if expr.is_Symbol:
        return env[expr]
    if expr.is_Rational:
        return flint.arb(int(expr.p)) / int(expr.q)
    if expr == sympy.pi:
        return flint.arb.pi()
    if expr == sympy.E:
        return flint.arb(1).exp()
    args = [_arb(a, env) for a in expr.args]
    if isinstance(expr, sympy.Add):
        return sum(args[1:], args[0])
    if isinstance(expr, sympy.Mul):
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    if isinstance(expr, sympy.Pow):
        base, e = args[0], expr.args[1]
        if e.is_Integer:
            return base ** int(e)
        return base ** args[1]
    if isinstance(expr, sympy.Abs):
        return abs(args[0])
    return _ARB[type(expr)](args[0])


@settings(max_examples=150)
@given(
    expression_text(["x", "y"], 4),
    st.floats(-3, 3),
    st.floats(0, 2),
    st.floats(-3, 3),
    st.floats(0, 2),
)
def test_enclosure_contains_sampled_values(
    text: str, x0: float, wx: float, y0: float, wy: float
) -> None:
    try:
        expr = parse_expression(text, NAMES)
    except ExpressionError:
        assume(False)
        return
    program = IntervalProgram([expr], [X, Y])
    lo = np.array([[x0, y0]])
    hi = np.array([[x0 + wx, y0 + wy]])
    out = program.evaluate(lo, hi)
    assume(not out.invalid[0])
    rng = np.random.default_rng(0)
    pts = rng.uniform(lo[0], hi[0], size=(70, 2))
    pts = np.vstack([pts, lo, hi])
    f = sympy.lambdify([X, Y], expr, "numpy")
    with np.errstate(all="ignore"):
        values = np.broadcast_to(np.asarray(f(pts[:, 0], pts[:, 1]), dtype=float), (len(pts),))
    finite = np.isfinite(values)
    scale = 1e-12 * np.maximum(1.0, np.abs(values[finite]))
    assert (values[finite] >= out.lo[0, 0] - scale).all()
    assert (values[finite] <= out.hi[0, 0] + scale).all()
    # arb at a few exact points: the arb ball must meet the interval (both rigorous).
    for p in pts[:5]:
        env = {X: flint.arb(float(p[0])), Y: flint.arb(float(p[1]))}
        try:
            ball = _arb(expr, env)
        except (ZeroDivisionError, ValueError, KeyError):
            continue
        if not ball.is_finite():
            continue
        mid, rad = float(ball.mid()), float(ball.rad())
        assert mid + rad >= out.lo[0, 0] - 1e-300
        assert mid - rad <= out.hi[0, 0] + 1e-300


def test_exp_is_enclosed_at_rounding_boundaries() -> None:
    # Interval exp near its argument's rounding: the enclosure must contain exp(x) exactly.
    for x in [1e-16, 0.1, 0.5, 1.0, 700.0, -745.0, math.log(2)]:
        program = IntervalProgram([sympy.exp(X)], [X])
        out = program.evaluate(np.array([[x]]), np.array([[x]]))
        exact = flint.arb(x).exp()
        assert out.lo[0, 0] <= float(exact.mid()) + float(exact.rad())
        assert float(exact.mid()) - float(exact.rad()) <= out.hi[0, 0]
        assert out.lo[0, 0] <= out.hi[0, 0]


@pytest.mark.parametrize(
    ("expr", "box", "label"),
    [
        (1 / X, (-1.0, 1.0), "denominator"),
        (sympy.log(X), (-1.0, 1.0), "log"),
        (sympy.sqrt(X), (-1.0, 1.0), "sqrt"),
    ],
)
def test_domain_violations_mark_the_box(
    expr: sympy.Expr, box: tuple[float, float], label: str
) -> None:
    program = IntervalProgram([expr], [X])
    out = program.evaluate(np.array([[box[0]]]), np.array([[box[1]]]))
    assert out.invalid[0]
    assert out.hi[0, 0] == math.inf
    assert label in program.labels[out.fault[0]] or str(X) in program.labels[out.fault[0]]


def test_abs_derivative_is_generalised_gradient() -> None:
    program = IntervalProgram([sympy.diff(sympy.Abs(X), X)], [X])
    out = program.evaluate(np.array([[-1.0]]), np.array([[1.0]]))
    assert out.lo[0, 0] == -1.0
    assert out.hi[0, 0] == 1.0


_IVAL = {
    sympy.sin: ival.sin,
    sympy.cos: ival.cos,
    sympy.tan: ival.tan,
    sympy.exp: ival.exp,
    sympy.log: ival.log,
    sympy.tanh: ival.tanh,
    sympy.atan: ival.atan,
    sympy.sinh: ival.sinh,
    sympy.cosh: ival.cosh,
    sympy.Abs: abs,
}


def _ival(expr: sympy.Expr, env: dict[sympy.Symbol, ival.Interval]) -> ival.Interval:
    """expr over the boxes env with ival's own Python operators, one operation at a time."""
    if expr.is_Symbol:
        return env[expr]
    if expr.is_Rational:
        return ival.Interval(Fraction(int(expr.p), int(expr.q)))
    if expr == sympy.pi:
        return ival.atan(ival.Interval(1.0)) * 4
    if expr == sympy.E:
        return ival.exp(ival.Interval(1.0))
    if isinstance(expr, sympy.Add):
        args = [_ival(a, env) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if isinstance(expr, sympy.Mul):
        # As the program compiles a product: the factors with a negative integer power
        # divide the product of the others once.
        def negative(a: sympy.Expr) -> bool:
            return isinstance(a, sympy.Pow) and a.exp.is_Integer and a.exp < 0

        num = [_ival(a, env) for a in expr.args if not negative(a)] or [ival.Interval(1.0)]
        den = [_ival(sympy.Pow(a.base, -a.exp), env) for a in expr.args if negative(a)]
        out = num[0]
        for a in num[1:]:
            out = out * a
        if den:
            d = den[0]
            for a in den[1:]:
                d = d * a
            out = out / d
        return out
    if isinstance(expr, sympy.Pow):
        base, e = _ival(expr.args[0], env), expr.args[1]
        if e.is_Integer:
            k = int(e)
            if k >= 0:
                return ival.pown(base, k)
            return 1 / (ival.pown(base, -k) if k != -1 else base)
        if e == sympy.Rational(1, 2):
            return ival.sqrt(base)
        if e.is_Rational:
            return ival.pow(base, _ival(e, env))
        return ival.exp(_ival(e, env) * ival.log(base))
    return _IVAL[type(expr)](_ival(expr.args[0], env))


@settings(max_examples=80)
@given(
    expression_text(["x", "y"], 4),
    st.lists(st.tuples(st.floats(-3, 3), st.floats(0, 2)), min_size=6, max_size=6),
)
def test_a_batch_is_what_ival_gives_box_by_box(text: str, sides: list[tuple[float, float]]) -> None:
    """The program's direct calls on a workspace give, on every box of a batch, exactly the
    interval ival's own operators give on that box alone (no row of the workspace leaks
    into another, n-ary sums and products are the same chains)."""
    try:
        expr = parse_expression(text, NAMES)
    except ExpressionError:
        assume(False)
        return
    program = IntervalProgram([expr, X * Y * expr + X + Y + 1], [X, Y])
    starts = np.array([[c for c, _ in sides[:3]], [c for c, _ in sides[3:]]]).T
    widths = np.array([[w for _, w in sides[:3]], [w for _, w in sides[3:]]]).T
    lo, hi = starts, starts + widths
    out = program.evaluate(lo, hi)
    for b in range(lo.shape[0]):
        env = {X: ival.Interval(lo[b, 0], hi[b, 0]), Y: ival.Interval(lo[b, 1], hi[b, 1])}
        for k, e in enumerate([expr, X * Y * expr + X + Y + 1]):
            if out.output_invalid[b, k]:
                continue
            with np.errstate(all="ignore"):
                ref = _ival(e, env)
            assert (out.lo[b, k], out.hi[b, k]) == (ref.lo, ref.hi)
