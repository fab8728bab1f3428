"""The two forms in which an agent's drift f_i is given.

- :class:`ExplicitDynamics`: a column of n SymPy expressions in the agent's own components
  (``x``, ``y``) and its neighbours' components (``x_a2``, ``y_a2``).
- :class:`PairwiseCoupling`: the structured form f_i = s(x_i) + sum_{j in N_i} p(x_i, x_j)
  with one template p (and optional s) shared by every agent that uses it. The template is
  written in the own components and the template neighbour's components ``x_j``, ``y_j``.
  Later stages exploit the structure (one vectorised evaluation for all agents sharing a
  template); :meth:`PairwiseCoupling.expand` gives the explicit column when needed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import sympy

from dynamics.errors import ExpressionError, ModelError
from dynamics.expressions import parse_expression
from dynamics.symbols import TEMPLATE_NEIGHBOR, neighbor_symbols, own_symbols

__all__ = ["Dynamics", "ExplicitDynamics", "PairwiseCoupling"]


def _as_column(exprs: Sequence[sympy.Expr] | sympy.MatrixBase, what: str) -> sympy.ImmutableMatrix:
    if isinstance(exprs, sympy.MatrixBase):
        if exprs.shape[1] != 1 and exprs.shape[0] == 1:
            exprs = exprs.T
        if exprs.shape[1] != 1:
            raise ModelError(what, f"expected a column of expressions, got shape {exprs.shape}.")
        return sympy.ImmutableMatrix(exprs)
    if isinstance(exprs, str) or not isinstance(exprs, Sequence):
        raise ModelError(what, "expected a list of expressions, one per state component.")
    items = [_as_expr(e, f"{what}[{k}]") for k, e in enumerate(exprs)]
    return sympy.ImmutableMatrix(len(items), 1, items)


def _as_expr(value: object, what: str) -> sympy.Expr:
    if isinstance(value, sympy.Expr):
        return value
    if isinstance(value, bool | str):
        raise ModelError(
            what,
            f"expected a SymPy expression or a number, got {value!r}; parse text with "
            "dynamics.parse_expression first.",
        )
    if isinstance(value, int | float | Fraction):
        exact = Fraction(value)
        return sympy.Rational(exact.numerator, exact.denominator)
    raise ModelError(what, f"expected a SymPy expression, got {type(value).__name__}.")


def _check_symbols(column: sympy.ImmutableMatrix, allowed: set[sympy.Symbol], what: str) -> None:
    for index, expr in enumerate(column):
        extra = sorted(str(s) for s in expr.free_symbols - allowed)
        if extra:
            raise ExpressionError(
                f"{what}[{index}]",
                f"uses {', '.join(repr(s) for s in extra)}, which is not a component of the "
                "agent or of its neighbours.",
            )


@dataclass(frozen=True)
class ExplicitDynamics:
    """f_i written out: a column of n expressions (single:integrator).

    Parameters
    ----------
    f
        One SymPy expression per state component.
    """

    f: sympy.ImmutableMatrix

    def __init__(self, f: Sequence[sympy.Expr] | sympy.MatrixBase) -> None:
        object.__setattr__(self, "f", _as_column(f, "f"))


@dataclass(frozen=True)
class PairwiseCoupling:
    """The template f_i = s(x_i) + sum_{j in N_i} p(x_i, x_j).

    Parameters
    ----------
    state
        Component names (``("x", "y")``).
    pair
        p as n expressions in the own components and the template neighbour's
        components ``<component>_j``.
    self_term
        s as n expressions in the own components; zero when omitted.
    """

    state: tuple[str, ...]
    pair: sympy.ImmutableMatrix
    self_term: sympy.ImmutableMatrix = field(default=None)

    def __init__(
        self,
        state: Sequence[str],
        pair: Sequence[sympy.Expr] | sympy.MatrixBase,
        self_term: Sequence[sympy.Expr] | sympy.MatrixBase | None = None,
    ) -> None:
        state = tuple(state)
        n = len(state)
        pair_col = _as_column(pair, "pair")
        self_col = (
            sympy.ImmutableMatrix.zeros(n, 1)
            if self_term is None
            else _as_column(self_term, "self")
        )
        for name, col in (("pair", pair_col), ("self", self_col)):
            if col.shape[0] != n:
                raise ModelError(
                    name,
                    f"has {col.shape[0]} components but the state has {n} ({', '.join(state)}).",
                )
        own = set(own_symbols(state))
        _check_symbols(pair_col, own | set(neighbor_symbols(state, TEMPLATE_NEIGHBOR)), "pair")
        _check_symbols(self_col, own, "self")
        object.__setattr__(self, "state", state)
        object.__setattr__(self, "pair", pair_col)
        object.__setattr__(self, "self_term", self_col)

    @classmethod
    def from_text(
        cls,
        state: Sequence[str],
        pair: Sequence[str],
        self_term: Sequence[str] | None = None,
        parameters: Mapping[str, Fraction] | None = None,
    ) -> PairwiseCoupling:
        """Build a template from expression strings (parsed safely, never evaluated).

        Examples
        --------
        >>> c = PairwiseCoupling.from_text(["x"], ["k*(x_j - x)"], parameters={"k": 2})
        >>> c.expand(["a2", "a3"])[0]
        -4*x + 2*x_a2 + 2*x_a3
        """
        state = tuple(state)
        names: dict[str, sympy.Expr] = {
            k: sympy.Rational(Fraction(v).numerator, Fraction(v).denominator)
            for k, v in (parameters or {}).items()
        }
        own = dict(zip(state, own_symbols(state), strict=True))
        nbr = {str(s): s for s in neighbor_symbols(state, TEMPLATE_NEIGHBOR)}

        def parse(
            texts: Sequence[str], allowed: Mapping[str, sympy.Expr], what: str
        ) -> list[sympy.Expr]:
            if isinstance(texts, str) or not isinstance(texts, Sequence):
                raise ModelError(what, "expected a list of expression strings, one per component.")
            return [
                parse_expression(t, {**names, **allowed}, field=f"{what}[{k}]")
                for k, t in enumerate(texts)
            ]

        pair_exprs = parse(pair, {**own, **nbr}, "pair")
        self_exprs = None if self_term is None else parse(self_term, own, "self")
        return cls(state, pair_exprs, self_exprs)

    def expand(self, neighbors: Sequence[str]) -> sympy.ImmutableMatrix:
        """The explicit column f_i for an agent with the given ordered neighbours."""
        template = neighbor_symbols(self.state, TEMPLATE_NEIGHBOR)
        total = sympy.Matrix(self.self_term)
        for j in neighbors:
            mapping = dict(zip(template, neighbor_symbols(self.state, j), strict=True))
            total += self.pair.xreplace(mapping)
        return sympy.ImmutableMatrix(total)


Dynamics = ExplicitDynamics | PairwiseCoupling
