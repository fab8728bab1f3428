"""The design's convex program: a solve that ends inaccurate is retried, never trusted."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import cvxpy as cp
import pytest

from certify.design.program import SOLVER_RETRIES, DesignSearch, agent_data
from dynamics import parse_spec_text

SPEC = (
    "name: pair\nstate: [x]\nhorizon: {T: 1, tau: 0.5}\n"
    "agents:\n"
    '  - {name: a, x0: [0], v_max: 1, neighbors: [b], f: ["0.1*(x_b - x)"]}\n'
    '  - {name: b, x0: [1], v_max: 1, neighbors: [a], f: ["0.1*(x_a - x)"]}\n'
)


def _search() -> DesignSearch:
    net = parse_spec_text(SPEC)
    one = [Fraction(1), Fraction(1)]
    data = agent_data(net, one, [Fraction(1, 10)] * 2, [Fraction(1, 10)] * 2, one)
    return DesignSearch(data, "product", None, net.n)


def _inaccurate_first(search: DesignSearch, bad: int, calls: list[dict[str, Any]]) -> None:
    """The first ``bad`` solves end OPTIMAL_INACCURATE (as Clarabel's defaults do on some
    networks of many alike agents)."""
    solve = search.problem.solve

    def patched(*args: Any, **kwargs: Any) -> Any:
        out = solve(*args, **kwargs)
        calls.append({k: v for k, v in kwargs.items() if k != "solver"})
        if len(calls) <= bad:
            search.problem._status = cp.OPTIMAL_INACCURATE
        return out

    search.problem.solve = patched  # type: ignore[method-assign]


def test_an_inaccurate_solve_is_retried_with_other_settings() -> None:
    search = _search()
    calls: list[dict[str, Any]] = []
    _inaccurate_first(search, 1, calls)
    assert search.solve(0.1) is not None
    assert calls == [SOLVER_RETRIES[0], SOLVER_RETRIES[1]]


def test_a_solve_inaccurate_with_every_setting_gives_no_design() -> None:
    search = _search()
    calls: list[dict[str, Any]] = []
    _inaccurate_first(search, len(SOLVER_RETRIES), calls)
    assert search.solve(0.1) is None
    assert len(calls) == len(SOLVER_RETRIES)


@pytest.mark.parametrize("dt", [0.05, 0.1])
def test_an_accurate_first_solve_is_not_repeated(dt: float) -> None:
    search = _search()
    calls: list[dict[str, Any]] = []
    _inaccurate_first(search, 0, calls)
    assert search.solve(dt) is not None
    assert len(calls) == 1
