"""The safety margin: designs, certificates and checks whose conditions keep relative slack m."""

from __future__ import annotations

import copy
import json
import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import flint
import pytest

from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.cli.commands import main
from certify.design.conditions import AgentData, DesignPoint, exact_margin, verify_design
from certify.errors import MarginError
from certify.format import certificate_json
from certify.pipeline import Certification, certify_network
from dynamics import load_network, parse_spec_text
from tests.certify.test_check import LINE


@pytest.fixture(scope="module")
def plain() -> Certification:
    return certify_network(parse_spec_text(LINE), BoundSettings())


@pytest.fixture(scope="module")
def with_margin() -> Certification:
    return certify_network(parse_spec_text(LINE), BoundSettings(), margin=0.2)


def _checked(cert: dict[str, Any]) -> list[str]:
    """The checker's failures on ``cert`` as written (JSON text read back)."""
    report = check_certificate(json.loads(certificate_json(cert)))
    return [str(f) for f in report.failures]


def _arb(value: object) -> flint.arb:
    q = Fraction(value)  # type: ignore[arg-type]
    return flint.arb(q.numerator) / q.denominator


def _limits(cert: dict[str, Any], name: str) -> tuple[flint.arb, flint.arb, flint.arb]:
    """dt_max, B1 and B2 of agent ``name`` from the certificate's own numbers (arb balls)."""
    agents = {a["name"]: a for a in cert["agents"]}
    a = agents[name]
    lam, v, dt = _arb(a["lambda"]), _arb(a["v_max"]), _arb(cert["dt"])
    l1, l2 = _arb(a["L1"]["upper"]), _arb(a["L2"]["upper"])
    mb2 = sum(
        ((_arb(agents[j]["M"]["upper"]) + _arb(agents[j]["v_max"])) ** 2 for j in a["neighbors"]),
        flint.arb(0),
    )
    mu = {(e["from"], e["to"]): _arb(e["value"]) for e in cert["mu"]}
    mub2 = sum((mu[(j, name)] ** 2 for j in a["neighbors"]), flint.arb(0))
    mb, mub = mb2.sqrt(), mub2.sqrt()
    rate = l1 * mb + l2 * lam * v
    dt_max = (1 - lam) * v / rate if rate > 0 else flint.arb("inf")
    b1 = 2 * (1 - lam) * v * dt / (1 + (l1 * mub + l2) * dt)
    b2 = (2 * (1 - lam) * v * dt - 2 * rate * dt * dt) / (1 + l1 * mub * dt)
    return dt_max, b1, b2


def test_a_design_with_margin_keeps_it_in_every_condition(with_margin: Certification) -> None:
    run = with_margin
    cert = run.certificate
    assert run.check.ok
    assert run.check.margin == Fraction(1, 5)
    assert cert["margin"] == "0.2"
    assert cert["verdict"] == "certified"
    assert _checked(cert) == []
    keep = flint.arb(4) / 5
    dt = _arb(cert["dt"])
    for a in cert["agents"]:
        dt_max, b1, b2 = _limits(cert, a["name"])
        d = _arb(a["d_max"])
        # arb comparisons are True only when proven: these are rigorous.
        assert dt <= keep * dt_max or not dt_max.is_finite()
        assert d <= keep * b1, a["name"]
        assert d <= keep * b2, a["name"]
    # The optimum is tight: some agent's d_max is within 1e-4 of (1 - m) min(B1, B2).
    tightest = min(
        float((1 - _arb(a["d_max"]) / min(_limits(cert, a["name"])[1:], key=float)).mid())
        for a in cert["agents"]
    )
    assert 0.2 <= tightest < 0.2001


def test_a_margin_makes_the_cells_finer(plain: Certification, with_margin: Certification) -> None:
    states = with_margin.certificate["product_log10_states"]
    assert states > plain.certificate["product_log10_states"]
    if with_margin.point.ell == plain.point.ell:
        # At one dt the conditions are homogeneous in d: the margin scales the optimum.
        for d, d0 in zip(with_margin.point.d_max, plain.point.d_max, strict=True):
            assert math.isclose(float(d), 0.8 * float(d0), rel_tol=1e-4)


def test_margin_zero_leaves_the_certificate_unchanged(plain: Certification) -> None:
    net = parse_spec_text(LINE)
    zero = certify_network(net, BoundSettings(), margin=Fraction(0)).certificate
    first = copy.deepcopy(plain.certificate)
    for cert in (first, zero):
        cert.pop("created")
    assert certificate_json(first) == certificate_json(zero)
    assert "margin" not in zero
    assert plain.check.margin == 0


def test_a_margin_with_optimised_lambda_keeps_the_time_step_condition() -> None:
    run = certify_network(parse_spec_text(LINE), BoundSettings(), rho=1.0, margin=Fraction(1, 4))
    cert = run.certificate
    assert run.check.ok
    assert cert["margin"] == "0.25"
    assert _checked(cert) == []
    dt, keep = _arb(cert["dt"]), flint.arb(3) / 4
    for a in cert["agents"]:
        dt_max = _limits(cert, a["name"])[0]
        assert dt <= keep * dt_max or not dt_max.is_finite()


def test_a_raised_margin_is_caught_by_the_checker(
    plain: Certification, with_margin: Certification
) -> None:
    # The design is the same; only the recorded margin claims more.
    for source, raised in ((with_margin, "0.3"), (with_margin, "0.2001"), (plain, "0.05")):
        cert = copy.deepcopy(source.certificate)
        cert["margin"] = raised
        failures = _checked(cert)
        assert failures
        assert all("safety margin" in f for f in failures), failures
        assert any("d_max_B" in f and f"m = {float(raised):g}" in f for f in failures), failures


@pytest.mark.parametrize("recorded", ["1", "-0.1", "3/2", 1.5])
def test_a_margin_outside_the_unit_interval_is_refused(
    with_margin: Certification, recorded: object
) -> None:
    cert = copy.deepcopy(with_margin.certificate)
    cert["margin"] = recorded
    failures = _checked(cert)
    assert any(f.startswith("FAILED margin:") and "[0, 1)" in f for f in failures), failures


def test_a_smaller_or_missing_margin_claims_less_and_still_checks(
    with_margin: Certification,
) -> None:
    for change in ("0.1", "1/5", 0.2, None):
        cert = copy.deepcopy(with_margin.certificate)
        if change is None:
            del cert["margin"]
        else:
            cert["margin"] = change
        assert _checked(cert) == [], change


def _single(L2: Fraction) -> list[AgentData]:
    one = Fraction(1)
    return [AgentData("a", one, Fraction(1, 2), one, Fraction(0), L2, (), one)]


def test_verify_design_decides_the_margin_exactly_at_its_boundary() -> None:
    # No neighbours and L_1 = 0: B1, B2 and dt_max are rational.
    data = _single(Fraction(1, 10))
    T, ell = Fraction(1), 4
    dt = T / ell
    b1 = 2 * Fraction(1, 2) * dt / (1 + Fraction(1, 10) * dt)
    b2 = 2 * Fraction(1, 2) * dt - 2 * Fraction(1, 10) * Fraction(1, 2) * dt * dt
    b = min(b1, b2)
    m = Fraction(1, 5)
    tiny = Fraction(1, 10**30)

    def holds(d: Fraction, margin: Fraction) -> dict[str, bool]:
        point = DesignPoint.from_diameters(ell, T, [d], [Fraction(1, 2)], data)
        check = verify_design(point, data, margin=margin)
        assert check.margin == margin
        return {c.name: c.holds for c in check.conditions}

    def d_holds(d: Fraction, margin: Fraction) -> bool:
        found = holds(d, margin)
        return found["d_max_B1"] and found["d_max_B2"]

    assert d_holds((1 - m) * b, m)  # equality is allowed with a margin
    assert not d_holds((1 - m) * b * (1 + tiny), m)
    assert not d_holds(b, Fraction(0))  # and strict without one
    assert d_holds(b * (1 - tiny), Fraction(0))
    # (deltat:interval): dt_max = (1 - lam) v / (L2 lam v) = 10 and dt = 1/4 = (1 - 39/40) 10.
    assert holds(b / 2, Fraction(39, 40))["dt_interval"]
    assert not holds(b / 2, Fraction(39, 40) + tiny)["dt_interval"]
    with pytest.raises(MarginError, match="margin"):
        holds(b / 2, Fraction(1))


@pytest.mark.parametrize(
    ("margin", "expected"),
    [
        (0.05, Fraction(1, 20)),
        (1e-5, Fraction(1, 10**5)),
        (Fraction(1, 3), Fraction(1, 3)),
        (0, Fraction(0)),
    ],
)
def test_exact_margin_reads_the_decimal_a_float_spells(
    margin: Fraction | float, expected: Fraction
) -> None:
    assert exact_margin(margin) == expected


@pytest.mark.parametrize("margin", [1, 1.0, -0.1, math.nan, math.inf, True, "0.1", None])
def test_the_python_api_refuses_a_margin_outside_the_unit_interval(margin: object) -> None:
    net = load_network("example:consensus")
    with pytest.raises(MarginError, match="margin") as info:
        certify_network(net, margin=margin)  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError)


def test_cli_run_with_margin_writes_checks_and_reports_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "line.yaml"
    spec.write_text(LINE)
    out = tmp_path / "run"
    assert main(["run", str(spec), "-o", str(out), "--format", "json", "--margin", "0.05"]) == 0
    printed = capsys.readouterr().out
    assert "safety margin m = 0.05" in printed
    assert "VALID" in printed
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["margin"] == "0.05"
    assert main(["check", str(out / "certificate.json")]) == 0


def test_cli_given_design_without_the_margin_is_rejected(
    plain: Certification, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The optimal design without a margin is nearly tight: it cannot keep 10%.
    spec = tmp_path / "line.yaml"
    spec.write_text(LINE)
    cert = plain.certificate
    design = tmp_path / "design.json"
    d = {a["name"]: str(Fraction(a["d_max"])) for a in cert["agents"]}
    design.write_text(json.dumps({"ell": cert["ell"], "d_max": d}))
    out = tmp_path / "given"
    argv = ["run", str(spec), "--design", str(design), "--margin", "0.1", "-o", str(out)]
    assert main([*argv, "--format", "json"]) == 1
    capsys.readouterr()
    rejected = json.loads((out / "certificate.json").read_text())
    assert rejected["verdict"] == "rejected"
    assert rejected["margin"] == "0.1"
    assert rejected["failed"]
    assert all(f["slack"] is not None and f["slack"] < 0 for f in rejected["failed"])
    # The same design without the margin is certified.
    assert (
        main(["run", str(spec), "--design", str(design), "-o", str(out), "--format", "json"]) == 0
    )
