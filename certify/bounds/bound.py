"""A rigorous bound with an attained lower value and the cover that proves it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

__all__ = ["Bound"]


@dataclass(frozen=True)
class Bound:
    """A rigorous upper bound with an attained lower value.

    ``lower <= sup <= upper``; ``witness`` is a point of the set where the quantity is at
    least ``lower``; ``tree`` is the bisection tree of the cover that proves ``upper``, built
    over the product of the balls around X_0 of the agent and its neighbours (in order) with
    the given ``radii`` (a superset of the set the bound is claimed over).
    """

    lower: float
    upper: float
    witness: tuple[float, ...]
    boxes: int
    tree: str
    fault: str | None = None
    radii: tuple[Fraction, ...] = ()
    #: Why the search stopped: ``"tol"`` (the gap is at most the target tol), ``"budget"``
    #: (the box budget ran out first) or ``"widened"`` (the upper end is above the target
    #: because the checker's confirmation raised it or, for M, because it is proven over
    #: balls a little larger than the final sets).
    stopped: str = "tol"
    #: How the upper end is proven: ``"joint"`` (by ``tree``, over the whole neighbourhood)
    #: or ``"block_rows"`` (L_1 only: upper^2 >= the sum of ``blocks``' squared upper ends,
    #: each proven by its own tree over the agent and one neighbour; ``tree`` is then empty
    #: and ``witness``, ``lower`` are the joint search's). A block's own form is the quantity
    #: its cover proves: ``L1#k`` over (x_i, x_k), ``L1~k`` over the difference x_k - x_i.
    form: str = "joint"
    blocks: tuple[Bound, ...] = ()

    @property
    def gap(self) -> float:
        """upper / lower - 1 (0 when both are 0, inf when only lower is 0)."""
        if self.upper == self.lower:
            return 0.0
        if self.lower <= 0:
            return math.inf
        return self.upper / self.lower - 1.0
