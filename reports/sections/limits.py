"""What limits the design: the agent, the binding condition, the dominant term, options."""

from __future__ import annotations

from certify.certificate.record import CertificateRecord
from reports.document import Document
from reports.limits import ENUMERABLE, design_limits
from reports.sections.common import paragraph, power10, with_code


def limits(doc: Document, view: CertificateRecord) -> None:
    """A short section naming what holds the cells' size down and what would coarsen them."""
    lim = design_limits(view)
    if lim is None:
        return
    doc.heading(1, "What limits the design")
    slack = (
        ""
        if lim.relative_slack is None
        else f" (its relative slack is {lim.relative_slack:.2g}: the design sits on it)"
    )
    listing = (
        "few enough to list (certify abstraction with its option explicit)"
        if lim.enumerable
        else f"too many to list (more than {ENUMERABLE:,}): use it through its post operator, "
        "as certify plan does"
    )
    paragraph(
        doc,
        f"Agent {lim.agent} has the most cells, about ",
        power10(lim.log10_cells, 2),
        " (the product system has about ",
        power10(lim.log10_total, 3),
        " states); its transition system has about ",
        power10(lim.log10_configurations, 2),
        f" cell configurations, {listing}. Its cells are held by {lim.condition}{slack}; "
        f"{lim.dominant}. To coarsen the design:",
    )
    doc.bullets([with_code(option) for option in lim.options])
