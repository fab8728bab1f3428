"""Human-readable renderings of networks and certificates for engineers and reviewers.

``write_reports`` turns a certificate (and nothing else) into ``report.md`` with PNG
figures and ``report.pdf`` compiled with typst.
"""

from certify.certificate.record import CertificateRecord, read_certificate
from reports.errors import CertificateFieldError, ReportError
from reports.network_summary import format_number, network_summary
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
