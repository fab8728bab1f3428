"""Measured states files: every agent's state and error radius become its initial ball."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest

import dynamics
from dynamics import SpecError, load_states, measured_network

F = Fraction


@pytest.fixture(scope="module")
def swap4() -> dynamics.Network:
    return dynamics.load_network("example:swap4")


def _states(**extra: object) -> dict[str, object]:
    data: dict[str, object] = {
        "radius": 0.01,
        "states": {
            "a1": [-3, -3],
            "a2": {"x": [3, -3], "radius": 0.02},
            "a3": [3, 3],
            "a4": [-3, 3.5],
        },
    }
    data.update(extra)
    return data


def test_measured_states_become_the_initial_balls(swap4: dynamics.Network, tmp_path: Path) -> None:
    path = tmp_path / "now.yaml"
    path.write_text(
        "network: swap4\nradius: 0.01\nstates:\n  a1: [-3, -3]\n"
        "  a2: {x: [3, -3], radius: 0.02}\n  a3: [3, 3]\n  a4: [-3, 3.1]\n",
        "utf-8",
    )
    net = load_states(path, swap4)
    assert [a.x0_radius for a in net.agents] == [F(1, 100), F(2, 100), F(1, 100), F(1, 100)]
    assert net.agents[3].x0 == (F(-3), F(31, 10))  # exact decimals
    assert net.agents[0].neighbors == swap4.agents[0].neighbors


@pytest.mark.parametrize(
    ("data", "where", "words"),
    [
        (_states(states={"a1": [0, 0]}), "states.a2", "no measured state"),
        (_states(radius=-1), "radius", ">= 0"),
        (_states(network="other"), "network", "'other'"),
        (_states(speed=1), "speed", "unknown key"),
        (
            {"states": {"a1": [0], "a2": [0, 0], "a3": [0, 0], "a4": [0, 0]}},
            "states.a1",
            "2 numbers",
        ),
        ({"states": {"zz": [0, 0]}}, "states.zz", "not an agent"),
        (
            {"states": {"a1": {"x": [0, 0], "r": 1}, "a2": [0, 0], "a3": [0, 0], "a4": [0, 0]}},
            "states.a1",
            "{x, radius}",
        ),
    ],
)
def test_bad_states_name_the_field(
    swap4: dynamics.Network, data: object, where: str, words: str
) -> None:
    with pytest.raises(SpecError) as err:
        measured_network(data, swap4, "now.yaml")
    assert err.value.location == where
    assert words in str(err.value)
