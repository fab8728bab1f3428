"""Cell decompositions of an agent's reach ball (docs/theory.md, "The transition system").

The reach set R_i([0,T]) is the open ball B(c, R) and R_i([0,T-dt]) the open ball
B(c, R') with R' < R and the same centre. The decomposition is built from the cubes of a
grid of side h with h sqrt(n) <= d_max (every cube has diameter at most d_max); cube k is
c + h (k + [-1/2, 1/2)^n), so the cube of index 0 is centred at c = X_i0 and the initial
state is the reference point of its cell. Two layers:

- layer 0: cube ∩ B(c, R'), for every cube whose interior meets B(c, R');
- layer 1: cube ∩ (B(c, R) \\ B(c, R')), for every cube whose interior meets the annulus.

A layer-0 cell lies in R_i([0,T-dt]) and a layer-1 cell does not meet it, so the
decomposition is compliant with R_i([0,T-dt]). The union of the cells is B(c, R), and cells
have pairwise disjoint interiors (half-open cubes). When the cube's centre lies in the cell
it is the reference point (within h sqrt(n) / 2 <= d_max / 2 of every point of the cube).
Otherwise the cube is split into its 2^n half-side sub-cubes, each of diameter at most
d_max / 2, and any point of a sub-cell is a valid reference point; one is found exactly.

Cells are not enumerated up front: a cell is named by ``(layer, cube index, sub-cube index
or None)`` and every query (locate a point, list the cells meeting a ball) touches only the
cubes near it, so a decomposition of any size costs nothing to build.

Geometry is decided in exact rational arithmetic (the inputs are binary64 numbers or
fractions), so membership and reference-point properties hold exactly.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

__all__ = ["Cell", "CellDecomposition"]

Point = tuple[Fraction, ...]


@dataclass(frozen=True, order=True)
class Cell:
    """A cell: its layer (0 inside R_i([0,T-dt]), 1 outside), cube index, sub-cube index."""

    layer: int
    cube: tuple[int, ...]
    sub: tuple[int, ...] | None = None

    def key(self) -> str:
        """A compact text name, e.g. ``0:3,-1`` or ``1:4,2/1,0``."""
        text = f"{self.layer}:{','.join(map(str, self.cube))}"
        return text if self.sub is None else text + "/" + ",".join(map(str, self.sub))


def _sq(v: Sequence[Fraction]) -> Fraction:
    return sum((x * x for x in v), Fraction(0))


def grid_side(d_max: Fraction, n: int) -> Fraction:
    """The largest binary64 side h with h^2 n <= d_max^2 (exactly)."""
    h = Fraction(float(d_max) / math.sqrt(n))
    while h * h * n > d_max * d_max:
        h = Fraction(math.nextafter(float(h), 0.0))
    return h


@dataclass(frozen=True)
class CellDecomposition:
    """The two-layer grid decomposition of B(center, outer) compliant with B(center, inner).

    Parameters
    ----------
    center
        The centre c of both balls (X_i0 for growth balls).
    outer, inner
        Radii R of R_i([0,T]) and R' of R_i([0,T-dt]), 0 < R' <= R.
    d_max
        The cell diameter bound.
    """

    center: Point
    outer: Fraction
    inner: Fraction
    d_max: Fraction
    h: Fraction = field(init=False)
    _float_center: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _float_h: float = field(init=False, repr=False, compare=False)
    _float_inner2: float = field(init=False, repr=False, compare=False)
    _float_outer2: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not 0 < self.inner <= self.outer:
            raise ValueError(f"Need 0 < inner <= outer, got {self.inner} and {self.outer}.")
        if self.d_max <= 0:
            raise ValueError(f"d_max must be positive, got {self.d_max}.")
        object.__setattr__(self, "h", grid_side(self.d_max, self.n))
        object.__setattr__(self, "_float_center", tuple(float(x) for x in self.center))
        object.__setattr__(self, "_float_h", float(self.h))
        object.__setattr__(self, "_float_inner2", float(self.inner) ** 2)
        object.__setattr__(self, "_float_outer2", float(self.outer) ** 2)

    @property
    def n(self) -> int:
        """State dimension."""
        return len(self.center)

    # -- regions ---------------------------------------------------------------------------

    def _radius2(self, p: Sequence[Fraction]) -> Fraction:
        return _sq([x - c for x, c in zip(p, self.center, strict=True)])

    def in_layer(self, layer: int, p: Sequence[Fraction]) -> bool:
        """Whether p lies in the layer's region (open inner ball, or the annulus)."""
        r2 = self._radius2(p)
        if layer == 0:
            return r2 < self.inner**2
        return self.inner**2 <= r2 < self.outer**2

    def contains_reach(self, p: Sequence[Fraction]) -> bool:
        """Whether p lies in R_i([0,T]) = B(c, R)."""
        return self._radius2(p) < self.outer**2

    # -- cubes -----------------------------------------------------------------------------

    def _box(self, cell: Cell) -> tuple[Point, Fraction]:
        """Lower corner and side of the cell's cube or sub-cube."""
        lo = tuple(
            c + (k - Fraction(1, 2)) * self.h for c, k in zip(self.center, cell.cube, strict=True)
        )
        if cell.sub is None:
            return lo, self.h
        half = self.h / 2
        return tuple(x + s * half for x, s in zip(lo, cell.sub, strict=True)), half

    def box(self, cell: Cell) -> tuple[Point, Point]:
        """The closed box [lo, hi] that contains the cell."""
        lo, side = self._box(cell)
        return lo, tuple(x + side for x in lo)

    def _closest(self, lo: Point, side: Fraction, q: Sequence[Fraction]) -> Point:
        return tuple(min(max(x, a), a + side) for x, a in zip(q, lo, strict=True))

    def _farthest(self, lo: Point, side: Fraction, q: Sequence[Fraction]) -> Point:
        return tuple(a if x - a > a + side - x else a + side for x, a in zip(q, lo, strict=True))

    def _interior_point(self, layer: int, lo: Point, side: Fraction) -> Point | None:
        """A point in the open box (lo, lo + side) that lies in the layer's region, or None."""
        mid = tuple(a + side / 2 for a in lo)
        if self.in_layer(layer, mid):
            return mid
        # The open box misses the region when its closest point is outside the ball (or,
        # for the annulus, its farthest point is inside the inner ball).
        near2 = self._radius2(self._closest(lo, side, self.center))
        far2 = self._radius2(self._farthest(lo, side, self.center))
        bound2 = self.inner**2 if layer == 0 else self.outer**2
        if near2 >= bound2 or (layer == 1 and far2 <= self.inner**2):
            return None
        # Walk from the box centre towards the point of the box closest to (layer 0) or
        # farthest from (layer 1 inner edge) the centre, stopping short of the box boundary.
        near = self._closest(lo, side, self.center)
        far = self._farthest(lo, side, self.center)
        targets = [near] if layer == 0 else [near, far]
        for target in targets:
            for k in range(1, 40):
                t = 1 - Fraction(1, 2**k)
                p = tuple(m + t * (x - m) for m, x in zip(mid, target, strict=True))
                if self.in_layer(layer, p):
                    return p
            for frac in (Fraction(1, 4), Fraction(1, 2), Fraction(3, 4)):
                p = tuple(m + frac * (x - m) for m, x in zip(mid, target, strict=True))
                if self.in_layer(layer, p):
                    return p
        if layer == 1:
            # Points on the segment near -> far cross radii from |near| to |far|; pick the
            # mid radius of the overlap with [R', R) by bisection on the segment.
            lo_r, hi_r = self._radius2(near), self._radius2(far)
            want = (max(lo_r, self.inner**2) + min(hi_r, self.outer**2)) / 2
            if lo_r < self.outer**2 and hi_r > self.inner**2:
                a, b = Fraction(0), Fraction(1)
                for _ in range(60):
                    m_ = (a + b) / 2
                    p = tuple(x + m_ * (y - x) for x, y in zip(near, far, strict=True))
                    if self._radius2(p) < want:
                        a = m_
                    else:
                        b = m_
                p = tuple(x + a * (y - x) for x, y in zip(near, far, strict=True))
                q = tuple(m + Fraction(63, 64) * (x - m) for m, x in zip(mid, p, strict=True))
                for cand in (q, p):
                    if self.in_layer(layer, cand) and all(
                        a_ < x < a_ + side for x, a_ in zip(cand, lo, strict=True)
                    ):
                        return cand
        return None

    def _cube_meets_layer(self, layer: int, cube: tuple[int, ...]) -> bool:
        lo, side = self._box(Cell(layer, cube))
        near = self._closest(lo, side, self.center)
        far = self._farthest(lo, side, self.center)
        if layer == 0:
            return self._radius2(near) < self.inner**2
        return self._radius2(near) < self.outer**2 and self._radius2(far) > self.inner**2

    def cells_of_cube(self, cube: tuple[int, ...]) -> list[Cell]:
        """The cells (0 to 2 + 2^(n+1)) that the cube contributes."""
        fast = self._cube_class_float(cube)
        if fast is not None:
            return fast
        out = []
        for layer in (0, 1):
            if not self._cube_meets_layer(layer, cube):
                continue
            lo, side = self._box(Cell(layer, cube))
            mid = tuple(a + side / 2 for a in lo)
            if self.in_layer(layer, mid):
                out.append(Cell(layer, cube))
                continue
            for sub in itertools.product((0, 1), repeat=self.n):
                cell = Cell(layer, cube, sub)
                slo, sside = self._box(cell)
                if self._interior_point(layer, slo, sside) is not None:
                    out.append(cell)
        return out

    def _cube_class_float(self, cube: tuple[int, ...]) -> list[Cell] | None:
        """The cube's cells when floating point decides them with a 1e-9 relative margin:
        a cube wholly inside B(c, R'), wholly inside the annulus, or wholly outside B(c, R).
        None when the cube is near a sphere (decided exactly by the caller)."""
        h = self._float_h
        near2 = far2 = 0.0
        for k in cube:
            a, b = abs((k - 0.5) * h), abs((k + 0.5) * h)
            lo_, hi_ = (0.0 if (k - 0.5) * (k + 0.5) <= 0 else min(a, b)), max(a, b)
            near2 += lo_ * lo_
            far2 += hi_ * hi_
        inner2, outer2 = self._float_inner2, self._float_outer2
        m = 1 + 1e-9
        if far2 * m < inner2:
            return [Cell(0, cube)]
        if near2 > outer2 * m:
            return []
        if near2 > inner2 * m and far2 * m < outer2:
            return [Cell(1, cube)]
        return None

    def reference(self, cell: Cell) -> Point:
        """The reference point x_{l,G}: in the cell, within d_max / 2 of all of it."""
        if cell.sub is None and self._cube_class_float(cell.cube) == [cell]:
            # A cube wholly inside its layer (decided in floating point with a margin, as
            # for the decomposition itself): its centre c + k h is in the cell.
            return tuple(c + k * self.h for c, k in zip(self.center, cell.cube, strict=True))
        lo, side = self._box(cell)
        p = self._interior_point(cell.layer, lo, side)
        if p is None:
            raise ValueError(f"Cell {cell.key()} is empty.")
        if cell.sub is None and p != tuple(a + side / 2 for a in lo):
            raise ValueError(f"Cell {cell.key()} is a whole cube but its centre is outside.")
        return p

    def contains(self, cell: Cell, p: Sequence[Fraction]) -> bool:
        """Whether p lies in the cell."""
        return self.locate(p) == cell

    def locate(self, p: Sequence[Fraction]) -> Cell:
        """The cell that contains p (a point of R_i([0,T])).

        Raises
        ------
        ValueError
            When p is outside R_i([0,T]).
        """
        q = tuple(Fraction(x) for x in p)
        if not self.contains_reach(q):
            raise ValueError(f"The point {[float(x) for x in q]} is outside R_i([0,T]).")
        layer = 0 if self.in_layer(0, q) else 1
        cube = tuple(
            math.floor((x - c) / self.h + Fraction(1, 2))
            for x, c in zip(q, self.center, strict=True)
        )
        lo, side = self._box(Cell(layer, cube))
        if self.in_layer(layer, tuple(a + side / 2 for a in lo)):
            return Cell(layer, cube)
        sub = tuple(min(1, math.floor(2 * (x - a) / side)) for x, a in zip(q, lo, strict=True))
        return Cell(layer, cube, sub)

    def locate_float(self, p: Sequence[float]) -> Cell | None:
        """:meth:`locate` for a binary64 point: decided in floating point where every
        threshold is farther than the proven rounding error (:func:`_locate_errors`),
        exactly otherwise. None outside R_i([0,T])."""
        c = self._float_center
        h = self._float_h
        d = [x - y for x, y in zip(p, c, strict=True)]
        r2 = sum(x * x for x in d)
        inner2, outer2 = self._float_inner2, self._float_outer2
        e_r2, e_v, e_m2 = _locate_errors(p, c, d, h, inner2, outer2)
        if abs(r2 - outer2) <= e_r2 or abs(r2 - inner2) <= e_r2:
            return self.locate_or_none([Fraction(x) for x in p])
        if r2 >= outer2:
            return None
        layer = 0 if r2 < inner2 else 1
        scaled = [x / h + 0.5 for x in d]
        cube = tuple(math.floor(v) for v in scaled)
        if any(abs(v - round(v)) <= e_v * (1 + abs(v)) for v in scaled):
            return self.locate_or_none([Fraction(x) for x in p])
        m2 = sum((k * h) ** 2 for k in cube)
        bound2 = inner2 if layer == 0 else outer2
        if abs(m2 - bound2) <= e_m2 * (m2 + bound2) or (
            layer == 1 and abs(m2 - inner2) <= e_m2 * (m2 + inner2)
        ):
            return self.locate_or_none([Fraction(x) for x in p])
        whole = m2 < inner2 if layer == 0 else inner2 <= m2 < outer2
        if whole:
            return Cell(layer, cube)
        halves = [2 * (v - k) for v, k in zip(scaled, cube, strict=True)]
        if any(abs(v - 1) <= 2 * e_v * (2 + abs(v)) for v in halves):
            return self.locate_or_none([Fraction(x) for x in p])
        return Cell(layer, cube, tuple(min(1, math.floor(v)) for v in halves))

    def cubes_near(self, q: Sequence[Fraction], radius: Fraction) -> Iterator[tuple[int, ...]]:
        """Indices of the cubes that can meet the closed ball B(q, radius)."""
        half = Fraction(1, 2)
        ranges = [
            range(
                math.floor((x - radius - c) / self.h + half),
                math.floor((x + radius - c) / self.h + half) + 1,
            )
            for x, c in zip(q, self.center, strict=True)
        ]
        return itertools.product(*ranges)

    def cubes(self) -> Iterator[tuple[int, ...]]:
        """Every cube index that can meet B(c, R)."""
        return self.cubes_near(self.center, self.outer)

    def cells(self) -> list[Cell]:
        """Every cell (an explicit enumeration; for small decompositions)."""
        return [cell for cube in self.cubes() for cell in self.cells_of_cube(cube)]

    def count_estimate(self) -> float:
        """Approximate number of cells: ball volume over cube volume."""
        n = self.n
        ball = math.pi ** (n / 2) / math.gamma(n / 2 + 1) * float(self.outer) ** n
        return float(ball / float(self.h) ** n)

    def cells_meeting_ball(self, q: Sequence[Fraction], radius: Fraction) -> list[Cell]:
        """Cells that provably meet the open ball B(q, radius) (a witness point is found).

        A cell is returned only with a point of it inside the ball, so the list is a
        guaranteed under-approximation of the cells meeting the ball; it misses at most
        cells whose overlap with the ball is a sliver near the sphere.
        """
        q = tuple(Fraction(x) for x in q)
        r2 = radius * radius
        if radius <= 0:
            return []
        out = []
        for cube in self.cubes_near(q, radius):
            for cell in self.cells_of_cube(cube):
                lo, side = self._box(cell)
                if self._witness(cell, lo, side, q, r2):
                    out.append(cell)
        return out

    def _witness(self, cell: Cell, lo: Point, side: Fraction, q: Point, r2: Fraction) -> bool:
        near = self._closest(lo, side, q)
        if _sq([a - b for a, b in zip(near, q, strict=True)]) >= r2:
            return False
        mid = tuple(a + side / 2 for a in lo)
        candidates = [mid, self.reference(cell)]
        for k in (1, 2, 4, 8, 16, 64):
            t = 1 - Fraction(1, k + 1)
            candidates.append(tuple(m + t * (x - m) for m, x in zip(mid, near, strict=True)))
        for p in candidates:
            inside_box = all(a <= x < a + side for x, a in zip(p, lo, strict=True))
            if (
                inside_box
                and _sq([a - b for a, b in zip(p, q, strict=True)]) < r2
                and self.locate_or_none(p) == cell
            ):
                return True
        return False

    def locate_or_none(self, p: Sequence[Fraction]) -> Cell | None:
        """:meth:`locate`, or None outside R_i([0,T])."""
        try:
            return self.locate(p)
        except ValueError:
            return None


#: The unit roundoff of binary64.
_U = 2.0**-53


def _locate_errors(
    p: Sequence[float],
    c: Sequence[float],
    d: Sequence[float],
    h: float,
    inner2: float,
    outer2: float,
) -> tuple[float, float, float]:
    """Proven bounds on the rounding errors of :meth:`CellDecomposition.locate_float`.

    With u = 2^-53, U = max |p_k|, |c~_k| and D = max |d~_k| (the computed p - c~, where
    c~ = fl(c) is within u|c| of the exact centre), each d~_k is within e = 4 u U of the
    exact p_k - c_k. Hence (each bound doubled, for the few roundings not counted):

    - r2 = sum d~_k^2 is within n e (2D + e) + 1.01 n^2 u D^2 of the exact |p - c|^2, and
      the thresholds fl(R)^2 within 3u R^2 of theirs: ``e_r2`` is twice their sum, an
      absolute bound (the error of p - c grows with the coordinates, not with the gap);
    - v~_k = fl(d~_k / h~) + 1/2 is within (e + 3u(D + e)) / h~ + 2u(|v~_k| + 1) of the
      exact (p_k - c_k)/h + 1/2: ``e_v`` is a bound relative to (1 + |v~_k|);
    - m2 = sum (k h~)^2 and the thresholds are within (n + 4) u and 3u of theirs, relative:
      ``e_m2`` bounds |m2~ - m2| + |b~ - b| relative to (m2~ + b~).
    """
    n = len(d)
    big = max(max(abs(x) for x in p), max(abs(x) for x in c))
    dd = max(abs(x) for x in d)
    e = 4 * _U * big
    e_r2 = 2 * (n * e * (2 * dd + e) + 1.01 * n * n * _U * dd * dd + 3 * _U * max(inner2, outer2))
    e_v = 2 * ((e + 3 * _U * (dd + e)) / h + 2 * _U)
    e_m2 = 2 * (n + 7) * _U
    return e_r2, e_v, e_m2
