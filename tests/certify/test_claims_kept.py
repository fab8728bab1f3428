"""Honest certificates check, whatever design the user gives; bad input is one error line.

Regressions of certificates the tool wrote that failed their own check (a user's design
with differing exact d_max), of a large safety margin refused although a design exists,
and of input that ended in a traceback or a misleading message.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from certify.bounds.compute import BoundSettings, compute_bounds
from certify.certificate.writer import build_certificate
from certify.check import check_certificate
from certify.cli.commands import main
from certify.design import load_design, verify_design
from certify.pipeline import _design_data, certify_network
from dynamics import load_network, parse_spec_text

GENERATORS = """
name: gens
state: [x]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: g1, x0: [0], v_max: 1, neighbors: [g2], f: ["0.3*(x_g2 - x)"]}
  - {name: g2, x0: [1], v_max: 1, neighbors: [g1, g3], f: ["0.2*(x_g1 - x) + 0.1*(x_g3 - x)"]}
  - {name: g3, x0: [2], v_max: 3/4, neighbors: [g2], f: ["0.3*sin(x_g2 - x)"]}
"""


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_a_design_with_differing_exact_d_max_checks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "gens.yaml"
    spec.write_text(GENERATORS)
    design = tmp_path / "design.yaml"
    design.write_text("ell: 4\nd_max: {g1: 0.0001, g2: 0.00013, g3: 1/7000}\n")
    code, out, err = _run(
        ["run", str(spec), "--design", str(design), "-o", str(tmp_path / "o"), "--format", "json"],
        capsys,
    )
    assert code == 0, out + err
    assert "VALID" in out
    cert = json.loads((tmp_path / "o" / "certificate.json").read_text())
    # d_max is stated exactly as designed (0.0001 is 1/10000, which no binary64 spells).
    assert [a["d_max"] for a in cert["agents"]] == ["0.0001", "0.00013", "1/7000"]


@pytest.fixture(scope="module")
def generators() -> tuple[Any, Any, Any]:
    network = parse_spec_text(GENERATORS)
    bounds = compute_bounds(network, BoundSettings(tol=0.05))
    return network, bounds, _design_data(network, bounds)


@settings(max_examples=25)
@given(
    ell=st.integers(3, 12),
    scales=st.lists(st.fractions(Fraction(1, 100), Fraction(3, 2)), min_size=3, max_size=3),
    mu_given=st.booleans(),
)
def test_every_users_design_certificate_checks(
    generators: tuple[Any, Any, Any],
    tmp_path_factory: pytest.TempPathFactory,
    ell: int,
    scales: list[Fraction],
    mu_given: bool,
) -> None:
    """Random exact designs: certified ones check VALID; rejected ones say so, and agree."""
    network, bounds, data = generators
    dt = network.T / ell
    d = {a.name: s * dt / 2 for a, s in zip(network.agents, scales, strict=True)}
    lines = [f"ell: {ell}", "d_max: {" + ", ".join(f"{k}: {v}" for k, v in d.items()) + "}"]
    if mu_given:  # a user's ratio, not the default d_max(j) / d_max(i): slightly larger
        lines.append(f"mu: [{{from: g1, to: g2, value: {d['g1'] / d['g2'] * Fraction(11, 10)}}}]")
    path = tmp_path_factory.mktemp("design") / "design.yaml"
    path.write_text("\n".join(lines) + "\n")
    point = load_design(path, network, data)
    check = verify_design(point, data, network.tau)
    cert = build_certificate(network, bounds, data, point, check, "given")
    report = check_certificate(json.loads(json.dumps(cert)))
    if check.ok:
        assert report.ok, [str(f) for f in report.failures]
    else:
        assert not report.ok
        failed = {(f["agent"], f["condition"]) for f in cert["failed"]}
        found = {(f.agent, f.condition) for f in report.failures if f.agent}
        assert failed <= found | {("", "edges"), ("", "dt < tau")}
        assert not any(f.condition == "failed" for f in report.failures)
        assert any(f.condition == "verdict" for f in report.failures)


def test_a_large_margin_finds_the_design_that_exists(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = certify_network(
        load_network("example:consensus"), BoundSettings(tol=0.05), margin=Fraction(995, 1000)
    )
    assert run.check.ok
    # dt <= (1 - m) dt_max: a fine time step (about 240 with one reach step, fewer with the
    # smaller sets of the steps the tool chooses).
    assert run.point.ell >= 200
    assert check_certificate(json.loads(json.dumps(run.certificate))).ok


@pytest.mark.parametrize(
    ("entry", "said"),
    [
        ("v_max: 1e400", "agents[0].v_max: 1e400 is too large"),
        ("v_max: 1", "agents[0].x0[0]: 1e-400 has no exact spelling"),
    ],
)
def test_huge_and_tiny_numbers_are_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], entry: str, said: str
) -> None:
    x0 = "1e-400" if "1e400" not in entry else "0"
    spec = tmp_path / "big.yaml"
    spec.write_text(
        "name: big\nstate: [x]\nhorizon: {T: 0.5, tau: 0.25}\nagents:\n"
        f"  - {{name: a, x0: [{x0}], {entry}, neighbors: [], f: ['-x']}}\n"
    )
    code, _, err = _run(["run", str(spec), "-o", str(tmp_path / "o")], capsys)
    assert code == 2
    assert err.startswith("error: "), err
    assert err.count("\n") == 1, err
    assert said in err
    assert not (tmp_path / "o").exists()


def test_numerical_warnings_stay_off_stderr(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "far.yaml"
    spec.write_text(
        "name: far\nstate: [x]\nhorizon: {T: 0.5, tau: 0.25}\nagents:\n"
        "  - {name: a, x0: [1e200], v_max: 1, neighbors: [], f: ['-x']}\n"
    )
    code, _, err = _run(["run", str(spec), "-o", str(tmp_path / "o")], capsys)
    assert code == 1
    assert err.startswith("error: "), err
    assert err.count("\n") == 1, err


def test_a_range_broken_at_its_midpoint_names_the_parameter(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "mid.yaml"
    spec.write_text(
        "name: mid\nstate: [x]\nhorizon: {T: 0.5, tau: 0.25}\nparameters: {k: [0, 2]}\n"
        "coupling: {pair: ['0.1*(x_j - x)'], self: ['-x'], domain: ['k - 1 != 0']}\n"
        "agents:\n  - {name: a, x0: [1], v_max: 1, neighbors: []}\n"
    )
    code, _, err = _run(["run", str(spec), "-o", str(tmp_path / "o")], capsys)
    assert code == 1
    assert "k = 1" in err, err
    assert "certificate spec" not in err, err


def test_too_many_local_workers_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _run(["bounds", "example:consensus", "--workers", "100000"], capsys)
    assert code == 2
    assert "--workers 100000" in err
    assert "--scheduler" in err
