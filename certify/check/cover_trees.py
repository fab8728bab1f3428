"""Cover trees: the boxes a recorded bisection tree stands for, and which miss the set.

A cover is a bisection tree in preorder over the bounding box of a product of balls (one
ball per variable block: the agent's, then each neighbour's), times the box of the agent's
uncertain parameters when it has any (their ranges, in the order of their names): ``L`` is
a leaf, ``P`` a pruned box, ``<d>.`` a split of variable d at the midpoint of the box (left
half first). The root box is the checker's own: each exact ball end rounded outward to
binary64.
"""

from __future__ import annotations

import functools
import math
import re
import sys
from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import ival
import numpy as np

from certify.check import interval_batch as ib

__all__ = [
    "TOKEN",
    "MalformedCoverError",
    "enclosure",
    "leaves_of",
    "misses",
    "root_box",
    "square_below",
]


TOKEN = re.compile(r"L|P|(\d+)\.")

_TOKENS = re.compile(r"L|P|\d+\.")

_TREE_TEXT = re.compile(r"(?:L|P|\d+\.)*")


class MalformedCoverError(ValueError):
    """A cover tree that is not a complete binary tree over the stated variables."""


def root_box(
    centers: Sequence[Sequence[Fraction]],
    radii: Sequence[Fraction],
    parameters: Sequence[tuple[Fraction, Fraction]] = (),
) -> tuple[list[float], list[float]]:
    """The bounding box of the product of balls times the parameter box, each end rounded
    outward to binary64."""
    lo, hi = [], []
    for c, r in zip(centers, radii, strict=True):
        for x in c:
            down, up = _outward(x, r)
            lo.append(down)
            hi.append(up)
    for p_lo, p_hi in parameters:
        lo.append(math.nextafter(float(p_lo), -math.inf))
        hi.append(math.nextafter(float(p_hi), math.inf))
    return lo, hi


@functools.lru_cache(maxsize=1 << 16)
def _outward(x: Fraction, r: Fraction) -> tuple[float, float]:
    """The ends of [x - r, x + r], each rounded outward (kept: the covers of one horizon
    share their balls, and a certificate's check meets the confirmation's)."""
    return math.nextafter(float(x - r), -math.inf), math.nextafter(float(x + r), math.inf)


@functools.lru_cache(maxsize=1 << 16)
def enclosure(q: Fraction) -> tuple[float, float]:
    """The binary64 numbers just below and above q (both float(q) when it is one):
    ``float`` of a Fraction divides two integers, correctly rounded."""
    try:
        f = float(q)
    except OverflowError:
        return (sys.float_info.max, math.inf) if q > 0 else (-math.inf, -sys.float_info.max)
    exact = Fraction(f)
    if exact == q:
        return f, f
    return (f, math.nextafter(f, math.inf)) if exact < q else (math.nextafter(f, -math.inf), f)


def leaves_of(
    tree: str, lo0: list[float], hi0: list[float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The leaves of a preorder bisection tree: (lo, hi, pruned) arrays, one row per leaf.

    One walk down the tree with the current node's box kept in two lists: a split saves the
    ends of its variable and halves the box there (left half first); a leaf records the box
    and hands over to the right half of the innermost split still in its left half, undoing
    the splits whose right halves are done. Each split halves the box of its own node at
    the midpoint, computed once for both halves, so the leaves tile the root box.

    Raises
    ------
    MalformedCoverError
        When the text is not a complete binary tree over ``len(lo0)`` variables.
    """
    m = len(lo0)
    prefix = _TREE_TEXT.match(tree)
    end = prefix.end() if prefix is not None else 0  # the text is tokens up to here
    lo, hi = list(lo0), list(hi0)
    los: list[tuple[float, ...]] = []
    his: list[tuple[float, ...]] = []
    pruned: list[bool] = []
    # The splits on the path to the current node: [variable, its lower end, its upper end,
    # the midpoint, whether the current node lies in the right half].
    path: list[list[Any]] = []
    complete = False
    for token in _TOKENS.findall(tree, 0, end):
        if complete:
            raise MalformedCoverError("the cover tree has more nodes than a binary tree allows.")
        if token in ("L", "P"):
            los.append(tuple(lo))
            his.append(tuple(hi))
            pruned.append(token == "P")  # noqa: S105 - a tree token
            while path and path[-1][4]:
                d, lo_d, hi_d, _, _ = path.pop()
                lo[d], hi[d] = lo_d, hi_d
            if not path:
                complete = True
                continue
            top = path[-1]
            top[4] = True
            lo[top[0]], hi[top[0]] = top[3], top[2]
            continue
        d = int(token[:-1])
        if d >= m:
            raise MalformedCoverError(f"the cover tree splits variable {d} of {m}.")
        mid = 0.5 * (lo[d] + hi[d])
        path.append([d, lo[d], hi[d], mid, False])
        hi[d] = mid
    if end != len(tree):
        raise MalformedCoverError(f"unexpected text at position {end} of the cover tree.")
    if not complete:
        raise MalformedCoverError("the cover tree is incomplete.")
    shape = (len(los), m)
    return (
        np.array(los, dtype=float).reshape(shape),
        np.array(his, dtype=float).reshape(shape),
        np.array(pruned, dtype=bool),
    )


def misses(
    lo: np.ndarray,
    hi: np.ndarray,
    centers: Sequence[Sequence[Fraction]],
    radii: Sequence[Fraction],
    n: int,
) -> np.ndarray:
    """Which boxes (rows of lo, hi) provably miss the product of balls.

    A box misses when, for some block b, the distance from the ball's centre to the box,
    sqrt(sum_k max(0, lo_k - c_k, c_k - hi_k)^2), exceeds the radius R_b: here a lower
    bound of the squared distance (interval arithmetic) exceeds an upper bound of R_b^2.
    """
    count = lo.shape[0]
    out = np.zeros(count, dtype=bool)
    for b, (c, r) in enumerate(zip(centers, radii, strict=True)):
        limit = _square_above(r)
        dist2 = ival.Interval(np.zeros(count), np.zeros(count))
        for k in range(n):
            ck = ival.Interval(c[k])
            below = np.asarray((ib.point(lo[:, b * n + k]) - ck).lo)
            above = np.asarray((ck - ib.point(hi[:, b * n + k])).lo)
            gap = np.maximum(np.maximum(below, above), 0.0)
            dist2 = dist2 + ival.sqr(ib.point(gap))
        out |= np.asarray(dist2.lo) > limit
    return out


def _square_above(q: Fraction) -> float:
    """The smallest binary64 number >= q^2 (inf beyond the largest)."""
    square = q * q
    try:
        f = float(square)  # correctly rounded (a quotient of two integers)
    except OverflowError:
        return math.inf
    return f if Fraction(f) >= square else math.nextafter(f, math.inf)


def square_below(q: Fraction) -> float:
    """The largest binary64 number <= q^2 (the largest finite one beyond it)."""
    square = q * q
    try:
        f = float(square)
    except OverflowError:
        return sys.float_info.max
    if math.isinf(f):
        return sys.float_info.max
    return f if Fraction(f) <= square else math.nextafter(f, -math.inf)
