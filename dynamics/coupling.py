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

from dynamics.domain import DomainCondition, merge_conditions
from dynamics.errors import ExpressionError, ModelError
from dynamics.expressions import parse_condition, parse_expression
from dynamics.symbols import TEMPLATE_NEIGHBOR, neighbor_symbols, own_symbols, symbol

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


def _check_symbols(
    column: Sequence[sympy.Expr] | sympy.ImmutableMatrix, allowed: set[sympy.Symbol], what: str
) -> None:
    for index, expr in enumerate(column):
        extra = sorted(str(s) for s in expr.free_symbols - allowed)
        if extra:
            raise ExpressionError(
                f"{what}[{index}]",
                f"uses {', '.join(repr(s) for s in extra)}, which is not a component of the "
                "agent or of its neighbours.",
            )


def _as_domain(conditions: Sequence[DomainCondition], what: str) -> tuple[DomainCondition, ...]:
    if not isinstance(conditions, list | tuple):
        raise ModelError(what, "expected a list of domain conditions.")
    for k, c in enumerate(conditions):
        if not isinstance(c, DomainCondition):
            raise ModelError(
                f"{what}[{k}]",
                f"expected a DomainCondition, got {type(c).__name__}; parse text with "
                "dynamics.parse_condition first.",
            )
    return merge_conditions(conditions)


@dataclass(frozen=True)
class ExplicitDynamics:
    """f_i written out: a column of n expressions (single:integrator).

    Parameters
    ----------
    f
        One SymPy expression per state component.
    domain
        The conditions under which f is defined (:mod:`dynamics.domain`), beyond those
        visible in ``f`` itself; the parser records those of the text as written.
    """

    f: sympy.ImmutableMatrix
    domain: tuple[DomainCondition, ...] = ()

    def __init__(
        self,
        f: Sequence[sympy.Expr] | sympy.MatrixBase,
        domain: Sequence[DomainCondition] = (),
    ) -> None:
        object.__setattr__(self, "f", _as_column(f, "f"))
        object.__setattr__(self, "domain", _as_domain(domain, "domain"))


@dataclass(frozen=True)
class PairwiseCoupling:
    """The template f_i = s(x_i) + sum_{j in N_i} p(x_i, x_j).

    Parameters
    ----------
    state
        Component names (``("x", "y")``).
    parameters
        Names of uncertain parameters (ranges of the network) that p and s may use; their
        symbols stay in the expressions.
    pair
        p as n expressions in the own components and the template neighbour's
        components ``<component>_j``.
    self_term
        s as n expressions in the own components; zero when omitted.
    domain
        The conditions under which s and p are defined, in the template's symbols (own
        and ``<component>_j``); each agent has them once per neighbour.
    """

    state: tuple[str, ...]
    pair: sympy.ImmutableMatrix
    self_term: sympy.ImmutableMatrix = field(default=None)
    domain: tuple[DomainCondition, ...] = ()
    parameters: tuple[str, ...] = ()

    def __init__(
        self,
        state: Sequence[str],
        pair: Sequence[sympy.Expr] | sympy.MatrixBase,
        self_term: Sequence[sympy.Expr] | sympy.MatrixBase | None = None,
        domain: Sequence[DomainCondition] = (),
        parameters: Sequence[str] = (),
    ) -> None:
        state = tuple(state)
        parameters = tuple(sorted(parameters))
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
        own = set(own_symbols(state)) | {symbol(p) for p in parameters}
        _check_symbols(pair_col, own | set(neighbor_symbols(state, TEMPLATE_NEIGHBOR)), "pair")
        _check_symbols(self_col, own, "self")
        conditions = _as_domain(domain, "domain")
        _check_symbols(
            [c.expr for c in conditions],
            own | set(neighbor_symbols(state, TEMPLATE_NEIGHBOR)),
            "domain",
        )
        object.__setattr__(self, "parameters", parameters)
        object.__setattr__(self, "domain", conditions)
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
        domain: Sequence[str] = (),
        uncertain: Sequence[str] = (),
    ) -> PairwiseCoupling:
        """Build a template from expression strings (parsed safely, never evaluated).

        ``parameters`` are substituted by their values; the names in ``uncertain`` (the
        network's parameter ranges) stay symbols.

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
        names.update({k: symbol(k) for k in uncertain})
        own = dict(zip(state, own_symbols(state), strict=True))
        nbr = {str(s): s for s in neighbor_symbols(state, TEMPLATE_NEIGHBOR)}
        conditions: list[DomainCondition] = []

        def parse(
            texts: Sequence[str], allowed: Mapping[str, sympy.Expr], what: str
        ) -> list[sympy.Expr]:
            if isinstance(texts, str) or not isinstance(texts, Sequence):
                raise ModelError(what, "expected a list of expression strings, one per component.")
            return [
                parse_expression(t, {**names, **allowed}, field=f"{what}[{k}]", domain=conditions)
                for k, t in enumerate(texts)
            ]

        pair_exprs = parse(pair, {**own, **nbr}, "pair")
        self_exprs = None if self_term is None else parse(self_term, own, "self")
        if isinstance(domain, str) or not isinstance(domain, Sequence):
            raise ModelError("domain", "expected a list of conditions such as 'x - 1 > 0'.")
        for k, text in enumerate(domain):
            conditions.extend(parse_condition(text, {**names, **own, **nbr}, field=f"domain[{k}]"))
        used = set().union(*(e.free_symbols for e in [*pair_exprs, *(self_exprs or [])]))
        used |= set().union(*(c.expr.free_symbols for c in conditions))
        return cls(
            state, pair_exprs, self_exprs, conditions, [k for k in uncertain if symbol(k) in used]
        )

    def expand(self, neighbors: Sequence[str]) -> sympy.ImmutableMatrix:
        """The explicit column f_i for an agent with the given ordered neighbours."""
        template = neighbor_symbols(self.state, TEMPLATE_NEIGHBOR)
        total = sympy.Matrix(self.self_term)
        for j in neighbors:
            mapping = dict(zip(template, neighbor_symbols(self.state, j), strict=True))
            total += self.pair.xreplace(mapping)
        return sympy.ImmutableMatrix(total)

    def expand_domain(self, neighbors: Sequence[str]) -> tuple[DomainCondition, ...]:
        """The domain conditions of f_i for an agent with the given ordered neighbours."""
        template = neighbor_symbols(self.state, TEMPLATE_NEIGHBOR)
        pairwise = set(template)
        # A condition that does not name the template neighbour (over the own state, the
        # parameters or constants only) holds for every agent, neighbours or not; one that
        # names it holds once per neighbour.
        per: list[DomainCondition] = [c for c in self.domain if not c.expr.free_symbols & pairwise]
        for j in neighbors:
            mapping = dict(zip(template, neighbor_symbols(self.state, j), strict=True))
            per.extend(c.xreplace(mapping) for c in self.domain if c.expr.free_symbols & pairwise)
        return merge_conditions(per)


Dynamics = ExplicitDynamics | PairwiseCoupling
