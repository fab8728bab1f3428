"""What a plan did: its horizons, steps, broken promises and outcome (``plan.json``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from certify.planning.task import Task
from certify.readiness import readiness
from dynamics import Network

__all__ = ["HorizonRecord", "PlanResult", "StepRecord", "Violation"]


@dataclass(frozen=True)
class Violation:
    """A broken promise of the executed plan (a bug): where, who, what, by how much."""

    horizon: int
    step: int
    agent: str
    kind: str
    value: float
    seed: int

    def text(self) -> str:
        """One line naming the horizon, step, agent and seed."""
        return (
            f"horizon {self.horizon}, step {self.step}, agent {self.agent}: {self.kind} "
            f"({self.value:.6g}; seed {self.seed})"
        )


@dataclass
class StepRecord:
    """One executed step: every agent's cell key, its reference point and the target point."""

    cells: list[str]
    references: list[list[float]]
    targets: list[list[float]]


@dataclass
class HorizonRecord:
    """What one horizon certified, planned and executed."""

    index: int
    certificate: Path | None
    verdict: str
    checked: bool
    dt: Fraction
    ell: int
    log10_states: float
    steps: list[StepRecord] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    arrived: list[str] = field(default_factory=list)
    min_obstacle_distance: float = float("inf")
    min_separation: float = float("inf")
    worst_v_ratio: float = 0.0
    start: float = 0.0
    #: Whether the executed steps kept every promise (no violation).
    continuous_ok: bool = True
    #: Whether the certificate was computed during the previous horizon (from its end cells).
    pipelined: bool = False
    #: Wall seconds by which the certificate was ready before the horizon began (negative:
    #: late); None for the first horizon, certified before anything moves.
    ready_early: float | None = None

    def to_json(self) -> dict[str, Any]:
        """The horizon's entry of ``plan.json``."""
        early = None if self.ready_early is None else round(self.ready_early, 3)
        return {
            "horizon": self.index,
            "start_time": self.start,
            "certificate": str(self.certificate) if self.certificate else None,
            "verdict": self.verdict,
            "checked": self.checked,
            "dt": str(self.dt),
            "ell": self.ell,
            "product_log10_states": self.log10_states,
            "steps": [
                {"cells": s.cells, "references": s.references, "targets": s.targets}
                for s in self.steps
            ],
            "continuous_check": {
                "ok": self.continuous_ok,
                "min_obstacle_distance": _finite(self.min_obstacle_distance),
                "min_neighbour_distance": _finite(self.min_separation),
                "worst_v_over_v_max": self.worst_v_ratio,
            },
            "arrived": self.arrived,
            "seconds": {k: round(v, 3) for k, v in self.seconds.items()},
            "pipelined": self.pipelined,
            "ready_early_seconds": early,
            # The name of earlier versions, kept for the scripts that read it.
            "ready_early_s": early,
        }


def _finite(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


@dataclass
class PlanResult:
    """The outcome of :func:`plan`."""

    network: Network
    task: Task
    horizons: list[HorizonRecord]
    reached: bool
    violations: list[Violation]
    stuck: list[str]
    seed: int
    #: Per agent, the executed trajectory (sampled nodes), shape (samples, n).
    trajectories: list[np.ndarray]
    #: Per agent, the boxes (lo, hi) of the cells it passed through.
    cells: list[list[tuple[list[float], list[float]]]]
    seconds: float = 0.0
    #: Whether each horizon lasted its duration of wall-clock time (``--realtime``).
    realtime: bool = False
    #: Why the plan could not go on (no path to a goal, a certificate that does not pass
    #: its check, no provably safe step), None if it did not stop so.
    stopped: str | None = None
    #: What the checks before planning found doubtful (a drift an agent cannot counter).
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Every goal reached with no violation."""
        return self.reached and not self.violations

    @property
    def verdict(self) -> str:
        """``reached``, ``violation`` or ``not reached``."""
        if self.violations:
            return "violation"
        return "reached" if self.reached else "not reached"

    def to_json(self) -> dict[str, Any]:
        """``plan.json`` (see ``certify/planning/plan.schema.json``)."""
        return {
            "format": "certify-plan/1",
            "network": self.network.name,
            "verdict": self.verdict,
            "task": self.task.to_json(),
            "seed": self.seed,
            "agents": list(self.network.names),
            "horizons": [h.to_json() for h in self.horizons],
            "violations": [dataclasses.asdict(v) for v in self.violations],
            "stuck": self.stuck,
            "stopped": self.stopped,
            "warnings": self.warnings,
            "seconds": round(self.seconds, 3),
            "readiness": readiness(self.horizons, self.realtime).to_json(),
        }
