"""Domain conditions are read from f as written, kept through printing, and stated in specs."""

from __future__ import annotations

import pytest
import sympy

from dynamics import (
    ModelError,
    SpecError,
    dump_spec,
    network_from_mapping,
    parse_condition,
    parse_expression,
    parse_spec_text,
)
from dynamics.domain import DomainCondition, merge_conditions

x, y = sympy.Symbol("x", real=True), sympy.Symbol("y", real=True)
NAMES = {"x": x, "y": y}


def _conditions(text: str) -> set[str]:
    found: list[DomainCondition] = []
    parse_expression(text, NAMES, domain=found)
    return {c.text() for c in merge_conditions(found)}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("log(x - 1)", {"x - 1 > 0"}),
        ("sqrt(x**2 - 1)**2", {"x**2 - 1 >= 0"}),
        ("x/x", {"x != 0"}),
        ("log(x) - log(x)", {"x > 0"}),
        ("x**(3/2)", {"x >= 0"}),
        ("x**(-1/2)", {"x > 0", "x >= 0", "sqrt(x) != 0"}),  # and of its printed 1/sqrt(x)
        ("x**(1/3)", {"x >= 0"}),
        ("x**(-2)", {"x != 0"}),
        ("x**sqrt(2)", {"x > 0"}),
        ("tan(y)", {"cos(y) != 0"}),
        ("sqrt(log(x))", {"x > 0", "log(x) >= 0"}),
        ("sin(x) + x**2 + abs(y)", set()),
        ("sqrt(2)*x + log(3)", set()),
    ],
)
def test_conditions_of_the_text_as_written(text: str, expected: set[str]) -> None:
    assert _conditions(text) == expected


def test_condition_source_is_what_the_user_wrote() -> None:
    found: list[DomainCondition] = []
    parse_expression("x/x + sqrt(x**2-1)", NAMES, domain=found)
    assert {c.source for c in found} >= {"x/x", "sqrt(x**2-1)"}


def test_parse_condition() -> None:
    assert {c.text() for c in parse_condition("log(x) >= 0", NAMES)} == {"x > 0", "log(x) >= 0"}
    assert [c.relation for c in parse_condition("x - y != 0", NAMES)] == ["!="]


SPEC = """
name: hidden
state: [x]
horizon: {T: 0.5, tau: 0.1}
coupling: {pair: ["(x_j - x)/(x_j - x + 3)"], domain: ["x_j + 2 > 0"]}
agents:
  - {name: a, x0: [1], v_max: 1, neighbors: [b], f: ["x/x - x"], domain: ["x + 5 > 0"]}
  - {name: b, x0: [2], v_max: 1, neighbors: [a]}
"""


def test_spec_states_the_conditions_printing_hides_and_round_trips() -> None:
    network = parse_spec_text(SPEC)
    a, b = network.agents
    assert {c.text() for c in a.domain} == {"x != 0", "x + 5 > 0"}
    assert {c.text() for c in b.domain} == {"x_a + 2 > 0", "-x + x_a + 3 != 0"}
    text = dump_spec(network)
    assert "domain: [x + 5 > 0, x != 0]" in text
    assert "domain: [x_j + 2 > 0]" in text
    again = parse_spec_text(text)
    assert again == network
    assert again.agents[1].domain == b.domain


def test_domain_on_a_template_agent_is_refused() -> None:
    data = {
        "name": "t",
        "state": ["x"],
        "horizon": {"T": 1, "tau": "1/4"},
        "coupling": {"pair": ["x_j - x"]},
        "agents": [
            {"name": "a", "x0": [0], "v_max": 1, "neighbors": ["b"], "domain": ["x > 0"]},
            {"name": "b", "x0": [0], "v_max": 1},
        ],
    }
    with pytest.raises(SpecError) as info:
        network_from_mapping(data, "t.json")
    assert info.value.location == "agents[0].domain"
    assert "coupling.domain" in info.value.message


def test_conditions_must_use_the_agents_symbols() -> None:
    from dynamics import Agent, ExplicitDynamics

    z = sympy.Symbol("z", real=True)
    with pytest.raises(ModelError, match="'z'"):
        Agent("a", ("x",), (0,), 1, (), ExplicitDynamics([x], [DomainCondition(z, ">")]))
