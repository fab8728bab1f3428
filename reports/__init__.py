"""Human-readable renderings of networks and certificates for engineers and reviewers.

``write_reports`` turns a certificate (and nothing else) into ``report.md`` with PNG
figures and ``report.pdf`` compiled with typst. It is imported on first use: its figures
need matplotlib, which costs more to load (half a second) than a small network takes to
certify, and a command that writes no report should not pay for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from certify.certificate.record import CertificateRecord, read_certificate
from reports.errors import CertificateFieldError, ReportError
from reports.network_summary import format_number, network_summary

if TYPE_CHECKING:
    from reports.write import REPORT_FORMATS, write_reports

__all__ = [
    "REPORT_FORMATS",
    "CertificateFieldError",
    "CertificateRecord",
    "ReportError",
    "format_number",
    "network_summary",
    "read_certificate",
    "write_reports",
]


def __getattr__(name: str) -> Any:
    if name in ("REPORT_FORMATS", "write_reports"):
        from reports import write

        return getattr(write, name)
    raise AttributeError(f"module 'reports' has no attribute {name!r}")
