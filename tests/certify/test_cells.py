"""Cell decompositions: every property docs/theory.md lists, on random balls in 1-3 dimensions."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from certify.abstraction.cells import Cell, CellDecomposition


@st.composite
def decompositions(draw: st.DrawFn) -> CellDecomposition:
    n = draw(st.integers(1, 3))
    center = tuple(Fraction(draw(st.integers(-50, 50)), 8) for _ in range(n))
    outer = Fraction(draw(st.integers(20, 200)), 100)
    inner = outer * Fraction(draw(st.integers(30, 100)), 100)
    d = outer * Fraction(draw(st.integers(10, 60)), 100)
    return CellDecomposition(center, outer, inner, d)


def _points(dec: CellDecomposition, count: int, seed: int) -> list[tuple[Fraction, ...]]:
    rng = np.random.default_rng(seed)
    c = np.array([float(x) for x in dec.center])
    out = []
    while len(out) < count:
        p = c + rng.uniform(-1, 1, dec.n) * float(dec.outer)
        q = tuple(Fraction(float(x)) for x in p)
        if dec.contains_reach(q):
            out.append(q)
    return out


def _dist2(a: tuple[Fraction, ...], b: tuple[Fraction, ...]) -> Fraction:
    return sum(((x - y) ** 2 for x, y in zip(a, b, strict=True)), Fraction(0))


@settings(max_examples=25)
@given(decompositions(), st.integers(0, 2**31))
def test_cell_properties(dec: CellDecomposition, seed: int) -> None:
    # Diameter: every cube has diameter h sqrt(n) <= d_max.
    assert dec.h**2 * dec.n <= dec.d_max**2
    for p in _points(dec, 150, seed):
        cell = dec.locate(p)
        lo, hi = dec.box(cell)
        assert all(a <= x <= b for x, a, b in zip(p, lo, hi, strict=True))
        assert dec.in_layer(cell.layer, p)
        # Compliance with R_i([0,T-dt]) = B(c, inner): layer-0 cells lie inside, layer-1
        # cells do not meet it.
        inside = _dist2(p, dec.center) < dec.inner**2
        assert inside == (cell.layer == 0)
        ref = dec.reference(cell)
        # The reference point is in the cell (strictly inside its box: nonempty interior)
        # and within d_max / 2 of every point of the cell.
        assert dec.locate(ref) == cell
        assert all(a < x < b for x, a, b in zip(ref, lo, hi, strict=True))
        assert 4 * _dist2(ref, p) <= dec.d_max**2
        assert dec.locate_float([float(x) for x in p]) == cell


def test_reference_is_within_half_diameter_of_the_whole_cell() -> None:
    dec = CellDecomposition((Fraction(0), Fraction(0)), Fraction(1), Fraction(3, 5), Fraction(1, 4))
    for cell in dec.cells():
        lo, hi = dec.box(cell)
        ref = dec.reference(cell)
        # The farthest point of the box from ref bounds the farthest point of the cell.
        far = tuple(a if x - a > b - x else b for x, a, b in zip(ref, lo, hi, strict=True))
        assert 4 * _dist2(ref, far) <= dec.d_max**2


def test_enumeration_covers_the_ball_once() -> None:
    dec = CellDecomposition(
        (Fraction(1), Fraction(-1)), Fraction(1, 2), Fraction(2, 5), Fraction(1, 20)
    )
    cells = dec.cells()
    assert len(cells) == len(set(cells))
    located = {dec.locate(p) for p in _points(dec, 20000, 1)}
    assert located <= set(cells)
    # Most cells are hit by 20000 samples; the rest are slivers at the two spheres.
    assert len(located) >= 0.75 * len(cells)
    for cell in cells:
        assert dec.locate(dec.reference(cell)) == cell
    whole = [c for c in cells if c.sub is None]
    assert len(whole) > len(cells) / 3
    # Cell volume is at least comparable to the ball's volume divided by the count estimate.
    assert len(cells) < 4 * dec.count_estimate()


def test_cells_meeting_ball_are_real() -> None:
    dec = CellDecomposition(
        (Fraction(0), Fraction(0)), Fraction(1), Fraction(7, 10), Fraction(1, 10)
    )
    q = (Fraction(3, 10), Fraction(-1, 5))
    radius = Fraction(1, 6)
    found = dec.cells_meeting_ball(q, radius)
    assert found
    for cell in found:
        lo, hi = dec.box(cell)
        near = tuple(min(max(x, a), b) for x, a, b in zip(q, lo, hi, strict=True))
        assert _dist2(near, q) < radius**2
    # Every cell that contains a point of the ball is found unless it is a boundary sliver.
    rng = np.random.default_rng(0)
    for _ in range(500):
        u = rng.normal(size=2)
        p = tuple(
            Fraction(float(x))
            for x in np.array([0.3, -0.2]) + u / np.linalg.norm(u) * 0.16 * rng.random()
        )
        cell = dec.locate(p)
        if cell.sub is None:
            assert cell in found


def test_bad_parameters() -> None:
    import pytest

    with pytest.raises(ValueError, match="inner"):
        CellDecomposition((Fraction(0),), Fraction(1), Fraction(2), Fraction(1, 10))
    with pytest.raises(ValueError, match="d_max"):
        CellDecomposition((Fraction(0),), Fraction(1), Fraction(1, 2), Fraction(0))
    dec = CellDecomposition((Fraction(0),), Fraction(1), Fraction(1, 2), Fraction(1, 10))
    with pytest.raises(ValueError, match="outside"):
        dec.locate((Fraction(2),))
    assert Cell(0, (1,)).key() == "0:1"
    assert math.isclose(dec.count_estimate(), 20.0)


@st.composite
def _far_point(draw: st.DrawFn) -> tuple[CellDecomposition, list[float]]:
    """A decomposition far from the origin (1e-6 to 1e12) and a point of it near a cell
    boundary or a sphere (within 1e-15 relative of the coordinates), or anywhere."""
    n = draw(st.integers(1, 3))
    scale = 10.0 ** draw(st.integers(-6, 12))
    centre = tuple(Fraction(draw(st.floats(-1, 1))) * Fraction(scale) for _ in range(n))
    d_max = Fraction(draw(st.sampled_from([1, 2, 5]))) / 2 ** draw(st.integers(2, 12))
    outer = d_max * draw(st.integers(2, 12)) + Fraction(1, 3) * d_max
    inner = outer * Fraction(draw(st.integers(1, 9)), 10)
    dec = CellDecomposition(centre, outer, inner, d_max)
    h = dec.h
    k = [draw(st.integers(-int(outer / h) - 1, int(outer / h) + 1)) for _ in range(n)]
    base = [c + (Fraction(j) - Fraction(1, 2)) * h for c, j in zip(centre, k, strict=True)]
    which = draw(st.sampled_from(["plane", "sphere", "any"]))
    if which == "sphere":
        direction = [draw(st.floats(-1, 1)) for _ in range(n)]
        norm = math.sqrt(sum(x * x for x in direction)) or 1.0
        radius = float(draw(st.sampled_from([outer, inner])))
        base = [c + Fraction(radius * x / norm) for c, x in zip(centre, direction, strict=True)]
    elif which == "any":
        base = [b + Fraction(draw(st.floats(0, 1))) * h for b in base]
    rel = draw(st.floats(-1e-15, 1e-15))
    big = max(float(abs(c)) for c in centre) + float(outer)
    return dec, [float(b) + rel * big for b in base]


@settings(max_examples=400, deadline=None)
@given(_far_point())
def test_the_binary64_location_is_the_exact_one_at_any_coordinates(
    case: tuple[CellDecomposition, list[float]],
) -> None:
    dec, p = case
    assert dec.locate_float(p) == dec.locate_or_none([Fraction(x) for x in p])
