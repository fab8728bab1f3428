"""Exceptions of the report renderers."""

from __future__ import annotations

__all__ = ["CertificateFieldError", "ReportError"]


class ReportError(RuntimeError):
    """A report could not be written (a folder not writable, the PDF compiler failed)."""


class CertificateFieldError(ValueError):
    """A certificate given to the report lacks a field or holds a value of the wrong kind.

    Parameters
    ----------
    source
        The certificate file (or ``"certificate"`` for an in-memory one).
    field
        The JSON path of the offending field, e.g. ``agents[3].M.upper``.
    message
        A full sentence saying what is wrong.
    """

    def __init__(self, source: str, field: str, message: str) -> None:
        self.source = source
        self.field = field
        super().__init__(f"{source}: field {field}: {message}")
