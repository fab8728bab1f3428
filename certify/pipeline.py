"""The whole certification pipeline: bounds, design (or a given design), verification, certificate.

Each stage is a function from one plain data object to the next (spec -> network -> bounds
-> design -> verified design -> certificate), so a stage can be re-run alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from certify.bounds.compute import BoundSettings, BoundsResult, compute_bounds
from certify.bounds.sharing import SearchMemory
from certify.certificate.writer import build_certificate, product_log10_states
from certify.cluster import Executor
from certify.design.conditions import (
    AgentData,
    DesignCheck,
    DesignPoint,
    exact_margin,
    verify_design,
)
from certify.design.file import load_design
from certify.design.program import DesignResult, agent_data, design_network
from certify.errors import NotCertifiableError
from dynamics import Network
from dynamics.numbers import format_exact

__all__ = ["Certification", "certify_network", "nominal_design"]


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
    #: Wall-clock seconds of each stage: reach (the reach sets, with M), bounds (L_1 and L_2
    #: over the final sets), design (the convex programs or the design file), certificate
    #: (the exact verification and the certificate).
    seconds: dict[str, float] = field(default_factory=dict)
    #: CPU seconds of this process in each stage (the same stages; work done on other
    #: workers is not counted).
    cpu_seconds: dict[str, float] = field(default_factory=dict)


def certify_network(
    network: Network,
    settings: BoundSettings | None = None,
    objective: str = "product",
    rho: float | None = None,
    design_file: str | Path | None = None,
    command: str = "",
    progress: Callable[[str, int, int], None] | None = None,
    executor: Executor | None = None,
    margin: Fraction | float = 0,
    memory: SearchMemory | None = None,
) -> Certification:
    """Bounds, then the optimal design (or the one in ``design_file``), verified exactly.

    The bounds' searches run on ``executor`` (default: in this process); the result does not
    depend on it.

    Parameters
    ----------
    network
        The network to certify.
    settings
        The bounds' search settings (default :class:`BoundSettings`).
    objective
        The design objective, one of :data:`certify.design.OBJECTIVES`.
    rho
        When given, lambda is optimised so that every reach ball holds at least ``rho`` cells.
    design_file
        A design to verify instead of optimising one.
    command
        The command line the certificate records.
    progress
        Called as ``progress(label, done, total)`` while the bounds are searched.
    executor
        Where the bounds' searches run.
    margin
        The safety margin m in [0, 1): every strict inequality of the theorem must hold with
        relative slack at least m (dt <= (1 - m) dt_max(i), d_max(i) <= (1 - m) min{B1(i),
        B2(i)}); the design is optimised under these and the certificate records m. A float
        is read as the decimal it spells (0.05 is exactly 1/20).
    memory
        Searches kept from an earlier run (the previous online horizon), shared where a
        neighbourhood is congruent to one searched there; it then holds this run's
        (:mod:`certify.bounds.sharing`).

    Raises
    ------
    MarginError
        When ``margin`` is not a number in [0, 1) (raised before any work is done).
    NotCertifiableError
        When the reach sets or bounds cannot be built, or no design is feasible.
    SpecError
        For an invalid design file.
    """
    m = exact_margin(margin)
    bounds, seconds, cpu_seconds = _bounds_stage(network, settings, progress, executor, memory)
    clock, cpu = time.perf_counter(), time.process_time()
    data = _design_data(network, bounds)
    design: DesignResult | None = None
    if design_file is not None:
        point, objective = load_design(design_file, network, data), "given"
    else:
        design = design_network(network, data, objective, rho, margin=m)
        point = design.point
    seconds["design"] = time.perf_counter() - clock
    cpu_seconds["design"] = time.process_time() - cpu
    clock, cpu = time.perf_counter(), time.process_time()
    check = verify_design(point, data, network.tau, m)
    cert = build_certificate(network, bounds, data, point, check, objective, design, command)
    seconds["certificate"] = time.perf_counter() - clock
    cpu_seconds["certificate"] = time.process_time() - cpu
    if network.ranges and design is not None:
        clock = time.perf_counter()
        _add_nominal(cert, network, settings, objective, rho, executor, m)
        seconds["nominal"] = time.perf_counter() - clock
    return Certification(network, bounds, data, point, check, design, cert, seconds, cpu_seconds)


def _bounds_stage(
    network: Network, settings: BoundSettings | None,
    progress: Callable[[str, int, int], None] | None, executor: Executor | None,
    memory: SearchMemory | None,
) -> tuple[BoundsResult, dict[str, float], dict[str, float]]:  # fmt: skip
    """The bounds, with the wall and CPU seconds of the reach sets and of the rest."""
    clock, cpu = time.perf_counter(), time.process_time()
    bounds = compute_bounds(network, settings, progress, executor, memory)
    reach = bounds.stats.get("reach_seconds", 0.0)
    reach_cpu = bounds.stats.get("reach_cpu_seconds", 0.0)
    seconds = {"reach": reach, "bounds": time.perf_counter() - clock - reach}
    cpu_seconds = {"reach": reach_cpu, "bounds": time.process_time() - cpu - reach_cpu}
    return bounds, seconds, cpu_seconds


def _add_nominal(
    cert: dict[str, Any], network: Network, settings: BoundSettings | None, objective: str,
    rho: float | None, executor: Executor | None, m: Fraction,
) -> None:  # fmt: skip
    """The nominal design for comparison (informative; the claim stands without it)."""
    try:
        cert["nominal_design"] = nominal_design(
            network, cert["product_log10_states"], settings, objective, rho, executor, m
        )
        cert["informative"].append("nominal_design")
    except NotCertifiableError:
        pass


def _design_data(network: Network, bounds: BoundsResult) -> list[AgentData]:
    """What the design needs of the bounds: M, L_1, L_2 and the reach radius per agent."""
    return agent_data(
        network,
        [Fraction(a.M.upper) for a in bounds.agents],
        [Fraction(a.L1.upper) for a in bounds.agents],
        [Fraction(a.L2.upper) for a in bounds.agents],
        [a.reach.radius for a in bounds.agents],
    )


def nominal_design(
    network: Network,
    log10_states: float,
    settings: BoundSettings | None = None,
    objective: str = "product",
    rho: float | None = None,
    executor: Executor | None = None,
    margin: Fraction = Fraction(0),
) -> dict[str, Any]:
    """The optimal design of the nominal network (every range at its midpoint), for scale.

    It is made with the same settings, objective and safety margin as the robust one.

    Returns the certificate's informative ``nominal_design`` record: the nominal values,
    the design's ell and product state count, and log10 of how many times more states the
    robust design has. The nominal numbers are not part of the claim (they are not checked).
    """
    values = {k: (lo + hi) / 2 for k, (lo, hi) in network.ranges.items()}
    plant = network.realised(values)
    bounds = compute_bounds(plant, settings, None, executor)
    data = _design_data(plant, bounds)
    point = design_network(plant, data, objective, rho, margin=margin).point
    radii = [a.reach.radius for a in bounds.agents]
    states = product_log10_states(plant, radii, list(point.d_max))
    return {
        "parameters": {k: format_exact(v) for k, v in values.items()},
        "ell": point.ell,
        "product_log10_states": states,
        "log10_ratio": log10_states - states,
    }
