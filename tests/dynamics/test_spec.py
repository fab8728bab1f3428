"""Spec files: the three formats, exact numbers, and every kind of bad input."""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest
import tomli_w
import yaml

from dynamics import (
    SpecError,
    dump_spec,
    load_network,
    network_from_mapping,
    network_to_mapping,
    parse_spec_text,
)

BASE: dict[str, Any] = {
    "name": "ring4",
    "state": ["x", "y"],
    "horizon": {"T": 1.0, "tau": 0.25},
    "parameters": {"k": 0.8},
    "design": {"lambda": 0.5},
    "coupling": {"pair": ["k*sin(x_j - x)", "k*sin(y_j - y)"], "self": ["-0.1*x", "-0.1*y"]},
    "agents": [
        {
            "name": "a1",
            "x0": [0.0, 0.0],
            "v_max": 1.0,
            "neighbors": ["a2", "a4"],
            "f": ["k*(x_a2 - x) + k*(x_a4 - x)", "k*(y_a2 - y) + k*(y_a4 - y)"],
            "lambda": 0.4,
        },
        {"name": "a2", "x0": [1, 0], "v_max": "1/3", "neighbors": ["a3"]},
        {"name": "a3", "x0": [1, 1], "v_max": 2, "neighbors": ["a4"]},
        {"name": "a4", "x0": [0, 1], "v_max": 1, "neighbors": ["a1"]},
    ],
}

SPEC_YAML = """\
name: ring4
state: [x, y]
horizon: {T: 1.0, tau: 0.25}
parameters: {k: 0.8}
design: {lambda: 0.5}
coupling:
  pair: ["k*sin(x_j - x)", "k*sin(y_j - y)"]
  self: ["-0.1*x", "-0.1*y"]
agents:
  - name: a1
    x0: [0.0, 0.0]
    v_max: 1.0
    neighbors: [a2, a4]
    f: ["k*(x_a2 - x) + k*(x_a4 - x)", "k*(y_a2 - y) + k*(y_a4 - y)"]
    lambda: 0.4
  - {name: a2, x0: [1, 0], v_max: "1/3", neighbors: [a3]}
  - {name: a3, x0: [1, 1], v_max: 2, neighbors: [a4]}
  - {name: a4, x0: [0, 1], v_max: 1, neighbors: [a1]}
"""


def test_three_formats_give_the_same_network(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text(SPEC_YAML)
    (tmp_path / "s.json").write_text(json.dumps(BASE))
    (tmp_path / "s.toml").write_text(tomli_w.dumps(BASE))
    nets = [load_network(tmp_path / f"s.{ext}") for ext in ("yaml", "json", "toml")]
    assert nets[0] == nets[1] == nets[2]
    net = nets[0]
    assert net.n == 2
    assert len(net) == 4
    assert net.parameters["k"] == Fraction(4, 5)
    assert net.agent("a2").v_max == Fraction(1, 3)
    assert net.agent("a1").lam == Fraction(2, 5)
    assert net.lambda_of("a3") == Fraction(1, 2)
    assert net.T == 1
    assert net.tau == Fraction(1, 4)
    assert sorted(net.graph.edges) == sorted(
        [("a2", "a1"), ("a4", "a1"), ("a3", "a2"), ("a4", "a3"), ("a1", "a4")]
    )
    assert net.agent("a2").uses_template
    assert not net.agent("a1").uses_template


def test_decimal_literals_are_exact() -> None:
    net = parse_spec_text(SPEC_YAML)
    # 0.8 and 0.1 mean exactly 4/5 and 1/10, not their binary64 neighbours.
    assert net.parameters["k"] == Fraction(4, 5)
    f = net.agent("a2").f
    assert "x/10" in str(f[0])


def test_normalised_spec_round_trips() -> None:
    net = parse_spec_text(SPEC_YAML)
    for fmt in ("yaml", "json"):
        assert parse_spec_text(dump_spec(net, fmt), fmt) == net
    assert network_from_mapping(network_to_mapping(net)) == net


def _mutated(change: Callable[[dict[str, Any]], object]) -> dict[str, Any]:
    spec = copy.deepcopy(BASE)
    change(spec)
    return spec


def _set(path: str, value: object) -> Callable[[dict[str, Any]], None]:
    def change(spec: dict[str, Any]) -> None:
        target: Any = spec
        keys: list[Any] = [int(p) if p.isdigit() else p for p in path.split("/")]
        for key in keys[:-1]:
            target = target[key]
        if value is _DELETE:
            del target[keys[-1]]
        else:
            target[keys[-1]] = value

    return change


_DELETE = object()

BAD_CASES = [
    # (id, change, expected location, expected text)
    ("missing name", _set("name", _DELETE), "", "'name' is missing"),
    ("missing agents", _set("agents", _DELETE), "", "'agents' is missing"),
    ("missing x0", _set("agents/1/x0", _DELETE), "agents[1]", "'x0' is missing"),
    ("missing v_max", _set("agents/2/v_max", _DELETE), "agents[2]", "'v_max' is missing"),
    ("missing tau", _set("horizon/tau", _DELETE), "horizon", "'tau' is missing"),
    ("unknown key", _set("agents/0/vmax", 1), "agents[0]", "unknown key 'vmax'"),
    ("unknown top key", _set("agnets", []), "", "unknown key 'agnets'"),
    ("state not a list", _set("state", "x"), "state", "expected a list"),
    ("empty state", _set("state", []), "state", "at least one component"),
    ("x0 wrong type", _set("agents/0/x0", "0,0"), "agents[0].x0", "expected a list"),
    ("x0 element type", _set("agents/0/x0", [0, [1]]), "agents[0].x0[1]", "expected a number"),
    ("v_max string", _set("agents/0/v_max", "fast"), "agents[0].v_max", "'fast'"),
    ("v_max bool", _set("agents/0/v_max", True), "agents[0].v_max", "boolean"),
    ("nan v_max", _set("agents/0/v_max", float("nan")), "agents[0].v_max", "finite"),
    ("inf x0", _set("agents/0/x0", [float("inf"), 0]), "agents[0].x0[0]", "finite"),
    ("nan string", _set("agents/0/v_max", "nan"), "agents[0].v_max", "expected a number"),
    ("zero v_max", _set("agents/0/v_max", 0), "agents[0].v_max", "must be positive"),
    ("negative v_max", _set("agents/1/v_max", -1), "agents[1].v_max", "must be positive"),
    ("tau >= T", _set("horizon/tau", 1.0), "horizon.tau", "must satisfy 0 < tau < T"),
    ("tau <= 0", _set("horizon/tau", 0), "horizon.tau", "must satisfy 0 < tau < T"),
    ("T <= 0", _set("horizon/T", -1), "horizon.T", "must be positive"),
    ("x0 length", _set("agents/2/x0", [1, 2, 3]), "agents[2].x0", "has 3 components"),
    ("f length", _set("agents/0/f", ["x"]), "agents[0].f", "has 1 components"),
    ("unknown symbol", _set("agents/0/f/1", "z"), "agents[0].f[1]", "unknown symbol 'z'"),
    (
        "foreign symbol",
        _set("agents/0/f/0", "x_a3 - x"),
        "agents[0].f[0]",
        "'x_a3' is a component of agent 'a3', which is not a neighbour",
    ),
    ("non-agent symbol", _set("agents/0/f/0", "x_a9"), "agents[0].f[0]", "'a9' is not an agent"),
    ("template symbol in f", _set("agents/0/f/0", "x_j"), "agents[0].f[0]", "template symbol"),
    (
        "unknown neighbour",
        _set("agents/0/neighbors", ["a9"]),
        "agents[0].neighbors[0]",
        "'a9' is not an agent",
    ),
    ("self loop", _set("agents/1/neighbors", ["a2"]), "agents[1].neighbors[0]", "itself"),
    (
        "duplicate neighbour",
        _set("agents/1/neighbors", ["a3", "a3"]),
        "agents[1].neighbors[1]",
        "listed twice",
    ),
    ("duplicate name", _set("agents/3/name", "a2"), "agents[3].name", "already used"),
    ("bad agent name", _set("agents/3/name", "a\nb"), "agents[3].name", "printable text"),
    ("empty network", _set("agents", []), "agents", "no agents"),
    ("lambda 0", _set("agents/0/lambda", 0), "agents[0].lambda", "0 < lambda < 1"),
    ("lambda 1", _set("design/lambda", 1), "design.lambda", "0 < lambda < 1"),
    ("lambda big", _set("agents/0/lambda", 1.5), "agents[0].lambda", "0 < lambda < 1"),
    ("no f no coupling", _set("coupling", _DELETE), "agents[1].f", "no coupling template"),
    (
        "template bad symbol",
        _set("coupling/pair/0", "x_a2"),
        "coupling.pair[0]",
        "unknown symbol 'x_a2'",
    ),
    (
        "template neighbour in self",
        _set("coupling/self/0", "x_j"),
        "coupling.self[0]",
        "unknown symbol 'x_j'",
    ),
    (
        "injection",
        _set("agents/0/f/0", "__import__('os').system('touch /tmp/certify-pwned')"),
        "agents[0].f[0]",
        "__import__",
    ),
    ("attribute", _set("agents/0/f/0", "x.__class__"), "agents[0].f[0]", "x.__class__"),
    ("f not strings", _set("agents/0/f", [{"a": 1}, "x"]), "agents[0].f[0]", "expression string"),
    ("parameter shadows neighbour", _set("parameters/x_a2", 1), "parameters.x_a2", "rename"),
    ("parameter is a function", _set("parameters/sin", 1), "parameters.sin", "function"),
    ("horizon not mapping", _set("horizon", [1, 0.5]), "horizon", "expected a mapping"),
    ("agents not list", _set("agents", {"a1": {}}), "agents", "expected a list"),
    ("domain not a comparison", _set("agents/0/domain", ["x - 1"]), "agents[0].domain[0]", "g > 0"),
    ("domain against 1", _set("agents/0/domain", ["x > 1"]), "agents[0].domain[0]", "g >= 0"),
    ("domain chained", _set("agents/0/domain", ["0 < x > 0"]), "agents[0].domain[0]", "g != 0"),
    ("domain constant false", _set("agents/0/domain", ["-1 > 0"]), "agents[0].domain[0]", "hold"),
    ("domain not a list", _set("agents/0/domain", "x > 0"), "agents[0].domain", "expected a list"),
    ("domain code", _set("agents/0/domain", ["__import__('os') > 0"]), "agents[0].domain[0]", "__"),
    ("domain unknown symbol", _set("agents/0/domain", ["z > 0"]), "agents[0].domain[0]", "'z'"),
]


@pytest.mark.parametrize(
    ("change", "location", "text"), [c[1:] for c in BAD_CASES], ids=[c[0] for c in BAD_CASES]
)
def test_bad_spec_names_the_location(
    change: Callable[[dict[str, Any]], None], location: str, text: str
) -> None:
    with pytest.raises(SpecError) as info:
        network_from_mapping(_mutated(change), "spec.json")
    err = info.value
    assert err.source == "spec.json"
    assert err.location == location
    assert text in err.message
    assert "\n" not in str(err)
    assert not Path("/tmp/certify-pwned").exists()


def test_agent_errors_name_the_agent() -> None:
    spec = _mutated(_set("agents/2/f", ["z", "y"]))
    with pytest.raises(SpecError, match=r"agents\[2\].f\[0\]: unknown symbol 'z' \(agent 'a3'\)"):
        network_from_mapping(spec, "s.yaml")


@pytest.mark.parametrize(
    ("fmt", "text", "fragment"),
    [
        ("yaml", "name: [unclosed\n", "malformed YAML at line"),
        ("yaml", "name: a\nname: b\n", "duplicate key 'name'"),
        ("json", '{"name": "a",}', "malformed JSON at line 1"),
        ("json", '{"name": "a", "name": "b"}', "duplicate key"),
        ("toml", "name = [\n", "malformed TOML"),
        ("yaml", "", "the spec is empty"),
        ("yaml", "- 1\n- 2\n", "expected a mapping"),
        ("json", '"just a string"', "expected a mapping"),
    ],
)
def test_malformed_files(fmt: str, text: str, fragment: str) -> None:
    with pytest.raises(SpecError, match=fragment) as info:
        parse_spec_text(text, fmt, f"bad.{fmt}")
    assert str(info.value).startswith(f"bad.{fmt}: ")
    assert "\n" not in str(info.value)


def test_yaml_nan_and_inf_rejected() -> None:
    for value in (".nan", ".inf", "-.inf"):
        with pytest.raises(SpecError, match="finite"):
            parse_spec_text(SPEC_YAML.replace("v_max: 1.0", f"v_max: {value}"), "yaml", "s.yaml")


def test_json_nan_rejected() -> None:
    text = json.dumps(BASE).replace('"v_max": 1.0', '"v_max": NaN')
    with pytest.raises(SpecError, match=r"agents\[0\].v_max: expected a finite number"):
        parse_spec_text(text, "json", "s.json")


def test_yaml_tags_are_not_constructed() -> None:
    text = "!!python/object/apply:os.system ['touch /tmp/certify-pwned']\n"
    with pytest.raises(SpecError, match="malformed YAML"):
        parse_spec_text(text, "yaml", "s.yaml")
    assert not Path("/tmp/certify-pwned").exists()


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="no such file"):
        load_network(tmp_path / "missing.yaml")
    with pytest.raises(SpecError, match="unknown file extension"):
        load_network(tmp_path / "spec.txt")
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(SpecError, match="not UTF-8"):
        load_network(tmp_path / "bin.yaml")
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(SpecError, match="directory"):
        load_network(tmp_path / "dir.yaml")
    with pytest.raises(SpecError, match="no built-in example 'nope'"):
        load_network("example:nope")


def test_yaml_document_dump_is_plain() -> None:
    text = dump_spec(parse_spec_text(SPEC_YAML))
    data = yaml.safe_load(text)
    assert data["agents"][1]["v_max"] == "1/3"
    assert data["horizon"]["tau"] == 0.25


def test_values_in_errors_are_printed_as_the_file_writes_them() -> None:
    text = (
        "name: n\nstate: [x]\nhorizon: {T: 1, tau: 0.5}\n"
        "agents:\n  - {name: a, x0: [0], v_max: [0.1, 0.2], f: ['-x']}\n"
    )
    with pytest.raises(SpecError) as err:
        parse_spec_text(text)
    message = str(err.value)
    assert "[0.1, 0.2]" in message
    assert "Decimal" not in message


NAMED = """\
name: drone net-1
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: drone-1, x0: [0, 0], v_max: 1, neighbors: [Δ 3],
     f: ["0.3*(x_Δ_3 - x)", "0.3*(y_Δ_3 - y)"]}
  - {name: Δ 3, x0: [1, 0], v_max: 1, neighbors: [drone-1], f: ["0.3*(x_drone_1 - x)", "-y"]}
"""


def test_names_may_hold_hyphens_spaces_and_unicode_letters() -> None:
    net = parse_spec_text(NAMED)
    assert net.name == "drone net-1"
    assert net.names == ("drone-1", "Δ 3")
    assert {str(s) for s in net.agents[0].f.free_symbols} == {"x", "y", "x_Δ_3", "y_Δ_3"}


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("x_Δ_3 - x", "x_Δ_4 - x", "did you mean 'x_Δ_3'?"),
        ("neighbors: [Δ 3]", "neighbors: [Δ3]", "did you mean 'Δ 3'?"),
        (
            "v_max: 1, neighbors: [drone-1]",
            "vmax: 1, neighbors: [drone-1]",
            "did you mean 'v_max'?",
        ),
        ('"-y"', '"-yy"', "did you mean 'y'?"),
        ("name: Δ 3,", "name: ' Δ 3',", "without leading or trailing spaces"),
    ],
)
def test_misspellings_get_a_suggestion(old: str, new: str, words: str) -> None:
    assert old in NAMED
    with pytest.raises(SpecError) as err:
        parse_spec_text(NAMED.replace(old, new, 1))
    assert words in str(err.value)


def test_two_names_spelled_alike_in_symbols_are_refused() -> None:
    text = NAMED.replace("name: Δ 3,", "name: drone_1,").replace("[Δ 3]", "[drone_1]")
    text = text.replace("x_Δ_3", "x_drone_1").replace("y_Δ_3", "y_drone_1")
    with pytest.raises(SpecError) as err:
        parse_spec_text(text)
    assert "both spelled 'drone_1'" in str(err.value)
