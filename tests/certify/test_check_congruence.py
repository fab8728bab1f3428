"""The checker proves one cover per congruent neighbourhood, and nothing it should not share."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

import dynamics
from certify.bounds.provable import proven_claim
from certify.check import CoverTask, prove_covers
from certify.check.congruence import shift_invariance
from certify.check.quantities import AgentPrograms

R = (Fraction(1, 4), Fraction(1, 4))


def _chain(pair: list[str], self_term: list[str] | None = None, count: int = 5) -> Any:
    """Agents 1 apart on a line, each reading the next one (the last: the one before)."""
    agents = []
    for k in range(count):
        nbr = f"a{k + 1}" if k + 1 < count else f"a{k - 1}"
        agents.append({"name": f"a{k}", "x0": [k, 0], "v_max": 0.5, "neighbors": [nbr]})
    coupling: dict[str, Any] = {"pair": pair}
    if self_term is not None:
        coupling["self"] = self_term
    spec = {
        "name": "chain",
        "state": ["x", "y"],
        "horizon": {"T": 0.5, "tau": 0.25},
        "coupling": coupling,
        "agents": agents,
    }
    return dynamics.network_from_mapping(spec, "chain")


def _proven(network: Any, agent: int, tree: str) -> Fraction:
    """The smallest claim the checker proves for ``agent``'s M from ``tree``."""
    (outcome,) = prove_covers(network, [CoverTask(agent, "M", R, tree, Fraction(0))])
    assert outcome.problem is None
    assert outcome.worst is not None
    return Fraction(proven_claim(outcome.worst))


TREE = "0.1.L0.1.LLL1.LL"  # a few splits of the root box, every leaf kept


def test_congruent_covers_are_replayed_once() -> None:
    net = _chain(["0.3*sin(x_j - x)", "0.3*sin(y_j - y)"])
    claim = _proven(net, 0, TREE)
    tasks = [CoverTask(k, "M", R, TREE, claim) for k in range(4)]
    outcomes = prove_covers(net, tasks)
    assert all(o.ok for o in outcomes)
    assert [o.shared for o in outcomes].count(False) == 1
    assert sum(o.boxes for o in outcomes) == outcomes[0].boxes


def test_a_claim_below_the_shared_proof_is_caught() -> None:
    """The congruent agent with the smallest claim is the one replayed."""
    net = _chain(["0.3*sin(x_j - x)", "0.3*sin(y_j - y)"])
    claim = _proven(net, 0, TREE)
    low = claim * (1 - Fraction(1, 1000))
    tasks = [CoverTask(0, "M", R, TREE, claim), CoverTask(2, "M", R, TREE, low)]
    tasks.append(CoverTask(1, "M", R, TREE, claim))
    first, forged, third = prove_covers(net, tasks)
    assert not forged.ok
    assert first.ok
    assert third.ok


def test_a_neighbourhood_that_is_not_a_translate_is_replayed_on_its_own() -> None:
    # exp(x_j - x) is much smaller where the neighbour is behind (a4) than ahead (a0).
    net = _chain(["0.3*exp(x_j - x)", "0.3*sin(y_j - y)"])
    small = _proven(net, 4, TREE)
    tasks = [CoverTask(4, "M", R, TREE, small), CoverTask(0, "M", R, TREE, small)]
    behind, ahead = prove_covers(net, tasks)
    assert behind.ok
    assert not ahead.ok
    assert not ahead.shared


def test_an_f_that_is_not_shift_invariant_is_replayed_per_agent() -> None:
    net = _chain(["0.3*sin(x_j - x)", "0.3*sin(y_j - y)"], ["-0.5*x", "0"])
    at_origin = _proven(net, 0, TREE)
    tasks = [CoverTask(0, "M", R, TREE, at_origin), CoverTask(3, "M", R, TREE, at_origin)]
    here, there = prove_covers(net, tasks)
    assert here.ok
    assert not there.ok  # |f| grows with x: the agent at x = 3 is not bounded by it


def test_a_different_tree_is_replayed_on_its_own() -> None:
    net = _chain(["0.3*sin(x_j - x)", "0.3*sin(y_j - y)"])
    claim = _proven(net, 0, TREE)
    tasks = [CoverTask(0, "M", R, TREE, claim), CoverTask(1, "M", R, "0.L1.LX", claim)]
    good, malformed = prove_covers(net, tasks)
    assert good.ok
    assert malformed.problem is not None


def test_the_checker_decides_invariance_by_identity() -> None:
    net = _chain(["(x_j - x)**2 - x_j**2 + 2*x_j*x", "0.1*(y_j**2 - y**2)"])
    # (x_j - x)^2 - x_j^2 + 2 x_j x = x^2 and y_j^2 - y^2 change under a shift.
    assert AgentPrograms(net).invariance(0) == (False, False)
    net = _chain(["(x_j - x)**2 - x_j**2 + 2*x_j*x - x**2 + sin(x_j - x)", "0*y"])
    assert AgentPrograms(net).invariance(0) == (True, True)


@st.composite
def _expressions(draw: st.DrawFn) -> str:
    pieces = ["(x_j - x)", "sin(x_j - x)", "x", "x_j", "(x_j - x)**2", "x*x_j", "cos(x_j)"]
    terms = draw(st.lists(st.sampled_from(pieces), min_size=1, max_size=4))
    signs = draw(st.lists(st.sampled_from(["+", "-"]), min_size=len(terms), max_size=len(terms)))
    return " ".join(f"{s} 0.25*{t}" for s, t in zip(signs, terms, strict=True))


@settings(max_examples=40, deadline=None)
@given(_expressions(), st.floats(-3, 3))
def test_a_coordinate_the_checker_calls_invariant_is_invariant(expr: str, shift: float) -> None:
    net = _chain([expr, "0.1*sin(y_j - y)"], count=2)
    f = AgentPrograms(net).f(0)
    syms = sorted(f.free_symbols, key=str)
    fn = sympy.lambdify(syms, list(f), "math")
    x_like = [s.name.endswith("0") or s.name == "o0" for s in syms]
    if shift_invariance(f, (), 2, 2)[0]:
        rng = np.random.default_rng(0)
        for _ in range(5):
            point = rng.uniform(-2, 2, size=len(syms))
            moved = point + shift * np.array(x_like, dtype=float)
            assert np.allclose(fn(*moved), fn(*point), atol=1e-9)
