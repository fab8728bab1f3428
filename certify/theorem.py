"""The theorem's three per-agent inequalities, each defined once for the producer and reports.

Each :class:`Inequality` holds everything said or computed about one condition of Theorem
5.1: its certificate field, the paper's label and equation number, what it bounds, how it is
named and typeset, and its limit in three arithmetics: the exact form ``value <= limit``
as x sqrt(A) + y sqrt(B) <= C (:meth:`Inequality.sides`, decided by squaring), the limit as
an arb ball (:meth:`Inequality.limit`), and in binary64 for the solver's search
(:meth:`Inequality.limit_float`). The design's exact test (:mod:`certify.design.conditions`),
its search (:mod:`certify.design.program`), the reports' worked proof and every table of
names read them from here. The checker keeps its own copy (:mod:`certify.check.conditions`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import flint

from certify.format import D_MAX_B1, D_MAX_B2, DT_INTERVAL
from certify.paper import REFERENCES

__all__ = [
    "INEQUALITIES",
    "Inequality",
    "Terms",
    "by_key",
    "sum_sqrt_at_most",
    "sum_sqrt_less",
]


def sum_sqrt_less(x: Any, A: Any, y: Any, B: Any, C: Any) -> bool:
    """Exactly decide x sqrt(A) + y sqrt(B) < C for rationals x, y, A, B >= 0
    (:class:`~fractions.Fraction` or ``flint.fmpq``)."""
    if C <= 0:
        return False
    u, w = x * x * A, y * y * B
    rest = C * C - u - w
    if rest <= 0:
        return False
    return bool(4 * u * w < rest * rest)


def sum_sqrt_at_most(x: Any, A: Any, y: Any, B: Any, C: Any) -> bool:
    """Exactly decide x sqrt(A) + y sqrt(B) <= C for rationals x, y, A, B >= 0."""
    if C < 0:
        return False
    u, w = x * x * A, y * y * B
    rest = C * C - u - w
    if rest < 0:
        return False
    return bool(4 * u * w <= rest * rest)


@dataclass(frozen=True)
class Terms:
    """One agent's exact quantities (``flint.fmpq``): L_1, L_2, lambda, v_max, dt and the
    squares M_bold^2 = sum_j (M(j) + v_max(j))^2, mu_bold^2 = sum_j mu(j, i)^2."""

    l1: Any
    l2: Any
    lam: Any
    v: Any
    dt: Any
    mb2: Any
    mub2: Any

    @property
    def mb(self) -> flint.arb:
        """M_bold as an arb ball."""
        return flint.arb(self.mb2).sqrt()

    @property
    def mub(self) -> flint.arb:
        """mu_bold as an arb ball."""
        return flint.arb(self.mub2).sqrt()


#: (x, A, y, B, C) of ``value <= limit`` as x sqrt(A) + y sqrt(B) <= C.
Sides = tuple[Any, Any, Any, Any, Any]
Q = Fraction
#: The binary64 limit from exact L_1, L_2, v_max, lambda and binary64 dt, M_bold, mu_bold.
FloatLimit = Callable[[Q, Q, Q, Q, float, float, float], float]


@dataclass(frozen=True)
class Inequality:
    """One condition: ``what`` < its limit (eq. ``number``), in every form the tool needs."""

    key: str
    label: str
    what: str
    limit_name: str
    part: str
    limit_text: str
    limit_latex: str
    sides: Callable[[Terms, Any], Sides]
    limit: Callable[[Terms], flint.arb]
    limit_float: FloatLimit

    @property
    def number(self) -> str:
        """The equation number in the paper."""
        return REFERENCES[self.label][0]

    @property
    def title(self) -> str:
        """What the paper's equation states, with the bound's name: ``the cell-diameter
        interval, B₁``."""
        name = REFERENCES[self.label][1]
        return f"{name}, {self.part}" if self.part else name

    @property
    def latex(self) -> str:
        """The inequality in LaTeX (plot labels)."""
        what = r"\Delta t" if self.what == "dt" else r"d_{\max}"
        return f"${what} < {self.limit_latex}$"

    @property
    def statement(self) -> str:
        """The inequality as text: ``d_max < B₁``."""
        return f"{'Δt' if self.what == 'dt' else 'd_max'} < {self.limit_text}"

    def value(self, dt: Any, d: Any) -> Any:
        """The number this condition bounds: dt, or the agent's d_max."""
        return dt if self.what == "dt" else d


def _zero() -> flint.fmpq:
    return flint.fmpq(0)


def _dt_limit(t: Terms) -> flint.arb:
    den = flint.arb(t.l1) * t.mb + flint.arb(t.l2 * t.lam * t.v)
    return flint.arb((1 - t.lam) * t.v) / den if den > 0 else flint.arb("inf")


def _b1(t: Terms) -> flint.arb:
    return flint.arb(2 * (1 - t.lam) * t.v * t.dt) / (
        1 + (flint.arb(t.l1) * t.mub + flint.arb(t.l2)) * flint.arb(t.dt)
    )


def _b2(t: Terms) -> flint.arb:
    rate = flint.arb(t.l1) * t.mb + flint.arb(t.l2 * t.lam * t.v)
    num = flint.arb(2 * (1 - t.lam) * t.v * t.dt) - 2 * rate * flint.arb(t.dt * t.dt)
    return num / (1 + flint.arb(t.l1 * t.dt) * t.mub)


def _dt_float(l1: Q, l2: Q, v: Q, lam: Q, dt: float, mb: float, mub: float) -> float:
    den = float(l1) * mb + float(l2) * float(lam) * float(v)
    return math.inf if den == 0 else float((1 - lam) * v) / den


def _b1_float(l1: Q, l2: Q, v: Q, lam: Q, dt: float, mb: float, mub: float) -> float:
    fl1, fl2, fv, flam = float(l1), float(l2), float(v), float(lam)
    return 2 * (1 - flam) * fv * dt / (1 + (fl1 * mub + fl2) * dt)


def _b2_float(l1: Q, l2: Q, v: Q, lam: Q, dt: float, mb: float, mub: float) -> float:
    fl1, fl2, fv, flam = float(l1), float(l2), float(v), float(lam)
    rate = fl1 * mb + fl2 * flam * fv
    return (2 * (1 - flam) * fv * dt - 2 * rate * dt**2) / (1 + fl1 * mub * dt)


#: (deltat:interval) dt (L1 M_bold + L2 lam v) < (1 - lam) v; the two bounds of (dmax:interval):
#: d (1 + L2 dt) + L1 dt mu_bold d < 2 (1 - lam) v dt (B1), and
#: d + L1 dt mu_bold d + 2 L1 M_bold dt^2 < 2 (1 - lam) v dt - 2 L2 lam v dt^2 (B2).
INEQUALITIES = (
    Inequality(
        DT_INTERVAL, "deltat:interval", "dt", "dt_max", "",
        "(1 − λ) v_max / (L₁ M + L₂ λ v_max)",
        r"(1-\lambda)\, v_{\max} / (L_1 \mathbf{M} + L_2 \lambda v_{\max})",
        lambda t, b: (
            b * t.l1, t.mb2, _zero(), _zero(), (1 - t.lam) * t.v - b * t.l2 * t.lam * t.v
        ),
        _dt_limit, _dt_float,
    ),
    Inequality(
        D_MAX_B1, "dmax:interval", "d_max", "B1", "B₁", "B₁", "B_1",
        lambda t, b: (
            b * t.l1 * t.dt, t.mub2, _zero(), _zero(),
            2 * (1 - t.lam) * t.v * t.dt - b * (1 + t.l2 * t.dt),
        ),
        _b1, _b1_float,
    ),
    Inequality(
        D_MAX_B2, "dmax:interval", "d_max", "B2", "B₂", "B₂", "B_2",
        lambda t, b: (
            b * t.l1 * t.dt, t.mub2, 2 * t.l1 * t.dt * t.dt, t.mb2,
            2 * (1 - t.lam) * t.v * t.dt - 2 * t.l2 * t.lam * t.v * t.dt * t.dt - b,
        ),
        _b2, _b2_float,
    ),
)  # fmt: skip


def by_key(key: str) -> Inequality:
    """The inequality of certificate field ``key`` (``dt_interval``, ``d_max_B1``, ...).

    Raises
    ------
    KeyError
        For a key that names no condition.
    """
    for c in INEQUALITIES:
        if c.key == key:
            return c
    raise KeyError(key)
