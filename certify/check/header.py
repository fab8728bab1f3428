"""Section 1 and the run's summary: the embedded spec, the horizon, the agents' data.

The SHA-256 of the embedded normalised spec; T, tau; dt = T / ell exactly and 0 < dt < tau;
the agents, x0, x0_radius, v_max and neighbours against the spec; the parameter box P of
the uncertain parameters; the safety margin m in [0, 1); and, once every other section is
checked, the summary: the verdict, no failed condition listed, the state count and the
informative fields (none of which may state a property of f).
"""

from __future__ import annotations

import hashlib
import json
from fractions import Fraction
from typing import Any

import flint

from certify.check.reading import ball, exact, real, show
from certify.check.report import CheckReport
from dynamics import Network

__all__ = [
    "ALLOWED_INFORMATIVE",
    "check_agents_fields",
    "check_horizon",
    "check_ranges",
    "check_summary",
    "margin",
    "spec_hash",
]


def spec_hash(spec: object) -> str:
    """SHA-256 of the canonical JSON text of the embedded spec (sorted keys, no spaces)."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def check_horizon(report: CheckReport, cert: dict[str, Any], network: Network) -> None:
    """T and tau as the spec's; dt = T / ell exactly; 0 < dt < tau."""
    T, tau = exact(cert["T"], "T"), exact(cert["tau"], "tau")
    dt, ell = exact(cert["dt"], "dt"), cert["ell"]
    if T != network.T or tau != network.tau:
        report.fail("", "horizon", f"T = {cert['T']}, tau = {cert['tau']} differ from the spec.")
    if not isinstance(ell, int) or ell < 1 or dt * ell != network.T:
        report.fail("", "T = ell dt", f"ell = {ell!r}, dt = {cert['dt']}: T = ell dt fails.")
    if not 0 < dt < network.tau:
        report.fail("", "dt < tau", f"dt = {float(dt):g}, tau = {float(network.tau):g}.")


#: The fields a certificate may call informative (none of them states a property of f).
ALLOWED_INFORMATIVE = frozenset(
    {
        "created",
        "tool",
        "command",
        "objective",
        "boxes",
        "bounds_settings",
        "cycle_certificate",
        "design_search",
        "default_design",
        "nominal_design",
    }
)


def margin(report: CheckReport, cert: dict[str, Any]) -> Fraction:
    """The recorded safety margin m (0 when the certificate has none); it must be in [0, 1).

    A margin outside [0, 1) is a failure, and the conditions are then checked without one.
    """
    if "margin" not in cert:
        return Fraction(0)
    m = exact(cert["margin"], "margin")
    if not 0 <= m < 1:
        report.fail(
            "",
            "margin",
            f"the safety margin {cert['margin']!r} is not in [0, 1): every condition must hold "
            "with relative slack m, 0 <= m < 1.",
        )
        return Fraction(0)
    return m


def _log10_states(n: int, radii: list[Fraction], d: list[Fraction]) -> flint.arb:
    """log10 of the product of per-agent cell counts, vol(R_i) / (d_i / sqrt(n))^n each."""
    half = flint.arb(n) / 2
    unit = flint.arb.pi() ** half / (half + 1).gamma()  # the volume of the unit ball
    total = flint.arb(0)
    for r, di in zip(radii, d, strict=True):
        cells = unit * (ball(r) * flint.arb(n).sqrt() / ball(di)) ** n
        total += cells.log().max(flint.arb(0)) / flint.arb(10).log()
    return total


def check_summary(
    report: CheckReport,
    cert: dict[str, Any],
    network: Network,
    d: list[Fraction],
    radii_R: list[Fraction],
) -> None:
    """The run-level claims: the verdict, no failed condition, the state count, the
    informative list."""
    if cert.get("verdict") == "certified" and cert.get("failed") != []:
        report.fail(
            "", "failed", f"a certified certificate lists failures: {cert.get('failed')!r}."
        )
    informative = cert.get("informative", [])
    if not isinstance(informative, list) or not set(informative) <= ALLOWED_INFORMATIVE:
        report.fail("", "informative", f"{informative!r} calls a checked field informative.")
    if len(radii_R) == len(d):
        true = _log10_states(network.n, radii_R, d)
        stated = cert.get("product_log10_states")
        if not real(stated) or not abs(ball(Fraction(stated)) - true) <= 1e-9 * (1 + abs(true)):
            report.fail("", "product_log10_states", f"the stated {stated!r} is not {show(true)}.")
    if cert.get("verdict") != "certified":
        listed = len(cert.get("failed", []))
        report.fail(
            "",
            "verdict",
            f"the certificate's own verdict is {cert.get('verdict')!r} ({listed} failed "
            "condition(s) listed in it): it certifies nothing.",
        )


def check_agents_fields(
    report: CheckReport, network: Network, agents: list[dict[str, Any]]
) -> None:
    """Each agent's x0, x0_radius, v_max and neighbours as the spec states them."""
    for a, spec_agent in zip(agents, network.agents, strict=True):
        name = spec_agent.name
        x0 = tuple(exact(v, f"{name}.x0") for v in a.get("x0", []))
        if x0 != spec_agent.x0:
            report.fail(name, "x0", f"{a.get('x0')} differs from the spec's X_0.")
        x0_radius = exact(a.get("x0_radius", 0), f"{name}.x0_radius")
        if x0_radius != spec_agent.x0_radius:
            report.fail(
                name,
                "x0_radius",
                f"the agent's radius of initial states {a.get('x0_radius', 0)} differs from the "
                f"spec's {spec_agent.x0_radius}.",
            )
        if exact(a.get("v_max"), f"{name}.v_max") != spec_agent.v_max:
            report.fail(name, "v_max", f"{a.get('v_max')} differs from the spec.")
        if list(a.get("neighbors", [])) != list(spec_agent.neighbors):
            report.fail(name, "neighbors", f"{a.get('neighbors')} differ from the spec.")


def check_ranges(report: CheckReport, cert: dict[str, Any], network: Network) -> None:
    """The stated parameter box P is the spec's (absent when every parameter is a number)."""
    stated = cert.get("parameter_ranges")
    if not network.ranges:
        if stated is not None:
            report.fail("", "parameter_ranges", "stated, but the spec has no parameter range.")
        return
    ok = isinstance(stated, dict) and list(stated) == list(network.ranges)
    for p, (lo, hi) in network.ranges.items():
        entry = stated.get(p) if isinstance(stated, dict) else None
        if not (
            ok
            and isinstance(entry, dict)
            and exact(entry.get("lo"), f"parameter_ranges.{p}.lo") == lo
            and exact(entry.get("hi"), f"parameter_ranges.{p}.hi") == hi
        ):
            report.fail(
                "",
                "parameter_ranges",
                f"the stated range of {p!r} is not the spec's [{float(lo):g}, {float(hi):g}].",
            )
            return
    if not ok:
        report.fail("", "parameter_ranges", "the stated ranges are not the spec's.")
