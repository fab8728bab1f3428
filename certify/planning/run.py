"""Plan on the certified abstraction, horizon after horizon, and execute the plan.

Per horizon: certify the network from the agents' current states and check the certificate
(refusing to go on when it does not pass), build its transition systems, and for each of the
horizon's steps let every agent choose a certified, provably safe successor cell
(:class:`~certify.planning.planner.StepPlanner`), then execute the step on the real coupled
dynamics with the hybrid feedback law (:func:`certify.abstraction.simulate.closed_loop`, the
same integration as ``certify simulate``) and confirm in continuous time what was proven:
no sample of a trajectory in an obstacle or closer than the separation to a neighbour,
|v_i| < v_max(i), every agent in its planned cell at the end of the step. The next horizon
starts from the states reached (exactly: each binary64 state is the next spec's x0).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from certify.abstraction.cells import Cell
from certify.abstraction.simulate import closed_loop
from certify.abstraction.transition_system import Abstraction
from certify.bounds.compute import BoundSettings
from certify.bounds.sharing import SearchMemory
from certify.certificate.record import read_certificate
from certify.check import CoverProver, check_certificate
from certify.cluster import Executor
from certify.errors import PlanError
from certify.files import write_text_atomic
from certify.format import certificate_json
from certify.numbers import sqrt_above
from certify.pipeline import certify_network
from certify.planning.field import DistanceField, distance_fields
from certify.planning.planner import Choice, StepPlanner
from certify.planning.task import Region, Task, neighbour_pairs
from certify.readiness import readiness
from dynamics import Network

__all__ = ["HorizonRecord", "PlanResult", "StepRecord", "Violation", "plan"]

F0 = Fraction(0)

#: Nodes per step at which the executed trajectories are checked.
NODES = 100

#: Horizons in a row without any agent coming closer to its goal before the plan stops.
STALLED_HORIZONS = 3

#: Validated integration steps of each reference trajectory's enclosure.
ENCLOSURE_STEPS = 16

#: Nodes per step kept in the result for figures.
KEPT_NODES = 10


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
            "seconds": round(self.seconds, 3),
            "readiness": readiness(self.horizons, self.realtime).to_json(),
        }


def _rho(ab: Abstraction, record: Any) -> list[Fraction]:
    """rho_i = (M(i) + v_max(i)) dt / 2 from the certificate's numbers, exactly."""
    return [(Fraction(a.M.upper) + a.v_max) * ab.dt / 2 for a in record.agents]


def _moved(network: Network, states: np.ndarray) -> Network:
    """The network started at ``states`` exactly (each binary64 number is its own x0)."""
    agents = tuple(
        dataclasses.replace(a, x0=tuple(Fraction(float(v)) for v in s))
        for a, s in zip(network.agents, states, strict=True)
    )
    return dataclasses.replace(network, agents=agents)


def _from_cells(network: Network, ab: Abstraction, cells: Sequence[Cell]) -> Network:
    """The network started from the cells the plan ends in: x0 the cell's reference point,
    ``x0_radius`` an exact upper bound of its distance to the farthest corner of the cell's
    box, so B(x0; x0_radius) holds every state in the cell."""
    agents = []
    for i, (a, cell) in enumerate(zip(network.agents, cells, strict=True)):
        ref = ab.reference(i, cell)
        lo, hi = ab.cells[i].box(cell)
        far2 = sum((max(r - a_, b_ - r) ** 2 for r, a_, b_ in zip(ref, lo, hi, strict=True)), F0)
        agents.append(dataclasses.replace(a, x0=ref, x0_radius=sqrt_above(far2)))
    return dataclasses.replace(network, agents=tuple(agents))


def _in_start_ball(network: Network, states: np.ndarray) -> list[int]:
    """The agents whose binary64 state is outside B(x0; x0_radius), decided exactly."""
    out = []
    for i, (a, s) in enumerate(zip(network.agents, states, strict=True)):
        d2 = sum(((Fraction(float(v)) - c) ** 2 for v, c in zip(s, a.x0, strict=True)), F0)
        if d2 > a.x0_radius**2:
            out.append(i)
    return out


def _region_distance(p: np.ndarray, region: Region) -> np.ndarray:
    """Binary64 distance of points (..., n) to a region: only for the continuous check."""
    a = np.array([float(x) for x in region.a])
    if region.kind == "ball":
        out: np.ndarray = np.linalg.norm(p - a, axis=-1) - float(region.radius)
        return out
    b = np.array([float(x) for x in region.b])
    outside = np.linalg.norm(np.maximum(np.maximum(a - p, p - b), 0.0), axis=-1)
    inside = np.min(np.minimum(p - a, b - p), axis=-1)
    signed: np.ndarray = np.where(outside > 0, outside, -inside)
    return signed


def _certify(
    current: Network,
    k: int,
    settings: BoundSettings | None,
    objective: str,
    executor: Executor | None,
    margin: Fraction | float,
    certificate: dict[str, Any] | None,
    prover: Callable[[Any], CoverProver | None] | None,
    memory: SearchMemory | None = None,
) -> tuple[dict[str, Any], Any, float, float]:
    """The horizon's certificate, checked; (certificate, check report, seconds, seconds)."""
    t0 = time.perf_counter()
    if certificate is None:
        run = certify_network(
            current, settings, objective, command=f"certify plan (horizon {k})",
            executor=executor, margin=margin, memory=memory,
        )  # fmt: skip
        cert = run.certificate
        own = prover(run) if prover is not None else _own_prover(run)
    else:
        cert, own = certificate, None
    t1 = time.perf_counter()
    # A given certificate is checked in full, and against this spec.
    report = check_certificate(cert, own, spec=current if certificate is not None else None)
    return cert, report, t1 - t0, time.perf_counter() - t1


def _own_prover(run: Any) -> CoverProver | None:
    from certify.bounds.confirmation import ProvenCovers

    confirmation = run.bounds.confirmation
    return None if confirmation is None else ProvenCovers([confirmation])


def plan(
    network: Network,
    task: Task,
    out_dir: Path | None = None,
    settings: BoundSettings | None = None,
    objective: str = "product",
    executor: Executor | None = None,
    margin: Fraction | float = 0,
    seed: int = 0,
    certificate: dict[str, Any] | None = None,
    report: Callable[[HorizonRecord, PlanResult], None] | None = None,
    prover: Callable[[Any], CoverProver | None] | None = None,
    pipeline: bool = False,
    realtime: bool = False,
    warm: bool = True,
) -> PlanResult:
    """Plan and execute ``task`` on ``network``, horizon after horizon; see the module doc.

    Parameters
    ----------
    network, task
        The network (its x0 are the start) and the task for it.
    out_dir
        Where every horizon's ``horizon-NNN/certificate.json`` is written (none if None).
    settings, objective, executor, margin
        As for :func:`certify.pipeline.certify_network`, for every horizon.
    seed
        Draws the plant's parameters when the network has ranges (one point for the run).
    certificate
        A certificate of ``network`` to use for the first horizon instead of certifying it;
        it is checked in full first.
    report
        Called after each horizon.
    prover
        ``prover(run)`` gives the cover prover of a run's own check (default: the covers its
        confirmation proved are not proved twice, the rest in this process).
    pipeline
        Certify (and check) horizon k + 1 while horizon k runs, from the cells its plan ends
        in (each cell's reference point, with the cell inside ``x0_radius``).
    realtime
        Let each horizon last its duration in wall-clock seconds (the plant's time), so the
        readiness of the next certificate is measured as a deployment would see it.
    warm
        Start each later horizon's choice of reach steps from the count the previous horizon
        chose (the choice runs again only if that count fails) and share its searches with
        the previous horizon's where a neighbourhood is congruent to one searched there
        (:mod:`certify.bounds.sharing`); ``False`` certifies every horizon from scratch.

    Raises
    ------
    PlanError
        When a goal cannot be reached around the obstacles from its agent's start, a
        certificate does not pass its check, or a horizon's start leaves no safe step.
    NotCertifiableError
        When a horizon cannot be certified.
    """
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="next-horizon") as pool:
        return _plan(
            network, task, out_dir, settings, objective, executor, margin, seed,
            certificate, report, prover, pool if pipeline else None, realtime, warm,
        )  # fmt: skip


_Certified = tuple[dict[str, Any], Any, float, float, float]


def _certify_at(*args: Any) -> _Certified:
    """:func:`_certify`, and the wall-clock time at which its certificate was ready."""
    out = _certify(*args)
    return (*out, time.perf_counter())


def _plan(
    network: Network,
    task: Task,
    out_dir: Path | None,
    settings: BoundSettings | None,
    objective: str,
    executor: Executor | None,
    margin: Fraction | float,
    seed: int,
    certificate: dict[str, Any] | None,
    report: Callable[[HorizonRecord, PlanResult], None] | None,
    prover: Callable[[Any], CoverProver | None] | None,
    pool: ThreadPoolExecutor | None,
    realtime: bool,
    warm: bool,
) -> PlanResult:
    start = time.perf_counter()
    pairs = neighbour_pairs(network)
    N = len(network)
    rng = np.random.default_rng(seed)
    values = (
        {
            k: lo + (hi - lo) * Fraction(float(rng.random()))
            for k, (lo, hi) in network.ranges.items()
        }
        if network.ranges
        else None
    )
    starts = np.array([[float(x) for x in a.x0] for a in network.agents])
    result = PlanResult(
        network, task, [], False, [], [], seed,
        [starts[i][None] for i in range(N)], [[] for _ in range(N)], realtime=realtime,
    )  # fmt: skip
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    fields: dict[str, DistanceField] | None = None
    detours: dict[str, DistanceField] = {}
    idle = 0
    inflate = 0.0
    refused: list[str] | None = None
    current = network
    states = starts.copy()
    clock = 0.0
    best = {name: float("inf") for name in task.goals}
    pending: Future[_Certified] | None = None
    # Entries are keyed by all an outcome depends on, so a dropped certification still
    # running beside the next one can only share outcomes that are right for it.
    memory = SearchMemory() if warm else None
    began = time.perf_counter()  # wall clock at which the current horizon begins
    for k in range(1, task.horizons + 1):
        if pending is None:
            cert, check, t_cert, t_check, ready = _certify_at(
                current, k, settings, objective, executor, margin,
                certificate if k == 1 else None, prover, memory,
            )  # fmt: skip
        else:
            cert, check, t_cert, t_check, ready = pending.result()
            pending = None
        if not check.ok:
            first = check.failures[0]
            raise PlanError(
                f"The certificate of horizon {k} does not pass its check "
                f"({len(check.failures)} failure(s), first: {first}); the plan does not start "
                "on it."
                if k == 1
                else f"The certificate of horizon {k} does not pass its check ({first})."
            )
        record = read_certificate(cert)
        if warm and (settings is None or settings.steps is None):
            hint = int(cert["reach_construction"]["steps"])
            settings = dataclasses.replace(settings or BoundSettings(), steps_hint=hint)
        path = None
        if out_dir is not None:
            folder = out_dir / f"horizon-{k:03d}"
            folder.mkdir(exist_ok=True)
            path = write_text_atomic(folder / "certificate.json", certificate_json(cert))
        horizon = HorizonRecord(
            k,
            path,
            record.verdict,
            True,
            record.dt,
            record.ell,
            record.product_log10_states,
            start=clock,
        )
        horizon.seconds = {"certify": t_cert, "check": t_check, "plan": 0.0, "execute": 0.0}
        horizon.pipelined = pool is not None and k > 1
        horizon.ready_early = None if k == 1 else began - ready
        result.horizons.append(horizon)
        if not record.certified:
            raise PlanError(f"Horizon {k} is not certified (verdict {record.verdict}).")
        ab = Abstraction.from_certificate(record, values)
        # chi_i(dt) enclosed in 16 validated steps (not 128): the guaranteed balls lose a
        # relative 1e-5 of their radius, the enclosures cost 8x less.
        ab.enclosure_steps = ENCLOSURE_STEPS
        rho = _rho(ab, record)
        if fields is None:
            inflate = max(float(r) for r in rho) + max(float(d) for d in ab.d_max)
            t0 = time.perf_counter()
            fields = distance_fields(dict(task.goals), starts, task.obstacles, inflate)
            for name, f in fields.items():
                i = network.index(name)
                if not np.isfinite(f(starts[i][None])[0]):
                    raise PlanError(
                        f"Agent {name} cannot reach its goal ({task.goals[name].describe()}): "
                        "no path leads there from its start around the obstacles, inflated by "
                        f"{inflate:.3g} (its clearance)."
                    )
            horizon.seconds["plan"] += time.perf_counter() - t0
        steering = {**fields, **detours}
        planner = StepPlanner(ab, task, steering, rho, pairs)
        if refused is not None:
            planner.refused = refused  # why each agent was last held, across horizons
        points = [tuple(Fraction(float(x)) for x in s) for s in states]
        why = planner.start_problem(points)
        if why:
            raise PlanError(f"Horizon {k}: {why}; no step from here is provably safe.")
        cells = [ab.cells[i].locate(points[i]) for i in range(N)]
        steps = _plan_horizon(ab, planner, cells, horizon)
        nxt = None
        if pool is not None and not steps[-1].reached and k < task.horizons:
            nxt = _from_cells(current, ab, [c.cell for c in steps[-1].choices])
            pending = pool.submit(
                _certify_at, nxt, k + 1, settings, objective, executor, margin, None, prover,
                memory,
            )  # fmt: skip
        t_run = time.perf_counter()
        states = _execute_horizon(ab, task, steps, states, horizon, result, pairs)
        if realtime:
            # The plant's horizon lasts its duration of wall-clock time.
            time.sleep(max(0.0, t_run + len(steps) * float(ab.dt) - time.perf_counter()))
        began = time.perf_counter()
        if nxt is not None and not result.violations:
            for i in _in_start_ball(nxt, states):
                result.violations.append(
                    Violation(
                        k, len(steps), network.names[i],
                        "ended outside the next horizon's initial ball", 0.0, seed,
                    )
                )  # fmt: skip
        refused = planner.refused
        clock += len(horizon.steps) * float(ab.dt)
        progress = False
        stalled = []
        for name, f in fields.items():
            i = network.index(name)
            value = float(f(states[i][None])[0])
            if value < best[name] - 1e-6:
                progress = True
                detours.pop(name, None)
            elif value > 0:
                stalled.append(i)
            best[name] = min(best[name], value)
        if report is not None:
            report(horizon, result)
        if result.violations or result.reached:
            _drop(pending)
            break
        idle = 0 if progress else idle + 1
        if idle >= STALLED_HORIZONS:
            result.stuck = _stuck(planner, task, network, states, fields, horizon.arrived)
            _drop(pending)
            break
        t0 = time.perf_counter()
        for i in stalled:
            name = network.names[i]
            detours[name] = _detour(task, name, i, planner, states, rho, ab, inflate, starts)
        horizon.seconds["plan"] += time.perf_counter() - t0
        current = nxt if nxt is not None else _moved(current, states)
    if not result.reached and not result.violations and not result.stuck:
        result.stuck = _stuck(
            planner,
            task,
            network,
            states,
            fields or {},
            result.horizons[-1].arrived if result.horizons else [],
        )
    result.seconds = time.perf_counter() - start
    return result


def _detour(
    task: Task,
    name: str,
    i: int,
    planner: StepPlanner,
    states: np.ndarray,
    rho: list[Fraction],
    ab: Abstraction,
    inflate: float,
    starts: np.ndarray,
) -> DistanceField:
    """The field of a stalled agent's goal around its neighbours too (steering only).

    Each neighbour j is a ball around its current state of radius sep + rho_j + d_max(j)
    (halved, then quartered, while the agent's own state is then blocked; the plain field
    if it stays blocked), on top of the obstacles, all inflated as for the first field, so
    the agent's next horizon steers around the neighbours that held it.
    """
    base = planner.fields[name]
    for shrink in (1, 2, 4):
        around = [
            Region.ball(
                tuple(Fraction(float(x)) for x in states[j]),
                (task.separation + rho[j] + ab.d_max[j]) / shrink,
            )
            for j in planner.neighbours[i]
        ]
        obstacles = [*task.obstacles, *around]
        field = distance_fields({name: task.goals[name]}, starts, obstacles, inflate)[name]
        # The agent itself must not sit in a blocked part of the grid.
        if np.isfinite(field(states[i][None])[0]):
            return field
    return base


def _stuck(
    planner: StepPlanner, task: Task, network: Network, states: np.ndarray,
    fields: dict[str, DistanceField], arrived: Sequence[str],
) -> list[str]:  # fmt: skip
    """One line per agent that has not reached its goal: where it is and what held it."""
    out = []
    for name, f in fields.items():
        if name in arrived:
            continue
        i = network.index(name)
        value = float(f(states[i][None])[0])
        goal = task.goals[name].describe()
        where = (
            f"is {value:.3g} from its goal ({goal})"
            if value > 0
            else f"is at its goal ({goal}) but its cell is not yet inside it"
        )
        why = planner.refused[i]
        held = f"; its best successor came too close to {why}" if why else ""
        out.append(f"{name} {where}{held}")
    return out


def _drop(pending: Future[_Certified] | None) -> None:
    """A next horizon that will not run: cancelled if it has not started (else it ends)."""
    if pending is not None:
        pending.cancel()


@dataclass
class _PlannedStep:
    """One step of a horizon's discrete plan, before it is executed."""

    choices: list[Choice]
    references: list[tuple[Fraction, ...]]
    lo: np.ndarray
    hi: np.ndarray
    arrived: list[str]
    reached: bool


def _plan_horizon(
    ab: Abstraction, planner: StepPlanner, cells: list[Any], horizon: HorizonRecord
) -> list[_PlannedStep]:
    """The horizon's discrete plan (until every goal is reached): it depends on the cells
    only, so it is fixed before anything moves and its end cells are known in advance."""
    N = len(cells)
    names = planner.names
    goals = [i for i in range(N) if planner.goal[i] is not None]
    out: list[_PlannedStep] = []
    t0 = time.perf_counter()
    for m in range(horizon.ell):
        ref = [ab.reference(i, c) for i, c in enumerate(cells)]
        boxes = [ab.reference_box(i, c) for i, c in enumerate(cells)]
        ref_lo = np.array([b[0] for b in boxes])[None]
        ref_hi = np.array([b[1] for b in boxes])[None]
        lo, hi = ab.enclose_all(ref_lo, ref_hi)
        balls = [ab.target_ball(i, lo[0, i], hi[0, i]) for i in range(N)]
        choices, why = planner.step(balls)
        if choices is None:
            horizon.seconds["plan"] += time.perf_counter() - t0
            raise PlanError(f"Horizon {horizon.index}, step {m + 1}: {why}.")
        cells = [c.cell for c in choices]
        arrived = [names[i] for i in goals if planner.in_goal(i, cells[i])]
        out.append(_PlannedStep(choices, ref, lo[0], hi[0], arrived, len(arrived) == len(goals)))
        if len(arrived) == len(goals):
            break
    horizon.seconds["plan"] += time.perf_counter() - t0
    return out


def _execute_horizon(
    ab: Abstraction,
    task: Task,
    steps: list[_PlannedStep],
    states: np.ndarray,
    horizon: HorizonRecord,
    result: PlanResult,
    pairs: list[tuple[int, int]],
) -> np.ndarray:
    """Execute the planned steps, checking each in continuous time; the end states."""
    x = states.copy()
    t1 = time.perf_counter()
    for m, step in enumerate(steps):
        choices = step.choices
        _execute_step(
            ab, task, x, step.references, choices, step.lo, step.hi, horizon, m + 1, result,
            pairs,
        )  # fmt: skip
        if result.violations:
            break
        cells = [c.cell for c in choices]
        horizon.steps.append(
            StepRecord(
                [c.key() for c in cells],
                [[float(v) for v in ab.reference(i, c)] for i, c in enumerate(cells)],
                [[float(v) for v in c.target] for c in choices],
            )
        )
        for i, c in enumerate(choices):
            result.cells[i].append(([float(v) for v in c.lo], [float(v) for v in c.hi]))
        horizon.arrived = step.arrived
        if step.reached:
            result.reached = True
            break
    horizon.seconds["execute"] += time.perf_counter() - t1
    return x


def _execute_step(
    ab: Abstraction,
    task: Task,
    x: np.ndarray,
    ref: list[tuple[Fraction, ...]],
    choices: list[Choice],
    lo: np.ndarray,
    hi: np.ndarray,
    horizon: HorizonRecord,
    step: int,
    result: PlanResult,
    pairs: list[tuple[int, int]],
) -> None:
    """Integrate one step under the feedback law; check it in continuous time (in place)."""
    names = list(ab.network.names)
    REF = np.array([[float(v) for v in r] for r in ref])[None]
    TARGET = np.array([[float(v) for v in c.target] for c in choices])[None]
    loop = closed_loop(ab, x[None], REF, TARGET, NODES)
    path = loop.path[:, 0, 0]  # (nodes, N, n)
    seed = result.seed

    def bad(i: int, kind: str, value: float) -> None:
        horizon.continuous_ok = False
        result.violations.append(Violation(horizon.index, step, names[i], kind, value, seed))

    worst = loop.worst[0]
    horizon.worst_v_ratio = max(horizon.worst_v_ratio, float(worst.max()))
    for a in np.flatnonzero(worst >= 1.0).tolist():
        bad(a, "|v| >= v_max", float(worst[a]))
    chi_ok = (loop.chi_end[0] >= lo - 1e-12) & (loop.chi_end[0] <= hi + 1e-12)
    for a in np.flatnonzero(~chi_ok.all(axis=1)).tolist():
        bad(a, "chi_i(dt) left its validated enclosure", 0.0)
    for k, obstacle in enumerate(task.obstacles):
        d = _region_distance(path, obstacle)  # (nodes, N)
        horizon.min_obstacle_distance = min(horizon.min_obstacle_distance, float(d.min()))
        for a in np.flatnonzero(d.min(axis=0) <= 0).tolist():
            bad(a, f"entered obstacles[{k}]", float(d[:, a].min()))
    for i, j in pairs:
        d = np.linalg.norm(path[:, i] - path[:, j], axis=-1)
        horizon.min_separation = min(horizon.min_separation, float(d.min()))
        if float(d.min()) < float(task.separation):
            bad(i, f"closer than the separation to {names[j]}", float(d.min()))
    end = path[-1]
    for i, c in enumerate(choices):
        got = ab.cells[i].locate_float(tuple(float(v) for v in end[i]))
        if got != c.cell:
            bad(
                i,
                f"ended outside its planned cell {c.cell.key()}",
                float(np.linalg.norm(end[i] - TARGET[0, i])),
            )
    keep = np.linspace(0, path.shape[0] - 1, KEPT_NODES + 1).round().astype(int)[1:]
    for i in range(len(names)):
        result.trajectories[i] = np.concatenate([result.trajectories[i], path[keep, i]])
    x[:] = end
