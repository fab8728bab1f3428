"""The coarsest admissible discretization: dt, d_max(i), mu(j, i) and lambda(i).

For a fixed dt (and fixed lambda) the conditions of Theorem discretizations:for:planning,
with mu(j, i) = d_max(j) / d_max(i), are the second-order-cone constraints of docs/theory.md
("The convex program"): for every agent i

    d_i (1 + L_2 dt) + L_1 dt ||d_N(i)||  <  2 (1 - lambda) v_max dt                 (B1)
    d_i + L_1 dt ||d_N(i)||  <  2 (1 - lambda) v_max dt - 2 (L_1 M_bold + L_2 lambda v_max) dt^2
                                                                                   (B2)

They are built once per network (:mod:`certify.design.cone`, solved by Clarabel) with the
dt-dependent coefficients filled in per solve, so the search over dt = T / ell re-solves
the same program. The solver's floats are only a proposal: :func:`round_design` turns
them into exact rationals with margin, and :mod:`certify.design.conditions` verifies every
strict inequality exactly.

A safety margin 0 < m < 1 multiplies every right-hand side by 1 - m (the constraints stay
second-order cones) and only time steps dt <= (1 - m) dt_max(i) are searched; when lambda
is optimised, that dt condition is a constraint of the program, linear in lambda.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from certify.design.conditions import (
    AgentData,
    DesignPoint,
    exact_margin,
    m_bold_float,
    verify_design,
)
from certify.design.cone import OBJECTIVES, DesignSearch
from certify.errors import NotCertifiableError
from certify.format import DT_INTERVAL
from certify.theorem import INEQUALITIES, by_key
from dynamics import Network

__all__ = [
    "OBJECTIVES",
    "DesignResult",
    "DesignSearch",
    "agent_data",
    "default_design",
    "design_network",
]


@dataclass(frozen=True)
class DesignResult:
    """An optimised, exactly verified design with the search record.

    Attributes
    ----------
    point
        The design: ell, dt, lambda(i), d_max(i), mu(j, i), all exact.
    objective
        The objective name.
    value
        The objective's value at the rounded design (float, for reporting).
    by_ell
        Objective value (None when infeasible) for every ell tried.
    solves, seconds
        Number of convex solves and total design time.
    default
        The paper's default choice (mu = 1, one common d_max) at the same ell, if feasible.
    """

    point: DesignPoint
    objective: str
    value: float
    by_ell: dict[int, float | None]
    solves: int
    seconds: float
    solve_seconds: list[float] = field(default_factory=list)
    default: DesignPoint | None = None


def agent_data(
    network: Network,
    M: Sequence[Fraction],
    L1: Sequence[Fraction],
    L2: Sequence[Fraction],
    reach_radius: Sequence[Fraction],
) -> list[AgentData]:
    """The exact per-agent data the conditions need, from the bounds' upper ends."""
    out = []
    for i, agent in enumerate(network.agents):
        out.append(
            AgentData(
                name=agent.name,
                v_max=agent.v_max,
                lam=network.lambda_used(agent),
                M=M[i],
                L1=L1[i],
                L2=L2[i],
                neighbors=tuple(network.index(j) for j in agent.neighbors),
                radius=reach_radius[i],
            )
        )
    return out


def _m_bold(data: list[AgentData]) -> np.ndarray:
    return np.array([m_bold_float(data, i) for i in range(len(data))])


def dt_limits(data: list[AgentData]) -> np.ndarray:
    """dt_max(i) = (1 - lambda) v_max / (L_1 M_bold + L_2 lambda v_max) (deltat:interval)."""
    limit = by_key(DT_INTERVAL).limit_float
    return np.array(
        [
            limit(a.L1, a.L2, a.v_max, a.lam, 0.0, m, 0.0)
            for a, m in zip(data, _m_bold(data), strict=True)
        ]
    )


def _objective_value(objective: str, d: Sequence[Fraction], data: list[AgentData], n: int) -> float:
    values = np.array([float(x) for x in d])
    if objective == "product":
        return float(np.sum(np.log(values)))
    if objective == "minmax":
        return float(values.min())
    vol = np.array([float(a.radius) ** n for a in data])
    return float(np.sum(vol / (values / math.sqrt(n)) ** n))


def round_design(
    data: list[AgentData],
    ell: int,
    T: Fraction,
    d: np.ndarray,
    lam: np.ndarray,
    fixed_lam: bool,
    margin: Fraction = Fraction(0),
) -> DesignPoint | None:
    """Exact design from solver floats: d rounded down with margin, lambda exact, then verified.

    The conditions are homogeneous in d with positive coefficients, so shrinking every d
    keeps them; the margin is shrunk further (up to 8 times) until the exact check passes
    (with the safety ``margin``).
    """
    lams = (
        [a.lam for a in data]
        if fixed_lam
        else [Fraction(float(x)).limit_denominator(10**12) for x in lam]
    )
    for attempt in range(8):
        factor = 1 - 1e-6 * (10**attempt)
        if factor <= 0:
            break
        ds = [Fraction(math.nextafter(max(float(x) * factor, 0.0), 0.0)) for x in d]
        if any(x <= 0 for x in ds):
            return None
        point = DesignPoint.from_diameters(ell, T, ds, lams, data)
        if verify_design(point, data, margin=margin).ok:
            return point
    return None


def default_design(
    data: list[AgentData], ell: int, T: Fraction, margin: Fraction = Fraction(0)
) -> DesignPoint | None:
    """The paper's default at this ell: mu = 1 on every edge and one common d_max.

    The largest common d satisfying every agent's B1 and B2 with mu_bold(i) = sqrt(N_i)
    (each times 1 - ``margin``), found by bisection on exact checks.
    """
    dt = float(T / ell)
    bounds = [c.limit_float for c in INEQUALITIES if c.what == "d_max"]
    caps = [
        min(
            b(a.L1, a.L2, a.v_max, a.lam, dt, m_bold_float(data, i), math.sqrt(len(a.neighbors)))
            for b in bounds
        )
        for i, a in enumerate(data)
    ]
    common = min(caps) * float(1 - margin)
    if common <= 0:
        return None
    for attempt in range(8):
        value = Fraction(math.nextafter(common * (1 - 1e-6 * 10**attempt), 0.0))
        point = DesignPoint.uniform(ell, T, value, [a.lam for a in data], data)
        if verify_design(point, data, margin=margin).ok:
            return point
    return None


#: Most time steps a design may use (dt = T / ell with ell at most this).
MAX_ELL = 10**9


def _smallest_ell(network: Network, limits: np.ndarray, margin: Fraction = Fraction(0)) -> int:
    """The smallest ell with dt = T/ell < tau and below every agent's (deltat:interval) limit.

    ``limits`` are the limits the search uses: dt_max(i), times 1 - ``margin``.

    Raises
    ------
    NotCertifiableError
        When that would take more than MAX_ELL steps (the agent and its limit named).
    """
    T = network.T
    ell_min = math.floor(T / network.tau) + 1
    if math.isfinite(float(limits.min())):
        smallest = float(limits.min())
        if not smallest > float(T) / MAX_ELL:
            name = network.agents[int(np.argmin(limits))].name
            kept = f" (with the safety margin {float(margin):g})" if margin else ""
            raise NotCertifiableError(
                f"Agent {name!r}: (eq. 5.5, the time-step interval){kept} needs dt < "
                f"{smallest:.3g}, more than "
                f"{MAX_ELL:.0e} steps of the horizon T = {float(T):g}; shorten the horizon or "
                "lower the coupling gains."
            )
        ell_min = max(ell_min, math.floor(float(T) / smallest) + 1)
    return ell_min


def _first_verified(
    network: Network,
    data: list[AgentData],
    ranked: list[int],
    solutions: dict[int, tuple[np.ndarray, np.ndarray]],
    by_ell: dict[int, float | None],
    objective: str,
    lam_fixed: bool,
    margin: Fraction = Fraction(0),
) -> tuple[float, DesignPoint] | None:
    """The best ranked solution that, rounded to exact numbers, passes the exact check.

    Only the winner is rounded and verified; if its exact check fails (a margin lost), the
    next best is tried, and the failed ell is marked infeasible in ``by_ell``.
    """
    for ell in ranked:
        d, lam = solutions[ell]
        point = round_design(data, ell, network.T, d, lam, lam_fixed, margin)
        if point is not None:
            return (_objective_value(objective, point.d_max, data, network.n), point)
        by_ell[ell] = None
    return None


def _search_ell(
    try_ell: Callable[[int], None],
    leader: Callable[[], int | None],
    tried: dict[int, float | None],
    ell_min: int,
    top: int,
) -> None:
    """Solve at enough ell in [ell_min, top] to find the best one (each solve fills ``tried``).

    A coarse scan (the first few ell, where the time-step interval and dt < tau usually put
    the optimum, then geometric steps up to ``top``) brackets the best ell found between its
    nearest tried neighbours; the brackets are then halved around the leader until its
    neighbours on both sides have been tried. The objective is not always unimodal in ell
    (every agent's cell bounds peak at a dt of its own), so this finds the best ell of the
    region the scan puts it in. On 900 random networks it found the best ell of the
    whole range every time, with 12 solves where the whole range took 90.
    """
    coarse = {ell_min, ell_min + 1, ell_min + 3}
    coarse.update(round(x) for x in np.geomspace(float(ell_min), float(top), 5))
    for ell in sorted(e for e in coarse if e <= top):
        try_ell(ell)
    while (centre := leader()) is not None:
        below = max((e for e in tried if e < centre), default=None)
        above = min((e for e in tried if e > centre), default=None)
        halves = [
            (e + centre) // 2 for e in (below, above) if e is not None and abs(e - centre) > 1
        ]
        if not halves:
            break
        for ell in halves:
            try_ell(ell)


def design_network(
    network: Network,
    data: list[AgentData],
    objective: str = "product",
    rho: float | None = None,
    max_ell: int | None = None,
    margin: Fraction | float = 0,
) -> DesignResult:
    """Search dt = T / ell for the best design under ``objective``; verify it exactly.

    With a safety ``margin`` m in [0, 1), every condition of the theorem holds for the
    design with relative slack at least m (see :func:`~certify.design.conditions.verify_design`).

    Raises
    ------
    NotCertifiableError
        When no ell admits a design; the message names the agent and the condition.
    MarginError
        When ``margin`` is not in [0, 1).
    """
    start = time.perf_counter()
    m = exact_margin(margin)
    T, tau = network.T, network.tau
    limits = dt_limits(data) * float(1 - m)
    dt_cap = min(float(tau), float(limits.min()))
    ell_min = _smallest_ell(network, limits, m)
    search = DesignSearch(data, objective, rho, network.n, m)
    by_ell: dict[int, float | None] = {}
    solutions: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    times: list[float] = []

    def score(value: float) -> float:
        return -value if objective == "cells" else value

    def leader() -> int | None:
        feasible = [(score(v), -e) for e, v in by_ell.items() if v is not None]
        return -max(feasible)[1] if feasible else None

    def try_ell(ell: int) -> None:
        if ell in by_ell:
            return
        dt = float(T / ell)
        if not dt < dt_cap:
            by_ell[ell] = None
            return
        t0 = time.perf_counter()
        sol = search.solve(dt)
        times.append(time.perf_counter() - t0)
        if sol is None:
            by_ell[ell] = None
            return
        solutions[ell] = sol
        d = [Fraction(float(x)) for x in sol[0] if x > 0]
        by_ell[ell] = (
            _objective_value(objective, d, data, network.n) if len(d) == len(data) else None
        )

    top = max_ell or max(4 * ell_min, ell_min + 40)
    _search_ell(try_ell, leader, by_ell, ell_min, top)
    ranked = sorted(
        (e for e, v in by_ell.items() if v is not None),
        key=lambda e: (-score(by_ell[e] or 0.0), e),
    )
    best = _first_verified(network, data, ranked, solutions, by_ell, objective, rho is None, m)
    if best is None:
        raise NotCertifiableError(explain_infeasible(network, data, limits, m))
    value, point = best
    default = default_design(data, point.ell, T, m)
    return DesignResult(
        point=point,
        objective=objective,
        value=value,
        by_ell=dict(sorted(by_ell.items())),
        solves=len(times),
        seconds=time.perf_counter() - start,
        solve_seconds=times,
        default=default,
    )


def explain_infeasible(
    network: Network, data: list[AgentData], limits: np.ndarray, margin: Fraction = Fraction(0)
) -> str:
    """Which agent and condition rule out every dt, with the numbers and what would help.

    ``limits`` are the dt limits the search used (dt_max(i) times 1 - ``margin``).
    """
    tau = float(network.tau)
    i = int(np.argmin(limits))
    a = data[i]
    mb = _m_bold(data)[i]
    kept = f"(1 - {float(margin):g}) " if margin else ""
    relation = "<=" if margin else "<"
    also = (
        f" (the safety margin {float(margin):g} asks for relative slack at least "
        f"{float(margin):g} in every condition; a smaller --margin may help)"
        if margin
        else ""
    )
    if limits[i] <= float(network.T) / (math.floor(network.T / network.tau) + 1) or limits[i] < tau:
        return (
            f"Agent {a.name!r}: the dt interval (eq. 5.5, the time-step interval) needs dt "
            f"{relation} "
            f"{kept}(1 - lambda) v_max / (L_1 M_bold + L_2 lambda v_max) = {limits[i]:.4g} "
            f"(L_1 = {float(a.L1):.4g}, M_bold = {mb:.4g}, L_2 = {float(a.L2):.4g}, "
            f"v_max = {float(a.v_max):.4g}, lambda = {float(a.lam):.4g}), and no dt = T/ell "
            f"with T = {float(network.T):g} satisfies it together with dt < tau and the d_max "
            f"bounds{also}; raise v_max, lower lambda, weaken the coupling, or shorten T."
        )
    return (
        f"No dt = T/ell < tau = {tau:g} admits cell diameters satisfying (eq. 5.6, the "
        "cell-diameter interval) for "
        f"every agent (the tightest is {a.name!r} with {kept}dt_max = {limits[i]:.4g}){also}; "
        "lower lambda, raise v_max or weaken the coupling."
    )
