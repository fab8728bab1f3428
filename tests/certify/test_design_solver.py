"""The design's conic program: a solve that ends inaccurate is retried, never trusted."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np
import pytest

from certify.design.cone import SOLVER_RETRIES, DesignSearch
from certify.design.program import agent_data, design_network
from dynamics import parse_spec_text

SPEC = (
    "name: pair\nstate: [x]\nhorizon: {T: 1, tau: 0.5}\n"
    "agents:\n"
    '  - {name: a, x0: [0], v_max: 1, neighbors: [b], f: ["0.1*(x_b - x)"]}\n'
    '  - {name: b, x0: [1], v_max: 1, neighbors: [a], f: ["0.1*(x_a - x)"]}\n'
)


def _data() -> tuple[Any, Any]:
    net = parse_spec_text(SPEC)
    one = [Fraction(1), Fraction(1)]
    return net, agent_data(net, one, [Fraction(1, 10)] * 2, [Fraction(1, 10)] * 2, one)


def _search(objective: str = "product", rho: float | None = None) -> DesignSearch:
    net, data = _data()
    return DesignSearch(data, objective, rho, net.n)


def _inaccurate_first(search: DesignSearch, bad: int, calls: list[dict[str, Any]]) -> None:
    """The first ``bad`` solves end AlmostSolved (as Clarabel's defaults do on some networks
    of many alike agents)."""
    solve = search._solve_once

    def patched(A: Any, b: Any, options: dict[str, float]) -> Any:
        status, x = solve(A, b, options)
        calls.append(dict(options))
        return ("AlmostSolved", x) if len(calls) <= bad else (status, x)

    search._solve_once = patched  # type: ignore[method-assign]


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


def _cell_bound(dt: float) -> float:
    """The largest common d of the symmetric pair at dt: both conditions with d_N = d."""
    l1 = l2 = 0.1
    b1 = 2 * 0.5 * dt / (1 + (l1 + l2) * dt)
    b2 = (2 * 0.5 * dt - 2 * (l1 * 2 + l2 * 0.5) * dt**2) / (1 + l1 * dt)
    return (1 - 1e-6) * min(b1, b2)


@pytest.mark.parametrize("objective", ["product", "cells", "minmax"])
def test_every_objective_reaches_the_symmetric_optimum(objective: str) -> None:
    # Both agents alike: the optimum is the common largest d, whatever the objective.
    d, lam = _search(objective).solve(0.1) or (None, None)
    assert d is not None
    assert np.allclose(d, _cell_bound(0.1), rtol=1e-5)
    assert np.allclose(lam, 0.5)


def test_lambda_is_optimised_under_the_planning_capability() -> None:
    d, lam = _search("product", rho=1.0).solve(0.1) or (None, None)
    assert d is not None
    # r = lambda v dt >= rho d, and lambda inside (0, 1).
    assert (lam * 1.0 * 0.1 >= d * (1 - 1e-6)).all()
    assert ((lam > 0) & (lam < 1)).all()


def test_the_design_is_verified_exactly() -> None:
    net, data = _data()
    result = design_network(net, data)
    assert result.point.ell >= 3  # dt < tau = 0.5
    assert result.solves <= 16
