"""Agent and Network built in Python: validation, the graph, pairwise templates."""

from __future__ import annotations

from fractions import Fraction

import networkx as nx
import pytest
import sympy
from hypothesis import given

from dynamics import (
    Agent,
    ExplicitDynamics,
    ModelError,
    Network,
    PairwiseCoupling,
    dump_spec,
    network_from_mapping,
    network_to_mapping,
    own_symbols,
    pairwise_ring,
    parse_spec_text,
)
from tests.strategies import spec_mapping

x, y = own_symbols(["x", "y"])
x2 = sympy.Symbol("x_b", real=True)


def _agent(**changes: object) -> Agent:
    fields: dict[str, object] = {
        "name": "a",
        "state": ("x",),
        "x0": (0,),
        "v_max": 1,
        "neighbors": ("b",),
        "dynamics": ExplicitDynamics([x2 - x]),
    }
    fields.update(changes)
    return Agent(**fields)  # type: ignore[arg-type]


def test_agent_is_frozen_and_exact() -> None:
    agent = _agent(x0=(0.5,), v_max="1/3", lam=0.25)
    assert agent.x0 == (Fraction(1, 2),)
    assert agent.v_max == Fraction(1, 3)
    assert agent.lam == Fraction(1, 4)
    with pytest.raises(AttributeError):
        agent.v_max = Fraction(2)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"name": " a"}, "name"),
        ({"name": "a\tb"}, "name"),
        ({"v_max": 0}, "v_max"),
        ({"v_max": float("inf")}, "v_max"),
        ({"x0": (0, 1)}, "x0"),
        ({"neighbors": ("a",)}, "neighbors[0]"),
        ({"neighbors": ("b", "b")}, "neighbors[1]"),
        ({"lam": 1}, "lambda"),
        ({"lam": 0}, "lambda"),
        ({"dynamics": ExplicitDynamics([x2 - x, x])}, "f"),
        ({"dynamics": ExplicitDynamics([y])}, "f[0]"),
        ({"neighbors": ()}, "f[0]"),
        ({"state": ()}, "state"),
    ],
)
def test_agent_validation(changes: dict[str, object], field: str) -> None:
    with pytest.raises(ModelError) as info:
        _agent(**changes)
    assert info.value.field == field


def test_explicit_dynamics_refuses_text() -> None:
    with pytest.raises(ModelError, match="parse text"):
        ExplicitDynamics(["x + 1"])  # type: ignore[list-item]


def _network(agents: tuple[Agent, ...], **changes: object) -> Network:
    fields: dict[str, object] = {
        "name": "net",
        "state": ("x",),
        "agents": agents,
        "T": 1,
        "tau": "1/4",
    }
    fields.update(changes)
    return Network(**fields)  # type: ignore[arg-type]


def test_network_validation() -> None:
    a = _agent()
    b = _agent(
        name="b", neighbors=("a",), dynamics=ExplicitDynamics([sympy.Symbol("x_a", real=True) - x])
    )
    net = _network((a, b))
    assert net.n == 1
    assert len(net) == 2
    assert net.names == ("a", "b")
    assert set(net.graph.edges) == {("b", "a"), ("a", "b")}
    assert nx.is_frozen(net.graph)
    with pytest.raises(ModelError, match="no agents"):
        _network(())
    with pytest.raises(ModelError) as info:
        _network((a,))
    assert info.value.field == "agents[0].neighbors[0]"
    with pytest.raises(ModelError) as info:
        _network((a, b, a))
    assert info.value.field == "agents[2].name"
    with pytest.raises(ModelError, match="0 < tau < T"):
        _network((a, b), tau=2)
    with pytest.raises(ModelError, match="state"):
        _network((a, b), state=("y",))
    with pytest.raises(ModelError, match="rename"):
        _network((a, b), parameters={"x_a": 1})


def test_pairwise_template_expands_and_stays_structured() -> None:
    coupling = PairwiseCoupling.from_text(
        ["x", "y"], ["k*(x_j - x)", "k*sin(y_j - y)"], ["-x", "0"], parameters={"k": "1/2"}
    )
    net = pairwise_ring(5, coupling, chords=[2])
    agent = net.agents[0]
    assert agent.uses_template
    assert agent.dynamics is coupling
    assert agent.neighbors == ("a4", "a1", "a2")
    xs = {j: sympy.Symbol(f"x_{j}", real=True) for j in agent.neighbors}
    expected = -x + sum(sympy.Rational(1, 2) * (xs[j] - x) for j in agent.neighbors)
    assert sympy.expand(agent.f[0] - expected) == 0
    assert net.graph.number_of_edges() == 15


def test_template_validation() -> None:
    with pytest.raises(ModelError) as info:
        PairwiseCoupling.from_text(["x"], ["x_k"])
    assert info.value.field == "pair[0]"
    with pytest.raises(ModelError) as info:
        PairwiseCoupling.from_text(["x"], ["x_j", "x"])
    assert info.value.field == "pair"
    with pytest.raises(ModelError) as info:
        PairwiseCoupling.from_text(["x"], ["x_j"], ["x_j"])
    assert info.value.field == "self[0]"


@given(spec_mapping())
def test_spec_model_round_trip(spec: dict[str, object]) -> None:
    net = network_from_mapping(spec)
    again = network_from_mapping(network_to_mapping(net))
    assert again == net
    assert parse_spec_text(dump_spec(net, "yaml")) == net
    assert parse_spec_text(dump_spec(net, "json"), "json") == net
    assert network_to_mapping(again) == network_to_mapping(net)


def test_a_generated_ring_may_have_a_parameter_range() -> None:
    from fractions import Fraction

    import dynamics

    c = dynamics.PairwiseCoupling.from_text(["x"], ["k*(x_j - x)"], uncertain=["k"])
    ring = dynamics.pairwise_ring(5, c, ranges={"k": ("0.18", "0.22")})
    assert ring.ranges == {"k": (Fraction(9, 50), Fraction(11, 50))}
    assert all(a.parameter_names == ("k",) for a in ring.agents)
    assert (
        ring.realised({"k": Fraction(1, 5)}).agents[0].f
        == dynamics.pairwise_ring(
            5, dynamics.PairwiseCoupling.from_text(["x"], ["k*(x_j - x)"], parameters={"k": "0.2"})
        )
        .agents[0]
        .f
    )
