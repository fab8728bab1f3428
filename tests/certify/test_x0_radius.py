"""Uncertain initial states: reach sets grow from B(x0, eps + x0_radius), and check verifies it."""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from certify.bounds.compute import BoundSettings
from certify.bounds.reach import EPSILON
from certify.check import check_certificate, spec_hash
from certify.cli.commands import main
from certify.format import certificate_json
from certify.pipeline import Certification, certify_network
from dynamics import Network, load_network

SPEC = Path(__file__).parent / "specs" / "consensus_x0_radius.yaml"
RADII = {"a1": Fraction(1, 20), "a2": Fraction(1, 5), "a3": Fraction(0)}
CHEAP = BoundSettings(tol=0.05, max_boxes=2000)


def _without_radii(network: Network) -> Network:
    agents = tuple(dataclasses.replace(a, x0_radius=Fraction(0)) for a in network.agents)
    return dataclasses.replace(network, agents=agents)


@pytest.fixture(scope="module")
def network() -> Network:
    return load_network(SPEC)


@pytest.fixture(scope="module")
def run(network: Network) -> Certification:
    result = certify_network(network, CHEAP)
    assert result.check.ok
    return result


@pytest.fixture(scope="module")
def point_run(network: Network) -> Certification:
    result = certify_network(_without_radii(network), CHEAP)
    assert result.check.ok
    return result


def test_the_spec_states_the_radii(network: Network) -> None:
    assert {a.name: a.x0_radius for a in network.agents} == RADII


def test_reach_sets_start_at_epsilon_plus_x0_radius(run: Certification) -> None:
    reach = run.bounds.reach
    assert reach.epsilon == EPSILON
    for i, agent in enumerate(run.network.agents):
        assert reach.radii[i][0] == EPSILON + RADII[agent.name]
    cert = run.certificate
    assert Fraction(cert["reach_construction"]["epsilon"]) == EPSILON
    for a in cert["agents"]:
        assert Fraction(a["reach_steps"][0]["radius_start"]) == EPSILON + RADII[a["name"]]


def test_reach_radius_grows_by_at_least_x0_radius(
    run: Certification, point_run: Certification
) -> None:
    for ball, point, agent in zip(
        run.bounds.agents, point_run.bounds.agents, run.network.agents, strict=True
    ):
        assert ball.reach.radius >= point.reach.radius + RADII[agent.name], agent.name
        assert ball.inflated.radius >= point.inflated.radius + RADII[agent.name], agent.name


def test_certificate_records_x0_radius_only_when_nonzero(
    run: Certification, point_run: Certification
) -> None:
    cert = run.certificate
    assert [a.get("x0_radius") for a in cert["agents"]] == ["0.05", "0.2", None]
    assert [a.get("x0_radius") for a in cert["spec"]["agents"]] == ["0.05", "0.2", None]
    plain = point_run.certificate
    assert all("x0_radius" not in a for a in plain["agents"])
    assert all("x0_radius" not in a for a in plain["spec"]["agents"])


def test_the_written_certificate_checks(run: Certification) -> None:
    report = check_certificate(json.loads(certificate_json(run.certificate)))
    assert report.ok, [str(f) for f in report.failures]


def test_cli_run_and_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    args = ["run", str(SPEC), "-o", str(out), "--format", "json", "--tol", "0.05"]
    assert main([*args, "--max-boxes", "2000"]) == 0
    assert "VALID" in capsys.readouterr().out
    assert main(["check", str(out / "certificate.json")]) == 0
    assert "VALID" in capsys.readouterr().out


def _agent(cert: dict[str, Any], name: str) -> dict[str, Any]:
    return next(a for a in cert["agents"] if a["name"] == name)


def _spec_agent(cert: dict[str, Any], name: str) -> dict[str, Any]:
    return next(a for a in cert["spec"]["agents"] if a["name"] == name)


def _rehash(cert: dict[str, Any]) -> None:
    cert["spec_sha256"] = spec_hash(cert["spec"])


def _set_radius(where: str, name: str, value: str | None) -> Callable[[dict[str, Any]], None]:
    """Set (``None``: remove) agent ``name``'s x0_radius in the agent record, the spec or both."""

    def change(cert: dict[str, Any]) -> None:
        targets = {"record": [_agent], "spec": [_spec_agent], "both": [_agent, _spec_agent]}
        for pick in targets[where]:
            entry = pick(cert, name)
            if value is None:
                entry.pop("x0_radius", None)
            else:
                entry["x0_radius"] = value
        if where != "record":
            _rehash(cert)

    return change


def _start_at(name: str, radius: Fraction) -> Callable[[dict[str, Any]], None]:
    def change(cert: dict[str, Any]) -> None:
        _agent(cert, name)["reach_steps"][0]["radius_start"] = str(radius)

    return change


def _shrink_into_epsilon(cert: dict[str, Any]) -> None:
    """a2's radius lowered by 0.1 and eps raised by 0.1: a2's start matches, a1's and a3's not.

    eps is one for every agent, and a1 and a3 have radii below 0.1 (a3 starts at a point):
    their recorded starts no longer match, so the shrunk radius cannot hide in the margin.
    """
    _set_radius("both", "a2", "0.1")(cert)
    cert["reach_construction"]["epsilon"] = str(EPSILON + Fraction(1, 10))


TAMPERINGS: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    ("radius shrunk in the agent record", _set_radius("record", "a2", "0.1"), "x0_radius"),
    ("radius removed from the agent record", _set_radius("record", "a1", None), "x0_radius"),
    ("radius given to a point start's record", _set_radius("record", "a3", "0.1"), "x0_radius"),
    ("radius shrunk in the spec, rehashed", _set_radius("spec", "a2", "0.1"), "x0_radius"),
    ("radius raised in the spec, rehashed", _set_radius("spec", "a2", "0.3"), "x0_radius"),
    ("radius shrunk in record and spec", _set_radius("both", "a2", "0.1"), "reach sets"),
    ("radius raised in record and spec", _set_radius("both", "a2", "0.3"), "reach sets"),
    ("radius removed from record and spec", _set_radius("both", "a1", None), "reach sets"),
    ("reach starts at eps, not eps + x0_radius", _start_at("a2", EPSILON), "reach sets"),
    (
        "reach starts inside the ball of initial states",
        _start_at("a2", Fraction(1, 10)),
        "reach sets",
    ),
    ("radius shrunk, epsilon raised by as much", _shrink_into_epsilon, "reach sets"),
]


@pytest.mark.parametrize(
    ("change", "condition"), [t[1:] for t in TAMPERINGS], ids=[t[0] for t in TAMPERINGS]
)
def test_check_rejects_a_tampered_radius(
    run: Certification, change: Callable[[dict[str, Any]], None], condition: str
) -> None:
    cert = copy.deepcopy(run.certificate)
    change(cert)
    report = check_certificate(json.loads(json.dumps(cert)))
    assert not report.ok
    assert any(condition in f.condition for f in report.failures), [str(f) for f in report.failures]


def test_check_names_the_start_it_expects(run: Certification) -> None:
    cert = copy.deepcopy(run.certificate)
    _set_radius("both", "a2", "0.1")(cert)
    report = check_certificate(json.loads(json.dumps(cert)))
    (failure,) = [
        f for f in report.failures if f.condition == "reach sets" and "step 0 starts" in f.detail
    ]
    assert failure.agent == "a2"
    assert f"eps + x0_radius = {EPSILON + Fraction(1, 10)}" in failure.detail


def test_closed_loop_starts_in_the_initial_sets(run: Certification) -> None:
    """Part of the simulated transitions start every agent in its ball of initial states."""
    import importlib

    import numpy as np

    sim = importlib.import_module("certify.abstraction.simulate")
    from certify.abstraction.transition_system import Abstraction

    ab = Abstraction.from_certificate(run.certificate)
    rng = np.random.default_rng(0)
    hard = np.zeros(400, dtype=bool)
    x0, *_ = sim._sample_starts(ab, 400, rng, hard, {})
    inside = np.ones(400, dtype=bool)
    for i, agent in enumerate(ab.network.agents):
        centre = np.array([float(c) for c in agent.x0])
        inside &= np.linalg.norm(x0[:, i] - centre, axis=1) <= float(agent.x0_radius) + 1e-12
    assert 50 <= inside.sum() <= 150
    assert sim.simulate(ab, 200, 0).ok
