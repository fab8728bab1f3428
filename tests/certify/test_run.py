"""certify run: optimised and given designs, determinism, infeasibility, exit codes."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from certify.bounds.compute import BoundSettings
from certify.cli.commands import main
from certify.pipeline import certify_network
from dynamics import parse_spec_text
from tests.certify.test_check import LINE


@pytest.fixture(scope="module")
def line_spec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "line3.yaml"
    path.write_text(LINE)
    return path


def test_run_writes_a_certificate(
    line_spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", str(line_spec), "-o", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "CERTIFIED" in out
    assert "paper's default" in out
    assert "VALID" in out
    assert "re-verified independently in" in out
    cert = json.loads((tmp_path / "certificate.json").read_text())
    for key in (
        "format",
        "spec",
        "spec_sha256",
        "T",
        "tau",
        "dt",
        "ell",
        "objective",
        "verdict",
        "tool",
        "agents",
        "mu",
    ):
        assert key in cert
    agent = cert["agents"][0]
    for key in (
        "name",
        "x0",
        "v_max",
        "lambda",
        "neighbors",
        "d_max",
        "r",
        "reach",
        "M",
        "L1",
        "L2",
        "M_bold",
        "mu_bold",
        "conditions",
    ):
        assert key in agent
    assert set(agent["conditions"]) == {"dt_interval", "d_max_B1", "d_max_B2"}
    assert all(
        c["slack"] > 0
        for a in cert["agents"]
        for c in a["conditions"].values()
        if c["slack"] is not None
    )
    assert Fraction(cert["dt"]) * cert["ell"] == Fraction(cert["T"])
    assert Fraction(cert["dt"]) < Fraction(cert["tau"])
    assert main(["check", str(tmp_path / "certificate.json")]) == 0


def test_run_without_check(
    line_spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", str(line_spec), "-o", str(tmp_path), "--format", "json", "--no-check"])
    out = capsys.readouterr().out
    assert code == 0
    assert "CERTIFIED" in out
    assert "VALID" not in out


def test_a_run_whose_certificate_does_not_check_exits_1(
    line_spec: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import certify.check as check

    real = check.check_certificate

    def lowered(
        cert: dict[str, object], prover: object = None, spec: object = None
    ) -> check.CheckReport:
        agents = cert["agents"]
        assert isinstance(agents, list)
        agents[0]["M"]["upper"] *= 0.5
        return real(cert)

    monkeypatch.setattr(check, "check_certificate", lowered)
    code = main(["run", str(line_spec), "-o", str(tmp_path), "--format", "json"])
    out = capsys.readouterr().out
    assert code == 1
    assert "CERTIFIED" not in out
    assert "DID NOT CHECK" in out
    assert "INVALID" in out


def test_deterministic(line_spec: Path) -> None:
    net = parse_spec_text(line_spec.read_text())
    first = certify_network(net, BoundSettings()).certificate
    second = certify_network(net, BoundSettings()).certificate
    first.pop("created")
    second.pop("created")
    assert json.dumps(first) == json.dumps(second)


@pytest.mark.parametrize("objective", ["cells", "minmax"])
def test_other_objectives(line_spec: Path, objective: str) -> None:
    net = parse_spec_text(line_spec.read_text())
    run = certify_network(net, BoundSettings(), objective=objective)
    assert run.check.ok
    assert run.certificate["objective"] == objective


def test_rho_gives_planning_capability(line_spec: Path) -> None:
    net = parse_spec_text(line_spec.read_text())
    run = certify_network(net, BoundSettings(), rho=1.0)
    assert run.check.ok
    for lam, a, d in zip(run.point.lam, net.agents, run.point.d_max, strict=True):
        assert lam * a.v_max * run.point.dt >= d


def _design(path: Path, cert: dict[str, object], factor: Fraction) -> Path:
    agents = cert["agents"]  # type: ignore[assignment]
    d = {a["name"]: str(Fraction(a["d_max"]) * factor) for a in agents}  # type: ignore[index]
    path.write_text(json.dumps({"ell": cert["ell"], "d_max": d}))
    return path


def test_design_file_check_mode(
    line_spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", str(line_spec), "-o", str(tmp_path / "opt"), "--format", "json"]) == 0
    cert = json.loads((tmp_path / "opt" / "certificate.json").read_text())
    good = _design(tmp_path / "good.json", cert, Fraction(1, 2))
    capsys.readouterr()
    g = str(tmp_path / "g")
    assert main(["run", str(line_spec), "--design", str(good), "-o", g, "--format", "json"]) == 0
    bad = _design(tmp_path / "bad.json", cert, Fraction(3))
    assert main(["run", str(line_spec), "--design", str(bad), "-o", str(tmp_path / "b")]) == 1
    out = capsys.readouterr().out
    assert "REJECTED" in out
    assert "d_max_B1" in out
    rejected = json.loads((tmp_path / "b" / "certificate.json").read_text())
    assert rejected["verdict"] == "rejected"
    assert rejected["failed"]
    assert main(["check", str(tmp_path / "b" / "certificate.json")]) == 1
    report = (tmp_path / "b" / "report.md").read_text()
    assert "REJECTED" in report
    assert "Failed conditions" in report


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ('{"d_max": {"a": 0.1, "b": 0.1, "c": 0.1}}', "exactly one of dt and ell"),
        ('{"ell": 5, "d_max": {"a": 0.1, "b": 0.1}}', "d_max: agent 'c' has no d_max"),
        ('{"ell": 5, "d_max": {"a": 0.1, "b": 0.1, "c": -1}}', "d_max.c: must be positive"),
        ('{"dt": 0.3, "d_max": {"a": 0.1, "b": 0.1, "c": 0.1}}', "must divide T"),
        (
            '{"ell": 5, "d_max": {"a": 0.1, "b": 0.1, "c": 0.1}, "mu": [{"from": "c", "to": "a", '
            '"value": 1}]}',
            "not an edge",
        ),
        (
            '{"ell": 5, "d_max": {"a": 0.1, "b": 0.1, "c": 0.1}, "lambda": {"a": 2}}',
            "lambda.a: must satisfy",
        ),
        ("{", "malformed JSON"),
    ],
)
def test_bad_design_file(
    line_spec: Path, tmp_path: Path, content: str, fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "design.json"
    path.write_text(content)
    code = main(
        [
            "run",
            str(line_spec),
            "--design",
            str(path),
            "-o",
            str(tmp_path / "o"),
            "--max-boxes",
            "500",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"error: {path}")
    assert fragment in err
    assert len(err.strip().splitlines()) == 1


def test_strong_coupling_needs_a_small_dt() -> None:
    """The dt interval shrinks with the coupling; the search finds the admissible ell."""
    spec = """
name: tight
state: [x]
horizon: {T: 0.5, tau: 0.05}
agents:
  - {name: a, x0: [0], v_max: 0.5, neighbors: [b], f: ["3*(x_b - x)"]}
  - {name: b, x0: [0.1], v_max: 1, neighbors: [], f: ["0"]}
"""
    run = certify_network(parse_spec_text(spec), BoundSettings(max_boxes=500))
    assert run.check.ok
    assert run.point.ell > 10


def test_infeasibility_explanation_names_agent_and_numbers() -> None:
    from certify.design.program import agent_data, explain_infeasible

    net = parse_spec_text(LINE)
    data = agent_data(
        net, [Fraction(5)] * 3, [Fraction(40)] * 3, [Fraction(1)] * 3, [Fraction(1)] * 3
    )
    import numpy as np

    text = explain_infeasible(net, data, np.array([1e-4, 1.0, 1.0]))
    assert "Agent 'a'" in text
    assert "L_1 = 40" in text
    assert "raise v_max" in text


def test_run_usage_errors(line_spec: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(line_spec), "--format", "xml"]) == 2
    assert main(["run", str(line_spec), "--objective", "best"]) == 2
    assert main(["run", str(line_spec), "--rho", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("error: ") == 3


def test_a_time_step_below_t_over_a_billion_is_refused_clearly() -> None:
    # The slow chain profile found a design stage that crashed (numpy geomspace on an ell
    # beyond int64) when (deltat:interval) allowed only an astronomically small dt.
    from certify.design.program import agent_data, design_network
    from certify.errors import NotCertifiableError

    net = parse_spec_text(
        "name: stiff\nstate: [x]\nhorizon: {T: 1, tau: 0.5}\n"
        'agents:\n  - {name: a, x0: [0], v_max: 0.1, neighbors: [], f: ["-x"]}\n'
    )
    data = agent_data(net, [Fraction(1)], [Fraction(0)], [Fraction(10) ** 30], [Fraction(1)])
    with pytest.raises(NotCertifiableError, match="Agent 'a'"):
        design_network(net, data)
