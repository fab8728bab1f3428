"""The natural domain of f as written: one condition per operation with a restricted domain.

SymPy simplifies an expression as it is built (``x/x`` becomes ``1``, ``sqrt(g)**2``
becomes ``g``, ``log(x) - log(x)`` becomes ``0``), which silently widens its domain. The
parser therefore records, while it reads the user's text, one :class:`DomainCondition`
for every operation that is not defined everywhere:

========================  ===================================
written                   condition
========================  ===================================
``log(g)``                ``g > 0``
``sqrt(g)``, ``g**(p/q)``  ``g >= 0`` (exponent > 0), ``g > 0`` (exponent < 0)
``g**a``, a irrational    ``g > 0`` (g**a is exp(a log(g)))
``a / g``, ``g**(-k)``    ``g != 0``
``tan(g)``                ``cos(g) != 0``
========================  ===================================

Powers follow SymPy's (principal, real-valued only for g >= 0) meaning: ``x**(1/3)`` is not
defined for x < 0. f is defined at a point exactly where all its conditions hold; the
bounds and the checker verify every condition on every box of every cover.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import sympy

__all__ = ["RELATIONS", "DomainCondition", "merge_conditions"]

#: The relations a condition states about its expression, compared with zero.
RELATIONS = (">", ">=", "!=")


@dataclass(frozen=True)
class DomainCondition:
    """``expr <relation> 0`` must hold wherever f is evaluated.

    Parameters
    ----------
    expr
        The argument of the restricted operation (SymPy, in the model's symbols).
    relation
        One of ``">"``, ``">="``, ``"!="``.
    source
        The operation as the user wrote it (``"sqrt(x**2 - 1)"``), for messages; not part
        of equality.
    """

    expr: sympy.Expr
    relation: str
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.relation not in RELATIONS:
            raise ValueError(f"Unknown domain relation {self.relation!r}; use one of {RELATIONS}.")

    def text(self) -> str:
        """The condition in the spec-file grammar, ``"x**2 - 1 >= 0"``."""
        from dynamics.expressions import expression_text

        return f"{expression_text(self.expr)} {self.relation} 0"

    def xreplace(self, mapping: Mapping[sympy.Basic, sympy.Basic]) -> DomainCondition:
        """The same condition with symbols renamed."""
        return DomainCondition(self.expr.xreplace(mapping), self.relation, self.source)

    def holds_at(self, value: sympy.Expr) -> bool | None:
        """Whether the condition holds for the number ``value`` (None if undecidable)."""
        relation = {">": value > 0, ">=": value >= 0, "!=": sympy.Ne(value, 0)}[self.relation]
        if relation is sympy.true:
            return True
        if relation is sympy.false:
            return False
        return None

    def sort_key(self) -> tuple[str, str]:
        """A canonical order (conditions are a set; tuples of them are kept sorted)."""
        return (sympy.srepr(self.expr), self.relation)


def merge_conditions(*groups: Iterable[DomainCondition]) -> tuple[DomainCondition, ...]:
    """The union of condition groups, duplicates removed, in canonical order.

    Conditions on constants are dropped when they hold (the parser refuses a constant
    expression that is undefined, so a false one never reaches here).
    """
    seen: dict[tuple[sympy.Expr, str], DomainCondition] = {}
    for group in groups:
        for c in group:
            if c.expr.is_number and c.holds_at(c.expr):
                continue
            seen.setdefault((c.expr, c.relation), c)
    return tuple(sorted(seen.values(), key=DomainCondition.sort_key))
