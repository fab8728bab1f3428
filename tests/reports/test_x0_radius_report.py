"""Reports of certificates with uncertain initial states say what they cover."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pytest

from certify.bounds.compute import BoundSettings
from certify.cli.commands import main
from certify.pipeline import certify_network
from dynamics import load_network, parse_spec_text
from reports import read_certificate, write_reports
from tests.certify.test_check import LINE
from tests.certify.test_x0_radius import CHEAP, SPEC
from tests.reports.test_report import _pdf_text

COVERS = "for every initial state within x0_radius of X_0"


@pytest.fixture(scope="module")
def cert() -> dict[str, Any]:
    return certify_network(load_network(SPEC), CHEAP).certificate


def test_record_reads_the_radii(cert: dict[str, Any]) -> None:
    view = read_certificate(cert)
    assert view.uncertain_start
    assert [str(a.x0_radius) for a in view.agents] == ["1/20", "1/5", "0"]


def test_report_says_what_the_certificate_covers(cert: dict[str, Any], tmp_path: Path) -> None:
    write_reports(cert, tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert COVERS in md.replace("\\_", "_")
    assert "| agent | x0 | x0 radius |" in md
    assert "| a1 | (0, 0) | 0.05 |" in md
    assert "| a2 | (1, 0) | 0.2 |" in md
    assert "| a3 | (0, 1) | 0 |" in md
    assert "growth balls from B(x0, x0\\_radius + ε)" in md
    text, _ = _pdf_text(tmp_path / "report.pdf")
    assert "x0 radius" in text
    assert "within x0_radius of X_0" in text
    with (tmp_path / "agents.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["x0_radius"] for r in rows] == ["0.05", "0.2", "0"]


def test_point_starts_are_reported_as_before(tmp_path: Path) -> None:
    cert = certify_network(parse_spec_text(LINE), BoundSettings(tol=0.05)).certificate
    assert not read_certificate(cert).uncertain_start
    write_reports(cert, tmp_path, ["md"])
    md = (tmp_path / "report.md").read_text()
    assert "x0_radius" not in md.replace("\\_", "_")
    assert "x0 radius" not in md
    assert "from the stated initial states" in md
    assert "x0_radius" not in (tmp_path / "agents.csv").read_text()


def test_show_lists_the_radii(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", str(SPEC)]) == 0
    out = capsys.readouterr().out
    assert "x0_radius" in out
    assert "0.05" in out
    assert main(["show", "example:consensus"]) == 0
    assert "x0_radius" not in capsys.readouterr().out
