"""Derivatives of f on its real domain.

SymPy differentiates ``abs(g)`` as a complex function unless it can prove ``g`` real:
``abs(log(x))'`` comes out in terms of ``log(x/sign(x))`` and an unevaluated
``Derivative(sign(log(x)), x)``, ``abs(sqrt(x) - 2)'`` in terms of ``atan2(0, x)``. On the
domain of f (:mod:`dynamics.domain`) every subexpression is real, so the derivative is
``sign(g) g'``, and that of ``sign(g)`` is ``2 DiracDelta(g) g'`` (zero off the kink).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy

__all__ = ["real_diff", "real_jacobian"]


class _RealAbs(sympy.Function):  # type: ignore[misc]
    """|g| of a real g (differentiated as sign(g) g')."""

    nargs = 1

    def fdiff(self, argindex: int = 1) -> sympy.Expr:
        return _RealSign(self.args[0])


class _RealSign(sympy.Function):  # type: ignore[misc]
    """sign(g) of a real g (differentiated as 2 DiracDelta(g) g')."""

    nargs = 1

    def fdiff(self, argindex: int = 1) -> sympy.Expr:
        return 2 * sympy.DiracDelta(self.args[0])


def _to_real(expr: sympy.Expr) -> sympy.Expr:
    return expr.replace(sympy.Abs, _RealAbs).replace(sympy.sign, _RealSign)


def _from_real(expr: sympy.Expr) -> sympy.Expr:
    return expr.replace(_RealAbs, sympy.Abs).replace(_RealSign, sympy.sign)


def real_diff(expr: sympy.Expr, symbol: sympy.Symbol) -> sympy.Expr:
    """d expr / d symbol, with every subexpression taken real.

    Examples
    --------
    >>> x = sympy.Symbol("x", real=True)
    >>> real_diff(sympy.Abs(sympy.log(x)), x)
    sign(log(x))/x
    """
    if not expr.has(sympy.Abs, sympy.sign):
        return sympy.diff(expr, symbol)
    return _from_real(sympy.diff(_to_real(expr), symbol))


def real_jacobian(
    column: sympy.MatrixBase, symbols: Sequence[sympy.Symbol]
) -> sympy.ImmutableMatrix:
    """The Jacobian of a column of expressions, entries by :func:`real_diff`."""
    return sympy.ImmutableMatrix([[real_diff(e, s) for s in symbols] for e in column])
