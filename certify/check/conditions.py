"""The theorem's three per-agent inequalities, each written once (the checker's own copy).

Each :class:`Condition` states its inequality as ``value <= limit`` in the exact form
x sqrt(A) + y sqrt(B) <= C (:meth:`Condition.sides`), and its limit in closed form as an arb
ball (:meth:`Condition.limit`). From these two the section derives everything it checks:
the strict inequality at the certificate's value (eqs. 5.5 and 5.6), the safety margin
(value / (1 - m) <= limit: no limit depends on the value it bounds), the stated bound and
slack (at most the true ones), and the slack shown in messages.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import flint

from certify.check.reading import ball, fq, real, show
from certify.check.report import CheckReport

__all__ = ["CONDITIONS", "Condition", "Terms", "check_condition", "sqrt_sum_is"]

_Q = flint.fmpq
_ZERO = flint.fmpq(0)


@dataclass(frozen=True)
class Terms:
    """The exact quantities of one agent's conditions: L_1, L_2, lambda, v_max, dt, and the
    squares M_bold^2 and mu_bold^2 (with their roots as arb balls)."""

    l1: flint.fmpq
    l2: flint.fmpq
    lm: flint.fmpq
    v: flint.fmpq
    dt: flint.fmpq
    mb2: flint.fmpq
    mub2: flint.fmpq

    @property
    def mb(self) -> flint.arb:
        return ball(self.mb2).sqrt()

    @property
    def mub(self) -> flint.arb:
        return ball(self.mub2).sqrt()


def sqrt_sum_is(
    rel: Callable[[Any, Any], bool], x: _Q, A: _Q, y: _Q, B: _Q, C: _Q
) -> bool:  # fmt: skip
    """x sqrt(A) + y sqrt(B) ``rel`` C exactly (rel is < or <=), for x, y, A, B >= 0.

    Both sides are squared after the sign checks: the left side is at most C iff C >= 0 and
    xA + yB + 2 sqrt(xA yB) <= C^2, i.e. the rest C^2 - xA - yB is >= 0 and 4 xA yB <= rest^2
    (strictly throughout for <).
    """
    if not rel(_ZERO, C):
        return False
    xa, yb = x * x * A, y * y * B
    remaining = C * C - xa - yb
    return bool(rel(_ZERO, remaining) and rel(4 * xa * yb, remaining * remaining))


#: (x, A, y, B, C) of ``value <= limit`` as x sqrt(A) + y sqrt(B) <= C.
_Sides = tuple[_Q, _Q, _Q, _Q, _Q]


@dataclass(frozen=True)
class Condition:
    """One inequality of the theorem: ``what`` < ``limit_name``, its field and equation."""

    key: str
    what: str
    limit_name: str
    equation: str
    sides: Callable[[Terms, _Q], _Sides]
    limit: Callable[[Terms], flint.arb | None]

    def value(self, t: Terms, d: _Q) -> _Q:
        """The number this condition bounds: dt, or the agent's d_max."""
        return t.dt if self.what == "dt" else d

    def holds(self, t: Terms, value: _Q) -> bool:
        """The theorem's strict inequality 0 < value < limit, exactly."""
        return value > 0 and sqrt_sum_is(operator.lt, *self.sides(t, value))

    def at_most(self, t: Terms, value: _Q) -> bool:
        """value <= limit, exactly."""
        return sqrt_sum_is(operator.le, *self.sides(t, value))

    def slack(self, t: Terms, value: _Q) -> flint.arb | None:
        """limit - value as an arb ball (None: no upper limit)."""
        limit = self.limit(t)
        return None if limit is None else limit - ball(value)


def _dt_limit(t: Terms) -> flint.arb | None:
    if not ((t.l1 > 0 and t.mb2 > 0) or t.l2 > 0):
        return None  # f constant in the states: no upper limit on dt
    return ball((1 - t.lm) * t.v) / (ball(t.l1) * t.mb + ball(t.l2 * t.lm * t.v))


def _b1(t: Terms) -> flint.arb:
    return ball(2 * (1 - t.lm) * t.v * t.dt) / (1 + (ball(t.l1) * t.mub + ball(t.l2)) * ball(t.dt))


def _b2(t: Terms) -> flint.arb:
    rate = ball(t.l1) * t.mb + ball(t.l2 * t.lm * t.v)
    numerator = ball(2 * (1 - t.lm) * t.v * t.dt) - 2 * rate * ball(t.dt * t.dt)
    return numerator / (1 + ball(t.l1 * t.dt) * t.mub)


#: (deltat:interval) dt (L1 M_bold + L2 lambda v) < (1 - lambda) v, and the two bounds of
#: (dmax:interval): d (1 + L2 dt) + L1 dt mu_bold d < 2 (1 - lambda) v dt (B1) and
#: d + L1 dt mu_bold d + 2 L1 M_bold dt^2 < 2 (1 - lambda) v dt - 2 L2 lambda v dt^2 (B2).
CONDITIONS = (
    Condition(
        "dt_interval", "dt", "dt_max", "5.5",
        lambda t, b: (b * t.l1, t.mb2, _ZERO, _ZERO, (1 - t.lm) * t.v - b * t.l2 * t.lm * t.v),
        _dt_limit,
    ),
    Condition(
        "d_max_B1", "d_max", "B1", "5.6",
        lambda t, b: (
            b * t.l1 * t.dt, t.mub2, _ZERO, _ZERO,
            2 * (1 - t.lm) * t.v * t.dt - b * (1 + t.l2 * t.dt),
        ),
        _b1,
    ),
    Condition(
        "d_max_B2", "d_max", "B2", "5.6",
        lambda t, b: (
            b * t.l1 * t.dt, t.mub2, 2 * t.l1 * t.dt * t.dt, t.mb2,
            2 * (1 - t.lm) * t.v * t.dt - 2 * t.l2 * t.lm * t.v * t.dt * t.dt - b,
        ),
        _b2,
    ),
)  # fmt: skip


def check_condition(
    report: CheckReport, name: str, c: Condition, t: Terms, d: _Q, entry: dict[str, Any],
    margin: Fraction,
) -> None:  # fmt: skip
    """One condition of agent ``name``: it holds (with the margin), and the certificate's
    ``entry`` states it as it is (holds, a bound and a slack no larger than the true ones)."""
    value = c.value(t, d)
    s = c.slack(t, value)
    shown = f"slack {float(s.mid()):.6g}" if s is not None else "no upper limit"
    if not c.holds(t, value):
        report.fail(name, c.key, f"the strict inequality fails ({shown}).")
        return
    # value <= (1 - m) limit  iff  value / (1 - m) <= limit.
    if margin and not c.at_most(t, value / fq(1 - margin)):
        report.fail(name, c.key, _margin_failure(c, margin, value, s))
    if entry.get("holds") is not True:
        report.fail(name, c.key, f"the certificate states holds = {entry.get('holds')!r}.")
    bound = entry.get("bound")
    true_bound = None if s is None else s + ball(value)
    if (bound is None) != (true_bound is None) or (
        bound is not None and (not real(bound) or not c.at_most(t, fq(Fraction(bound))))
    ):
        report.fail(
            name,
            c.key,
            f"the stated bound {bound!r} exceeds the true bound "
            f"{show(true_bound) if true_bound is not None else 'none'}.",
        )
    claimed = entry.get("slack")
    if (claimed is not None and s is not None) and (
        not real(claimed) or not claimed > 0 or not c.at_most(t, fq(Fraction(claimed)) + value)
    ):
        report.fail(name, c.key, f"the stated slack {claimed} exceeds the true {shown}.")


def _margin_failure(c: Condition, margin: Fraction, value: _Q, slack: flint.arb | None) -> str:
    """The message of a condition that holds, but not with relative slack ``margin``."""
    what, limit_name, m = c.what, c.limit_name, float(margin)
    if slack is None:  # no upper limit: not reached (the margin holds then)
        return f"the safety margin m = {m:g} is not kept by {what} = {float(value):.17g}."
    limit = slack + ball(value)
    relative = slack / limit
    return (
        f"the safety margin m = {m:g} is not kept: {what} = {float(value):.17g} exceeds "
        f"(1 - m) {limit_name} = {show(ball(1 - margin) * limit)} ({limit_name} = "
        f"{show(limit)}); its relative slack ({limit_name} - {what}) / {limit_name} is only "
        f"{float(relative.mid()):.6g}."
    )
