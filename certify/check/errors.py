"""Errors of the checker."""

from __future__ import annotations

__all__ = ["CertificateError"]


class CertificateError(ValueError):
    """The certificate file cannot be read or is not a certificate (exit code 2)."""
