"""Write a certificate's reports into a folder: Markdown, PDF, figures and the agents CSV.

Everything is first written to a temporary folder beside the target and then moved into
place, so a failure (a compiler error, a full disk) leaves no half-written report.
"""

from __future__ import annotations

import csv
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from certify.certificate.record import CertificateRecord, read_certificate
from reports.content import ReportFigures, agent_rows, build_document
from reports.document import Document
from reports.errors import CertificateFieldError, ReportError
from reports.figures import (
    bound_gaps_figure,
    graph_figure,
    objective_figure,
    reach_figure,
    slack_figure,
)
from reports.markdown import render_markdown
from reports.typst_pdf import compile_pdf, render_typst

__all__ = ["REPORT_FORMATS", "write_reports"]

#: The report formats ``write_reports`` accepts.
REPORT_FORMATS = ("md", "pdf")

_FIGURES = "figures"


def _draw(view: CertificateRecord, folder: Path, agents: Sequence[str]) -> ReportFigures:
    (folder / _FIGURES).mkdir()

    def rel(p: Path | None) -> str | None:
        return None if p is None else f"{_FIGURES}/{p.name}"

    fig_dir = folder / _FIGURES
    return ReportFigures(
        graph=rel(graph_figure(view, fig_dir / "graph.png")),
        reach=rel(reach_figure(view, fig_dir / "reach_sets.png", agents)),
        slacks=rel(slack_figure(view, fig_dir / "slacks.png")),
        objective=rel(objective_figure(view, fig_dir / "objective_by_ell.png")),
        gaps=rel(bound_gaps_figure(view, fig_dir / "bound_gaps.png")),
        csv="agents.csv",
    )


def _write_csv(view: CertificateRecord, path: Path) -> None:
    header, rows = agent_rows(view)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)


def write_reports(
    cert: Mapping[str, Any],
    out_dir: str | Path,
    formats: Sequence[str] = REPORT_FORMATS,
    agents: Sequence[str] = (),
    source: str = "certificate",
) -> list[Path]:
    """Render ``cert`` into ``out_dir`` as ``report.md`` and/or ``report.pdf``.

    Figures go to ``out_dir/figures`` (PNG, linked from the Markdown and embedded in the
    PDF) and the full per-agent table to ``out_dir/agents.csv``.

    Parameters
    ----------
    cert
        The certificate (as loaded from ``certificate.json``); nothing else is read.
    out_dir
        The target folder (created if missing).
    formats
        Any of ``"md"`` and ``"pdf"``.
    agents
        Names of agents to detail in the proof data, besides the tightest one.
    source
        The certificate's file name, for error messages.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    CertificateFieldError
        When the certificate lacks a field the report needs, or names an unknown agent.
    ReportError
        When the folder cannot be written or the PDF does not compile.
    """
    unknown = [f for f in formats if f not in REPORT_FORMATS]
    if unknown:
        raise ValueError(f"Unknown report format {unknown[0]!r}; available: md, pdf.")
    view = read_certificate(cert, source)
    names = {a.name for a in view.agents}
    for name in agents:
        if name not in names:
            raise CertificateFieldError(
                source, "agents", f"there is no agent {name!r} (--agent) in the certificate."
            )
    target = Path(out_dir)
    try:
        target.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".report-", dir=target))
    except OSError as exc:
        raise ReportError(f"Cannot write the report into {target}: {exc.strerror}.") from None
    try:
        figs = _draw(view, staging, agents)
        _write_csv(view, staging / "agents.csv")
        doc: Document = build_document(view, figs, agents)
        if "md" in formats:
            (staging / "report.md").write_text(render_markdown(doc), "utf-8")
        if "pdf" in formats:
            verdict = "CERTIFIED" if view.certified else "REJECTED"
            compile_pdf(render_typst(doc, verdict), staging, staging / "report.pdf")
        written = []
        final_figs = target / _FIGURES
        if final_figs.exists():
            shutil.rmtree(final_figs)
        for item in sorted(staging.iterdir()):
            dest = target / item.name
            item.replace(dest)
            written.append(dest)
        return written
    except OSError as exc:
        raise ReportError(f"Cannot write the report into {target}: {exc}.") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
