"""The report's content, composed once from a certificate and rendered as Markdown and PDF.

Sections (one module each in :mod:`reports.sections`): verdict and summary, failures
(rejected certificates) or what limits the design, the theorem, per-agent tables, proof
data for the tightest agent (and any named agent), the cycle condition, what the
certificate certifies and what it does not claim.
Figures are referenced by file name; see :mod:`reports.figures`.
"""

from __future__ import annotations

from collections.abc import Sequence

from certify.certificate.record import CertificateRecord
from reports.document import Document
from reports.sections.agents import agent_tables
from reports.sections.common import FULL_TABLE_LIMIT, ReportFigures, agent_rows, paragraph
from reports.sections.cycles import claimed, cycles, not_claimed
from reports.sections.limits import limits
from reports.sections.proof import proof
from reports.sections.summary import failures, summary
from reports.sections.theorem import theorem

__all__ = [
    "FULL_TABLE_LIMIT",
    "ReportFigures",
    "agent_rows",
    "build_document",
]


def build_document(
    view: CertificateRecord, figs: ReportFigures, agents: Sequence[str] = ()
) -> Document:
    """The whole report for ``view``; ``agents`` adds proof data for those agents."""
    doc = Document(f"Certificate report: {view.name}")
    summary(doc, view, figs)
    if not view.certified:
        failures(doc, view)
    else:
        limits(doc, view)
    theorem(doc)
    agent_tables(doc, view, figs)
    doc.heading(1, "Proof data")
    paragraph(
        doc,
        "Each inequality of the theorem instantiated with the certificate's numbers, so that "
        "it can be followed by hand.",
    )
    from reports.figures import spotlight_agents

    for k, a in enumerate(spotlight_agents(view, agents)):
        proof(doc, view, a, tightest=k == 0)
    cycles(doc, view)
    claimed(doc, view)
    not_claimed(doc, view)
    return doc
