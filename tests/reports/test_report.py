"""Markdown and PDF reports: content, figures, large networks, rejected runs, the CLI."""

from __future__ import annotations

import copy
import json
import re
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pypdf
import pytest
from matplotlib import image as mpimg

from certify.bounds.compute import BoundSettings
from certify.cli.commands import main
from certify.pipeline import certify_network
from dynamics import parse_spec_text
from reports import CertificateFieldError, read_certificate, write_reports
from reports.document import Document, Table
from reports.markdown import render_markdown
from reports.typst_pdf import compile_pdf, render_typst
from tests.certify.test_check import LINE


@pytest.fixture(scope="module")
def certified() -> dict[str, Any]:
    return certify_network(parse_spec_text(LINE), BoundSettings()).certificate


@pytest.fixture(scope="module")
def rejected(certified: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("bad")
    d = {a["name"]: str(Fraction(a["d_max"]) * 3) for a in certified["agents"]}
    design = folder / "design.json"
    design.write_text(json.dumps({"ell": certified["ell"], "d_max": d}))
    run = certify_network(parse_spec_text(LINE), BoundSettings(), design_file=design)
    assert run.certificate["verdict"] == "rejected"
    return run.certificate


@pytest.fixture(scope="module")
def report_dir(certified: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("report")
    write_reports(certified, folder, agents=["c"])
    return folder


def _pdf_text(path: Path) -> tuple[str, int]:
    reader = pypdf.PdfReader(path)
    text = "\n".join(page.extract_text() for page in reader.pages)
    return " ".join(text.split()), len(reader.pages)


def test_files_written(report_dir: Path, certified: dict[str, Any]) -> None:
    for name in ("report.md", "report.pdf", "agents.csv"):
        assert (report_dir / name).stat().st_size > 0
    rows = (report_dir / "agents.csv").read_text().splitlines()
    names = [a["name"] for a in certified["agents"]]
    assert rows[0].startswith("agent,")
    assert [r.split(",")[0] for r in rows[1:]] == names
    assert pypdf.PdfReader(report_dir / "report.pdf").pages
    assert not [p for p in report_dir.iterdir() if p.name.startswith(".")]


def test_pdf_has_every_agent_and_the_dt_of_the_markdown(
    report_dir: Path, certified: dict[str, Any]
) -> None:
    md = (report_dir / "report.md").read_text()
    text, _ = _pdf_text(report_dir / "report.pdf")
    for agent in certified["agents"]:
        assert agent["name"] in text
    m = re.search(r"Δt = T/ℓ = ([^ ]+(?: ≈ [0-9.]+)?) with ℓ = (\d+)", md)
    assert m is not None
    printed = m.group(1).split("≈")[-1].strip()
    assert printed in text
    assert Fraction(printed) == pytest.approx(Fraction(certified["dt"]), rel=1e-5)
    assert "CERTIFIED" in text


def test_markdown_links_and_tables(report_dir: Path) -> None:
    md = (report_dir / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) >= 4
    for link in links:
        assert not link.startswith("/")
        assert (report_dir / link).is_file()
    assert re.search(r"^\|.*\|$", md, re.M)
    assert re.search(r"^\|(:?---:?\|)+$", md, re.M)
    assert "$$" in md  # displayed formulas


def test_images_are_not_trivial(report_dir: Path) -> None:
    pngs = sorted((report_dir / "figures").glob("*.png"))
    assert {p.stem for p in pngs} >= {"graph", "reach_sets", "slacks", "objective_by_ell"}
    for p in pngs:
        assert p.stat().st_size > 10_000
        pixels = mpimg.imread(p)
        assert pixels.shape[0] > 200
        assert pixels.shape[1] > 200
        assert float(np.std(pixels[..., :3])) > 0.02


def test_proof_data_for_named_agent(report_dir: Path) -> None:
    md = (report_dir / "report.md").read_text()
    assert "Agent c (named by the user)" in md
    assert "(the agent with the smallest relative slack)" in md
    assert "\\tag{5.5}" in md


def test_rejected_report_names_failing_conditions(rejected: dict[str, Any], tmp_path: Path) -> None:
    write_reports(rejected, tmp_path)
    md = (tmp_path / "report.md").read_text()
    text, _ = _pdf_text(tmp_path / "report.pdf")
    assert "REJECTED" in md
    assert "REJECTED" in text
    assert "Failed conditions" in md
    for f in rejected["failed"]:
        assert f["agent"] in text
    assert "FAILS" in md
    assert "(eq. 5.6, the cell-diameter interval)" in text


def _large(certified: dict[str, Any], n: int) -> dict[str, Any]:
    """A certificate-shaped document with n agents (reports read; they do not check)."""
    template = certified["agents"][1]
    cert = copy.deepcopy({k: v for k, v in certified.items() if k != "agents"})
    names = [f"r{k:04d}" for k in range(n)]
    rng = np.random.default_rng(1)
    agents = []
    for k, name in enumerate(names):
        a = copy.deepcopy(template)
        a["name"] = name
        angle = 2 * np.pi * k / n
        a["x0"] = [float(20 * np.cos(angle)), float(20 * np.sin(angle))]
        a["neighbors"] = [names[k - 1], names[(k + 1) % n]]
        a["d_max"] = float(template["d_max"] * (1 + 0.01 * rng.random()))
        a["M"]["gap"] = float(0.01 * rng.random())
        agents.append(a)
    cert["agents"] = agents
    cert["mu"] = [
        {"from": j, "to": a["name"], "value": str(Fraction(1))}
        for a in agents
        for j in a["neighbors"]
    ]
    return cert


def test_large_network_report_stays_short(certified: dict[str, Any], tmp_path: Path) -> None:
    cert = _large(certified, 1000)
    write_reports(cert, tmp_path)
    text, pages = _pdf_text(tmp_path / "report.pdf")
    assert pages <= 30
    assert "min / median / max" in text
    rows = (tmp_path / "agents.csv").read_text().splitlines()
    assert len(rows) == 1001
    md = (tmp_path / "report.md").read_text()
    assert "agents.csv" in md


def test_certificate_errors_name_the_field(certified: dict[str, Any]) -> None:
    broken = copy.deepcopy(certified)
    del broken["agents"][1]["M"]["upper"]
    with pytest.raises(CertificateFieldError, match=r"agents\[1\]\.M\.upper"):
        read_certificate(broken, "c.json")
    broken = copy.deepcopy(certified)
    broken["dt"] = "one sixth"
    with pytest.raises(CertificateFieldError, match=r"c\.json: field dt"):
        read_certificate(broken, "c.json")
    with pytest.raises(CertificateFieldError, match="format"):
        read_certificate({"format": "other"}, "c.json")


def test_text_from_the_certificate_cannot_inject_markup(tmp_path: Path) -> None:
    evil = 'x #import "a.typ" $ ] [ * _ \\ // <b> | `code`'
    doc = Document(evil)
    doc.paragraph(evil)
    doc.add(Table.of(["name", "value"], [[evil, "1"]], "lr"))
    md = render_markdown(doc)
    assert "| x \\#import" in md  # the pipe inside the cell is escaped
    assert md.count("\\|") >= 1
    compile_pdf(render_typst(doc), tmp_path, tmp_path / "evil.pdf")
    text, _ = _pdf_text(tmp_path / "evil.pdf")
    assert '#import "a.typ"' in text


def test_cli_run_and_report_agree(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "line.yaml"
    spec.write_text(LINE)
    assert main(["run", str(spec), "-o", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    assert "report.pdf" in out
    first = (tmp_path / "run" / "report.md").read_text()
    cert = tmp_path / "run" / "certificate.json"
    assert main(["report", str(cert), "-o", str(tmp_path / "again"), "--format", "md"]) == 0
    assert (tmp_path / "again" / "report.md").read_text() == first
    assert not (tmp_path / "again" / "report.pdf").exists()


def test_cli_report_errors(
    certified: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "certificate.json"
    broken = copy.deepcopy(certified)
    del broken["agents"][0]["d_max"]
    path.write_text(json.dumps(broken))
    assert main(["report", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "agents[0].d_max" in err
    assert str(path) in err
    assert not (tmp_path / "out" / "report.md").exists()
    path.write_text(json.dumps(certified))
    assert main(["report", str(path), "--agent", "nobody", "-o", str(tmp_path / "o2")]) == 2
    assert "'nobody'" in capsys.readouterr().err
    assert main(["report", str(path), "--format", "docx"]) == 2
    assert "docx" in capsys.readouterr().err
    path.write_text("{not json")
    assert main(["report", str(path)]) == 2
    assert "malformed JSON" in capsys.readouterr().err


@pytest.fixture(scope="module")
def with_margin() -> dict[str, Any]:
    return certify_network(parse_spec_text(LINE), BoundSettings(), margin=0.2).certificate


def _csv(path: Path) -> list[dict[str, str]]:
    import csv

    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_a_report_states_the_margin_and_the_relative_slack_of_each_condition(
    with_margin: dict[str, Any], tmp_path: Path
) -> None:
    write_reports(with_margin, tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert "| safety margin | m = 0.2: every condition holds with relative slack at least m" in md
    assert "with relative slack at least the safety margin m = 0.2" in md
    assert "margin Δt | margin $d_{\\max}$ |" in md
    rows = [line.strip("|").split("|") for line in md.splitlines() if line.startswith("| a |")]
    design = next(cells for cells in rows if len(cells) == 11)  # the design table's row
    dt_margin, d_margin = (Fraction(cell.strip()) for cell in design[-2:])
    assert d_margin >= Fraction(1, 5)  # rounded down, so still at least m
    assert dt_margin >= Fraction(1, 5)
    assert "BELOW" not in md
    text, _ = _pdf_text(tmp_path / "report.pdf")
    assert "safety margin" in text
    assert "margin Δt" in text
    table = _csv(tmp_path / "agents.csv")
    assert all(float(row["margin_d_max"]) >= 0.2 for row in table)
    assert all(row["margin_dt"] == "" or float(row["margin_dt"]) >= 0.2 for row in table)


def test_a_report_without_margin_still_shows_the_relative_slacks(report_dir: Path) -> None:
    md = (report_dir / "report.md").read_text()
    assert "safety margin" not in md
    assert "margin Δt" in md
    table = _csv(report_dir / "agents.csv")
    assert all(0 < float(row["margin_d_max"]) < 1e-4 for row in table)


def test_a_report_flags_a_condition_below_the_margin(
    certified: dict[str, Any], with_margin: dict[str, Any], tmp_path: Path
) -> None:
    # Reports render what a certificate states (the checker would refuse this one).
    claimed = copy.deepcopy(certified)
    claimed["margin"] = "0.1"
    write_reports(claimed, tmp_path / "claimed", ["md"])
    assert "BELOW m (" in (tmp_path / "claimed" / "report.md").read_text()
    large = _large(with_margin, 45)
    write_reports(large, tmp_path / "large", ["md"])
    md = (tmp_path / "large" / "report.md").read_text()
    assert "min / median / max" in md
    assert "| safety margin | m = 0.2" in md


_LATEX_LABEL = re.compile(r"\([a-z]+(?::[a-z0-9]+)+\)")


def test_reports_name_the_papers_equations_by_number_not_by_label(
    report_dir: Path, rejected: dict[str, Any], tmp_path: Path
) -> None:
    write_reports(rejected, tmp_path)
    for text in (
        (report_dir / "report.md").read_text("utf-8"),
        (tmp_path / "report.md").read_text("utf-8"),
    ):
        assert not _LATEX_LABEL.findall(text)
        assert "Theorem 5.1" in text
    assert "eq. 5.6, the cell-diameter interval" in (tmp_path / "report.md").read_text("utf-8")


def test_plain_references_rewrite_every_known_label() -> None:
    from certify.paper import REFERENCES, plain_references

    for label, (number, _) in REFERENCES.items():
        assert plain_references(f"x ({label}) y").startswith(f"x (eq. {number}, ")
    assert plain_references("(discretizations:for:planning)") == "(Theorem 5.1)"
    assert plain_references("f(x:y) (unknown:label)") == "f(x:y) (unknown:label)"


def test_the_pdf_shows_equation_numbers_not_labels(report_dir: Path) -> None:
    text, _ = _pdf_text(report_dir / "report.pdf")
    assert not _LATEX_LABEL.findall(text)
    assert "(5.5)" in text


def test_the_report_and_the_run_say_what_limits_the_design(
    certified: dict[str, Any], report_dir: Path
) -> None:
    from reports.limits import design_limits, limits_line

    view = read_certificate(certified)
    lim = design_limits(view)
    assert lim is not None
    cells = {a.name: view.log10_cells(a) for a in view.agents}
    assert lim.agent == max(cells, key=lambda k: cells[k])
    assert lim.condition
    assert lim.relative_slack is not None
    assert lim.relative_slack >= 0
    assert any("--steps" in o for o in lim.options)
    assert lim.dominant.startswith(("the coupling dominates", "the agent's own dynamics"))
    line = limits_line(view)
    assert line.startswith(f"limits the design: agent {lim.agent} ")
    md = (report_dir / "report.md").read_text("utf-8")
    assert "## What limits the design" in md
    assert f"Agent {lim.agent} has the most cells" in md


def test_a_bound_stopped_by_its_budget_suggests_more_boxes_not_a_tighter_tol(
    certified: dict[str, Any],
) -> None:
    from reports.limits import design_limits

    lim = design_limits(read_certificate(certified))
    assert lim is not None
    cert = copy.deepcopy(certified)
    agent = next(a for a in cert["agents"] if a["name"] == lim.agent)
    agent["L1"].update(gap=1.9, stopped="budget")
    options = design_limits(read_certificate(cert)).options  # type: ignore[union-attr]
    assert any("--max-boxes" in o and "190%" in o for o in options)
    assert not any("--tol" in o for o in options)
    agent["L1"].update(gap=0.05, stopped="tol")
    options = design_limits(read_certificate(cert)).options  # type: ignore[union-attr]
    assert any("--tol" in o for o in options)


def test_a_rejected_report_has_no_limits_section(rejected: dict[str, Any], tmp_path: Path) -> None:
    from reports.limits import design_limits

    assert design_limits(read_certificate(rejected)) is None
    write_reports(rejected, tmp_path)
    assert "What limits the design" not in (tmp_path / "report.md").read_text("utf-8")


@pytest.mark.parametrize(
    ("log10_ratio", "spelled"), [(2.0, "100 times as many"), (310.0, "10^{310} times as many")]
)
def test_the_default_design_ratio_is_spelled_whatever_its_size(
    log10_ratio: float, spelled: str
) -> None:
    """A thousand agents that all differ put the paper's default design 10^310 times above
    the optimised one, beyond binary64: it is written as a power of 10."""
    from reports.document import Math, Text
    from reports.sections.summary import as_many

    parts = as_many(log10_ratio)
    text = "".join(
        p.latex if isinstance(p, Math) else p.text for p in parts if isinstance(p, Math | Text)
    )
    assert spelled in text
