"""Naming conventions for the symbols of agent dynamics.

Agent ``i``'s own components are the bare component names (``x``, ``y``); the components of
its neighbour ``a2`` are ``x_a2``, ``y_a2``. In a pairwise-coupling template the one neighbour
is called ``j``: ``x_j``, ``y_j``. All symbols are real.

Agent names may be any printable text (``drone-1``, ``Δ2``, ``pump 3``); in symbols each
character of a name that cannot be part of an identifier is spelled ``_``
(:func:`symbol_name`): the components of ``drone-1`` are ``x_drone_1``, ``y_drone_1``.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Sequence

import sympy

__all__ = [
    "TEMPLATE_NEIGHBOR",
    "neighbor_symbols",
    "own_symbols",
    "symbol",
    "symbol_name",
]

#: The neighbour's name inside a pairwise-coupling template.
TEMPLATE_NEIGHBOR = "j"


def symbol_name(agent: str) -> str:
    """How f spells agent ``agent`` in its symbols: the name with every character that
    cannot continue an identifier (a hyphen, a space, a dot) replaced by ``_``, in the
    NFKC normal form in which expressions read identifiers (``drone-1`` -> ``drone_1``,
    ``Δ 3`` -> ``Δ_3``)."""
    spelled = "".join(c if ("a" + c).isidentifier() else "_" for c in agent)
    return unicodedata.normalize("NFKC", spelled)


def symbol(name: str) -> sympy.Symbol:
    """The real SymPy symbol called ``name``."""
    return sympy.Symbol(name, real=True)


def own_symbols(state: Sequence[str]) -> tuple[sympy.Symbol, ...]:
    """Symbols of an agent's own state components."""
    return tuple(symbol(c) for c in state)


def neighbor_symbols(state: Sequence[str], neighbor: str) -> tuple[sympy.Symbol, ...]:
    """Symbols of neighbour ``neighbor``'s state components (``<component>_<neighbor>``,
    the name spelled by :func:`symbol_name`)."""
    return tuple(symbol(f"{c}_{symbol_name(neighbor)}") for c in state)
