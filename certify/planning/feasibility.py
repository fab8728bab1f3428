"""Before planning: whether the task can be done at all, said where it cannot.

Three checks, on the task and the first horizon's certificate:

- **A goal smaller than a cell** cannot be reached: a goal is reached when the agent's
  cell lies inside it, and the smallest cell of agent i is a cube of side h_i / 2 (h_i its
  cubes' side, d_max(i) / sqrt(n)). A box goal with a side below h_i / 2, or a ball goal
  whose inscribed cube 2 r / sqrt(n) is below it, holds no cell (exactly).
- **A goal covered by obstacles together**: the goal's bounding box is split in halves
  along every axis, and a piece is covered when it lies inside one obstacle or outside the
  goal (both exact); a goal every piece of which is covered at the finest level has no free
  point.
- **A drift the input cannot counter**: with every agent at its goal's centre (the others
  at their x0), an agent whose |f_i| exceeds v_max(i) cannot stay there. This is a warning
  (an agent may pass through its goal), stated with the numbers; a plan that stalls says
  it again for the agent concerned.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np

from certify.abstraction.flows import AgentFlows
from certify.planning.task import Region, Task
from dynamics import Network

__all__ = ["drift_warnings", "unreachable_goal"]

#: Halvings per axis of a goal's bounding box when looking for a free point in it.
COVER_DEPTH = {1: 12, 2: 6, 3: 4}


def unreachable_goal(task: Task, network: Network, sides: list[Fraction]) -> str:
    """Why some goal can never be reached (smaller than a cell, or covered by the
    obstacles), '' if none. ``sides``: per agent, its cubes' side h_i."""
    n = network.n
    for name, goal in task.goals.items():
        i = network.index(name)
        half = sides[i] / 2  # the smallest cell's side
        if goal.kind == "box":
            fits = min(b - a for a, b in zip(goal.a, goal.b, strict=True)) >= half
        else:
            fits = 4 * goal.radius**2 >= n * half * half  # inscribed cube 2r/sqrt(n)
        if not fits:
            return (
                f"The goal of agent {name} ({goal.describe()}) is smaller than its smallest "
                f"cell (side {float(half):.3g}): no cell lies inside it, so it cannot be "
                "reached; enlarge the goal, or certify finer cells."
            )
        if _covered(goal, task.obstacles, COVER_DEPTH.get(n, 2)):
            return (
                f"The goal of agent {name} ({goal.describe()}) lies inside the obstacles "
                "together: it has no free point to reach."
            )
    return ""


def _covered(goal: Region, obstacles: tuple[Region, ...], depth: int) -> bool:
    """Whether every piece of the goal's bounding box, halved ``depth`` times along each
    axis, lies inside one obstacle or outside the goal (exactly)."""
    if not obstacles:
        return False
    lo, hi = goal.bounding_box()
    stack = [(tuple(lo), tuple(hi), 0)]
    while stack:
        a, b, level = stack.pop()
        if _outside(goal, a, b) or any(o.contains_box(a, b) for o in obstacles):
            continue
        if level == depth:
            return False  # a piece of the goal not shown covered
        mid = tuple((x + y) / 2 for x, y in zip(a, b, strict=True))
        for corner in itertools.product((0, 1), repeat=len(a)):
            lo2 = tuple(m if c else x for x, m, c in zip(a, mid, corner, strict=True))
            hi2 = tuple(y if c else m for y, m, c in zip(b, mid, corner, strict=True))
            stack.append((lo2, hi2, level + 1))
    return True


def _outside(goal: Region, lo: tuple[Fraction, ...], hi: tuple[Fraction, ...]) -> bool:
    """Whether the box [lo, hi] misses the closed goal (exactly)."""
    if goal.kind == "box":
        return any(y < a or x > b for x, y, a, b in zip(lo, hi, goal.a, goal.b, strict=True))
    gap2 = sum(
        (max(x - c, c - y, Fraction(0)) ** 2 for x, y, c in zip(lo, hi, goal.a, strict=True)),
        Fraction(0),
    )
    return gap2 > goal.radius**2


def drift_warnings(
    task: Task, network: Network, values: dict[str, Fraction] | None
) -> dict[str, str]:
    """Per agent whose drift at the goals exceeds its v_max: what it is (binary64)."""
    plant = network.realised(values) if values is not None else network
    at = np.array([[float(x) for x in a.x0] for a in network.agents])
    for name, goal in task.goals.items():
        lo, hi = goal.bounding_box()
        at[network.index(name)] = [(float(x) + float(y)) / 2 for x, y in zip(lo, hi, strict=True)]
    f = AgentFlows(plant).evaluate(at[None])[0]
    out = {}
    for name in task.goals:
        i = network.index(name)
        speed = float(np.linalg.norm(f[i]))
        v_max = float(network.agents[i].v_max)
        if speed >= v_max:
            out[name] = (
                f"with every agent at its goal's centre, the drift on {name} is |f| = "
                f"{speed:.3g}, at least its v_max {v_max:.3g}: it cannot stay at its goal"
            )
    return out
