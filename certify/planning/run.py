"""Plan on the certified abstraction, horizon after horizon, and execute the plan.

Per horizon (:class:`certify.receding.RecedingHorizons` certifies, checks and writes it, or
certifies it while the horizon before runs): build the certificate's transition systems, and
for each of the horizon's steps let every agent choose a certified, provably safe successor
cell (:class:`~certify.planning.planner.StepPlanner`), then execute the steps on the coupled
dynamics with the hybrid feedback law and confirm in continuous time what was proven
(:mod:`certify.planning.execute`). The first step of the first horizon is proved for every
start in the spec's initial balls; the next horizon starts from the states reached
(:mod:`certify.planning.handover`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from certify.abstraction.cells import Cell
from certify.abstraction.transition_system import Abstraction
from certify.bounds.compute import BoundSettings
from certify.certificate.record import read_certificate
from certify.check import CoverProver, check_certificate
from certify.cluster import Executor
from certify.errors import PlanError
from certify.pipeline import Certification
from certify.planning.execute import PlannedStep, execute_horizon
from certify.planning.feasibility import drift_warnings, unreachable_goal
from certify.planning.field import DistanceField, distance_fields
from certify.planning.geometry import enclose
from certify.planning.handover import (
    checked_start,
    from_cells,
    moved,
    outside_start_balls,
    start_balls,
)
from certify.planning.planner import StepPlanner
from certify.planning.records import HorizonRecord, PlanResult, StepRecord, Violation
from certify.planning.stalls import detour, pocket, stuck_reasons
from certify.planning.task import Task, separation_pairs
from certify.receding import Certified, RecedingHorizons, plant_values
from dynamics import Network

__all__ = ["HorizonRecord", "PlanResult", "StepRecord", "Violation", "plan"]

#: Horizons in a row without any agent coming closer to its goal before the plan stops.
STALLED_HORIZONS = 3

#: Validated integration steps of each reference trajectory's enclosure.
ENCLOSURE_STEPS = 16

Ball = tuple[tuple[Fraction, ...], Fraction]


def _rho(ab: Abstraction, record: Any) -> list[Fraction]:
    """rho_i = (M(i) + v_max(i)) dt / 2 from the certificate's numbers, exactly."""
    return [(Fraction(a.M.upper) + a.v_max) * ab.dt / 2 for a in record.agents]


def _checker(
    prover: Callable[[Any], CoverProver | None] | None,
) -> Callable[[dict[str, Any], Certification | None, Network, bool], Any]:
    """The check of each horizon's certificate: in full (and against the spec) for a given
    one; for the run's own, without proving again the covers its confirmation proved."""

    def check(cert: dict[str, Any], run: Certification | None, net: Network, given: bool) -> Any:
        own = None
        if run is not None:
            own = prover(run) if prover is not None else _own_prover(run)
        return check_certificate(cert, own, spec=net if given else None)

    return check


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
    start: np.ndarray | None = None,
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
        A certificate of ``network`` for the first horizon (checked in full first).
    report
        Called after each horizon.
    prover
        ``prover(run)``: the cover prover of a run's own check (default: the covers its
        confirmation proved are not proved twice, the rest in this process).
    pipeline, realtime, warm
        As for :class:`certify.receding.RecedingHorizons`; pipelined, horizon k + 1 starts
        from the cells horizon k's plan ends in (:func:`certify.planning.handover.from_cells`).
    start
        The plant's initial states (N, n), anywhere in the initial balls (default: the
        x0); the first step is proved for every state of those balls.

    Returns
    -------
    PlanResult
        What was planned and executed. A plan that cannot go on (a goal no path leads to
        around the obstacles, a certificate that does not pass its check, a start or a step
        with no provably safe successor) ends there with ``stopped`` saying why, and the
        horizons done so far.

    Raises
    ------
    NotCertifiableError
        When a horizon cannot be certified.
    ValueError
        When ``start`` lies outside the initial balls.
    """
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="next-horizon") as pool:
        driver = RecedingHorizons(
            settings, objective, executor, margin, "certify plan", out_dir,
            pool if pipeline else None, realtime, warm, _checker(prover), certificate,
        )  # fmt: skip
        planning = _Planning(network, task, seed, start, driver, report)
        try:
            planning.run()
        except PlanError as exc:
            planning.result.stopped = str(exc)
        finally:
            driver.stop()
    result = planning.result
    result.seconds = time.perf_counter() - planning.began
    return result


class _Planning:
    """One plan's state across its horizons: the goal fields, detours, progress."""

    def __init__(
        self,
        network: Network,
        task: Task,
        seed: int,
        start: np.ndarray | None,
        driver: RecedingHorizons,
        report: Callable[[HorizonRecord, PlanResult], None] | None,
    ) -> None:
        self.began = time.perf_counter()
        self.network, self.task, self.driver, self.report = network, task, driver, report
        self.pairs = separation_pairs(task, network)
        self.values = plant_values(network, np.random.default_rng(seed))
        self.starts = (
            checked_start(network, start)
            if start is not None
            else np.array([[float(x) for x in a.x0] for a in network.agents])
        )
        N = len(network)
        self.result = PlanResult(
            network, task, [], False, [], [], seed,
            [self.starts[i][None] for i in range(N)], [[] for _ in range(N)],
            realtime=driver.realtime,
        )  # fmt: skip
        self.fields: dict[str, DistanceField] | None = None
        self.detours: dict[str, DistanceField] = {}
        self.drift: dict[str, str] = {}  # per agent, a drift it cannot counter at its goal
        #: Agents waiting in a pocket: the agent each waits for, and the value of that
        #: agent's goal field below which it has passed.
        self.waiting: dict[str, tuple[str, float]] = {}
        self.best = {name: float("inf") for name in task.goals}
        self.idle = 0
        self.inflate = 0.0
        self.clock = 0.0
        self.planner: StepPlanner | None = None
        self.states = self.starts.copy()

    def run(self) -> None:
        """Every horizon until the goals are reached, a promise is broken or it stalls."""
        current = self.network
        for k in range(1, self.task.horizons + 1):
            got = self.driver.obtain(current, k)
            horizon, ab, rho = self._begin(k, got)
            planner = self._planner(ab, rho, horizon)
            balls = start_balls(current, self.states, k)
            why = planner.start_problem(balls)
            if why:
                raise PlanError(f"Horizon {k}: {why}; no step from here is provably safe.")
            cells = [ab.cells[i].locate(p) if r == 0 else None for i, (p, r) in enumerate(balls)]
            steps = _plan_horizon(ab, planner, cells, balls, horizon)
            nxt = None
            if self.driver.pipelined and not steps[-1].reached and k < self.task.horizons:
                nxt = from_cells(current, ab, [c.cell for c in steps[-1].choices])
                self.driver.hand_over(nxt, k + 1)
            self.driver.motion_begins()
            self.states = execute_horizon(
                ab, self.task, steps, self.states, horizon, self.result, self.pairs
            )
            self.driver.motion_ends(len(steps) * float(ab.dt))
            self._check_hand_over(nxt, k, len(steps))
            self.clock += len(horizon.steps) * float(ab.dt)
            if self._done(planner, horizon, rho, ab):
                return
            current = nxt if nxt is not None else moved(current, self.states)
        self._explain()

    def _begin(self, k: int, got: Certified) -> tuple[HorizonRecord, Abstraction, list[Fraction]]:
        """The horizon's record and transition systems, from its checked certificate."""
        check = got.check
        if not check.ok:
            first = check.failures[0]
            raise PlanError(
                f"The certificate of horizon {k} does not pass its check "
                f"({len(check.failures)} failure(s), first: {first}); the plan does not start "
                "on it."
                if k == 1
                else f"The certificate of horizon {k} does not pass its check ({first})."
            )
        record = read_certificate(got.certificate)
        horizon = HorizonRecord(
            k, got.path, record.verdict, True, record.dt, record.ell,
            record.product_log10_states, start=self.clock,
        )  # fmt: skip
        horizon.seconds = {
            "certify": got.seconds, "check": got.check_seconds, "plan": 0.0, "execute": 0.0,
        }  # fmt: skip
        horizon.pipelined = got.pipelined
        horizon.ready_early = got.ready_early
        self.result.horizons.append(horizon)
        if not record.certified:
            raise PlanError(f"Horizon {k} is not certified (verdict {record.verdict}).")
        ab = Abstraction.from_certificate(record, self.values)
        # chi_i(dt) enclosed in 16 validated steps (not 128): the guaranteed balls lose a
        # relative 1e-5 of their radius, the enclosures cost 8x less.
        ab.enclosure_steps = ENCLOSURE_STEPS
        return horizon, ab, _rho(ab, record)

    def _planner(self, ab: Abstraction, rho: list[Fraction], horizon: HorizonRecord) -> StepPlanner:
        """The horizon's step planner (the goal fields made on the first horizon)."""
        if self.fields is None:
            t0 = time.perf_counter()
            why = unreachable_goal(self.task, self.network, [d.h for d in ab.cells])
            if why:
                raise PlanError(why)
            self.drift = drift_warnings(self.task, self.network, self.values)
            self.result.warnings = list(self.drift.values())
            self.inflate = max(float(r) for r in rho) + max(float(d) for d in ab.d_max)
            self.fields = _goal_fields(self.task, self.network, self.starts, self.inflate)
            horizon.seconds["plan"] += time.perf_counter() - t0
        planner = StepPlanner(ab, self.task, {**self.fields, **self.detours}, rho, self.pairs)
        if self.planner is not None:
            planner.refused = self.planner.refused  # why each agent was last held
        self.planner = planner
        return planner

    def _check_hand_over(self, nxt: Network | None, k: int, steps: int) -> None:
        """Pipelined: every state reached lies in the next horizon's initial ball."""
        if nxt is None or self.result.violations:
            return
        for i in outside_start_balls(nxt, self.states):
            self.result.violations.append(
                Violation(
                    k, steps, self.network.names[i],
                    "ended outside the next horizon's initial ball", 0.0, self.result.seed,
                )
            )  # fmt: skip

    def _done(
        self, planner: StepPlanner, horizon: HorizonRecord, rho: list[Fraction], ab: Abstraction
    ) -> bool:
        """Whether the plan ends after this horizon (reached, broken, or stalled); else the
        stalled agents get detours for the next one."""
        fields = self.fields or {}
        progress, stalled = False, []
        for name, f in fields.items():
            i = self.network.index(name)
            value = float(f(self.states[i][None])[0])
            if value < self.best[name] - 1e-6:
                progress = True
                if name not in self.waiting:
                    self.detours.pop(name, None)
            elif value > 0:
                stalled.append(i)
            self.best[name] = min(self.best[name], value)
        if self.report is not None:
            self.report(horizon, self.result)
        if self.result.violations or self.result.reached:
            return True
        self.idle = 0 if progress else self.idle + 1
        if self.idle >= STALLED_HORIZONS:
            self._explain()
            return True
        t0 = time.perf_counter()
        self._release_pockets()
        for i in stalled:
            name = self.network.names[i]
            if name in self.waiting:
                continue
            if not self._give_way(planner, i, rho, ab):
                self.detours[name] = detour(
                    self.task, name, i, planner, self.states, rho, ab, self.inflate, self.starts
                )
        horizon.seconds["plan"] += time.perf_counter() - t0
        return False

    def _give_way(self, planner: StepPlanner, i: int, rho: list[Fraction], ab: Abstraction) -> bool:
        """Two agents that hold each other head-on: the one farther from its goal waits in
        a pocket off the other's way until the other has passed. Whether one was set."""
        names = self.network.names
        held = planner.refused[i]
        if not held.startswith("agent "):
            return False
        j = self.network.index(held[len("agent ") :])
        if planner.refused[j] != f"agent {names[i]}" or names[j] in self.waiting:
            return False
        fields = self.fields or {}
        if names[i] not in fields or names[j] not in fields:
            return False
        value = [float(fields[names[a]](self.states[a][None])[0]) for a in (i, j)]
        yielder, other = (i, j) if value[0] >= value[1] else (j, i)
        clear = float(self.task.separation + rho[i] + rho[j] + 2 * (ab.d_max[i] + ab.d_max[j]))
        got = pocket(
            yielder, other, fields[names[yielder]], fields[names[other]], self.states, clear
        )
        if got is None:
            return False
        lead, passed = got
        self.detours[names[yielder]] = lead
        self.waiting[names[yielder]] = (names[other], passed - clear)
        self.detours.pop(names[other], None)
        return True

    def _release_pockets(self) -> None:
        """An agent waiting in a pocket goes on once the agent it waits for has passed."""
        fields = self.fields or {}
        for name, (other, below) in list(self.waiting.items()):
            j = self.network.index(other)
            if float(fields[other](self.states[j][None])[0]) < below:
                del self.waiting[name]
                self.detours.pop(name, None)

    def _explain(self) -> None:
        """Why the agents that have not arrived are where they are."""
        if self.result.reached or self.result.violations or self.planner is None:
            return
        arrived = self.result.horizons[-1].arrived if self.result.horizons else []
        lines = stuck_reasons(
            self.planner, self.task, self.network, self.states, self.fields or {}, arrived
        )
        self.result.stuck = [
            line + (f"; {self.drift[name]}" if name in self.drift else "")
            for line, name in ((ln, ln.split(" ", 1)[0]) for ln in lines)
        ]


def _goal_fields(
    task: Task, network: Network, starts: np.ndarray, inflate: float
) -> dict[str, DistanceField]:
    """Every goal's distance field; a goal no path leads to from its agent's start is
    refused."""
    fields = distance_fields(dict(task.goals), starts, task.obstacles, inflate)
    for name, f in fields.items():
        i = network.index(name)
        if not np.isfinite(f(starts[i][None])[0]):
            raise PlanError(
                f"Agent {name} cannot reach its goal ({task.goals[name].describe()}): "
                "no path leads there from its start around the obstacles, inflated by "
                f"{inflate:.3g} (its clearance)."
            )
    return fields


def _plan_horizon(
    ab: Abstraction,
    planner: StepPlanner,
    cells: list[Cell | None],
    balls: Sequence[tuple[tuple[Fraction, ...], Fraction]],
    horizon: HorizonRecord,
) -> list[PlannedStep]:
    """The horizon's discrete plan (until every goal is reached): it depends on the cells
    only, so it is fixed before anything moves and its end cells are known in advance.

    An agent whose start is a ball (``cells[i]`` None) may be in any cell the ball meets;
    its first step encloses chi_i(dt) from every reference point of those cells (all within
    x0_radius + d_max of x0), so the step's guaranteed ball serves each of them."""
    N = len(cells)
    names = planner.names
    goals = [i for i in range(N) if planner.goal[i] is not None]
    out: list[PlannedStep] = []
    t0 = time.perf_counter()
    for m in range(horizon.ell):
        known = [c for c in cells if c is not None]
        ref: list[tuple[Fraction, ...] | None] = [
            None if c is None else ab.reference(i, c) for i, c in enumerate(cells)
        ]
        boxes = [
            ab.reference_box(i, c) if c is not None else _ball_box(*balls[i], ab.d_max[i])
            for i, c in enumerate(cells)
        ]
        ref_lo = np.array([b[0] for b in boxes])[None]
        ref_hi = np.array([b[1] for b in boxes])[None]
        lo, hi = ab.enclose_all(ref_lo, ref_hi)
        guaranteed = [ab.target_ball(i, lo[0, i], hi[0, i]) for i in range(N)]
        choices, why = planner.step(guaranteed)
        if choices is None:
            horizon.seconds["plan"] += time.perf_counter() - t0
            where = "" if len(known) == N else " (from every start of the initial balls)"
            raise PlanError(f"Horizon {horizon.index}, step {m + 1}{where}: {why}.")
        cells = [c.cell for c in choices]
        arrived = [names[i] for i in goals if planner.in_goal(i, choices[i].cell)]
        out.append(PlannedStep(choices, ref, lo[0], hi[0], arrived, len(arrived) == len(goals)))
        if len(arrived) == len(goals):
            break
    horizon.seconds["plan"] += time.perf_counter() - t0
    return out


def _ball_box(
    x0: tuple[Fraction, ...], r0: Fraction, d_max: Fraction
) -> tuple[list[float], list[float]]:
    """Floats around every reference point of a cell that meets B[x0; r0]: the box
    x0 -+ (r0 + d_max), outward rounded."""
    reach = r0 + d_max
    return [enclose(x - reach)[0] for x in x0], [enclose(x + reach)[1] for x in x0]
