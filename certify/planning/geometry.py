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
- neighbours i, j keep |x_i(t) - x_j(t)| >= sep during the step if
  dist(box(l_i), box(l_j)) >= sep + rho_i + rho_j and the same for l'_i, l'_j (for
  t <= dt/2 both are within rho of their start boxes, after it of their end boxes).

Distances between boxes, and from a box to a ball's centre, are square roots of rationals;
every test compares their squares, in exact rational arithmetic. A binary64 evaluation
decides first where it is clear by a relative 1e-9 (it is correct to about 1e-15), and the
exact comparison decides the rest.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

from certify.planning.task import Region

__all__ = ["box_gap2", "boxes_apart", "clear_of", "point_box"]

Point = Sequence[Fraction]

#: Relative margin above which the binary64 comparison is trusted.
FLOAT_GUARD = 1e-9


def box_gap2(lo1: Point, hi1: Point, lo2: Point, hi2: Point) -> Fraction:
    """The squared distance between the boxes [lo1, hi1] and [lo2, hi2] (0 if they meet)."""
    total = Fraction(0)
    for a, b, c, d in zip(lo1, hi1, lo2, hi2, strict=True):
        g = max(c - b, a - d, Fraction(0))
        total += g * g
    return total


def _gap2_float(lo1: Point, hi1: Point, lo2: Point, hi2: Point) -> float:
    total = 0.0
    for a, b, c, d in zip(lo1, hi1, lo2, hi2, strict=True):
        g = max(float(c) - float(b), float(a) - float(d), 0.0)
        total += g * g
    return total


def _quick(value2: float, bound: Fraction) -> bool | None:
    """Whether value^2 > bound^2, in binary64 where that is clear; None where it is not."""
    b2 = float(bound) ** 2
    scale = max(value2, b2, 1e-300)
    if value2 - b2 > FLOAT_GUARD * scale:
        return True
    if b2 - value2 > FLOAT_GUARD * scale:
        return False
    return None


def boxes_apart(lo1: Point, hi1: Point, lo2: Point, hi2: Point, distance: Fraction) -> bool:
    """Whether dist(box1, box2) >= ``distance`` (``distance`` >= 0), exactly."""
    quick = _quick(_gap2_float(lo1, hi1, lo2, hi2), distance)
    if quick is not None:
        return quick
    return box_gap2(lo1, hi1, lo2, hi2) >= distance * distance


def clear_of(lo: Point, hi: Point, obstacle: Region, rho: Fraction) -> bool:
    """Whether dist(box [lo, hi], obstacle) > rho (rho >= 0), exactly."""
    if obstacle.kind == "box":
        lo2, hi2 = obstacle.a, obstacle.b
        bound = rho
    else:
        lo2 = hi2 = obstacle.a
        bound = obstacle.radius + rho
    quick = _quick(_gap2_float(lo, hi, lo2, hi2), bound)
    if quick is not None:
        return quick
    return box_gap2(lo, hi, lo2, hi2) > bound * bound


def point_box(p: Point) -> tuple[Point, Point]:
    """A point as a degenerate box."""
    return tuple(p), tuple(p)
