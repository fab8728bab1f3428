"""Covers proven once for congruent neighbourhoods: the checker's own argument.

A cover bounds sup phi over a product of balls B(x0_b; r_b), one per block b (the agent,
then its neighbours). Suppose f (and every domain condition of f) is unchanged when
coordinate c of all blocks is shifted by the same amount s, for every real s: then phi, a
function of f and its derivatives, is unchanged too, and sup phi over the product of balls
depends on the centres of those coordinates only through their differences from the
agent's own. Two agents with the same canonical f and domain, the same quantity, the same
radii, the same parameter box, the same centres relative to their own in every invariant
coordinate and the same absolute centres in the others, have the same supremum over their
sets. A cover proving claim c for one of them proves sup phi <= c^2 for all of them, so a
claim >= c of any of them holds without replaying its own cover.

Invariance is decided here on the checker's canonical f, by substitution: coordinate c of
every block is replaced by itself plus a fresh symbol s, and the difference to f must be
zero, as SymPy evaluates it or after expanding it. That is an identity of expressions, so
it holds for every s and every point; an f that is invariant only by an identity SymPy
does not apply is treated as not invariant (its covers are then replayed one by one).

The checker shares a replay only between covers with the same tree (a member's own cover is
still the one it states); the covered agent with the smallest claim is replayed, and the
others follow it only if that replay proves its claim.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from fractions import Fraction
from functools import lru_cache

import sympy

from dynamics import DomainCondition, Network

__all__ = ["congruence_key", "neighbourhood_shape", "shift_invariance"]

#: Differences longer than this (SymPy operations) are not expanded: they count as nonzero.
EXPAND_LIMIT = 400


def _vanishes(difference: sympy.Expr) -> bool:
    if difference == 0:
        return True
    if sympy.count_ops(difference) > EXPAND_LIMIT:
        return False
    return bool(sympy.expand(difference) == 0)


@lru_cache(maxsize=256)
def shift_invariance(
    f: sympy.ImmutableMatrix, domain: tuple[DomainCondition, ...], n: int, blocks: int
) -> tuple[bool, ...]:
    """Per coordinate c, whether f and the domain expressions (in the checker's canonical
    variables ``o{c}``, ``n{k}_{c}``) are unchanged by a common shift of coordinate c."""
    s = sympy.Symbol("shift", real=True)
    out = []
    for c in range(n):
        names = [f"o{c}", *(f"n{k}_{c}" for k in range(blocks - 1))]
        mapping = {sympy.Symbol(x, real=True): sympy.Symbol(x, real=True) + s for x in names}
        exprs = [*f, *(condition.expr for condition in domain)]
        out.append(all(_vanishes(e.xreplace(mapping) - e) for e in exprs))
    return tuple(out)


def congruence_key(
    network: Network,
    index: int,
    blocks: Sequence[int],
    invariant: Sequence[bool],
    radii: Sequence[Fraction],
    parameters: Sequence[tuple[Fraction, Fraction]],
    shape: Hashable | None = None,
) -> Hashable | None:
    """What sup phi over agent ``index``'s cover domain depends on besides f and the
    quantity (exactly), or None when no coordinate is invariant (nothing to share).
    ``shape`` is :func:`neighbourhood_shape` of the agent when the caller has it."""
    if not any(invariant):
        return None
    if shape is None:
        shape = neighbourhood_shape(network, index, blocks, invariant)
    return (shape, tuple(radii), tuple(parameters))


def neighbourhood_shape(
    network: Network, index: int, blocks: Sequence[int], invariant: Sequence[bool]
) -> Hashable:
    """The blocks' centres, relative to the agent's own in the invariant coordinates and
    absolute in the others (exactly)."""
    own = network.agents[index].x0
    return tuple(
        tuple(
            (x - o) if inv else x
            for x, o, inv in zip(network.agents[b].x0, own, invariant, strict=True)
        )
        for b in blocks
    )
