"""Exceptions of the report renderers (a certificate's bad field is the record's error)."""

from __future__ import annotations

from certify.errors import CertificateFieldError

__all__ = ["CertificateFieldError", "ReportError"]


class ReportError(RuntimeError):
    """A report could not be written (a folder not writable, the PDF compiler failed)."""
