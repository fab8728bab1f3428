"""The planner's geometry against exact rational arithmetic, at any magnitude.

Coordinates from 1e-6 to 1e12, and near-ties at 1e-15 relative: every answer of the
float pre-tests must be the exact one (a pre-test that is not sure must leave the decision
to exact arithmetic).
"""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from certify.planning.geometry import (
    Box,
    box_gap2,
    box_in_region,
    boxes_apart,
    clear_of,
    enclose,
    inside_ball,
)
from certify.planning.task import Region

F = Fraction


@st.composite
def _near_tie(draw: st.DrawFn) -> tuple[Box, Box, F]:
    """Two boxes in 1 to 3 dimensions at a magnitude 1e-6..1e12, and a distance within
    1e-15 (relative to the coordinates) of theirs, or anywhere."""
    n = draw(st.integers(1, 3))
    scale = F(10) ** draw(st.integers(-6, 12))
    base = [F(draw(st.floats(-1, 1))) * scale for _ in range(n)]
    size = scale * F(draw(st.integers(1, 1000)), 1000)

    def box() -> Box:
        lo = [b + F(draw(st.floats(-1, 1))) * size for b in base]
        hi = [x + F(draw(st.floats(0, 1))) * size for x in lo]
        return Box.of(lo, hi)

    p, q = box(), box()
    gap2 = box_gap2(p.lo, p.hi, q.lo, q.hi)
    exact = F(float(gap2) ** 0.5)
    kind = draw(st.sampled_from(["tie", "near", "any"]))
    if kind == "tie" and gap2 > 0:
        return p, q, F(float(gap2) ** 0.5)
    if kind == "near":
        big = max(abs(x) for x in (*p.lo, *p.hi, *q.lo, *q.hi)) or F(1)
        exact += F(draw(st.floats(-1e-15, 1e-15))) * big
    else:
        exact = F(draw(st.floats(0, 2))) * size
    return p, q, max(exact, F(0))


@settings(max_examples=600, deadline=None)
@given(_near_tie())
def test_two_boxes_are_apart_exactly_when_they_are(case: tuple[Box, Box, F]) -> None:
    p, q, d = case
    assert boxes_apart(p, q, d) == (box_gap2(p.lo, p.hi, q.lo, q.hi) >= d * d)


@settings(max_examples=600, deadline=None)
@given(_near_tie(), st.booleans())
def test_a_box_is_clear_of_an_obstacle_exactly_when_it_is(
    case: tuple[Box, Box, F], ball: bool
) -> None:
    p, q, d = case
    gap2 = box_gap2(p.lo, p.hi, q.lo, q.hi)
    if ball:  # a ball about q's low corner: radius part of the distance, rho the rest
        radius = d / 2 + F(1, 10**30)
        obstacle = Region.ball(q.lo, radius)
        got = clear_of(p, obstacle, d - radius if d > radius else F(0))
        rho = d - radius if d > radius else F(0)
        want = box_gap2(p.lo, p.hi, q.lo, q.lo) > (radius + rho) ** 2
    else:
        obstacle = (
            Region.box(q.lo, q.hi) if all(a < b for a, b in zip(q.lo, q.hi, strict=True)) else None
        )
        if obstacle is None:
            return
        got = clear_of(p, obstacle, d)
        want = gap2 > d * d
    assert got == want


@settings(max_examples=600, deadline=None)
@given(_near_tie())
def test_a_point_is_inside_a_ball_exactly_when_it_is(case: tuple[Box, Box, F]) -> None:
    p, q, d = case
    dist2 = sum(((a - b) ** 2 for a, b in zip(p.lo, q.hi, strict=True)), F(0))
    radius = F(float(dist2) ** 0.5)  # a near-tie with the distance
    for r in (radius, radius + d * F(1, 10**15), d):
        assert inside_ball(p.lo, q.hi, r) == (dist2 < r * r)


@settings(max_examples=300, deadline=None)
@given(_near_tie())
def test_a_box_is_in_a_ball_goal_exactly_when_it_is(case: tuple[Box, Box, F]) -> None:
    p, q, d = case
    if d <= 0:
        return
    goal = Region.ball(q.lo, d)
    assert box_in_region(p, goal) == goal.contains_box(p.lo, p.hi)


def test_the_float_enclosures_bracket_every_exact_input() -> None:
    for x in (F(1, 3), F(10) ** 12 + F(1, 7), -(F(10) ** -6) / 3, F(2) ** 2000, F(0)):
        lo, hi = enclose(x)
        assert F(lo) <= x <= F(hi) if hi != float("inf") else F(lo) <= x


def test_the_reported_near_ties_are_decided_exactly() -> None:
    # An obstacle at rho - 1e-11 from a cell at 1e6: the cell is not clear.
    lo = (F(10**6), F(10**6))
    cell = Box.of(lo, (lo[0] + F(1, 100), lo[1] + F(1, 100)))
    rho = F(1, 4)
    obstacle = Region.box((lo[0] + F(1, 100) + rho - F(1, 10**11), lo[1]), (lo[0] + 1, lo[1] + 1))
    assert not clear_of(cell, obstacle, rho)
    # At coordinate 1: a gap of 4500.9 * 2^-52 is not the 4500.95 * 2^-52 asked for.
    u = F(1, 2**52)
    a = Box.of((F(0),), (F(1),))
    b = Box.of((F(1) + F(45009, 10) * u,), (F(2),))
    assert not boxes_apart(a, b, F(450095, 100) * u)
    assert boxes_apart(a, b, F(45009, 10) * u)
    # A ball obstacle of radius 1e200 (its square overflows binary64): decided, no crash.
    huge = Region.ball((F(0), F(0)), F(10) ** 200)
    assert not clear_of(cell, huge, rho)
