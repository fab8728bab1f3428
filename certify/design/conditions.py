"""Exact verification of the theorem's conditions for a design (producer side).

Every strict inequality of Theorem discretizations:for:planning is decided in exact rational
arithmetic: a condition with square roots, x sqrt(A) + y sqrt(B) < C with x, y >= 0, is
squared (twice) with sign checks, never evaluated in floating point. The reported bound
and slack of each condition are python-flint arb balls, of which the certificate keeps the
rigorous lower end of the slack.

A safety margin 0 < m < 1 asks for relative slack at least m instead: dt <= (1 - m) dt_max(i)
and d_max(i) <= (1 - m) B(i). No limit depends on the value it bounds (dt_max not on dt, B1
and B2 not on d_max(i) once dt and mu are fixed), so this is the theorem's inequality at the
value divided by 1 - m, with the strict < replaced by <=.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import flint

from certify.errors import MarginError
from certify.numbers import to_arb
from certify.theorem import INEQUALITIES, Terms, sum_sqrt_at_most, sum_sqrt_less

__all__ = [
    "AgentData",
    "ConditionCheck",
    "DesignCheck",
    "DesignPoint",
    "exact_margin",
    "m_bold_float",
    "sum_sqrt_at_most",
    "sum_sqrt_less",
    "verify_design",
]


@dataclass(frozen=True)
class AgentData:
    """What the conditions need of agent i, exactly: v_max, lambda, M, L_1, L_2, neighbours."""

    name: str
    v_max: Fraction
    lam: Fraction
    M: Fraction
    L1: Fraction
    L2: Fraction
    neighbors: tuple[int, ...]
    radius: Fraction


def m_bold_float(data: Sequence[AgentData], i: int) -> float:
    """M_bold(i) = |(M(j) + v_max(j))_{j in N_i}| in binary64 (informative and for the
    solver; the conditions use its exact square)."""
    return math.sqrt(sum(float(data[j].M + data[j].v_max) ** 2 for j in data[i].neighbors))


@dataclass(frozen=True)
class DesignPoint:
    """A candidate design, exact: dt = T / ell, lambda(i), d_max(i), mu(j, i) per edge."""

    ell: int
    dt: Fraction
    lam: tuple[Fraction, ...]
    d_max: tuple[Fraction, ...]
    mu: dict[tuple[int, int], Fraction] = field(default_factory=dict)

    @classmethod
    def from_diameters(
        cls,
        ell: int,
        T: Fraction,
        d: Sequence[Fraction],
        lam: Sequence[Fraction],
        data: Sequence[AgentData],
    ) -> DesignPoint:
        """mu(j, i) = d_max(j) / d_max(i) exactly (the smallest allowed; cycle products 1)."""
        mu = {(j, i): d[j] / d[i] for i, a in enumerate(data) for j in a.neighbors}
        return cls(ell, T / ell, tuple(lam), tuple(d), mu)

    @classmethod
    def uniform(
        cls,
        ell: int,
        T: Fraction,
        d: Fraction,
        lam: Sequence[Fraction],
        data: Sequence[AgentData],
    ) -> DesignPoint:
        """The paper's default: one common d_max and mu = 1 on every edge."""
        mu = {(j, i): Fraction(1) for i, a in enumerate(data) for j in a.neighbors}
        return cls(ell, T / ell, tuple(lam), tuple(d for _ in data), mu)


def exact_margin(margin: Fraction | float | int) -> Fraction:
    """The safety margin as an exact number in [0, 1).

    A float is read as the decimal it spells (``0.05`` is exactly 1/20), as numbers in spec
    files are; a :class:`~fractions.Fraction` or an int is taken as it is.

    Parameters
    ----------
    margin
        The relative slack every strict inequality of the theorem must keep.

    Returns
    -------
    Fraction
        ``margin``, exactly.

    Raises
    ------
    MarginError
        When ``margin`` is not a finite number or lies outside [0, 1).
    """
    if isinstance(margin, bool) or not isinstance(margin, Fraction | float | int):
        raise MarginError(
            f"margin must be a number in [0, 1), got {type(margin).__name__} {margin!r}."
        )
    if isinstance(margin, float):
        if not math.isfinite(margin):
            raise MarginError(f"margin must be a finite number in [0, 1), got {margin!r}.")
        value = Fraction(repr(margin))
    else:
        value = Fraction(margin)
    if not 0 <= value < 1:
        raise MarginError(f"margin must satisfy 0 <= margin < 1, got {margin!r}.")
    return value


@dataclass(frozen=True)
class ConditionCheck:
    """One inequality for one agent: whether it holds exactly, its bound and slack (arb).

    ``holds`` is decided with the design's safety margin: the value is at most (1 - margin)
    times the bound (strictly below the bound when the margin is 0).
    """

    agent: str
    name: str
    holds: bool
    value: flint.arb
    bound: flint.arb
    margin: Fraction = Fraction(0)

    @property
    def slack(self) -> flint.arb:
        """bound - value, as an arb ball."""
        return self.bound - self.value

    @property
    def margin_slack(self) -> flint.arb:
        """(1 - margin) bound - value, as an arb ball (the slack when the margin is 0)."""
        if not self.margin:
            return self.slack
        return to_arb(1 - self.margin) * self.bound - self.value


@dataclass(frozen=True)
class DesignCheck:
    """All conditions of a design; ``ok`` when every one holds with the safety ``margin``."""

    conditions: list[ConditionCheck]
    edges_ok: bool
    dt_ok: bool
    margin: Fraction = Fraction(0)

    @property
    def ok(self) -> bool:
        """Whether the design satisfies every condition of the theorem."""
        return self.dt_ok and self.edges_ok and all(c.holds for c in self.conditions)

    def failed(self) -> list[ConditionCheck]:
        """The conditions that do not hold."""
        return [c for c in self.conditions if not c.holds]

    def of_agent(self, name: str) -> dict[str, ConditionCheck]:
        """Agent ``name``'s conditions by condition name (:data:`certify.format.CONDITIONS`)."""
        return {c.name: c for c in self.conditions if c.agent == name}


def _exact(q: Fraction) -> flint.fmpq:
    """``q`` as python-flint's exact rational (its arithmetic is several times faster than
    :class:`~fractions.Fraction`'s on the long binary64 denominators of a design)."""
    return flint.fmpq(q.numerator, q.denominator)


def verify_design(
    point: DesignPoint,
    data: Sequence[AgentData],
    tau: Fraction | None = None,
    margin: Fraction = Fraction(0),
) -> DesignCheck:
    """Check (deltat:interval), (dmax:interval) B1 and B2, and (diameters:restrictions).

    With a safety ``margin`` 0 < m < 1 each of the three per-agent conditions must hold with
    relative slack at least m: dt <= (1 - m) dt_max(i), d_max(i) <= (1 - m) B1(i) and
    d_max(i) <= (1 - m) B2(i); with m = 0 they are the theorem's strict inequalities.

    Cycle products (diameters:restrictions:consistency) follow from the edge conditions:
    d_max itself is a positive potential with d_max(j) <= mu(j, i) d_max(i) on every edge,
    so every cycle's product of mu is at least 1.

    Raises
    ------
    MarginError
        When ``margin`` is not in [0, 1).
    """
    margin = exact_margin(margin)
    dt = _exact(point.dt)
    # value <= (1 - m) limit  iff  value / (1 - m) <= limit: every condition is checked at the
    # scaled value, strictly when there is no margin.
    keep = _exact(1 - margin)
    decide: Callable[[Any, Any, Any, Any, Any], bool] = (
        sum_sqrt_at_most if margin else sum_sqrt_less
    )
    edges_ok = all(
        point.d_max[j] <= mu * point.d_max[i] for (j, i), mu in point.mu.items()
    ) and all((j, i) in point.mu for i, a in enumerate(data) for j in a.neighbors)
    speed = [_exact(a.M + a.v_max) for a in data]
    zero = flint.fmpq(0)
    checks: list[ConditionCheck] = []
    for i, a in enumerate(data):
        lam, d = _exact(point.lam[i]), _exact(point.d_max[i])
        mb2 = sum((speed[j] ** 2 for j in a.neighbors), zero)
        mub2 = sum((_exact(point.mu.get((j, i), Fraction(0))) ** 2 for j in a.neighbors), zero)
        terms = Terms(_exact(a.L1), _exact(a.L2), lam, _exact(a.v_max), dt, mb2, mub2)
        for c in INEQUALITIES:
            value = c.value(dt, d)
            holds = value > 0 and decide(*c.sides(terms, value / keep))
            if c.what == "dt":
                holds = holds and 0 < lam < 1
            limit = c.limit(terms)
            checks.append(ConditionCheck(a.name, c.key, holds, flint.arb(value), limit, margin))
    dt_ok = point.dt > 0 and (tau is None or point.dt < tau)
    return DesignCheck(checks, edges_ok, dt_ok, margin)
