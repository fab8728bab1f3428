"""The independent checker: re-verify a certificate from its embedded spec and stored numbers.

This package is the trusted core. It shares no code with the producer (reach sets, bounds,
design): it imports only the model (``dynamics``, to read the embedded spec), SymPy (to
differentiate f_i), NumPy (arrays of balls) and python-flint (arb ball arithmetic);
decisions are made in exact rational arithmetic wherever no transcendental function is
involved. Each distinct f_i is compiled once to a straight-line arb program
(:mod:`certify.check.arb_program`), and the boxes of all agents that share it are enclosed
in batches (:mod:`certify.check.covers`).

The producer may call :func:`prove_covers`, :func:`proven_claim`, :func:`repaired_tree`,
:func:`attained_phi` and :func:`proven_lower` before it writes a certificate, so that it
states only numbers this checker reproduces; the checker itself never calls the producer.
"""

from __future__ import annotations

import time
from typing import Any

import flint

from certify.check.covers import (
    CoverOutcome,
    CoverTask,
    prove_covers,
    proven_claim,
    repaired_tree,
    root_box,
)
from certify.check.errors import CertificateError
from certify.check.quantities import AgentPrograms
from certify.check.reading import FORMAT, load_certificate
from certify.check.report import CheckReport, Failure
from certify.check.sections import CoverProver, check_sections
from certify.check.witness import attained_phi, proven_lower

__all__ = [
    "FORMAT",
    "AgentPrograms",
    "CertificateError",
    "CheckReport",
    "CoverOutcome",
    "CoverProver",
    "CoverTask",
    "Failure",
    "attained_phi",
    "check_certificate",
    "load_certificate",
    "prove_covers",
    "proven_claim",
    "proven_lower",
    "repaired_tree",
    "root_box",
]


def check_certificate(cert: dict[str, Any], prover: CoverProver | None = None) -> CheckReport:
    """Re-verify ``cert``; the report lists every failed condition and the time taken.

    ``prover(network, tasks)`` proves the covers instead of this process (it must return
    what :func:`prove_covers` returns for them: the caller runs the same function elsewhere).
    """
    start = time.perf_counter()
    saved = flint.ctx.prec
    flint.ctx.prec = 96  # above binary64, so stated floats are compared sharply
    try:
        report = check_sections(cert, prover)
    finally:
        flint.ctx.prec = saved
    report.seconds = time.perf_counter() - start
    return report
