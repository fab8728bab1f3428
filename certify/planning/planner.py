"""One synchronous step of a discrete plan: every agent picks a certified, safe successor cell.

Under the configuration the network is in (every agent's cell), agent i's guaranteed
successors are the cells that meet the ball B(c_i; r_i - w_i) around the enclosure of its
reference trajectory's end chi_i(dt) (:meth:`certify.abstraction.Abstraction.post`). The
planner samples points of that open ball (its centre, and points at 0.4, 0.7 and 0.95 of its
radius in a fixed set of directions), each an exact binary64 point shown to lie strictly
inside the ball in rational arithmetic; the cell containing a sample meets the ball, so it is
a certified successor, and the sample (or the cell's reference point, when that is inside the
ball too) is the transition's target point for the feedback law.

Agents choose in a fixed priority order (the spec's, with an agent that found no safe choice
moved to the front on a retry). Each ranks its candidates - an agent with a goal by (cell
inside the goal first, then the distance field at the target, then the distance from c_i,
the least effort), an agent without one by the distance from c_i alone - and takes the first
one that is safe (:mod:`certify.planning.geometry`): its cell clear of every obstacle by
rho_i and apart from every neighbour's chosen cell by sep + rho_i + rho_j.

What this guarantees: every transition taken is one of the certified transition systems'
(so the feedback law realises it), and is provably safe. What it does not: completeness; a
greedy choice can stall (an agent blocked behind a neighbour, or held off its goal by its
own drift), and the plan then reports which agent is stuck and why.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from certify.abstraction.cells import Cell
from certify.abstraction.transition_system import Abstraction
from certify.planning.field import DistanceField
from certify.planning.geometry import boxes_apart, clear_of
from certify.planning.task import Region, Task

__all__ = ["Choice", "StepPlanner", "directions"]

Point = tuple[Fraction, ...]

#: Fractions of the guaranteed ball's radius at which candidate targets are sampled.
RADII = (0.95, 0.7, 0.4)

#: Tries of one step, each with the agent that found no safe choice moved to the front.
RETRIES = 4


def directions(n: int) -> np.ndarray:
    """Unit directions in which candidates are sampled: 16 in the plane, 26 in space
    (the cube's neighbours), the 2n coordinate directions beyond."""
    if n == 2:
        a = np.arange(16) * (2 * math.pi / 16)
        return np.stack([np.cos(a), np.sin(a)], axis=1)
    if n == 1:
        return np.array([[1.0], [-1.0]])
    if n == 3:
        offs = np.array([o for o in itertools.product((-1, 0, 1), repeat=3) if any(o)], float)
        out: np.ndarray = offs / np.linalg.norm(offs, axis=1, keepdims=True)
        return out
    eye = np.eye(n)
    return np.concatenate([eye, -eye])


@dataclass(frozen=True)
class Choice:
    """An agent's transition: the cell it moves to, the target point, and the box of the cell."""

    cell: Cell
    target: Point
    lo: Point
    hi: Point


@dataclass(frozen=True)
class Candidate:
    """A sampled successor with its ranking key."""

    key: tuple[float, ...]
    choice: Choice


def _box_in_region_float(lo: Point, hi: Point, region: Region) -> bool | None:
    """Whether the box lies in the region, in binary64 where that is clear by 1e-9; None
    where the exact test must decide."""
    a = np.array([float(x) for x in region.a])
    blo = np.array([float(x) for x in lo])
    bhi = np.array([float(x) for x in hi])
    scale = 1e-9 * (1.0 + float(np.max(np.abs(a))) + float(np.max(np.abs(bhi - blo))))
    if region.kind == "box":
        b = np.array([float(x) for x in region.b])
        slack = min(float(np.min(blo - a)), float(np.min(b - bhi)))
    else:
        far = np.maximum(np.abs(blo - a), np.abs(bhi - a))
        slack = float(region.radius) - float(np.linalg.norm(far))
    if slack > scale:
        return True
    if slack < -scale:
        return False
    return None


def _inside_ball(
    p: np.ndarray, c: np.ndarray, exact: Point, center: Point, radius: Fraction
) -> bool:
    """Whether the point lies strictly inside B(center; radius): in binary64 when that is
    clear by a relative 1e-9, exactly otherwise."""
    d2, r2 = float(np.sum((p - c) ** 2)), float(radius) ** 2
    if d2 < r2 * (1 - 1e-9):
        return True
    if d2 > r2 * (1 + 1e-9):
        return False
    return sum(((a - b) ** 2 for a, b in zip(exact, center, strict=True)), Fraction(0)) < (
        radius * radius
    )


class StepPlanner:
    """Chooses each step's successors for one horizon's abstraction.

    Parameters
    ----------
    ab
        The horizon's abstraction (from its checked certificate).
    task
        The task.
    fields
        Agent name -> distance field of its goal.
    rho
        Per agent: rho_i = (M(i) + v_max(i)) dt / 2, exactly.
    pairs
        The neighbour pairs (i < j, an edge in either direction).
    """

    def __init__(
        self,
        ab: Abstraction,
        task: Task,
        fields: dict[str, DistanceField],
        rho: Sequence[Fraction],
        pairs: Sequence[tuple[int, int]],
    ) -> None:
        self.ab, self.task, self.fields, self.rho = ab, task, fields, list(rho)
        self.names = list(ab.network.names)
        self.goal: list[Region | None] = [task.goals.get(name) for name in self.names]
        self.neighbours: list[list[int]] = [[] for _ in self.names]
        for i, j in pairs:
            self.neighbours[i].append(j)
            self.neighbours[j].append(i)
        self.dirs = directions(ab.network.n)
        #: Per agent, why its best-ranked candidate was last refused (for a stuck report).
        self.refused: list[str] = ["" for _ in self.names]

    def in_goal(self, i: int, cell: Cell) -> bool:
        """Whether agent i's cell lies inside its goal (exactly; False without a goal)."""
        goal = self.goal[i]
        if goal is None:
            return False
        lo, hi = self.ab.cells[i].box(cell)
        quick = _box_in_region_float(lo, hi, goal)
        return quick if quick is not None else goal.contains_box(lo, hi)

    def candidates(self, i: int, center: Point, radius: Fraction) -> list[Candidate]:
        """Agent i's sampled successors in B(center; radius), best first.

        Every sample is a binary64 point shown to lie strictly inside the ball (in binary64
        where that is clear by a relative 1e-9, exactly otherwise) and located in its cell
        exactly (:meth:`~certify.abstraction.cells.CellDecomposition.locate_float`).
        """
        d = self.ab.cells[i]
        c = np.array([float(x) for x in center])
        rf = float(radius)
        points = np.concatenate([c[None], c + rf * np.concatenate(
            [f * self.dirs for f in RADII])])  # fmt: skip
        seen: dict[Cell, Choice] = {}
        for p in points:
            exact = tuple(Fraction(x) for x in p.tolist())
            if not _inside_ball(p, c, exact, center, radius):
                continue
            cell = d.locate_float(p.tolist())
            if cell is None or cell in seen:
                continue
            ref = self.ab.reference(i, cell)
            ref_f = np.array([float(x) for x in ref])
            target = ref if _inside_ball(ref_f, c, ref, center, radius) else exact
            lo, hi = d.box(cell)
            seen[cell] = Choice(cell, target, lo, hi)
        if not seen:
            return []
        choices = list(seen.values())
        t = np.array([[float(x) for x in ch.target] for ch in choices])
        effort = np.linalg.norm(t - c, axis=1)
        field = self.fields.get(self.names[i])
        out = []
        if field is None:
            out = [Candidate((float(e),), ch) for e, ch in zip(effort, choices, strict=True)]
        else:
            values = field(t)
            for e, v, ch in zip(effort, values, choices, strict=True):
                arrived = 0.0 if self.in_goal(i, ch.cell) else 1.0
                out.append(Candidate((arrived, float(v), float(e)), ch))
        return sorted(out, key=lambda k: k.key)

    def _safe(self, i: int, choice: Choice, chosen: dict[int, Choice]) -> str:
        """'' when the transition to ``choice`` is provably safe, else why it is not."""
        rho = self.rho[i]
        for k, obstacle in enumerate(self.task.obstacles):
            if not clear_of(choice.lo, choice.hi, obstacle, rho):
                return f"obstacles[{k}]"
        for j in self.neighbours[i]:
            other = chosen.get(j)
            if other is None:
                continue
            need = self.task.separation + rho + self.rho[j]
            if not boxes_apart(choice.lo, choice.hi, other.lo, other.hi, need):
                return f"neighbour {self.names[j]}"
        return ""

    def step(self, balls: Sequence[tuple[Point, Fraction]]) -> tuple[list[Choice] | None, str]:
        """Every agent's choice for one step, given its guaranteed ball (centre, radius).

        Returns (choices, "") or (None, why no safe choice was found for some agent).
        """
        count = len(self.names)
        options = [self.candidates(i, c, r) for i, (c, r) in enumerate(balls)]
        order = list(range(count))
        why = ""
        for _ in range(RETRIES):
            chosen: dict[int, Choice] = {}
            failed = -1
            for i in order:
                pick = None
                for rank, cand in enumerate(options[i]):
                    reason = self._safe(i, cand.choice, chosen)
                    if not reason:
                        pick = cand.choice
                        break
                    if rank == 0:
                        self.refused[i] = reason
                if pick is None:
                    failed = i
                    break
                if options[i] and pick == options[i][0].choice:
                    self.refused[i] = ""
                chosen[i] = pick
            if failed < 0:
                return [chosen[i] for i in range(count)], ""
            reasons = sorted({self._safe(failed, c.choice, chosen) for c in options[failed]} - {""})
            why = (
                f"agent {self.names[failed]} has no provably safe successor among "
                f"{len(options[failed])} sampled cells of its post set (too close to "
                f"{', '.join(reasons) or 'nothing: no cell was sampled'})"
            )
            order.remove(failed)
            order.insert(0, failed)
        return None, why

    def start_problem(self, points: Sequence[Point]) -> str:
        """'' when the horizon's start points leave room for a safe first step, else why."""
        for i, p in enumerate(points):
            for k, obstacle in enumerate(self.task.obstacles):
                if not clear_of(p, p, obstacle, self.rho[i]):
                    return (
                        f"agent {self.names[i]} starts within rho = {float(self.rho[i]):.3g} "
                        f"(its speed bound times dt/2) of obstacles[{k}]"
                    )
        for i, near in enumerate(self.neighbours):
            for j in near:
                if j < i:
                    continue
                need = self.task.separation + self.rho[i] + self.rho[j]
                if not boxes_apart(points[i], points[i], points[j], points[j], need):
                    return (
                        f"neighbours {self.names[i]} and {self.names[j]} start closer than "
                        f"the separation plus their rho ({float(need):.3g})"
                    )
        return ""
