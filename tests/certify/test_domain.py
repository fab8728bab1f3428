"""f is enclosed as written, on its natural domain, by the bounds and by the checker."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.cli.commands import main
from certify.format import certificate_json
from certify.pipeline import certify_network
from dynamics import Agent, parse_spec_text

SQRT2D = """
name: sqrt2d
state: [x, y]
horizon: {T: 0.1, tau: 0.05}
agents:
  - {name: a, x0: [0, 2], v_max: 0.1, neighbors: [b], f: ["sqrt(x**2 - 1)", "-y + x_b"]}
  - {name: b, x0: [0, 0], v_max: 0.1, neighbors: [], f: ["-x", "-y"]}
"""


def _two_agents(f: str, x0: str, x0_b: str = "1") -> str:
    return (
        "name: dom\nstate: [x]\nhorizon: {T: 0.1, tau: 0.05}\nagents:\n"
        f'  - {{name: a, x0: [{x0}], v_max: 0.1, neighbors: [b], f: ["{f}"]}}\n'
        f'  - {{name: b, x0: [{x0_b}], v_max: 0.1, neighbors: [], f: ["-x"]}}\n'
    )


def _run(text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    spec = tmp_path / "spec.yaml"
    spec.write_text(text)
    code = main(["run", str(spec), "-o", str(tmp_path / "out"), "--format", "json"])
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("f", "x0", "x0_b", "expected"),
    [
        ("sqrt(x**2 - 1)", "0", "1", "sqrt(x**2 - 1) needs x**2 - 1 >= 0, which fails at"),
        ("x**(3/2)", "0", "1", "x**(3/2) needs x >= 0, which fails at x = -"),
        ("x/x + log(x) - log(x)", "0", "1", "needs x != 0, which fails at the initial state"),
        ("log(x)", "0", "1", "log(x) needs x > 0, which fails at the initial state (x = 0)"),
        ("sqrt(x) + 1", "0", "1", "sqrt(x) needs x >= 0, which fails at x = -"),
        ("-tan(x)", "1.5707963", "1", "tan(x) needs cos(x) != 0, but cos(x) takes both signs"),
        ("1/x_b", "1", "0", "1/x_b needs x_b != 0, which fails at the initial state (x_b = 0)"),
        ("sqrt(x) + x_b", "-5", "1", "sqrt(x) needs x >= 0, which fails at the initial state"),
        ("-x**sqrt(2)", "0", "1", "x**sqrt(2) needs x > 0, which fails at the initial state"),
    ],
)
def test_undefined_f_is_refused_naming_operation_and_point(
    f: str,
    x0: str,
    x0_b: str,
    expected: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, err = _run(_two_agents(f, x0, x0_b), tmp_path, capsys)
    assert code == 1
    assert err.startswith("error: Agent 'a': f is not defined on its reach set: "), err
    assert expected in err, err
    assert "Traceback" not in err
    assert err.count("\n") == 1
    assert not (tmp_path / "out" / "certificate.json").exists()


def test_the_2d_example_of_an_undefined_square_root(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = _run(SQRT2D, tmp_path, capsys)
    assert code == 1
    assert "sqrt(x**2 - 1) needs x**2 - 1 >= 0, which fails at the initial state (x = 0)" in err


def test_a_singularity_reached_later_gets_the_same_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (
        "name: later\nstate: [x]\nhorizon: {T: 1, tau: 0.25}\nagents:\n"
        '  - {name: a, x0: [0.3], v_max: 0.5, neighbors: [], f: ["log(x)"]}\n'
    )
    code, err = _run(text, tmp_path, capsys)
    assert code == 1
    assert "f is not defined on its reach set: log(x) needs x > 0, which fails at x = -" in err
    assert "shorten the horizon T or lower v_max" in err


@pytest.mark.parametrize(
    "f", ["-x**sqrt(2)/10", "-x**(4*atan(1))/10", "abs(log(x)) - x", "abs(sqrt(x) - 2) - x"]
)
def test_legal_expressions_certify_and_check(f: str) -> None:
    network = parse_spec_text(_two_agents(f, "2"))
    run = certify_network(network, BoundSettings(tol=0.01))
    assert run.check.ok
    report = check_certificate(json.loads(certificate_json(run.certificate)))
    assert report.ok, [str(x) for x in report.failures]


def test_a_certificate_for_an_undefined_f_does_not_check(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A certificate written without the domain conditions (as by hand) is rejected."""
    network = parse_spec_text(SQRT2D)
    with monkeypatch.context() as patch:
        patch.setattr(Agent, "domain", property(lambda self: ()))
        run = certify_network(network, BoundSettings(tol=0.01))
        assert run.check.ok
        forged = json.loads(certificate_json(run.certificate))
    report = check_certificate(forged)
    assert not report.ok
    text = " ".join(str(f) for f in report.failures)
    assert "sqrt(x**2 - 1) needs x**2 - 1 >= 0" in text, text


def test_a_certificate_keeps_the_conditions_simplification_hid() -> None:
    """x/x is written 1 with its condition, and the checker verifies that condition."""
    network = parse_spec_text(_two_agents("x/x - x + log(x) - log(x)", "2"))
    run = certify_network(network, BoundSettings(tol=0.01))
    assert run.check.ok
    cert: dict[str, Any] = json.loads(certificate_json(run.certificate))
    agent = cert["spec"]["agents"][0]
    assert agent["f"] == ["-x + 1"]
    assert sorted(agent["domain"]) == ["x != 0", "x > 0"]
    assert check_certificate(cert).ok
