"""Which agents' boxes can be near a box: a uniform hash grid over the workspace.

Keeping every pair of agents apart asks, for each agent's chosen cell, whether any other
agent's chosen cell lies within sep + rho_i + rho_j of it. Testing all pairs costs N^2
exact tests per step; the grid keeps only the pairs whose boxes, each inflated by half the
largest distance asked for (``reach``), share a grid bucket. Two boxes closer than ``reach``
have inflated boxes that overlap, and the bucket range of a box is computed from its
outward float enclosure, with the inflation rounded outward and the division by the bucket
side rounded to nearest (a monotone map: overlapping intervals keep overlapping bucket
ranges). So no pair that could be too close is ever left out; the exact test
(:func:`certify.planning.geometry.boxes_apart`) decides each pair kept.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from collections.abc import Iterator

from certify.planning.geometry import Box

__all__ = ["ProximityGrid"]

_INF = math.inf


class ProximityGrid:
    """A hash grid of boxes (keyed by agent index) for near-neighbour queries.

    Parameters
    ----------
    reach
        The largest distance a query asks about (here max sep + rho_i + rho_j), >= 0.
    side
        The bucket side (a float > 0): about the largest box plus ``reach`` keeps each box
        in at most 2^n buckets.
    """

    def __init__(self, reach: float, side: float) -> None:
        self.half = math.nextafter(reach / 2, _INF)
        self.side = side
        self._buckets: defaultdict[tuple[int, ...], list[int]] = defaultdict(list)

    def _keys(self, box: Box) -> Iterator[tuple[int, ...]]:
        ranges = []
        for lo, hi in zip(box.lo_dn, box.hi_up, strict=True):
            a = math.nextafter(lo - self.half, -_INF)
            b = math.nextafter(hi + self.half, _INF)
            if not (math.isfinite(a) and math.isfinite(b)):
                raise OverflowError("A box beyond the float range cannot be indexed.")
            ranges.append(range(math.floor(a / self.side), math.floor(b / self.side) + 1))
        return itertools.product(*ranges)

    def add(self, agent: int, box: Box) -> None:
        """Index ``agent``'s box."""
        for key in self._keys(box):
            self._buckets[key].append(agent)

    def near(self, box: Box) -> set[int]:
        """Every indexed agent whose box may lie within ``reach`` of ``box`` (a superset)."""
        out: set[int] = set()
        for key in self._keys(box):
            out.update(self._buckets.get(key, ()))
        return out
