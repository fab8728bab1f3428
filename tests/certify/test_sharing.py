"""Congruent neighbourhoods share one search; a rigidly moved network is certified from memory."""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

import certify.bounds.batch as batch
import dynamics
from certify.bounds.compute import BoundSettings
from certify.bounds.sharing import SearchMemory
from certify.check import check_certificate
from certify.kernel.local_problem import group_agents
from certify.pipeline import certify_network

SETTINGS = BoundSettings(tol=0.05, max_boxes=4000)


def _chain(pair: list[str], shift: tuple[str, str] = ("0", "0"), count: int = 5) -> Any:
    """Agents on a line 1 apart, each drawn towards the next (the last towards the one
    before): every neighbourhood but the last is the same up to a translation."""
    agents = []
    for k in range(count):
        nbr = f"a{k + 1}" if k + 1 < count else f"a{k - 1}"
        x0 = [str(Fraction(k) + Fraction(shift[0])), shift[1]]
        agents.append({"name": f"a{k}", "x0": x0, "v_max": 0.5, "neighbors": [nbr]})
    spec = {
        "name": "chain",
        "state": ["x", "y"],
        "horizon": {"T": 0.5, "tau": 0.25},
        "coupling": {"pair": pair},
        "agents": agents,
    }
    return dynamics.network_from_mapping(spec, "chain")


SINE = ["0.3*sin(x_j - x)", "0.3*sin(y_j - y)"]


@pytest.mark.parametrize(
    ("pair", "self_term", "expected"),
    [
        (SINE, None, (True, True)),
        (SINE, ["-0.1*x", "0"], (False, True)),
        (["0.2*(x_j - x)/(4 - (x_j - x)**2 - (y_j - y)**2)", "0"], None, (True, True)),
        (["0.2*x_j - 0.2*x", "0.1*(y_j**2 - y**2)"], None, (True, False)),
        (["0.1*log(2 + x_j - x)", "0.1*sqrt(y)"], None, (True, False)),
    ],
)
def test_shift_invariance_is_decided_per_coordinate(
    pair: list[str], self_term: list[str] | None, expected: tuple[bool, bool]
) -> None:
    net = _chain(pair)
    if self_term is not None:
        spec = dynamics.network_to_mapping(net)
        spec["coupling"]["self"] = self_term
        net = dynamics.network_from_mapping(spec, "chain")
    assert all(g.shift_invariant == expected for g in group_agents(net))


@st.composite
def _pairs(draw: st.DrawFn) -> list[str]:
    def term(c: str) -> str:
        kind = draw(st.sampled_from(["diff", "sin", "prod", "own", "nbr", "square"]))
        a = draw(st.sampled_from(["0.1", "0.25", "0.5"]))
        other = "y" if c == "x" else "x"
        return {
            "diff": f"{a}*({c}_j - {c})",
            "sin": f"{a}*sin({c}_j - {c})",
            "prod": f"{a}*({c}_j - {c})*({other}_j - {other})",
            "own": f"{a}*{c}",
            "nbr": f"{a}*cos({c}_j)",
            "square": f"{a}*({c}_j - {c})**2",
        }[kind]

    return [
        " + ".join(term("x") for _ in range(draw(st.integers(1, 3)))),
        " + ".join(term("y") for _ in range(draw(st.integers(1, 3)))),
    ]


@settings(max_examples=30, deadline=None)
@given(_pairs(), st.floats(-3, 3), st.floats(-3, 3))
def test_a_coordinate_said_invariant_is_invariant(pair: list[str], sx: float, sy: float) -> None:
    """f at points shifted in the coordinates called invariant is f at the points."""
    group = group_agents(_chain(pair, count=2))[0]
    syms = group.symbols
    f = sympy.lambdify(syms, list(group.f), "math")
    rng = np.random.default_rng(0)
    invariant = group.shift_invariant
    shift = [sx if invariant[0] else 0.0, sy if invariant[1] else 0.0]
    for _ in range(5):
        point = rng.uniform(-2, 2, size=len(syms))
        moved = point + np.tile(shift, len(syms) // 2)
        assert np.allclose(f(*moved), f(*point), atol=1e-9)


def _count_searches(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls = [0]
    real = batch.maximise

    def counting(*args: Any, **kwargs: Any) -> Any:
        calls[0] += args[2].center_lo.shape[0]
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "maximise", counting)
    return calls


def test_congruent_agents_share_one_search(monkeypatch: pytest.MonkeyPatch) -> None:
    net = _chain(SINE)
    searched = _count_searches(monkeypatch)
    shared = certify_network(net, SETTINGS)
    with_sharing = searched[0]
    searched[0] = 0
    alone = certify_network(net, BoundSettings(tol=0.05, max_boxes=4000, congruent=False))
    assert shared.bounds.stats["shared_searches"] > 0
    assert with_sharing < searched[0] / 2  # 2 of 5 neighbourhoods are distinct
    assert check_certificate(shared.certificate).ok
    for a, b in zip(shared.bounds.agents, alone.bounds.agents, strict=True):
        for q in ("M", "L1", "L2"):
            x, y = getattr(a, q), getattr(b, q)
            # Both enclose the same supremum.
            assert x.lower <= y.upper
            assert y.lower <= x.upper
            assert x.upper <= y.upper * (1 + 0.05) + 1e-12


def test_a_rigidly_moved_network_is_certified_from_memory(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    memory = SearchMemory()
    first = certify_network(_chain(SINE), SETTINGS, memory=memory)
    searched = _count_searches(monkeypatch)
    moved = _chain(SINE, shift=("0.25", "-0.5"))
    second = certify_network(moved, SETTINGS, memory=memory)
    assert searched[0] == 0
    report = check_certificate(second.certificate)
    assert report.ok, report.failures[:3]
    assert second.certificate["product_log10_states"] == pytest.approx(
        first.certificate["product_log10_states"], rel=1e-12
    )
    # Lower ends are the moved network's own: attained at points of its own sets.
    for a, b in zip(first.bounds.agents, second.bounds.agents, strict=True):
        assert b.M.witness[0] == pytest.approx(a.M.witness[0] + 0.25)
        assert math.isfinite(b.M.upper)
        assert b.M.lower > 0


def test_a_moved_network_that_is_not_congruent_is_searched(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    memory = SearchMemory()
    certify_network(_chain(SINE), SETTINGS, memory=memory)
    searched = _count_searches(monkeypatch)
    spec = dynamics.network_to_mapping(_chain(SINE, shift=("0.25", "0")))
    spec["agents"][2]["x0"] = ["2.3", "0.01"]  # one agent out of line
    second = certify_network(dynamics.network_from_mapping(spec, "chain"), SETTINGS, memory=memory)
    assert searched[0] > 0
    assert check_certificate(second.certificate).ok


def test_a_warm_start_repeats_a_rigidly_moved_construction(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With the previous count, a rigidly moved network needs no search at all."""
    memory = SearchMemory()
    first = certify_network(_chain(SINE), SETTINGS, memory=memory)
    reach = first.bounds.reach
    searched = _count_searches(monkeypatch)
    warm = BoundSettings(tol=0.05, max_boxes=4000, steps_hint=reach.steps)
    second = certify_network(_chain(SINE, shift=("-1.5", "2")), warm, memory=memory)
    assert searched[0] == 0
    assert "kept" in second.bounds.reach.choice
    assert check_certificate(second.certificate).ok


def test_a_warm_start_builds_the_sets_the_choice_builds() -> None:
    """With the count the choice chose, the hinted construction is the chosen one."""
    net = _chain(SINE)
    alone = BoundSettings(tol=0.05, max_boxes=4000, congruent=False)
    chosen = certify_network(net, alone).bounds.reach
    warm = BoundSettings(tol=0.05, max_boxes=4000, congruent=False, steps_hint=chosen.steps)
    kept = certify_network(net, warm).bounds.reach
    assert "kept" in kept.choice
    assert kept.radii == chosen.radii
    assert kept.rates == chosen.rates
