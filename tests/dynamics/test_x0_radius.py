"""Uncertain initial states: ``x0_radius`` in spec files, the Python API and bad input."""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from certify.cli.commands import main
from dynamics import (
    Agent,
    ExplicitDynamics,
    ModelError,
    SpecError,
    dump_spec,
    network_from_mapping,
    network_to_mapping,
    own_symbols,
    parse_spec_text,
)
from tests.dynamics.test_spec import BASE

RADII_YAML = """\
name: balls
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
coupling:
  pair: ["0.5*(x_j - x)", "0.5*(y_j - y)"]
agents:
  - {name: a1, x0: [0, 0], x0_radius: 0.05, v_max: 1, neighbors: [a2]}
  - {name: a2, x0: [1, 0], x0_radius: "1/5", v_max: 1, neighbors: [a3]}
  - {name: a3, x0: [0, 1], v_max: 1, neighbors: [a1]}
"""


def _with_radius(index: int, value: object) -> dict[str, Any]:
    spec = copy.deepcopy(BASE)
    spec["agents"][index]["x0_radius"] = value
    return spec


def test_x0_radius_is_read_exactly_and_defaults_to_zero() -> None:
    net = parse_spec_text(RADII_YAML)
    assert [a.x0_radius for a in net.agents] == [Fraction(1, 20), Fraction(1, 5), 0]
    assert all(isinstance(a.x0_radius, Fraction) for a in net.agents)
    assert all(a.x0_radius == 0 for a in network_from_mapping(BASE).agents)


def test_x0_radius_reads_the_same_in_every_format() -> None:
    spec = _with_radius(2, "0.05")
    for fmt, text in (
        ("json", json.dumps(spec)),
        ("toml", tomli_w.dumps(spec)),
        ("yaml", RADII_YAML),
    ):
        net = parse_spec_text(text, fmt)
        radius = net.agents[0 if fmt == "yaml" else 2].x0_radius
        assert radius == Fraction(1, 20), fmt


def test_normalised_spec_writes_x0_radius_only_when_nonzero() -> None:
    plain = network_to_mapping(network_from_mapping(BASE))
    assert all("x0_radius" not in a for a in plain["agents"])
    net = parse_spec_text(RADII_YAML)
    data = network_to_mapping(net)
    assert [a.get("x0_radius") for a in data["agents"]] == ["0.05", "0.2", None]
    assert list(data["agents"][0])[:3] == ["name", "x0", "x0_radius"]
    zero = network_to_mapping(network_from_mapping(_with_radius(1, 0)))
    assert zero == plain
    for fmt in ("yaml", "json"):
        assert parse_spec_text(dump_spec(net, fmt), fmt) == net
    assert network_from_mapping(data) == net


def test_agents_with_different_radii_differ() -> None:
    assert network_from_mapping(_with_radius(0, "0.1")) != network_from_mapping(BASE)


def test_python_api_takes_x0_radius() -> None:
    (x,) = own_symbols(("x",))
    fields: dict[str, Any] = {
        "name": "a",
        "state": ("x",),
        "x0": (Fraction(1),),
        "v_max": Fraction(1),
        "neighbors": (),
        "dynamics": ExplicitDynamics([-x]),
    }
    assert Agent(**fields).x0_radius == 0
    agent = Agent(**fields, x0_radius="1/4")
    assert agent.x0_radius == Fraction(1, 4)
    with pytest.raises(ModelError, match=r"must be at least 0") as info:
        Agent(**fields, x0_radius=Fraction(-1, 10))
    assert info.value.field == "x0_radius"
    assert "got -0.1." in info.value.message
    with pytest.raises(ModelError, match="finite") as info:
        Agent(**fields, x0_radius=float("nan"))
    assert info.value.field == "x0_radius"


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (-0.05, "must be at least 0"),
        ("-1/3", "must be at least 0"),
        (float("nan"), "finite"),
        (float("inf"), "finite"),
        ("wide", "expected a number"),
        (True, "boolean"),
        ([0.1], "expected a number"),
    ],
    ids=["negative", "negative fraction", "nan", "inf", "word", "boolean", "list"],
)
def test_bad_x0_radius_names_the_field(value: object, text: str) -> None:
    with pytest.raises(SpecError) as info:
        network_from_mapping(_with_radius(2, value), "spec.yaml")
    assert info.value.location == "agents[2].x0_radius"
    assert text in info.value.message
    assert "(agent 'a3')" in info.value.message
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("suffix", "value", "text"),
    [
        (
            ".yaml",
            "-0.05",
            "must be at least 0 (the radius of the ball of initial states), got -0.05",
        ),
        (".yaml", ".nan", "expected a finite number"),
        (".yaml", "-.inf", "expected a finite number"),
        (".yaml", "far", "expected a number"),
        (".json", "-1", "must be at least 0"),
        (".json", "NaN", "expected a finite number"),
        (".json", '"x"', "expected a number"),
        (".toml", "-0.5", "must be at least 0"),
        (".toml", "nan", "expected a finite number"),
        (".toml", "inf", "expected a finite number"),
    ],
)
def test_bad_x0_radius_through_the_cli_exits_2_with_one_line(
    tmp_path: Path, suffix: str, value: str, text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = "__RADIUS__"
    spec = _with_radius(2, marker)
    text_of = tomli_w.dumps if suffix == ".toml" else json.dumps  # JSON text is YAML too
    content = text_of(spec).replace(f'"{marker}"', value)
    path = tmp_path / f"spec{suffix}"
    path.write_text(content)
    for verb in ("show", "run"):
        code = main(
            [verb, str(path), "-o", str(tmp_path / "out")] if verb == "run" else [verb, str(path)]
        )
        out, err = capsys.readouterr()
        assert code == 2, (verb, out, err)
        assert not out
        lines = err.strip().splitlines()
        assert len(lines) == 1, err
        assert lines[0].startswith(f"error: {path}: agents[2].x0_radius: ")
        assert text in lines[0]
        assert "(agent 'a3')" in lines[0]
    assert not (tmp_path / "out").exists()
