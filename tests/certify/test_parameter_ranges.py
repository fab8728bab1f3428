"""Uncertain parameters: bounds over the parameter box, certificates for the whole family.

The certificate for k in [0.7, 0.9] must hold at both ends (its bounds dominate the nominal
ones, its closed-loop runs pass at k = 0.7 and 0.9), the checker must prove every cover over
the box and catch a range changed after the fact, and a certificate for the single value
k = 0.7 must be exposed by the plant at k = 0.9.
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from certify.abstraction.simulate import simulate
from certify.abstraction.transition_system import Abstraction
from certify.bounds.compute import BoundSettings, compute_bounds
from certify.certificate.schema import validate_certificate
from certify.check import check_certificate, spec_hash
from certify.cli.commands import main
from certify.kernel.local_problem import Quantity, group_agents
from certify.pipeline import certify_network
from dynamics import ModelError, Network, SpecError, parse_spec_text

#: A directed ring on a line: in one dimension the adversarial samples align with the
#: worst case, so the theorem's input bound is nearly attained and a wrong k shows.
LINE = """
name: line
state: [x]
horizon: {T: 0.5, tau: 0.25}
parameters: {k: K}
coupling:
  pair: ["k*(x_j - x)"]
agents:
  - {name: a1, x0: [0], v_max: 1, neighbors: [a2]}
  - {name: a2, x0: [1], v_max: 1, neighbors: [a3]}
  - {name: a3, x0: [2], v_max: 1, neighbors: [a1]}
"""

#: A per-agent parameter in an explicit f (a drag c_i of its own per vehicle).
DRAG = """
name: drag
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
parameters: {c1: [0.4, 0.6], c2: {lo: 0.9, hi: 1.1}}
agents:
  - {name: a1, x0: [0, 0], v_max: 1, neighbors: [a2],
     f: ["-c1*x + 0.3*(x_a2 - x)", "-c1*y + 0.3*(y_a2 - y)"]}
  - {name: a2, x0: [1, 0], v_max: 1, neighbors: [a1],
     f: ["-c2*x + 0.3*(x_a1 - x)", "-c2*y + 0.3*(y_a1 - y)"]}
"""


def line(k: str) -> Network:
    return parse_spec_text(LINE.replace("K", k), "yaml", "line.yaml")


@pytest.fixture(scope="module")
def robust() -> dict[str, Any]:
    """The certificate for k in [0.7, 0.9] (validated here: module fixtures run before the
    suite's per-test schema check is in place)."""
    cert = certify_network(line("[0.7, 0.9]")).certificate
    validate_certificate(json.loads(json.dumps(cert)), "the robust certificate")
    return cert


@pytest.fixture(scope="module")
def nominal() -> dict[str, Any]:
    """The certificate for the single value k = 0.7."""
    cert = certify_network(line("0.7")).certificate
    validate_certificate(json.loads(json.dumps(cert)), "the nominal certificate")
    return cert


def test_ranges_are_read_in_both_forms_and_written_back() -> None:
    net = parse_spec_text(DRAG, "yaml", "drag.yaml")
    assert dict(net.ranges) == {
        "c1": (Fraction(2, 5), Fraction(3, 5)),
        "c2": (Fraction(9, 10), Fraction(11, 10)),
    }
    assert net.agents[0].parameter_names == ("c1",)
    assert net.agents[1].parameter_names == ("c2",)
    # A one-point range is that number, substituted like any other.
    assert line("[0.7, 0.7]").ranges == {}
    assert line("[0.7, 0.7]").agents[0].f == line("0.7").agents[0].f


def test_realised_network_is_the_family_at_that_point() -> None:
    family = line("[0.7, 0.9]")
    assert family.realised({"k": Fraction(4, 5)}).agents[0].f == line("0.8").agents[0].f
    with pytest.raises(ModelError, match="outside the range"):
        family.realised({"k": Fraction(1)})
    with pytest.raises(ModelError, match="not an uncertain parameter"):
        family.realised({"k": Fraction(4, 5), "z": Fraction(1)})


@pytest.mark.parametrize(
    ("value", "field", "message"),
    [
        ("[0.9, 0.7]", "parameters.k", "lo = 0.9 > hi = 0.7"),
        ("[.nan, 0.9]", "parameters.k[0]", "finite number"),
        ("[0.7, .inf]", "parameters.k[1]", "finite number"),
        ("{lo: 0.7}", "parameters.k", "'hi' is missing"),
        ("[0.7, 0.8, 0.9]", "parameters.k", "list of 3 items"),
        ("{lo: 0.7, hi: 0.9, mid: 0.8}", "parameters.k", "unknown key 'mid'"),
    ],
)
def test_bad_ranges_name_the_field(value: str, field: str, message: str) -> None:
    with pytest.raises(SpecError) as info:
        line(value)
    assert f"{field}:" in str(info.value)
    assert message in str(info.value)


def test_a_range_no_f_uses_is_refused() -> None:
    text = LINE.replace("{k: K}", "{k: 0.7, z: [1, 2]}")
    with pytest.raises(SpecError, match=r"parameters\.z: a range is given for 'z'"):
        parse_spec_text(text, "yaml", "line.yaml")


def test_bad_range_on_the_command_line_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(LINE.replace("K", "[0.9, 0.7]"))
    assert main(["run", str(spec), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("error: ")
    assert "parameters.k" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_range_where_f_is_singular_is_exit_1_naming_the_parameter(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "singular.yaml"
    spec.write_text(
        "name: s\nstate: [x]\nhorizon: {T: 0.5, tau: 0.25}\nparameters: {k: [0.5, 1.5]}\n"
        'agents:\n  - {name: a1, x0: [0], v_max: 1, f: ["x/(k - 1)"]}\n'
    )
    assert main(["run", str(spec), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "Agent 'a1'" in err
    assert "x/(k - 1)" in err
    assert "k = " in err
    assert not (tmp_path / "out").exists()


def test_bounds_over_the_range_dominate_those_at_each_end() -> None:
    settings = BoundSettings(tol=0.01)
    family = compute_bounds(line("[0.7, 0.9]"), settings)
    for end in ("0.7", "0.9"):
        at = compute_bounds(line(end), settings)
        for a, b in zip(family.agents, at.agents, strict=True):
            assert a.M.upper >= b.M.lower
            assert a.L1.upper >= b.L1.lower
            # Both radii over-approximate; where |f| is largest at this end the two are
            # the same sets, and their rates the same bound found by two searches (the
            # family's over one more variable), equal to within a few units in the last
            # place either way.
            assert a.reach.radius >= b.reach.radius * (1 - Fraction(1, 10**12))
    # The Jacobians are in the states only: L_1 is k's top, attained at k = 0.9.
    assert all(abs(a.L1.lower - 0.9) < 1e-9 for a in family.agents)
    assert all(abs(a.L1.witness[-1] - 0.9) < 1e-12 for a in family.agents)


@settings(max_examples=8)
@given(
    lo=st.floats(0.1, 2.0),
    width=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**16),
)
def test_sampled_states_and_parameters_stay_below_the_bound(
    lo: float, width: float, seed: int
) -> None:
    """|f(x, p)| <= M for sampled x in the reach sets and p in P (the enclosure property)."""
    text = DRAG.replace("[0.4, 0.6]", f"[{lo!r}, {lo + width + 0.01!r}]")
    net = parse_spec_text(text, "yaml", "drag.yaml")
    result = compute_bounds(net, BoundSettings(tol=0.05, max_boxes=2000))
    rng = np.random.default_rng(seed)
    for i, agent in enumerate(net.agents):
        j = net.index(agent.neighbors[0])
        (p_lo, p_hi) = net.ranges[agent.parameter_names[0]]
        f_of = sympy.lambdify([*agent.symbols, *agent.parameter_symbols], list(agent.f))
        for _ in range(50):
            points = []
            for b in (i, j):
                ball = result.agents[b].reach
                u = rng.normal(size=2)
                u *= float(ball.radius) * rng.random() ** 0.5 / np.linalg.norm(u)
                points.append([float(c) + v for c, v in zip(ball.center, u, strict=True)])
            p = float(p_lo) + (float(p_hi) - float(p_lo)) * rng.random()
            f = f_of(*points[0], *points[1], p)
            assert float(np.hypot(*f)) <= result.agents[i].M.upper * (1 + 1e-12)


def test_the_search_spans_the_parameter_box() -> None:
    group = group_agents(line("[0.7, 0.9]"))[0]
    assert group.parameters == 1
    assert len(group.symbols) == 2 * 1 + 1
    k = group.symbols[-1]
    assert str(k) == "_p0"
    # L_1 and L_2 differentiate in the states only: |D f| = k in both blocks.
    assert group.entries(Quantity.L1) == [k**2]
    assert group.entries(Quantity.L2) == [k**2]


def test_robust_certificate_checks_and_states_its_ranges(robust: dict[str, Any]) -> None:
    assert robust["verdict"] == "certified"
    assert robust["parameter_ranges"] == {"k": {"lo": "0.7", "hi": "0.9"}}
    cover = robust["agents"][0]["M"]["cover"]
    assert cover["domain_parameters"] == {"k": ["0.7", "0.9"]}
    assert robust["spec"]["parameters"] == {"k": ["0.7", "0.9"]}
    assert check_certificate(robust).ok


def _rehashed(cert: dict[str, Any]) -> dict[str, Any]:
    cert["spec_sha256"] = spec_hash(cert["spec"])
    return cert


def test_a_range_narrowed_in_the_statement_is_caught(robust: dict[str, Any]) -> None:
    cert = copy.deepcopy(robust)
    cert["parameter_ranges"]["k"]["hi"] = "0.8"
    report = check_certificate(cert)
    assert not report.ok
    assert any(f.condition == "parameter_ranges" for f in report.failures)


def test_a_range_narrowed_in_the_spec_is_caught(robust: dict[str, Any]) -> None:
    cert = copy.deepcopy(robust)
    cert["spec"]["parameters"]["k"] = ["0.7", "0.8"]
    cert["parameter_ranges"]["k"]["hi"] = "0.8"
    report = check_certificate(_rehashed(cert))
    assert not report.ok
    assert any("parameter box" in f.detail for f in report.failures)


def test_a_range_widened_everywhere_is_caught_by_the_covers(robust: dict[str, Any]) -> None:
    """Stating a wider family (consistently everywhere) is refused by the proofs themselves."""
    cert = copy.deepcopy(robust)
    cert["spec"]["parameters"]["k"] = ["0.7", "1.5"]
    cert["parameter_ranges"]["k"]["hi"] = "1.5"
    for agent in cert["agents"]:
        for label in ("M", "L1", "L2"):
            agent[label]["cover"]["domain_parameters"]["k"][1] = "1.5"
        for step in agent["reach_steps"]:
            step["cover"]["domain_parameters"]["k"][1] = "1.5"
    report = check_certificate(_rehashed(cert))
    assert not report.ok
    assert any("not proven" in f.detail for f in report.failures)


def test_a_witness_parameter_outside_the_range_is_caught(robust: dict[str, Any]) -> None:
    cert = copy.deepcopy(robust)
    cert["agents"][0]["L1"]["witness"][-1] = 0.95
    report = check_certificate(cert)
    assert any("parameter outside its range" in f.detail for f in report.failures)


def test_robust_certificate_passes_at_both_ends(robust: dict[str, Any]) -> None:
    ab = Abstraction.from_certificate(robust)
    for k in ("0.7", "0.9"):
        for seed in range(2):
            result = simulate(ab, 150, seed, adversarial=1.0, parameters={"k": Fraction(k)})
            assert result.ok, result.violations[:3]
            assert result.points == [{"k": float(Fraction(k))}]


def test_simulation_draws_corners_then_uniform_points(robust: dict[str, Any]) -> None:
    result = simulate(Abstraction.from_certificate(robust), 60, 0)
    assert result.ok
    assert result.points[:2] == [{"k": 0.7}, {"k": 0.9}]
    assert len(result.points) == 6
    assert all(0.7 <= p["k"] <= 0.9 for p in result.points)


def test_nominal_certificate_is_exposed_by_the_plant_at_the_other_end(
    nominal: dict[str, Any],
) -> None:
    ab = Abstraction.from_certificate(nominal)
    assert simulate(ab, 200, 0, adversarial=1.0).ok
    exposed = simulate(ab.with_plant(line("0.9")), 200, 0, adversarial=1.0)
    assert not exposed.ok
    assert {v.kind for v in exposed.violations} <= {"|v| >= v_max", "missed target"}


def test_simulate_cli_takes_parameters_and_a_plant(
    robust: dict[str, Any],
    nominal: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    cert = tmp_path / "robust.json"
    cert.write_text(json.dumps(robust))
    assert main(["simulate", str(cert), "--transitions", "40", "--parameters", "k=0.75"]) == 0
    assert "k = 0.75" in capsys.readouterr().out
    assert main(["simulate", str(cert), "--transitions", "40", "--parameters", "z=1"]) == 2
    assert "parameters.z" in capsys.readouterr().err
    plain = tmp_path / "nominal.json"
    plain.write_text(json.dumps(nominal))
    plant = tmp_path / "plant.yaml"
    # k = 1.2, far enough from the certified 0.7 that the feedback needs |v| >= v_max within
    # 200 transitions whatever the last bits of the certificate's bounds (k = 0.9 was at
    # the edge: worst |v| / v_max 0.99 or 1.008 depending on them).
    plant.write_text(LINE.replace("K", "1.2"))
    code = main(["simulate", str(plain), "--transitions", "200", "--plant", str(plant)])
    out = capsys.readouterr().out
    assert code == 1
    assert "VIOLATION" in out
    assert f"--plant {plant}" in out


def test_abstraction_realises_the_plant_at_the_midpoints_or_as_asked(
    robust: dict[str, Any],
) -> None:
    ab = Abstraction.from_certificate(robust)
    assert ab.parameters == {"k": Fraction(4, 5)}
    assert ab.network.ranges == {}
    assert ab.certified_network.ranges == {"k": (Fraction(7, 10), Fraction(9, 10))}
    at = Abstraction.from_certificate(robust, {"k": Fraction(9, 10)})
    assert at.network.agents[0].f == line("0.9").agents[0].f
    config = (ab.cells[0].locate(ab.cells[0].center), ab.cells[1].locate(ab.cells[1].center))
    assert ab.post(0, config)
    assert at.post(0, config)


def test_online_horizons_of_a_family(tmp_path: Path) -> None:
    from certify.online import run_online

    horizons = run_online(line("[0.7, 0.9]"), 2, tmp_path)
    assert [h.verdict for h in horizons] == ["certified", "certified"]
    second = json.loads((tmp_path / "horizon-002" / "certificate.json").read_text())
    assert second["parameter_ranges"] == {"k": {"lo": "0.7", "hi": "0.9"}}
    assert check_certificate(second).ok
