"""Certification of networks of interacting agents (Boskos and Dimarogonas, online abstractions).

Pipeline stages: reach sets, rigorous bounds M(i), L_1(i), L_2(i), the design of the coarsest
admissible discretization, the certificate and its independent checker, and the ``certify``
command line.
"""

from certify.errors import ExitCode, NotCertifiableError, UsageError

__all__ = ["ExitCode", "NotCertifiableError", "UsageError"]
