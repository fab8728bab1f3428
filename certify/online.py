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

Pipelined (``pipeline``), horizon k + 1 is certified while horizon k runs, from the states
at the start of horizon k with each agent's ball enlarged by how far it can move in one
horizon, (M(i) + v_max(i)) T (:func:`travel_bounds`), so its certificate exists when
horizon k ends, wherever horizon k took the agent.

Compiled work is shared between horizons: the interval programs of every canonical f_i
(:mod:`certify.kernel.local_problem`) and the numeric f_i used for the plan are compiled once.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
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
from certify.errors import NotCertifiableError
from certify.numbers import sqrt_above
from certify.pipeline import Certification
from certify.readiness import readiness
from certify.receding import Certified, RecedingHorizons, plant_values
from dynamics import Network

__all__ = ["Horizon", "handed_over", "run_online", "travel_bounds"]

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
    #: Whether the certificate was made while the horizon before ran (``--pipeline``).
    pipelined: bool = False
    #: Seconds between the certificate being ready and its horizon beginning (negative:
    #: late); None for the first horizon, which is certified before anything runs.
    ready_early: float | None = None
    #: Largest initial radius x0_radius of the horizon's agents.
    start_radius: float = 0.0
    #: With ``pipeline``: the largest distance of an agent's state at the end of the horizon
    #: from the next horizon's x0, over its x0_radius (at most 1: the next certificate,
    #: made before the state was known, covers it).
    handover_ratio: float | None = None
    #: Seconds per stage of the horizon's certification (reach, bounds, design, ...).
    stages: dict[str, float] = dataclasses.field(default_factory=dict)
    #: CPU seconds of the certification (of the whole process while it ran).
    cpu_seconds: float = 0.0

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
            "pipelined": self.pipelined,
            "ready_early_seconds": None if self.ready_early is None else round(self.ready_early, 3),
            "max_x0_radius": self.start_radius,
            "max_distance_over_next_x0_radius": self.handover_ratio,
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


def handed_over(
    network: Network, states: np.ndarray, travel: Sequence[Fraction] | None = None
) -> Network:
    """The network started from ``states`` (binary64), rounded to multiples of 10^-6.

    Each agent's x0 is its state rounded, and its ``x0_radius`` an exact upper bound of the
    rounding's length, so the closed ball B(x0; x0_radius) contains the state itself. With
    ``travel``, each agent's radius is larger by its ``travel``: the ball then contains every
    point within that distance of the state (where the agent can be a horizon later).
    """
    agents = []
    for i, (a, s) in enumerate(zip(network.agents, states, strict=True)):
        exact = [Fraction(float(v)) for v in s]
        x0 = tuple(Fraction(round(v * 10**6), 10**6) for v in exact)
        radius = sqrt_above(sum(((v - c) ** 2 for v, c in zip(exact, x0, strict=True)), F0))
        if travel is not None:
            radius += travel[i]
        agents.append(dataclasses.replace(a, x0=x0, x0_radius=radius))
    return dataclasses.replace(network, agents=tuple(agents))


def _handover_ratio(network: Network, states: np.ndarray) -> float:
    """max over agents of |state - x0| / x0_radius (binary64, for the summary; the claim
    that the state lies in the ball is the argument of :func:`travel_bounds`)."""
    centers = np.array([[float(v) for v in a.x0] for a in network.agents])
    radii = np.array([float(a.x0_radius) for a in network.agents])
    distance = np.linalg.norm(states - centers, axis=1)
    return float(np.max(np.where(radii > 0, distance / np.maximum(radii, 1e-300), np.inf)))


def travel_bounds(network: Network, run: Certification) -> list[Fraction]:
    """(M(i) + v_max(i)) T per agent: how far agent i can move during the certified horizon.

    Every trajectory of the horizon stays in the certified reach sets, where |f_i| <= M(i),
    and |v_i| <= v_max(i), so |x_i(T) - x_i(0)| <= integral of |f_i + v_i| <= (M(i) +
    v_max(i)) T, exactly (M(i) is the certificate's binary64 upper bound, read exactly).
    """
    return [
        (Fraction(b.M.upper) + a.v_max) * network.T
        for a, b in zip(network.agents, run.bounds.agents, strict=True)
    ]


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
    pipeline: bool = False,
    realtime: bool = False,
) -> list[Horizon]:
    """Run ``horizons`` consecutive horizons; write one certificate per horizon and a summary.

    Stops early when a horizon cannot be certified (``NotCertifiableError`` propagates) or
    is rejected. Each horizon's bounds run on ``executor`` (default: this process). Every
    horizon's design keeps the safety ``margin`` (see
    :func:`certify.pipeline.certify_network`). With ``warm`` each later horizon's choice of
    reach steps starts from the count the previous horizon chose (and runs again only if
    that count fails), and its searches are shared with the previous horizon's wherever a
    neighbourhood is congruent to one searched there (:mod:`certify.bounds.sharing`).

    With ``pipeline``, horizon k + 1 is certified while horizon k runs (in a second thread):
    from the states at the start of horizon k, each with ``x0_radius`` enlarged by how far
    the agent can move during horizon k (:func:`travel_bounds`), so the certificate covers
    wherever horizon k ends. With ``realtime`` each horizon lasts T seconds of wall-clock
    time, and each horizon records whether its certificate was ready before it began.

    Raises
    ------
    MarginError
        When ``margin`` is not a number in [0, 1) (before the first horizon).
    """
    m = exact_margin(margin)
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="next-horizon") as pool:
        return _run(
            network, horizons, out_dir, seed, settings, objective, report, executor, m, warm,
            pool if pipeline else None, realtime,
        )  # fmt: skip


def _run(
    network: Network,
    horizons: int,
    out_dir: Path,
    seed: int,
    settings: BoundSettings | None,
    objective: str,
    report: Callable[[Horizon], None] | None,
    executor: Executor | None,
    m: Fraction,
    warm: bool,
    pool: ThreadPoolExecutor | None,
    realtime: bool,
) -> list[Horizon]:
    rng = np.random.default_rng(seed)
    driver = RecedingHorizons(
        settings, objective, executor, m, "certify online", out_dir, pool, realtime, warm
    )
    values = plant_values(network, rng)
    flows = AgentFlows(network.realised(values) if values is not None else network)
    done: list[Horizon] = []
    current = network
    states = np.array([[float(v) for v in a.x0] for a in network.agents])
    v_max = np.array([float(a.v_max) for a in network.agents])
    for k in range(1, horizons + 1):
        got = _obtain(driver, current, k)
        run = got.run
        if run is None:
            raise ValueError("An online horizon is certified by the run itself.")
        record = read_certificate(got.certificate)
        nxt = None
        if driver.pipelined and k < horizons and record.verdict == "certified":
            # Horizon k + 1 from where horizon k starts, wherever horizon k takes it.
            nxt = handed_over(current, states, travel_bounds(current, run))
            driver.hand_over(nxt, k + 1)
        driver.motion_begins()
        states = _plan(states, v_max, flows, float(current.T), run.point.ell, rng)
        driver.motion_ends(float(current.T))
        horizon = _horizon(k, got, record, current, states, nxt)
        done.append(horizon)
        if report is not None:
            report(horizon)
        _write_summary(out_dir, network, done, seed, pool is not None, realtime)
        late_ball = horizon.handover_ratio is not None and horizon.handover_ratio > 1
        if horizon.verdict != "certified" or horizon.reach_ratio >= 1 or late_ball:
            driver.stop()
            break
        current = nxt if nxt is not None else handed_over(current, states)
    return done


def _obtain(driver: RecedingHorizons, current: Network, k: int) -> Certified:
    """Horizon k's certificate; a pipelined one that cannot be certified says why."""
    try:
        return driver.obtain(current, k)
    except NotCertifiableError as exc:
        if not driver.pipelined or k == 1:
            raise
        reach = max(float(a.x0_radius) for a in current.agents)
        raise NotCertifiableError(
            f"Horizon {k}, certified while horizon {k - 1} ran, from initial balls of "
            f"radius up to {reach:.4g} (how far an agent can move in one horizon): "
            f"{str(exc).rstrip('.')}. Without pipelining every horizon starts from "
            "the state reached, with a much smaller initial ball."
        ) from None


def _horizon(
    k: int, got: Certified, record: Any, current: Network, states: np.ndarray,
    nxt: Network | None,
) -> Horizon:  # fmt: skip
    """The horizon's record, with how far the plan went within the reach radii."""
    run = got.run
    if run is None or got.path is None:
        raise ValueError("An online horizon is certified by the run itself, and written.")
    centers = np.array([[float(v) for v in a.x0] for a in current.agents])
    radii = np.array([float(a.reach.radius) for a in run.bounds.agents])
    ratio = float(np.max(np.linalg.norm(states - centers, axis=1) / radii))
    return Horizon(
        k,
        got.seconds,
        record.verdict,
        run.point.ell,
        run.point.dt,
        record.product_log10_states,
        got.path,
        ratio,
        pipelined=got.pipelined,
        ready_early=got.ready_early,
        start_radius=max(float(a.x0_radius) for a in current.agents),
        handover_ratio=None if nxt is None else _handover_ratio(nxt, states),
        stages=dict(run.seconds),
        cpu_seconds=sum(run.cpu_seconds.values()),
    )


def _write_summary(
    out_dir: Path, network: Network, done: list[Horizon], seed: int, pipeline: bool,
    realtime: bool,
) -> None:  # fmt: skip
    summary = {
        "network": network.name,
        "horizons": [h.to_json() for h in done],
        "seed": seed,
        "pipeline": pipeline,
        "realtime": realtime,
        "readiness": readiness(done, realtime).to_json(),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n", "utf-8")
