"""The independent checker: re-verify a certificate from its embedded spec and stored numbers.

This package is the trusted core. It shares no code with the producer (reach sets, bounds,
design): it imports only the model (``dynamics``, to read the embedded spec), SymPy (to
differentiate f_i), NumPy, python-flint (arb balls: witnesses, constants, conditions), ival
(intervals on arrays: the leaves of covers, in batches) and jsonschema (the published schema,
read as a file). Decisions are exact rational arithmetic wherever no transcendental function
is involved. :func:`check_certificate` below is the whole order of the checks, one module
per section of the certificate; ``docs/checker.md`` maps every field to its check.

The producer may call :func:`prove_covers` and :func:`attained_phi` before it writes a
certificate, so that it states only numbers this checker reproduces; the checker itself
never calls the producer.
"""

from __future__ import annotations

import time
from fractions import Fraction
from typing import Any

import flint

from certify.check import header
from certify.check.binding import spec_differs
from certify.check.bounds import check_bounds
from certify.check.claims import CoverProver, Covers
from certify.check.cover_trees import leaves_of, root_box
from certify.check.covers import CoverOutcome, CoverTask, prove_covers
from certify.check.design import check_conditions, check_edges
from certify.check.errors import CertificateError
from certify.check.header import spec_hash
from certify.check.parts import cover_centers
from certify.check.quantities import AgentPrograms
from certify.check.reach import check_reach
from certify.check.reading import FORMAT, exact, load_certificate
from certify.check.report import CheckReport, Failure
from certify.check.structure import parse_certificate_text, validate_structure
from certify.check.witness import attained_phi
from dynamics import Network, SpecError, network_from_mapping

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
    "cover_centers",
    "leaves_of",
    "load_certificate",
    "parse_certificate_text",
    "prove_covers",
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
    validate_structure(cert, source)  # 0. the published schema
    saved = flint.ctx.prec
    flint.ctx.prec = 96  # above binary64, so stated floats are compared sharply
    try:
        report = _check_sections(cert, prover)
    finally:
        flint.ctx.prec = saved
    report.spec_sha256 = spec_hash(cert["spec"])
    report.network = str(cert["spec"]["name"])
    report.agents = len(cert["spec"]["agents"])
    if spec is not None:  # 6. the user's own spec file, if given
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


def _check_sections(cert: dict[str, Any], prover: CoverProver | None) -> CheckReport:
    """Every section of ``cert``, in order; the covers of sections 2 and 3 proven together."""
    report = CheckReport()
    # 1. the embedded spec, the horizon and the agents' data (certify.check.header)
    if spec_hash(cert["spec"]) != cert["spec_sha256"]:
        report.fail("", "spec_sha256", "the embedded spec does not match its hash.")
    try:
        network = network_from_mapping(cert["spec"], "the embedded spec")
    except SpecError as exc:
        report.fail("", "spec", f"the embedded spec is invalid: {exc}")
        return report
    header.check_horizon(report, cert, network)
    agents = cert["agents"]
    if not isinstance(agents, list) or [a.get("name") for a in agents] != list(network.names):
        report.fail("", "agents", "the agents differ from the spec's (names or order).")
        return report
    header.check_ranges(report, cert, network)
    margin = header.margin(report, cert)
    header.check_agents_fields(report, network, agents)
    if report.failures:
        return report
    d, lam = _stated(agents, "d_max"), _stated(agents, "lambda")
    M, L1, L2 = (_stated(agents, q, "upper") for q in ("M", "L1", "L2"))
    covers = Covers(AgentPrograms(network), prover)
    # 2. the reach sets (certify.check.reach)
    radii_R, radii_inf = check_reach(report, covers, cert, network, agents, M)
    # 4. the design: edges and ratios, then the theorem's conditions (certify.check.design)
    mu = check_edges(report, cert, network, d, {n: k for k, n in enumerate(network.names)})
    dt = exact(cert["dt"], "dt")
    check_conditions(report, network, agents, d, M, L1, L2, lam, mu, dt, margin)
    # 3. the bounds M, L_1, L_2 (certify.check.bounds), their covers proven with section 2's
    tol = exact(cert["bounds_settings"]["tol"], "bounds_settings.tol")
    check_bounds(report, covers, network, agents, radii_R, radii_inf, tol)
    covers.prove(report, network)
    # 5. the summary: verdict, failed list, state count, informative fields
    header.check_summary(report, cert, network, d, radii_R)
    return report


def _stated(agents: list[dict[str, Any]], field: str, end: str = "") -> list[Fraction]:
    """Every agent's stated ``field`` (its ``end``, for a bound), exactly."""
    return [
        exact(a[field][end] if end else a[field], f"agents[{k}].{field}" + f".{end}" * bool(end))
        for k, a in enumerate(agents)
    ]
