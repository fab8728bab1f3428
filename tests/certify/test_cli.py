"""The certify command: verbs, exit codes, and one-line errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from certify.cli.commands import main
from tests.dynamics.test_spec import BASE


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_show_example(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["show", "example:consensus"], capsys)
    assert code == 0
    assert not err
    for text in ("consensus", "a1", "a6", "T = 0.5", "tau = 0.25", "x_a4"):
        assert text in out


def test_show_large_network_is_truncated(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["show", "example:ring1000"], capsys)
    assert code == 0
    assert "980 more agents" in out


def test_examples_and_demo(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, _ = run(["examples"], capsys)
    assert code == 0
    assert "example:ring1000" in out
    assert "example:platoon3d" in out
    code, out, _ = run(["demo", "-o", str(tmp_path)], capsys)
    assert code == 0
    assert "consensus" in out
    assert "VALID" in out
    for name in ("certificate.json", "report.md", "report.pdf", "figures/graph.png"):
        assert (tmp_path / name).is_file()


def test_no_command_is_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, _ = run([], capsys)
    assert code == 2


@pytest.mark.parametrize(
    "argv", [["bogus"], ["show"], ["show", "a", "b"], ["--nope"], ["show", "--all"]]
)
def test_usage_errors_exit_2_with_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: ")


@pytest.mark.parametrize(
    ("content", "suffix", "fragment"),
    [
        ("name: [", ".yaml", "malformed YAML"),
        ("{", ".json", "malformed JSON"),
        ("a = ", ".toml", "malformed TOML"),
        (json.dumps({**BASE, "horizon": {"T": 1, "tau": 2}}), ".json", "horizon.tau: must satisfy"),
        (json.dumps({**BASE, "agents": []}), ".json", "agents: the network has no agents"),
    ],
)
def test_bad_spec_exit_2_one_line(
    tmp_path: Path,
    content: str,
    suffix: str,
    fragment: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / f"spec{suffix}"
    path.write_text(content)
    code, out, err = run(["show", str(path)], capsys)
    assert code == 2
    assert not out
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"error: {path}: ")
    assert fragment in lines[0]
    assert "Traceback" not in err


def test_debug_shows_traceback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: [")
    code, _, err = run(["--debug", "show", str(path)], capsys)
    assert code == 2
    assert "Traceback" in err
    assert "error: " in err


def test_injection_through_cli_is_not_executed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "pwned"
    spec = json.loads(json.dumps(BASE))
    spec["agents"][0]["f"][0] = f"__import__('os').system('touch {target}')"
    path = tmp_path / "s.json"
    path.write_text(json.dumps(spec))
    code, _, err = run(["show", str(path)], capsys)
    assert code == 2
    assert "agents[0].f[0]" in err
    assert not target.exists()


def test_console_script_and_module_entry_points() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "certify", "show", "example:nope"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: example:nope: there is no built-in example")
    proc = subprocess.run(
        [sys.executable, "-m", "certify", "--help"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0
    assert "demo" in proc.stdout


def test_bounds_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "b.json"
    code, out, _ = run(
        [
            "bounds",
            "example:consensus",
            "--tol",
            "0.05",
            "--max-boxes",
            "2000",
            "--json",
            str(target),
        ],
        capsys,
    )
    assert code == 0
    assert "a6" in out
    data = json.loads(target.read_text())
    assert data["format"] == "certify-bounds/1"
    assert len(data["agents"]) == 6


@pytest.mark.parametrize("argv", [["--tol", "0"], ["--tol", "x"], ["--max-boxes", "0"]])
def test_bounds_bad_options(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["bounds", "example:consensus", *argv], capsys)
    assert code == 2
    assert err.startswith("error: ")


@pytest.mark.parametrize("verb", ["run", "online"])
@pytest.mark.parametrize("value", ["1", "-0.1", "nan", "abc", "inf", "1/0", "2"])
def test_a_margin_outside_the_unit_interval_exits_2_naming_it(
    verb: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run([verb, "example:consensus", "--margin", value, "-o", str(tmp_path)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: ")
    assert "--margin" in lines[0]
    assert repr(value) in lines[0]
    assert not list(tmp_path.iterdir())


def test_bounds_not_certifiable_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\nstate: [x]\nhorizon: {T: 1, tau: 0.5}\nagents:\n"
        "  - {name: a, x0: [0], v_max: 1, neighbors: [b], f: ['1/(x_b - x)']}\n"
        "  - {name: b, x0: [0.01], v_max: 1, f: ['0']}\n"
    )
    code, _, err = run(["bounds", str(path), "--max-boxes", "300", "--steps", "1"], capsys)
    assert code == 1
    assert err.startswith("error: Agent 'a'")
    assert len(err.strip().splitlines()) == 1


def test_a_file_of_the_wrong_kind_is_named_as_such(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "grid5.yaml"
    assert main(["examples", "--write", "consensus", str(spec)]) == 0
    capsys.readouterr()
    assert main(["check", str(spec)]) == 2
    err = capsys.readouterr().err
    assert "is a network spec, not a certificate" in err
    assert len(err.strip().splitlines()) == 1
    cert = tmp_path / "certificate.json"
    cert.write_text(json.dumps({"format": "certify-certificate/1", "agents": []}), "utf-8")
    assert main(["run", str(cert), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "certificate file" in err
    assert "not a network spec" in err
    json_spec = tmp_path / "spec.json"
    json_spec.write_text(json.dumps({"name": "a", "state": ["x"], "agents": []}), "utf-8")
    assert main(["check", str(json_spec)]) == 2
    assert "network spec" in capsys.readouterr().err


def test_examples_write_a_starting_spec_and_keep_existing_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine.yaml"
    assert main(["examples", "--write", "example:formation", str(out)]) == 0
    from dynamics import example_text, load_network

    assert out.read_text("utf-8") == example_text("formation")
    assert load_network(out).name == "formation"
    assert main(["examples", "--write", "formation", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["examples", "--write", "nope", str(tmp_path / "x.yaml")]) == 2
    assert "no example 'nope'" in capsys.readouterr().err


def test_no_stale_demo_certificate_is_in_the_repository() -> None:
    root = Path(__file__).resolve().parents[2]
    tracked = subprocess.run(
        ["git", "ls-files", "certify-demo"], cwd=root, capture_output=True, text=True, check=False
    )
    assert tracked.stdout.strip() == ""


def test_show_prints_the_lambda_the_design_uses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(
        "name: s\nstate: [x]\nhorizon: {T: 1, tau: 0.5}\n"
        "agents:\n  - {name: a, x0: [0], v_max: 1, f: ['-x']}\n"
        "  - {name: b, x0: [1], v_max: 1, f: ['-x'], lambda: 0.3}\n",
        "utf-8",
    )
    code, out, _ = run(["show", str(spec)], capsys)
    assert code == 0
    assert "0.5 (the default)" in out
    rows = [line for line in out.splitlines() if line.startswith("│ a ") or line.startswith("│ b ")]
    assert "0.5" in rows[0]
    assert "0.3" in rows[1]
    assert "-  " not in rows[0]


def test_the_ell_line_shows_the_ell_around_the_chosen_one() -> None:
    from certify.cli.display import ell_line

    by_ell: dict[int, float | None] = {k: None if k < 10 else -30.0 + k / 10 for k in range(1, 41)}
    line = ell_line(by_ell, 25, 40)
    assert "25 (chosen): -27.5" in line
    assert line.startswith("objective by ell: ..., ")
    assert "1: infeasible" not in line
    assert "(40 ell tried, 40 convex solves)" in line
    assert ell_line({3: -1.0, 4: -2.0}, 3, 2) == "objective by ell: 3 (chosen): -1, 4: -2"


def test_the_online_summary_of_one_horizon_has_no_later_average() -> None:
    from certify.cli.horizons import online_summary

    one = online_summary("n", 5, [140.44])
    assert one == "1 horizon(s) of n (5 agents): 140.44 s in total"
    three = online_summary("n", 5, [4.0, 2.0, 3.0])
    assert "first 4.00 s, later 2.50 s on average" in three
