"""Where an agent can be during one transition, and whether that region is safe (exactly).

During a transition of duration dt agent i moves with speed
|dx_i/dt| = |f_i(x_i, x_j) + v_i| < M(i) + v_max(i) =: s_i, because the certificate's theorem
keeps every state in its reach set (where |f_i| <= M(i)) and the feedback law keeps
|v_i| < v_max(i). So with x_i(0) in cell l and x_i(dt) in cell l',

    |x_i(t) - x_i(0)| <= s_i t   and   |x_i(t) - x_i(dt)| <= s_i (dt - t),

and since min(t, dt - t) <= dt/2, x_i(t) lies within rho_i = s_i dt / 2 of box(l) or of
box(l') (the cells' bounding boxes). Hence (docs/theory.md, "Planning on the abstraction"):

- the transition avoids a closed obstacle O if dist(box(l), O) > rho_i and
  dist(box(l'), O) > rho_i;
- agents i, j keep |x_i(t) - x_j(t)| >= sep during the step if
  dist(box(l_i), box(l_j)) >= sep + rho_i + rho_j and the same for l'_i, l'_j (for
  t <= dt/2 both are within rho of their start boxes, after it of their end boxes).

Every decision here is exact. Distances between boxes, and from a box to a ball's centre,
are square roots of rationals, so every test compares their squares. A binary64
pre-test decides first, on *enclosures*: each exact input x is held as the two floats
next to fl(x) (fl is correctly rounded, so they bracket x), and each operation's result is
moved one float outward (the exact result of a correctly rounded operation lies within one
ulp of it). The pre-test decides only when the two enclosures it compares are disjoint, so
its answer is the exact one at any magnitude; where they overlap (a near-tie, or an
overflow to infinity) exact rational arithmetic decides.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from certify.planning.task import Region

__all__ = [
    "Box",
    "box_gap2",
    "box_in_region",
    "boxes_apart",
    "clear_of",
    "enclose",
    "inside_ball",
    "obstacle_box",
]

Point = Sequence[Fraction]

_INF = math.inf


def _dn(x: float) -> float:
    """The float below x: below the exact result of the operation that rounded to x."""
    return math.nextafter(x, -_INF)


def _up(x: float) -> float:
    """The float above x: above the exact result of the operation that rounded to x."""
    return math.nextafter(x, _INF)


def enclose(x: Fraction) -> tuple[float, float]:
    """Floats lo <= x <= hi (x itself twice when it is an integer of at most 53 bits; else
    the floats next to fl(x), one ulp apart even where fl(x) is x: telling that apart
    costs more than the near-ties it would decide)."""
    if x.denominator == 1 and -(2**53) <= x.numerator <= 2**53:
        f = float(x.numerator)
        return f, f
    try:
        f = x.numerator / x.denominator  # int / int true division: correctly rounded
    except OverflowError:
        big = sys.float_info.max
        return (big, _INF) if x > 0 else (-_INF, -big)
    return _dn(f), _up(f)


@dataclass(frozen=True)
class Box:
    """A closed box [lo, hi] (exact), with float enclosures of its corners."""

    lo: tuple[Fraction, ...]
    hi: tuple[Fraction, ...]
    lo_dn: tuple[float, ...]
    lo_up: tuple[float, ...]
    hi_dn: tuple[float, ...]
    hi_up: tuple[float, ...]

    @classmethod
    def of(cls, lo: Point, hi: Point) -> Box:
        """The box [lo, hi] with its enclosures."""
        lo_e = [enclose(x) for x in lo]
        hi_e = [enclose(x) for x in hi]
        return cls(
            tuple(lo),
            tuple(hi),
            tuple(a for a, _ in lo_e),
            tuple(b for _, b in lo_e),
            tuple(a for a, _ in hi_e),
            tuple(b for _, b in hi_e),
        )

    @classmethod
    def point(cls, p: Point) -> Box:
        """The point p as a degenerate box."""
        return cls.of(p, p)


def box_gap2(lo1: Point, hi1: Point, lo2: Point, hi2: Point) -> Fraction:
    """The squared distance between the boxes [lo1, hi1] and [lo2, hi2] (0 if they meet)."""
    total = Fraction(0)
    for a, b, c, d in zip(lo1, hi1, lo2, hi2, strict=True):
        g = max(c - b, a - d, Fraction(0))
        total += g * g
    return total


def _gap2_enclosure(p: Box, q: Box) -> tuple[float, float]:
    """Floats lo <= dist(p, q)^2 <= hi, each operation rounded outward."""
    s_lo = s_hi = 0.0
    for k in range(len(p.lo)):
        ends = (
            _dn(q.lo_dn[k] - p.hi_up[k]),
            _dn(p.lo_dn[k] - q.hi_up[k]),
            _up(q.lo_up[k] - p.hi_dn[k]),
            _up(p.lo_up[k] - q.hi_dn[k]),
        )
        if any(math.isnan(e) for e in ends):  # inf - inf: no float bound
            return 0.0, _INF
        g_lo, g_hi = max(ends[0], ends[1], 0.0), max(ends[2], ends[3], 0.0)
        s_lo = _dn(s_lo + _dn(g_lo * g_lo)) if g_lo > 0 else s_lo
        s_hi = _up(s_hi + _up(g_hi * g_hi)) if g_hi > 0 else s_hi
    return max(s_lo, 0.0), s_hi


def _square_enclosure(x: Fraction) -> tuple[float, float]:
    """Floats lo <= x^2 <= hi for x >= 0 (hi is infinite where x^2 overflows)."""
    lo, hi = enclose(x)
    lo = max(lo, 0.0)
    return max(_dn(lo * lo), 0.0), _up(hi * hi)


def _exceeds(value: tuple[float, float], bound: tuple[float, float], strict: bool) -> bool | None:
    """value > bound (value >= bound unless ``strict``) for the exact numbers the two
    enclosures hold, where the enclosures decide it; None where they overlap."""
    v_lo, v_hi = value
    b_lo, b_hi = bound
    if v_lo > b_hi or (not strict and v_lo >= b_hi):
        return True
    if v_hi < b_lo or (strict and v_hi <= b_lo):
        return False
    return None


def boxes_apart(p: Box, q: Box, distance: Fraction) -> bool:
    """Whether dist(p, q) >= ``distance`` (``distance`` >= 0), exactly."""
    quick = _exceeds(_gap2_enclosure(p, q), _square_enclosure(distance), strict=False)
    if quick is not None:
        return quick
    return box_gap2(p.lo, p.hi, q.lo, q.hi) >= distance * distance


def obstacle_box(obstacle: Region) -> Box:
    """The obstacle's box (a ball: its centre as a point box)."""
    if obstacle.kind == "box":
        return Box.of(obstacle.a, obstacle.b)
    return Box.point(obstacle.a)


def clear_of(p: Box, obstacle: Region, rho: Fraction, shape: Box | None = None) -> bool:
    """Whether dist(p, obstacle) > rho (rho >= 0), exactly (``shape``: the obstacle's
    :func:`obstacle_box`, when the caller keeps it)."""
    q = shape if shape is not None else obstacle_box(obstacle)
    bound = rho if obstacle.kind == "box" else obstacle.radius + rho
    quick = _exceeds(_gap2_enclosure(p, q), _square_enclosure(bound), strict=True)
    if quick is not None:
        return quick
    return box_gap2(p.lo, p.hi, q.lo, q.hi) > bound * bound


def _dist2_enclosure(p: Point, c: Point) -> tuple[float, float]:
    """Floats lo <= |p - c|^2 <= hi, each operation rounded outward."""
    s_lo = s_hi = 0.0
    for x, y in zip(p, c, strict=True):
        x_lo, x_hi = enclose(x)
        y_lo, y_hi = enclose(y)
        d_lo, d_hi = _dn(x_lo - y_hi), _up(x_hi - y_lo)
        if math.isnan(d_lo) or math.isnan(d_hi):  # inf - inf: no float bound
            return 0.0, _INF
        a_hi = max(abs(d_lo), abs(d_hi))
        a_lo = 0.0 if d_lo <= 0 <= d_hi else min(abs(d_lo), abs(d_hi))
        s_lo = _dn(s_lo + _dn(a_lo * a_lo)) if a_lo > 0 else s_lo
        s_hi = _up(s_hi + _up(a_hi * a_hi)) if a_hi > 0 else s_hi
    return max(s_lo, 0.0), s_hi


def inside_ball(p: Point, center: Point, radius: Fraction) -> bool:
    """Whether p lies strictly inside the open ball B(center; radius), exactly."""
    quick = _exceeds(_square_enclosure(radius), _dist2_enclosure(p, center), strict=True)
    if quick is not None:
        return quick
    return sum(((a - b) ** 2 for a, b in zip(p, center, strict=True)), Fraction(0)) < (
        radius * radius
    )


def box_in_region(p: Box, region: Region) -> bool:
    """Whether the box lies in the closed region, exactly."""
    if region.kind == "box":
        return all(a <= x for a, x in zip(region.a, p.lo, strict=True)) and all(
            x <= b for x, b in zip(p.hi, region.b, strict=True)
        )
    corners = zip(p.lo, p.hi, region.a, strict=True)
    far = tuple(lo if abs(lo - a) > abs(hi - a) else hi for lo, hi, a in corners)
    # The farthest corner in the ball: |far - a| <= radius, i.e. not radius < |far - a|.
    quick = _exceeds(_dist2_enclosure(far, region.a), _square_enclosure(region.radius), True)
    if quick is not None:
        return not quick
    return region.contains_box(p.lo, p.hi)
