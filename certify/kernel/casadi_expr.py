"""SymPy expressions as CasADi expressions (for derivatives and local optimisation).

A tree walk over validated SymPy objects; no code is generated or executed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import casadi
import sympy

__all__ = ["to_casadi"]

_FUNCTIONS: dict[type, Callable[[Any], Any]] = {
    sympy.sin: casadi.sin,
    sympy.cos: casadi.cos,
    sympy.tan: casadi.tan,
    sympy.exp: casadi.exp,
    sympy.log: casadi.log,
    sympy.tanh: casadi.tanh,
    sympy.atan: casadi.atan,
    sympy.sinh: casadi.sinh,
    sympy.cosh: casadi.cosh,
    sympy.Abs: casadi.fabs,
    sympy.sign: casadi.sign,
}


def to_casadi(expr: sympy.Basic, env: Mapping[sympy.Symbol, Any]) -> Any:
    """The CasADi expression of ``expr`` with each symbol replaced by ``env[symbol]``."""
    memo: dict[sympy.Basic, Any] = {}

    def walk(e: sympy.Basic) -> Any:
        if e in memo:
            return memo[e]
        if e.is_Symbol:
            out = env[e]
        elif e.is_Number or e in (sympy.pi, sympy.E):
            out = float(e)
        elif isinstance(e, sympy.Add):
            out = walk(e.args[0])
            for a in e.args[1:]:
                out = out + walk(a)
        elif isinstance(e, sympy.Mul):
            out = walk(e.args[0])
            for a in e.args[1:]:
                out = out * walk(a)
        elif isinstance(e, sympy.Pow):
            base, exponent = e.args
            if exponent.is_Integer:
                out = walk(base) ** int(exponent)
            elif exponent == sympy.Rational(1, 2):
                out = casadi.sqrt(walk(base))
            else:
                out = walk(base) ** float(exponent)
        elif isinstance(e, sympy.DiracDelta):
            out = 0.0
        elif type(e) in _FUNCTIONS:
            out = _FUNCTIONS[type(e)](walk(e.args[0]))
        else:
            raise ValueError(f"Cannot translate {e} to CasADi.")
        memo[e] = out
        return out

    return walk(expr)
