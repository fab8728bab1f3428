"""Online horizons: certify, follow a random admissible plan for T, re-certify from there.

The paper's scheme is online: after each horizon [kT, (k+1)T] the abstraction is rebuilt
from the agents' states at (k+1)T. ``run_online`` simulates that loop: it certifies the
network, integrates the open-loop dynamics dx_i/dt = f_i + v_i under random admissible
inputs (piecewise constant over each dt, |v_i| <= v_max(i), random directions), checks that
every agent stayed inside its certified reach set, and starts the next horizon from the
states reached: each is rounded to a multiple of 10^-6 (the next spec's x0), and the
rounding's length, bounded above exactly, is the next horizon's ``x0_radius``, so the next
certificate covers the state reached and not only its rounding. A first horizon started
from measured states (:func:`dynamics.load_states`) carries their error radius the same way.

Compiled work is shared between horizons: the interval programs of every canonical f_i
(:mod:`certify.kernel.local_problem`) and the numeric f_i used for the plan are compiled once.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from certify.abstraction.flows import AgentFlows
from certify.bounds.compute import BoundSettings
from certify.certificate.record import read_certificate
from certify.cluster import Executor
from certify.design.conditions import exact_margin
from certify.files import write_text_atomic
from certify.format import certificate_json
from certify.numbers import sqrt_above
from certify.pipeline import certify_network
from dynamics import Network

__all__ = ["Horizon", "handed_over", "run_online"]

F0 = Fraction(0)


@dataclass(frozen=True)
class Horizon:
    """What one horizon produced."""

    index: int
    seconds: float
    verdict: str
    ell: int
    dt: Fraction
    product_log10_states: float
    certificate: Path
    reach_ratio: float

    def to_json(self) -> dict[str, Any]:
        """The summary entry of this horizon."""
        return {
            "horizon": self.index,
            "seconds": round(self.seconds, 3),
            "verdict": self.verdict,
            "ell": self.ell,
            "dt": str(self.dt),
            "product_log10_states": self.product_log10_states,
            "certificate": str(self.certificate),
            "max_distance_over_reach_radius": self.reach_ratio,
        }


def _plan(
    start: np.ndarray,
    v_max: np.ndarray,
    flows: AgentFlows,
    T: float,
    ell: int,
    rng: np.random.Generator,
    steps: int = 20,
) -> np.ndarray:
    """States at T from ``start`` under a random admissible plan (RK4, ``steps`` per dt)."""
    N, n = start.shape
    x = start[None]
    h = T / ell / steps
    for _ in range(ell):
        u = rng.normal(size=(N, n))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        v = (u * (v_max * rng.random(N))[:, None])[None]
        for _ in range(steps):
            k1 = flows.evaluate(x) + v
            k2 = flows.evaluate(x + h / 2 * k1) + v
            k3 = flows.evaluate(x + h / 2 * k2) + v
            k4 = flows.evaluate(x + h * k3) + v
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    out: np.ndarray = x[0]
    return out


def handed_over(network: Network, states: np.ndarray) -> Network:
    """The network started from ``states`` (binary64), rounded to multiples of 10^-6.

    Each agent's x0 is its state rounded, and its ``x0_radius`` an exact upper bound of the
    rounding's length, so the closed ball B(x0; x0_radius) contains the state itself.
    """
    agents = []
    for a, s in zip(network.agents, states, strict=True):
        exact = [Fraction(float(v)) for v in s]
        x0 = tuple(Fraction(round(v * 10**6), 10**6) for v in exact)
        radius = sqrt_above(sum(((v - c) ** 2 for v, c in zip(exact, x0, strict=True)), F0))
        agents.append(dataclasses.replace(a, x0=x0, x0_radius=radius))
    return dataclasses.replace(network, agents=tuple(agents))


def run_online(
    network: Network,
    horizons: int,
    out_dir: Path,
    seed: int = 0,
    settings: BoundSettings | None = None,
    objective: str = "product",
    report: Callable[[Horizon], None] | None = None,
    executor: Executor | None = None,
    margin: Fraction | float = 0,
    warm: bool = True,
) -> list[Horizon]:
    """Run ``horizons`` consecutive horizons; write one certificate per horizon and a summary.

    Stops early when a horizon cannot be certified (``NotCertifiableError`` propagates) or
    is rejected. Each horizon's bounds run on ``executor`` (default: this process). Every
    horizon's design keeps the safety ``margin`` (see
    :func:`certify.pipeline.certify_network`). With ``warm`` each later horizon's choice of
    reach steps starts from the count the previous horizon chose (and runs again only if
    that count fails).

    Raises
    ------
    MarginError
        When ``margin`` is not a number in [0, 1) (before the first horizon).
    """
    m = exact_margin(margin)
    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    # With parameter ranges every horizon is certified for the whole family, and the plan
    # follows one plant of it: a uniform point of the ranges, drawn once per run.
    plant = (
        network.realised(
            {
                k: lo + (hi - lo) * Fraction(float(rng.random()))
                for k, (lo, hi) in network.ranges.items()
            }
        )
        if network.ranges
        else network
    )
    flows = AgentFlows(plant)
    done: list[Horizon] = []
    current = network
    states = np.array([[float(v) for v in a.x0] for a in network.agents])
    v_max = np.array([float(a.v_max) for a in network.agents])
    for k in range(1, horizons + 1):
        start = time.perf_counter()
        run = certify_network(
            current,
            settings,
            objective,
            command=f"certify online (horizon {k})",
            executor=executor,
            margin=m,
        )
        folder = out_dir / f"horizon-{k:03d}"
        folder.mkdir(exist_ok=True)
        path = write_text_atomic(folder / "certificate.json", certificate_json(run.certificate))
        record = read_certificate(run.certificate)
        if warm and (settings is None or settings.steps is None):
            settings = dataclasses.replace(
                settings or BoundSettings(), steps_hint=run.bounds.reach.steps
            )
        states = _plan(states, v_max, flows, float(current.T), run.point.ell, rng)
        centers = np.array([[float(v) for v in a.x0] for a in current.agents])
        radii = np.array([float(a.reach.radius) for a in run.bounds.agents])
        ratio = float(np.max(np.linalg.norm(states - centers, axis=1) / radii))
        horizon = Horizon(
            k,
            time.perf_counter() - start,
            record.verdict,
            run.point.ell,
            run.point.dt,
            record.product_log10_states,
            path,
            ratio,
        )
        done.append(horizon)
        if report is not None:
            report(horizon)
        summary = {
            "network": network.name,
            "horizons": [h.to_json() for h in done],
            "seed": seed,
        }
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n", "utf-8")
        if horizon.verdict != "certified" or ratio >= 1:
            break
        current = handed_over(current, states)
    return done
