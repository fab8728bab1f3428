"""Exceptions of the certification pipeline, and the command-line exit codes."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["ExitCode", "NotCertifiableError", "UsageError"]


class ExitCode(IntEnum):
    """Exit codes of every ``certify`` command (a public contract)."""

    #: Success: the command did what was asked (a check passed, a network certified).
    OK = 0
    #: The network is not certifiable, or a check failed.
    NOT_CERTIFIED = 1
    #: Bad input or usage: unreadable or invalid files, unknown options.
    BAD_INPUT = 2


class UsageError(ValueError):
    """The command line itself is wrong (unknown option, missing argument)."""


class NotCertifiableError(RuntimeError):
    """The network cannot be certified as asked; the message says why and what would help."""
