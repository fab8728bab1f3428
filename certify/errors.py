"""Exceptions of the certification pipeline, and the command-line exit codes."""

from __future__ import annotations

from enum import IntEnum

from dynamics import SpecError

__all__ = [
    "CertificateFieldError",
    "ClusterLostError",
    "ExitCode",
    "MarginError",
    "NotCertifiableError",
    "PlanError",
    "TaskError",
    "UsageError",
]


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


class MarginError(ValueError):
    """A safety margin outside [0, 1), or not a finite number; the message names ``margin``."""


class NotCertifiableError(RuntimeError):
    """The network cannot be certified as asked; the message says why and what would help."""


class CertificateFieldError(ValueError):
    """A certificate read as a record lacks a field or holds a value of the wrong kind.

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


class ClusterLostError(RuntimeError):
    """The Dask cluster a command ran on went away before the work was done."""


class TaskError(SpecError):
    """A task file cannot be read or does not fit its network (bad input, exit code 2).

    Parameters are those of :class:`dynamics.SpecError`: the file (or ``example:NAME``), the
    path of the offending field (``goals.a1.radius``), and a full sentence.
    """


class PlanError(RuntimeError):
    """A plan cannot start or go on (an unreachable goal, a certificate that fails its check).

    The message names the agent (and horizon and step) and says why.
    """
