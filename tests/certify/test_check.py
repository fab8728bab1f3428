"""The independent checker: accepts honest certificates, rejects every tampering."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from certify.bounds.compute import BoundSettings
from certify.check import CertificateError, check_certificate
from certify.cli.commands import main
from certify.format import certificate_json, spec_sha256
from certify.pipeline import certify_network
from dynamics import example_names, load_network, parse_spec_text

LINE = """
name: line3
state: [x]
horizon: {T: 0.5, tau: 0.2}
agents:
  - {name: a, x0: [0], v_max: 1, neighbors: [b], f: ["0.5*(x_b - x)"]}
  - {name: b, x0: [1], v_max: 0.5, neighbors: [a, c], f: ["0.2*(x_a - x) + 0.3*sin(x_c - x)"]}
  - {name: c, x0: [2], v_max: 1, neighbors: [], f: ["-0.1*x"]}
"""


@pytest.fixture(scope="module")
def consensus_cert() -> dict[str, Any]:
    run = certify_network(load_network("example:consensus"), BoundSettings(tol=0.01))
    assert run.check.ok
    return run.certificate


@pytest.fixture(scope="module")
def line_cert() -> dict[str, Any]:
    run = certify_network(parse_spec_text(LINE), BoundSettings(tol=0.01))
    assert run.check.ok
    return run.certificate


def test_accepts_untampered(consensus_cert: dict[str, Any], line_cert: dict[str, Any]) -> None:
    for cert in (consensus_cert, line_cert):
        report = check_certificate(json.loads(json.dumps(cert)))
        assert report.ok, [str(f) for f in report.failures]
        assert report.boxes > 0


def _agent(cert: dict[str, Any], name: str) -> dict[str, Any]:
    return next(a for a in cert["agents"] if a["name"] == name)


def _rehash(cert: dict[str, Any]) -> None:
    cert["spec_sha256"] = spec_sha256(cert["spec"])


def _remove_neighbour(c: dict[str, Any]) -> None:
    spec_b = c["spec"]["agents"][1]
    spec_b["neighbors"] = ["a"]
    spec_b["f"] = ["(x_a - x)/5"]
    _rehash(c)


def _frac(value: object, factor: Fraction) -> str:
    return str(Fraction(value) * factor)  # type: ignore[arg-type]


TAMPERINGS: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    (
        "d_max raised",
        lambda c: _agent(c, "a").__setitem__("d_max", _agent(c, "a")["d_max"] * 3),
        "d_max",
    ),
    (
        "L1 upper lowered",
        lambda c: _agent(c, "b")["L1"].__setitem__("upper", _agent(c, "b")["L1"]["upper"] * 0.9),
        "L1",
    ),
    (
        "M upper lowered",
        lambda c: _agent(c, "b")["M"].__setitem__("upper", _agent(c, "b")["M"]["upper"] * 0.98),
        "M",
    ),
    ("x0 moved", lambda c: _agent(c, "c").__setitem__("x0", ["2.1"]), "x0"),
    (
        "x0 moved in spec",
        lambda c: c["spec"]["agents"][2].__setitem__("x0", ["2.1"]),
        "spec_sha256",
    ),
    (
        "mu lowered on a cycle",
        lambda c: c["mu"][0].__setitem__("value", _frac(c["mu"][0]["value"], Fraction(9, 10))),
        "diameters:restrictions",
    ),
    ("dt changed", lambda c: c.__setitem__("dt", "1/7"), "T = ell dt"),
    ("margin raised, design kept", lambda c: c.__setitem__("margin", "0.01"), "safety margin"),
    ("margin of 1", lambda c: c.__setitem__("margin", "1"), "margin"),
    ("ell changed", lambda c: c.__setitem__("ell", c["ell"] + 1), "T = ell dt"),
    (
        "reach radius shrunk",
        lambda c: _agent(c, "a")["reach"]["R"].__setitem__(
            "radius", _frac(_agent(c, "a")["reach"]["R"]["radius"], Fraction(9, 10))
        ),
        "reach",
    ),
    ("neighbour removed from spec", _remove_neighbour, "neighbors"),
    (
        "step rate lowered",
        lambda c: _agent(c, "a")["reach_steps"][0].__setitem__(
            "rate", _frac(_agent(c, "a")["reach_steps"][0]["rate"], Fraction(99, 100))
        ),
        "reach",
    ),
    ("cover marked pruned", lambda c: _agent(c, "b")["M"]["cover"].__setitem__("tree", "P"), "M"),
    (
        "a box removed from a cover",
        lambda c: _agent(c, "b")["M"]["cover"].__setitem__(
            "tree", _agent(c, "b")["M"]["cover"]["tree"][:-1]
        ),
        "M upper",
    ),
    (
        "a leaf of a cover marked pruned",
        lambda c: _agent(c, "b")["L2"]["cover"].__setitem__(
            "tree", _agent(c, "b")["L2"]["cover"]["tree"].replace("L", "P", 1)
        ),
        "L2 upper",
    ),
    (
        "a reach step's cover over smaller balls",
        lambda c: _agent(c, "a")["reach_steps"][0]["cover"].__setitem__(
            "domain_radii",
            [
                _frac(r, Fraction(1, 2))
                for r in _agent(c, "a")["reach_steps"][0]["cover"]["domain_radii"]
            ],
        ),
        "reach step 0",
    ),
    (
        "L1 witness moved out of the set",
        lambda c: _agent(c, "b")["L1"].__setitem__(
            "witness", [w + 10.0 for w in _agent(c, "b")["L1"]["witness"]]
        ),
        "L1",
    ),
    (
        "M lower raised above what its witness attains",
        lambda c: _agent(c, "b")["M"].__setitem__("lower", _agent(c, "b")["M"]["upper"]),
        "M",
    ),
    (
        "slack inflated",
        lambda c: _agent(c, "a")["conditions"]["d_max_B1"].__setitem__("slack", 1.0),
        "d_max_B1",
    ),
    ("lambda changed", lambda c: _agent(c, "a").__setitem__("lambda", "0.9"), ""),
    (
        "a condition's bound doubled",
        lambda c: _agent(c, "b")["conditions"]["d_max_B2"].__setitem__(
            "bound", 2 * _agent(c, "b")["conditions"]["d_max_B2"]["bound"]
        ),
        "d_max_B2",
    ),
    (
        "holds set to false",
        lambda c: _agent(c, "b")["conditions"]["dt_interval"].__setitem__("holds", False),
        "dt_interval",
    ),
    (
        "M_bold halved",
        lambda c: _agent(c, "b").__setitem__("M_bold", _agent(c, "b")["M_bold"] / 2),
        "M_bold",
    ),
    (
        "mu_bold halved",
        lambda c: _agent(c, "b").__setitem__("mu_bold", _agent(c, "b")["mu_bold"] / 2),
        "mu_bold",
    ),
    ("a gap changed", lambda c: _agent(c, "b")["M"].__setitem__("gap", 0.0), "gap"),
    (
        "the inflated set's centre moved",
        lambda c: _agent(c, "a")["reach"]["inflated"].__setitem__("center", [5]),
        "reach inflated",
    ),
    ("verdict forged", lambda c: c.__setitem__("verdict", "rejected"), "verdict"),
    (
        "state count lowered",
        lambda c: c.__setitem__("product_log10_states", c["product_log10_states"] - 1),
        "product_log10_states",
    ),
    (
        "a failure listed",
        lambda c: c.__setitem__("failed", [{"agent": "a", "condition": "d_max_B1", "slack": -1}]),
        "failed",
    ),
    ("r changed", lambda c: _agent(c, "a").__setitem__("r", "1/1000"), "r"),
    ("dt changed", lambda c: c.__setitem__("dt", _frac(c["dt"], Fraction(1, 2))), "dt"),
    ("ell changed", lambda c: c.__setitem__("ell", c["ell"] + 1), "ell"),
    (
        "epsilon raised",
        lambda c: c["reach_construction"].__setitem__("epsilon", "1/10"),
        "reach",
    ),
    (
        "R's centre moved",
        lambda c: _agent(c, "b")["reach"]["R"].__setitem__("center", ["3/2"]),
        "reach",
    ),
    (
        "inflated radius shrunk",
        lambda c: _agent(c, "a")["reach"]["inflated"].__setitem__(
            "radius", _frac(_agent(c, "a")["reach"]["inflated"]["radius"], Fraction(1, 2))
        ),
        "inflated",
    ),
    ("neighbours edited", lambda c: _agent(c, "b").__setitem__("neighbors", ["a"]), ""),
    ("v_max edited", lambda c: _agent(c, "c").__setitem__("v_max", "1/2"), ""),
    (
        "mu value lowered",
        lambda c: c["mu"][0].__setitem__("value", _frac(c["mu"][0]["value"], Fraction(1, 2))),
        "",
    ),
    (
        "a claim called informative",
        lambda c: c.__setitem__("informative", [*c["informative"], "M_bold"]),
        "informative",
    ),
]


@pytest.mark.parametrize(
    ("change", "condition"), [t[1:] for t in TAMPERINGS], ids=[t[0] for t in TAMPERINGS]
)
def test_rejects_tampered(
    line_cert: dict[str, Any], change: Callable[[dict[str, Any]], None], condition: str
) -> None:
    cert = copy.deepcopy(line_cert)
    change(cert)
    try:
        report = check_certificate(json.loads(json.dumps(cert)))
    except CertificateError as exc:  # refused as malformed, naming the field
        assert condition in str(exc), str(exc)  # noqa: PT017
        return
    assert not report.ok
    assert any(condition in f.condition or condition in f.detail for f in report.failures), [
        str(f) for f in report.failures
    ]


def test_check_cli_exit_codes(
    line_cert: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps(line_cert))
    assert main(["check", str(good)]) == 0
    assert "VALID" in capsys.readouterr().out
    bad = copy.deepcopy(line_cert)
    _agent(bad, "a")["d_max"] *= 3
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    assert "FAILED agent a: d_max_B1" in out
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    assert main(["check", str(broken)]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    other = tmp_path / "other.json"
    other.write_text('{"format": "something else"}')
    assert main(["check", str(other)]) == 2
    assert main(["check", str(tmp_path / "missing.json")]) == 2


def test_checker_imports_no_solver_and_no_producer() -> None:
    # The checker package imports nothing of the rest of certify (certify/__init__ brings
    # only the error classes), and no solver. Its batch arithmetic is the interval library
    # ival (a dependency it trusts, as it trusts python-flint), never the producer's
    # interval programs or searches.
    code = (
        "import sys, certify.check;"
        "bad = [m for m in sys.modules if m.split('.')[0] in"
        " ('cvxpy', 'casadi', 'clarabel', 'scipy')"
        " or (m.startswith('certify.') and not m.startswith('certify.check')"
        " and m != 'certify.errors')];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("name", example_names())
def test_every_example_is_certified_and_checks(name: str) -> None:
    run = certify_network(load_network(f"example:{name}"))
    assert run.check.ok
    report = check_certificate(json.loads(certificate_json(run.certificate)))
    assert report.ok, [str(f) for f in report.failures][:5]
