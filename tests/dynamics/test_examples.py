"""The built-in examples load, and the generated one matches its generator."""

from __future__ import annotations

import pytest

from dynamics import PairwiseCoupling, example_names, load_network, pairwise_ring


def test_expected_examples_present() -> None:
    assert {"consensus", "kuramoto_grid", "formation", "platoon3d", "ring1000"} <= set(
        example_names()
    )


@pytest.mark.parametrize("name", example_names())
def test_example_loads(name: str) -> None:
    net = load_network(f"example:{name}")
    assert len(net) >= 3  # a network, not a single agent (maze has three)
    for agent in net.agents[:50]:
        assert agent.f.shape == (net.n, 1)


def test_platoon_has_an_agent_without_neighbours() -> None:
    net = load_network("example:platoon3d")
    assert net.n == 3
    assert any(not a.neighbors for a in net.agents)
    assert len({a.v_max for a in net.agents}) > 1


def test_ring1000_is_the_generated_ring() -> None:
    params = {"k": "0.2", "c": "0.05"}
    coupling = PairwiseCoupling.from_text(
        ["x", "y"], ["k*sin(x_j - x)", "k*sin(y_j - y)"], ["-c*x", "-c*y"], parameters=params
    )
    expected = pairwise_ring(
        1000,
        coupling,
        name="ring1000",
        T="0.5",
        tau="0.25",
        v_max=1,
        radius=20,
        parameters=params,
        lam="0.5",
    )
    net = load_network("example:ring1000")
    assert net == expected
    assert all(a.uses_template for a in net.agents)
