"""The binary64 numbers a checker's proof supports: claims, lower ends, repaired covers.

The producer states an upper end c only when the checker's replay of its cover bounds phi
by c^2, and a lower end w only when phi at the witness is at least w^2 in arb; these helpers
turn the checker's outcome into those numbers (:mod:`certify.bounds.confirmation`). They
decide nothing the checker relies on: the checker verifies the stated numbers again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import flint
import numpy as np

from certify.check import leaves_of
from certify.check.cover_trees import TOKEN

__all__ = ["proven_claim", "proven_lower", "repaired_tree"]


def repaired_tree(
    tree: str, lo0: list[float], hi0: list[float], bad: Sequence[int]
) -> tuple[str, frozenset[int]]:
    """``tree`` with its leaves at the positions ``bad`` made provable, if they can be.

    A pruned box becomes a leaf (it is then enclosed instead); a leaf becomes a split of its
    widest variable into two leaves. Returns the new tree and the positions of the changed
    leaves in it.
    """
    lo, hi, _ = leaves_of(tree, lo0, hi0)
    wanted = set(bad)
    parts: list[str] = []
    changed: set[int] = set()
    k = new = 0
    for match in TOKEN.finditer(tree):
        token = match.group(0)
        if token in ("L", "P"):
            if k in wanted and token == "P":  # noqa: S105
                token = "L"  # noqa: S105
                changed.add(new)
                new += 1
            elif k in wanted:
                token = f"{int(np.argmax(hi[k] - lo[k]))}.LL"
                changed.update((new, new + 1))
                new += 2
            else:
                new += 1
            k += 1
        parts.append(token)
    return "".join(parts), frozenset(changed)


def proven_claim(worst: flint.arb) -> float:
    """The smallest binary64 c >= 0 with c^2 >= worst (so a cover bounded by worst proves c).

    ``worst`` is an exact point (a phi upper bound); the comparison is exact.
    """
    if not worst > 0:
        return 0.0
    man, exp = worst.upper().mid().man_exp()
    target = Fraction(int(man)) * Fraction(2) ** int(exp)
    c = math.sqrt(float(target))
    while Fraction(c) ** 2 < target:
        c = math.nextafter(c, math.inf)
    while c > 0 and Fraction(math.nextafter(c, -math.inf)) ** 2 >= target:
        c = math.nextafter(c, -math.inf)
    return c


def proven_lower(phi: flint.arb) -> float:
    """The largest binary64 w >= 0 with w^2 <= phi in arb (so ``phi`` attains w)."""
    saved = flint.ctx.prec
    flint.ctx.prec = 96
    try:
        if not phi > 0:
            return 0.0
        w = float(phi.sqrt().lower().mid())
        while w > 0 and not phi >= flint.arb(w) * flint.arb(w):
            w = math.nextafter(w, -math.inf)
        return max(w, 0.0)
    finally:
        flint.ctx.prec = saved
