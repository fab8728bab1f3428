"""The independent checker: re-verify a certificate from its embedded spec and stored numbers.

This package is the trusted core. It shares no code with the producer (reach sets, bounds,
design): it imports only the model (``dynamics``, to read the embedded spec), SymPy (to
differentiate f_i), NumPy, python-flint (arb ball arithmetic: witnesses, constants,
conditions) and ival (interval arithmetic on arrays: the leaves of covers, in batches);
decisions are made in exact rational arithmetic wherever no transcendental function is
involved. Each distinct f_i is compiled once to a straight-line program
(:mod:`certify.check.arb_program`), and the boxes of all agents that share it are enclosed
in batches (:mod:`certify.check.covers`, :mod:`certify.check.interval_batch`).

The producer may call :func:`prove_covers`, :func:`proven_claim`, :func:`repaired_tree`,
:func:`attained_phi` and :func:`proven_lower` before it writes a certificate, so that it
states only numbers this checker reproduces; the checker itself never calls the producer.
"""

from __future__ import annotations

import time
from typing import Any

import flint

from certify.check.binding import spec_differs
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
from certify.check.sections import CoverProver, check_sections, spec_hash
from certify.check.structure import parse_certificate_text, validate_structure
from certify.check.witness import attained_phi, proven_lower
from dynamics import Network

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
    "parse_certificate_text",
    "prove_covers",
    "proven_claim",
    "proven_lower",
    "repaired_tree",
    "root_box",
    "spec_hash",
    "validate_structure",
]


def check_certificate(
    cert: dict[str, Any],
    prover: CoverProver | None = None,
    spec: Network | None = None,
    spec_file: str = "",
    source: str = "certificate",
) -> CheckReport:
    """Re-verify ``cert``; the report lists every failed condition and the time taken.

    ``prover(network, tasks)`` proves the covers instead of this process (it must return
    what :func:`prove_covers` returns for them: the caller runs the same function elsewhere).
    ``spec`` is the user's own network (read from ``spec_file``): the embedded spec must be
    its normal form, else the check fails naming the first difference. ``source`` names
    the certificate in the error of a malformed one (its file).

    Raises
    ------
    CertificateError
        ``cert`` is not a well-formed certificate (the published schema, one ratio per
        edge); nothing is checked then.
    """
    start = time.perf_counter()
    validate_structure(cert, source)
    saved = flint.ctx.prec
    flint.ctx.prec = 96  # above binary64, so stated floats are compared sharply
    try:
        report = check_sections(cert, prover)
    finally:
        flint.ctx.prec = saved
    report.spec_sha256 = spec_hash(cert["spec"])
    report.network = str(cert["spec"]["name"])
    report.agents = len(cert["spec"]["agents"])
    if spec is not None:
        report.spec_file = spec_file
        difference = spec_differs(cert, spec)
        if difference is not None:
            report.fail(
                "",
                "spec",
                f"the certificate is not of the network in {spec_file or 'the spec file'}: "
                f"{difference}.",
            )
    report.seconds = time.perf_counter() - start
    return report
