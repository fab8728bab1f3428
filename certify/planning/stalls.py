"""When a plan stops moving: detours around the agents that held one, and why each is stuck.

Both only steer or explain; safety never depends on them.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from certify.abstraction.transition_system import Abstraction
from certify.planning.field import DistanceField, distance_fields
from certify.planning.planner import StepPlanner
from certify.planning.task import Region, Task
from dynamics import Network

__all__ = ["detour", "pocket", "stuck_reasons"]


def detour(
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
    others = _held_by(task, i, planner, states, rho, ab)
    for shrink in (1, 2, 4):
        around = [
            Region.ball(
                tuple(Fraction(float(x)) for x in states[j]),
                (task.separation + rho[j] + ab.d_max[j]) / shrink,
            )
            for j in others
        ]
        obstacles = [*task.obstacles, *around]
        field = distance_fields({name: task.goals[name]}, starts, obstacles, inflate)[name]
        # The agent itself must not sit in a blocked part of the grid.
        if np.isfinite(field(states[i][None])[0]):
            return field
    return base


def _held_by(
    task: Task,
    i: int,
    planner: StepPlanner,
    states: np.ndarray,
    rho: list[Fraction],
    ab: Abstraction,
) -> list[int]:
    """The agents that may hold agent i: its neighbours where only they keep apart, else
    every agent within three times the distance the two keep (binary64; steering only)."""
    if planner.neighbours is not None:
        return planner.neighbours[i]
    if task.separation == 0:
        return []
    keep = np.array(
        [float(task.separation + rho[i] + rho[j] + ab.d_max[j]) for j in range(len(rho))]
    )
    d = np.linalg.norm(states - states[i], axis=1)
    return [j for j in np.flatnonzero(d < 3 * keep).tolist() if j != i]


def stuck_reasons(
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


def _descent(field: DistanceField, start: np.ndarray) -> np.ndarray:
    """The way ``field`` leads from ``start`` to its goal: grid nodes, steepest descent."""
    ws = field.workspace
    if ws is None or field.values is None:
        return np.array([start])
    values = field.values.reshape(ws.shape)
    node = np.clip(np.round((start - ws.lo) / ws.h).astype(int), 0, np.array(ws.shape) - 1)
    out = [start]
    offsets = [np.array(o) for o in np.ndindex(*([3] * len(ws.shape)))]
    for _ in range(int(np.sum(ws.shape))):
        best, best_v = None, values[tuple(node)]
        for o in offsets:
            k = node + o - 1
            if np.all(k >= 0) and np.all(k < ws.shape) and values[tuple(k)] < best_v:
                best, best_v = k, values[tuple(k)]
        if best is None or best_v <= 0:
            break
        node = best
        out.append(ws.lo + node * ws.h)
    return np.array(out)


def pocket(
    yielder: int,
    other: int,
    mine: DistanceField,
    theirs: DistanceField,
    states: np.ndarray,
    clearance: float,
) -> tuple[DistanceField, float] | None:
    """Where ``yielder`` can wait while ``other`` passes (two agents holding each other
    head-on, in a corridor): the nearest free grid node, on the yielder's own grid path,
    farther than ``clearance`` from the way ``other`` goes to its goal. Returns the field
    that leads the yielder there, and the value of ``other``'s field at the pocket (once
    ``other`` is well below it, it has passed), or None where no pocket is found.
    Steering only."""
    if mine.workspace is None:
        return None
    ws = mine.workspace
    way = _descent(theirs, states[other])
    nodes = ws.nodes
    near = np.full(nodes.shape[0], np.inf)
    for chunk in np.array_split(way, max(1, len(way) // 64)):
        d = np.linalg.norm(nodes[:, None, :] - chunk[None, :, :], axis=-1).min(axis=1)
        near = np.minimum(near, d)
    graph = ws.graph()  # the fields on the same grid as the goals'
    here = Region.ball(tuple(Fraction(float(x)) for x in states[yielder]), Fraction(1, 10**6))
    reach = DistanceField(here, ws, graph)
    if reach.values is None:
        return None
    cost = np.where(ws.free & (near > clearance), reach.values, np.inf)
    k = int(np.argmin(cost))
    if not np.isfinite(cost[k]):
        return None
    spot = Region.ball(tuple(Fraction(float(x)) for x in nodes[k]), Fraction(ws.h))
    return DistanceField(spot, ws, graph), float(theirs(nodes[k][None])[0])
