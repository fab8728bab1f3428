"""Deciding the sign of a constant in ball arithmetic, where SymPy cannot.

A constant that is exactly zero may not look like zero to SymPy (``cosh(1)**2 - sinh(1)**2 -
1``), and SymPy then simplifies ``c/c`` to 1 or ``log(c) - log(c)`` to 0, so the spec would
define f through an operation that is undefined. Every constant argument of a restricted
operation (a divisor, a logarithm's or a root's argument, the cosine under ``tan``) is
therefore decided here, rigorously: rational constants exactly, the others by an enclosure
in arb ball arithmetic (python-flint) at increasing precision. A condition is accepted only
when the enclosure proves it; one whose enclosure still contains a forbidden value is
refused, since no finite precision can tell an exact zero from a tiny number.

(This is a small recursive evaluator over the SymPy tree, written here because the model
must decide its constants without the checker's compiled programs, which live in another
package and evaluate arrays of boxes.)
"""

from __future__ import annotations

from collections.abc import Callable

import flint
import sympy

__all__ = ["PRECISIONS", "constant_ball", "decide_constant"]

#: Working precisions (bits) tried in turn.
PRECISIONS = (128, 512, 2048)


def _abs(x: flint.arb) -> flint.arb:
    return abs(x)


def _sqrt(x: flint.arb) -> flint.arb:
    return x.sqrt() if x >= 0 else flint.arb.nan()


def _log(x: flint.arb) -> flint.arb:
    return x.log() if x > 0 else flint.arb.nan()


_FUNCTIONS: dict[type, Callable[[flint.arb], flint.arb]] = {
    sympy.sin: lambda x: x.sin(),
    sympy.cos: lambda x: x.cos(),
    sympy.tan: lambda x: x.tan() if not x.cos().contains(0) else flint.arb.nan(),
    sympy.exp: lambda x: x.exp(),
    sympy.log: _log,
    sympy.tanh: lambda x: x.tanh(),
    sympy.atan: lambda x: x.atan(),
    sympy.sinh: lambda x: x.sinh(),
    sympy.cosh: lambda x: x.cosh(),
    sympy.Abs: _abs,
}


def _ball(expr: sympy.Expr) -> flint.arb:
    if expr.is_Rational:
        return flint.arb(int(expr.p)) / int(expr.q)
    if isinstance(expr, sympy.Float):
        exact = sympy.Rational(expr)
        return flint.arb(int(exact.p)) / int(exact.q)
    if expr == sympy.pi:
        return flint.arb.pi()
    if expr == sympy.E:
        return flint.arb(1).exp()
    if isinstance(expr, sympy.Add):
        total = flint.arb(0)
        for term in expr.args:
            total += _ball(term)
        return total
    if isinstance(expr, sympy.Mul):
        product = flint.arb(1)
        for factor in expr.args:
            product *= _ball(factor)
        return product
    if isinstance(expr, sympy.Pow):
        base, exponent = _ball(expr.base), expr.exp
        if exponent.is_Integer:
            k = int(exponent)
            if k < 0 and base.contains(0):
                return flint.arb.nan()
            return base**k if k >= 0 else 1 / base ** (-k)
        if exponent.is_Rational and exponent > 0:
            return (
                base ** _ball(exponent)
                if base > 0
                else (flint.arb(0) if base == 0 else flint.arb.nan())
            )
        return (_ball(exponent) * _log(base)).exp()
    fn = _FUNCTIONS.get(type(expr))
    if fn is not None and len(expr.args) == 1:
        return fn(_ball(expr.args[0]))
    return flint.arb.nan()  # a constant this evaluator does not know: nothing is proven


def constant_ball(expr: sympy.Expr, prec: int) -> flint.arb:
    """An arb ball enclosing the constant ``expr``, computed at ``prec`` bits."""
    saved = flint.ctx.prec
    flint.ctx.prec = prec
    try:
        return _ball(expr)
    finally:
        flint.ctx.prec = saved


def decide_constant(expr: sympy.Expr, relation: str) -> tuple[bool, bool, flint.arb | None]:
    """Whether ``expr <relation> 0`` is proven, or refuted, for the constant ``expr``.

    Returns ``(proven, refuted, ball)``: a rational constant is decided exactly (ball None);
    another is enclosed at each of :data:`PRECISIONS` until its ball proves or refutes the
    condition. Neither (an enclosure that still straddles the boundary, or none) means the
    condition cannot be decided, and must not be assumed.
    """
    if expr.is_Rational:
        value = sympy.Rational(expr)
        holds = bool({">": value > 0, ">=": value >= 0, "!=": value != 0}[relation])
        return holds, not holds, None
    last: flint.arb | None = None
    for prec in PRECISIONS:
        ball = constant_ball(expr, prec)
        last = ball
        if not ball.is_finite():
            continue
        if {">": ball > 0, ">=": ball >= 0, "!=": not ball.contains(0)}[relation]:
            return True, False, ball
        if {">": ball <= 0, ">=": ball < 0, "!=": ball == 0}[relation]:
            return False, True, ball
    return False, False, last
