"""The whole certification pipeline: bounds, design (or a given design), verification, certificate.

Each stage is a function from one plain data object to the next (spec -> network -> bounds
-> design -> verified design -> certificate), so a stage can be re-run alone.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from certify.bounds.compute import BoundSettings, BoundsResult, compute_bounds
from certify.certificate.writer import build_certificate
from certify.design.conditions import AgentData, DesignCheck, DesignPoint, verify_design
from certify.design.file import load_design
from certify.design.program import DesignResult, agent_data, design_network
from dynamics import Network

__all__ = ["Certification", "certify_network"]


@dataclass(frozen=True)
class Certification:
    """Everything a run produced."""

    network: Network
    bounds: BoundsResult
    data: list[AgentData]
    point: DesignPoint
    check: DesignCheck
    design: DesignResult | None
    certificate: dict[str, Any]


def certify_network(
    network: Network,
    settings: BoundSettings | None = None,
    objective: str = "product",
    rho: float | None = None,
    design_file: str | Path | None = None,
    command: str = "",
    progress: Callable[[str, int, int], None] | None = None,
) -> Certification:
    """Bounds, then the optimal design (or the one in ``design_file``), verified exactly.

    Raises
    ------
    NotCertifiableError
        When the reach sets or bounds cannot be built, or no design is feasible.
    SpecError
        For an invalid design file.
    """
    bounds = compute_bounds(network, settings, progress)
    data = agent_data(
        network,
        [Fraction(a.M.upper) for a in bounds.agents],
        [Fraction(a.L1.upper) for a in bounds.agents],
        [Fraction(a.L2.upper) for a in bounds.agents],
        [a.reach.radius for a in bounds.agents],
    )
    design: DesignResult | None = None
    if design_file is not None:
        point = load_design(design_file, network, data)
        objective = "given"
    else:
        design = design_network(network, data, objective, rho)
        point = design.point
    check = verify_design(point, data, network.tau)
    cert = build_certificate(network, bounds, data, point, check, objective, design, command)
    return Certification(network, bounds, data, point, check, design, cert)
