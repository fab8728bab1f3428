"""Transition systems from a certificate: post sets, the feedback law, closed-loop runs."""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from certify.abstraction.feedback import feedback_law
from certify.abstraction.simulate import simulate
from certify.abstraction.transition_system import Abstraction
from certify.bounds.compute import BoundSettings
from certify.cli.commands import main
from certify.pipeline import certify_network
from dynamics import load_network, parse_spec_text
from tests.certify.test_check import LINE


@pytest.fixture(scope="module")
def consensus() -> dict[str, Any]:
    return certify_network(load_network("example:consensus"), BoundSettings()).certificate


@pytest.fixture(scope="module")
def line() -> dict[str, Any]:
    return certify_network(parse_spec_text(LINE), BoundSettings()).certificate


def _chi_end(ab: Abstraction, i: int, config: tuple[Any, ...]) -> np.ndarray:
    refs = [np.array([float(v) for v in ab.reference(j, c)])
            for j, c in zip(ab.configuration_agents(i), config, strict=True)]  # fmt: skip
    y = np.concatenate(refs[1:])[None, :] if len(refs) > 1 else np.zeros((1, 0))
    sol = solve_ivp(
        lambda _t, z: ab.flows.evaluate_agent(i, z[None, :], y)[0],
        (0, float(ab.dt)), refs[0], method="DOP853", rtol=1e-12, atol=1e-14,
    )  # fmt: skip
    out: np.ndarray = sol.y[:, -1]
    return out


def test_post_against_brute_force(consensus: dict[str, Any]) -> None:
    ab = Abstraction.from_certificate(consensus)
    rng = np.random.default_rng(3)
    start = ab.initial_state()
    for i in range(len(ab.network.agents)):
        blocks = ab.configuration_agents(i)
        config = tuple(start[j] for j in blocks)
        post = set(ab.post(i, config))
        chi = _chi_end(ab, i, config)
        lo, hi = ab.reference_enclosure(i, [config])
        assert np.all(lo[0] <= chi)
        assert np.all(chi <= hi[0])
        w = float(np.linalg.norm(hi[0] - lo[0]) / 2)
        r = float(ab.r[i])
        dec = ab.cells[i]
        # Sound: every returned cell meets the ball B(chi(dt); r_i).
        for cell in post:
            blo, bhi = dec.box(cell)
            near = np.clip(chi, [float(v) for v in blo], [float(v) for v in bhi])
            assert np.linalg.norm(near - chi) < r
        # Complete up to the enclosure width: cells of points of B(chi; r - 2w) whose cube
        # lies inside R_i([0,T-dt]) are all returned.
        for _ in range(400):
            u = rng.normal(size=2)
            p = chi + u / np.linalg.norm(u) * (r - 2 * w) * 0.999 * rng.random()
            cell = dec.locate([Fraction(float(v)) for v in p])
            blo, bhi = dec.box(cell)
            corners = [
                np.array([float(c if b_ else a) for a, c, b_ in zip(blo, bhi, bits, strict=True)])
                for bits in np.ndindex(2, 2)
            ]
            center = np.array([float(v) for v in dec.center])
            if all(np.linalg.norm(c - center) < float(dec.inner) for c in corners):
                assert cell in post


def test_feedback_law_reaches_the_target(consensus: dict[str, Any]) -> None:
    ab = Abstraction.from_certificate(consensus)
    start = ab.initial_state()
    i = 1
    config = tuple(start[j] for j in ab.configuration_agents(i))
    # A point of the own cell away from its reference point.
    x0 = [float(v) + 0.3 * float(ab.cells[i].h) for v in ab.reference(i, config[0])]
    lo, hi = ab.reference_enclosure(i, [config])
    target = (lo[0] + hi[0]) / 2 + np.array([0.0, 0.9 * float(ab.r[i])])
    law = feedback_law(ab, i, config, x0, target)
    y = law.neighbour_references  # neighbours held at their reference points
    v_max = float(ab.network.agents[i].v_max)
    speeds = []

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        v = law(t, x, y)
        speeds.append(float(np.linalg.norm(v)))
        return ab.flows.evaluate_agent(i, x[None, :], y[None, :])[0] + v

    sol = solve_ivp(rhs, (0, law.dt), x0, method="DOP853", rtol=1e-11, atol=1e-13)
    assert np.linalg.norm(sol.y[:, -1] - target) < 1e-8
    assert max(speeds) < v_max
    with pytest.raises(ValueError, match="guaranteed ball"):
        feedback_law(ab, i, config, x0, target + 0.2)
    with pytest.raises(ValueError, match="not in the cell"):
        feedback_law(ab, i, config, [x0[0] + 0.5 * float(ab.cells[i].h), x0[1]], target)


def test_product_operator_and_explicit_systems(line: dict[str, Any]) -> None:
    ab = Abstraction.from_certificate(line)
    q0 = ab.initial_state()
    sets = ab.reachable([q0], 1)
    assert sets[0] == {q0}
    posts = [set(ab.post(i, tuple(q0[j] for j in ab.configuration_agents(i)))) for i in range(3)]
    assert sets[1] == {(a, b, c) for a in posts[0] for b in posts[1] for c in posts[2]}
    ts = ab.explicit_transitions("a")
    assert len(ts) == len([c for c in ab.cells[0].cells() if c.layer == 0]) * len(
        ab.cells[1].cells()
    )
    config = tuple(q0[j] for j in ab.configuration_agents(0))
    assert set(ts[config]) == posts[0]
    with pytest.raises(ValueError, match="configurations"):
        ab.explicit_transitions("b", limit=10)


def test_closed_loop_has_no_violation(consensus: dict[str, Any]) -> None:
    result = simulate(Abstraction.from_certificate(consensus), 10_000, seed=7)
    assert result.ok, result.violations[:3]
    assert result.adversarial > 4000
    assert 0.5 < result.worst_ratio < 1
    assert result.max_target_error < 1e-9
    assert result.min_reach_margin > 0


def test_tampered_diameters_are_exposed(consensus: dict[str, Any]) -> None:
    cert = copy.deepcopy(consensus)
    for a in cert["agents"]:
        a["d_max"] *= 3
    result = simulate(Abstraction.from_certificate(cert), 300, seed=1)
    assert not result.ok
    assert any(v.kind == "|v| >= v_max" for v in result.violations)
    assert result.worst_ratio > 1


@pytest.mark.parametrize("name", ["kuramoto_grid", "formation", "platoon3d"])
def test_examples_closed_loop(name: str) -> None:
    cert = certify_network(load_network(f"example:{name}"), BoundSettings()).certificate
    result = simulate(Abstraction.from_certificate(cert), 1000, seed=2)
    assert result.ok, result.violations[:3]


def test_cli_simulate_and_export(
    line: dict[str, Any], consensus: dict[str, Any], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    good = tmp_path / "good.json"
    good.write_text(json.dumps(consensus))
    assert main(["simulate", str(good), "--transitions", "200", "--seed", "4"]) == 0
    assert "NO VIOLATION" in capsys.readouterr().out
    bad = copy.deepcopy(consensus)
    for a in bad["agents"]:
        a["d_max"] *= 3
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(bad))
    assert main(["simulate", str(tampered), "--transitions", "100", "--seed", "5"]) == 1
    out = capsys.readouterr().out
    assert "VIOLATION" in out
    assert "--seed 5" in out
    assert main(["simulate", str(tmp_path / "missing.json")]) == 2
    assert "cannot read" in capsys.readouterr().err
    small = tmp_path / "line.json"
    small.write_text(json.dumps(line))
    target = tmp_path / "abstraction.json"
    assert main(["abstraction", str(small), "-o", str(target), "--explicit"]) == 0
    data = json.loads(target.read_text())
    assert data["format"] == "certify-abstraction/1"
    first = data["agents"][0]
    assert first["cells"]
    assert first["transitions"]
    cell = first["cells"][0]
    assert {"key", "lo", "hi", "reference", "inside_T_minus_dt"} <= set(cell)
    compact = tmp_path / "compact.json"
    assert main(["abstraction", str(good), "-o", str(compact)]) == 0
    assert "cells" not in json.loads(compact.read_text())["agents"][0]


def test_cli_online(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "online"
    assert main(["online", "example:consensus", "--horizons", "2", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "horizon 2: certified" in text
    summary = json.loads((out / "summary.json").read_text())
    assert [h["horizon"] for h in summary["horizons"]] == [1, 2]
    first = json.loads((out / "horizon-001" / "certificate.json").read_text())
    second = json.loads((out / "horizon-002" / "certificate.json").read_text())
    assert first["spec"]["agents"][0]["x0"] != second["spec"]["agents"][0]["x0"]
    assert main(["check", str(out / "horizon-002" / "certificate.json")]) == 0
