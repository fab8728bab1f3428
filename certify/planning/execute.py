"""Execute a horizon's discrete plan on the coupled dynamics, and check it in continuous time.

Each step runs under the hybrid feedback law (:func:`certify.abstraction.simulate.closed_loop`,
the same integration as ``certify simulate``) and is confirmed against what was proven: no
sample of a trajectory in an obstacle or closer than the separation to another agent (every
pair, or the neighbours, as the task says), |v_i| < v_max(i), chi_i(dt) in its validated
enclosure, and every agent in its planned cell at the end of the step. A step that starts
from a ball (the first step of a plan whose starts are known only within x0_radius) is
executed from the cell the plant's state is actually in.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from scipy.spatial import cKDTree

from certify.abstraction.simulate import closed_loop
from certify.abstraction.transition_system import Abstraction
from certify.planning.field import signed_distance
from certify.planning.planner import Choice
from certify.planning.records import HorizonRecord, PlanResult, StepRecord, Violation
from certify.planning.task import Task

__all__ = [
    "KEPT_NODES",
    "NODES",
    "PlannedStep",
    "execute_horizon",
    "pair_distances",
]


#: Nodes per step at which the executed trajectories are checked.
NODES = 100


#: Nodes per step kept in the result for figures.
KEPT_NODES = 10


@dataclass
class PlannedStep:
    """One step of a horizon's discrete plan, before it is executed."""

    choices: list[Choice]
    #: Per agent, its cell's reference point (None: the step starts from a ball, and the
    #: reference is that of the cell the plant is found in).
    references: list[tuple[Fraction, ...] | None]
    lo: np.ndarray
    hi: np.ndarray
    arrived: list[str]
    reached: bool


def execute_horizon(
    ab: Abstraction,
    task: Task,
    steps: list[PlannedStep],
    states: np.ndarray,
    horizon: HorizonRecord,
    result: PlanResult,
    pairs: Sequence[tuple[int, int]] | None,
) -> np.ndarray:
    """Execute the planned steps, checking each in continuous time; the end states.

    ``pairs``: the pairs that keep the task's separation (None: every pair)."""
    x = states.copy()
    t1 = time.perf_counter()
    for m, step in enumerate(steps):
        choices = step.choices
        ref = _references(ab, x, step.references)
        if ref is None:
            horizon.continuous_ok = False
            result.violations.append(
                Violation(horizon.index, m + 1, "", "a start outside the reach sets", 0.0, 0)
            )
            break
        path = _execute_step(ab, x, ref, choices, step, horizon, m + 1, result)
        _check_step(ab, task, path, choices, horizon, m + 1, result, pairs)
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


def _references(
    ab: Abstraction, x: np.ndarray, planned: Sequence[tuple[Fraction, ...] | None]
) -> np.ndarray | None:
    """The reference points of the step's configuration (N, n): the planned cells', and for
    an agent that starts from a ball, that of the cell its state is in (None if a state is
    outside its reach set)."""
    out = []
    for i, r in enumerate(planned):
        if r is None:
            cell = ab.cells[i].locate_float(tuple(float(v) for v in x[i]))
            if cell is None:
                return None
            r = ab.reference(i, cell)
        out.append([float(v) for v in r])
    return np.array(out)


def _execute_step(
    ab: Abstraction,
    x: np.ndarray,
    ref: np.ndarray,
    choices: list[Choice],
    step: PlannedStep,
    horizon: HorizonRecord,
    index: int,
    result: PlanResult,
) -> np.ndarray:
    """Integrate one step under the feedback law (``x`` in place); the path (nodes, N, n),
    with the promises of the feedback law itself checked."""
    target = np.array([[float(v) for v in c.target] for c in choices])[None]
    loop = closed_loop(ab, x[None], ref[None], target, NODES)
    path: np.ndarray = loop.path[:, 0, 0]
    names = list(ab.network.names)

    def bad(i: int, kind: str, value: float) -> None:
        horizon.continuous_ok = False
        result.violations.append(
            Violation(horizon.index, index, names[i], kind, value, result.seed)
        )

    worst = loop.worst[0]
    horizon.worst_v_ratio = max(horizon.worst_v_ratio, float(worst.max()))
    for a in np.flatnonzero(worst >= 1.0).tolist():
        bad(a, "|v| >= v_max", float(worst[a]))
    chi_ok = (loop.chi_end[0] >= step.lo - 1e-12) & (loop.chi_end[0] <= step.hi + 1e-12)
    for a in np.flatnonzero(~chi_ok.all(axis=1)).tolist():
        bad(a, "chi_i(dt) left its validated enclosure", 0.0)
    end = path[-1]
    for i, c in enumerate(choices):
        got = ab.cells[i].locate_float(tuple(float(v) for v in end[i]))
        if got != c.cell:
            bad(
                i,
                f"ended outside its planned cell {c.cell.key()}",
                float(np.linalg.norm(end[i] - target[0, i])),
            )
    keep = np.linspace(0, path.shape[0] - 1, KEPT_NODES + 1).round().astype(int)[1:]
    for i in range(len(names)):
        result.trajectories[i] = np.concatenate([result.trajectories[i], path[keep, i]])
    x[:] = end
    return path


def _check_step(
    ab: Abstraction,
    task: Task,
    path: np.ndarray,
    choices: list[Choice],
    horizon: HorizonRecord,
    index: int,
    result: PlanResult,
    pairs: Sequence[tuple[int, int]] | None,
) -> None:
    """The step's path against the obstacles and the separation (binary64 samples)."""
    names = list(ab.network.names)

    def bad(i: int, kind: str, value: float) -> None:
        horizon.continuous_ok = False
        result.violations.append(
            Violation(horizon.index, index, names[i], kind, value, result.seed)
        )

    for k, obstacle in enumerate(task.obstacles):
        d = signed_distance(path, obstacle)  # (nodes, N)
        horizon.min_obstacle_distance = min(horizon.min_obstacle_distance, float(d.min()))
        for a in np.flatnonzero(d.min(axis=0) <= 0).tolist():
            bad(a, f"entered obstacles[{k}]", float(d[:, a].min()))
    closest, close = pair_distances(path, pairs, float(task.separation))
    horizon.min_separation = min(horizon.min_separation, closest)
    for i, j, d_ij in close:
        bad(i, f"closer than the separation to {names[j]}", d_ij)


def pair_distances(
    path: np.ndarray, pairs: Sequence[tuple[int, int]] | None, separation: float
) -> tuple[float, list[tuple[int, int, float]]]:
    """The least distance between two agents over the path's nodes (nodes, N, n), and the
    pairs closer than ``separation`` (with their least distance).

    ``pairs`` None: every pair, through a k-d tree per node (scipy's), not all N^2."""
    if pairs is not None:
        if not pairs:
            return math.inf, []
        i_idx = np.array([p[0] for p in pairs])
        j_idx = np.array([p[1] for p in pairs])
        d = np.linalg.norm(path[:, i_idx] - path[:, j_idx], axis=-1).min(axis=0)
        close = [
            (i, j, x)
            for i, j, x in zip(i_idx.tolist(), j_idx.tolist(), d.tolist(), strict=True)
            if x < separation
        ]
        return float(d.min()), close
    if path.shape[1] < 2:
        return math.inf, []
    best = math.inf
    found: dict[tuple[int, int], float] = {}
    for node in path:
        tree = cKDTree(node)
        nearest, _ = tree.query(node, k=2)
        best = min(best, float(nearest[:, 1].min()))
        if separation > 0:
            for i, j in sorted(tree.query_pairs(separation)):
                dist = float(np.linalg.norm(node[i] - node[j]))
                if dist < separation:
                    found[(i, j)] = min(found.get((i, j), math.inf), dist)
    return best, [(i, j, d) for (i, j), d in sorted(found.items())]
