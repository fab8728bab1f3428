"""Naming conventions for the symbols of agent dynamics.

Agent ``i``'s own components are the bare component names (``x``, ``y``); the components of
its neighbour ``a2`` are ``x_a2``, ``y_a2``. In a pairwise-coupling template the one neighbour
is called ``j``: ``x_j``, ``y_j``. All symbols are real.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy

__all__ = [
    "TEMPLATE_NEIGHBOR",
    "neighbor_symbols",
    "own_symbols",
    "symbol",
]

#: The neighbour's name inside a pairwise-coupling template.
TEMPLATE_NEIGHBOR = "j"


def symbol(name: str) -> sympy.Symbol:
    """The real SymPy symbol called ``name``."""
    return sympy.Symbol(name, real=True)


def own_symbols(state: Sequence[str]) -> tuple[sympy.Symbol, ...]:
    """Symbols of an agent's own state components."""
    return tuple(symbol(c) for c in state)


def neighbor_symbols(state: Sequence[str], neighbor: str) -> tuple[sympy.Symbol, ...]:
    """Symbols of neighbour ``neighbor``'s state components (``<component>_<neighbor>``)."""
    return tuple(symbol(f"{c}_{neighbor}") for c in state)
