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
from typing import overload

import numpy as np

from certify.abstraction.cells import Cell, CellDecomposition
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
    """An agent's transition: the cell it moves to, the target point, and the cell's box
    (exact, and in binary64 for the quick tests)."""

    cell: Cell
    target: Point
    lo: Point
    hi: Point
    lo_f: np.ndarray
    hi_f: np.ndarray


@dataclass
class Candidate:
    """A sampled successor: its ranking key and sample point; its cell and binary64 box
    are found when it is considered (:meth:`StepPlanner.locate`)."""

    key: tuple[float, ...]
    point: np.ndarray
    cell: Cell | None = None
    lo_f: np.ndarray | None = None
    hi_f: np.ndarray | None = None


class Candidates(Sequence[Candidate]):
    """An agent's ranked sample points, made :class:`Candidate` objects only when read (a
    step mostly reads the first one or two of about fifty)."""

    def __init__(self, keys: list[tuple[float, ...]], points: np.ndarray) -> None:
        self._keys, self._points = keys, points
        self._made: dict[int, Candidate] = {}

    def __len__(self) -> int:
        return len(self._keys)

    @overload
    def __getitem__(self, k: int) -> Candidate: ...
    @overload
    def __getitem__(self, k: slice) -> list[Candidate]: ...
    def __getitem__(self, k: int | slice) -> Candidate | list[Candidate]:
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        k = range(len(self))[k]
        made = self._made.get(k)
        if made is None:
            made = self._made[k] = Candidate(self._keys[k], self._points[k])
        return made


def _located(cand: Candidate) -> tuple[Cell, np.ndarray, np.ndarray]:
    """The cell and binary64 box of a located candidate (:meth:`StepPlanner.locate`)."""
    if cand.cell is None or cand.lo_f is None or cand.hi_f is None:
        raise ValueError("The candidate has not been located.")
    return cand.cell, cand.lo_f, cand.hi_f


def _float_box(d: CellDecomposition, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """The cell's box in binary64 (within a few ulps of the exact one: for ranking and the
    quick tests, which leave a relative 1e-9 to the exact ones)."""
    h = float(d.h)
    lo = np.array([float(c) for c in d.center]) + (np.array(cell.cube, float) - 0.5) * h
    if cell.sub is None:
        return lo, lo + h
    lo = lo + np.array(cell.sub, float) * (h / 2)
    return lo, lo + h / 2


def _gap(lo1: np.ndarray, hi1: np.ndarray, lo2: np.ndarray, hi2: np.ndarray) -> float:
    return float(np.linalg.norm(np.maximum(np.maximum(lo2 - hi1, lo1 - hi2), 0.0)))


def _quick(distance: float, bound: float, scale: float) -> bool | None:
    """distance > bound in binary64 where clear by a relative 1e-9; None where it is not."""
    guard = 1e-9 * (scale + distance + bound)
    if distance - bound > guard:
        return True
    if bound - distance > guard:
        return False
    return None


def _box_in_region_float(blo: np.ndarray, bhi: np.ndarray, region: Region) -> bool | None:
    """Whether the box lies in the region, in binary64 where that is clear by 1e-9; None
    where the exact test must decide."""
    a = np.array([float(x) for x in region.a])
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


def _deep_inside(points: np.ndarray, region: Region, depth: float) -> np.ndarray:
    """Which points (rows) lie at least ``depth`` inside the region, in binary64 (a cell of
    diameter at most ``depth`` around such a point lies in the region; for ranking only)."""
    a = np.array([float(x) for x in region.a])
    if region.kind == "box":
        b = np.array([float(x) for x in region.b])
        out: np.ndarray = np.all((points - a >= depth) & (b - points >= depth), axis=1)
        return out
    inside: np.ndarray = np.linalg.norm(points - a, axis=1) + depth <= float(region.radius)
    return inside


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
        #: Every obstacle in binary64: box corners (a ball: its centre twice) and radius.
        self._obstacles = [
            (
                np.array([float(x) for x in o.a]),
                np.array([float(x) for x in o.b]),
                float(o.radius),
            )
            for o in task.obstacles
        ]
        #: Per agent, why its best-ranked candidate was last refused (for a stuck report).
        self.refused: list[str] = ["" for _ in self.names]

    def in_goal(self, i: int, cell: Cell) -> bool:
        """Whether agent i's cell lies inside its goal (exactly; False without a goal)."""
        goal = self.goal[i]
        if goal is None:
            return False
        lo, hi = self.ab.cells[i].box(cell)
        quick = _box_in_region_float(
            np.array([float(x) for x in lo]), np.array([float(x) for x in hi]), goal
        )
        return quick if quick is not None else goal.contains_box(lo, hi)

    def candidates(self, i: int, center: Point, radius: Fraction) -> Candidates:
        """Agent i's sample points in B(center; radius), best first (a binary64 ranking).

        An agent with a goal ranks by (sample deep enough inside the goal that its cell is,
        then the distance field at it, then its distance from the centre: the least
        effort); one without a goal by the distance from the centre. Cells are located only
        for the candidates considered (:meth:`locate`), so a step costs little more than one
        location per agent when the best candidate is safe.
        """
        c = np.array([float(x) for x in center])
        rf = float(radius)
        points = np.concatenate([c[None], c + rf * np.concatenate([f * self.dirs for f in RADII])])
        effort = np.linalg.norm(points - c, axis=1)
        keep = effort < rf * (1 + 1e-9)
        points, effort = points[keep], effort[keep]
        field = self.fields.get(self.names[i])
        goal = self.goal[i]
        if field is None or goal is None:
            order = np.argsort(effort, kind="stable")
            return Candidates([(e,) for e in effort[order].tolist()], points[order])
        values = field(points)
        deep = _deep_inside(points, goal, float(self.ab.d_max[i]))
        arrived = np.where(deep, 0.0, 1.0)
        order = np.lexsort((effort, values, arrived))
        keys = [arrived[order].tolist(), values[order].tolist(), effort[order].tolist()]
        return Candidates(list(zip(*keys, strict=True)), points[order])

    def locate(self, i: int, cand: Candidate) -> bool:
        """Find the candidate's cell and binary64 box; False outside the reach set."""
        if cand.cell is None:
            cell = self.ab.cells[i].locate_float(cand.point.tolist())
            if cell is None:
                return False
            cand.cell = cell
            cand.lo_f, cand.hi_f = _float_box(self.ab.cells[i], cell)
        return True

    def _choice(self, i: int, cand: Candidate, center: Point, radius: Fraction) -> Choice | None:
        """The candidate as a transition: its sample shown strictly inside the ball exactly
        (None if it is not), the target point and the cell's exact box."""
        cell, lo_f, hi_f = _located(cand)
        exact = tuple(Fraction(x) for x in cand.point.tolist())
        c = np.array([float(x) for x in center])
        if not _inside_ball(cand.point, c, exact, center, radius):
            return None
        ref = self.ab.reference(i, cell)
        ref_f = np.array([float(x) for x in ref])
        target = ref if _inside_ball(ref_f, c, ref, center, radius) else exact
        lo, hi = self.ab.cells[i].box(cell)
        return Choice(cell, target, lo, hi, lo_f, hi_f)

    def _safe(self, i: int, cand: Candidate, chosen: dict[int, Choice]) -> str:
        """'' when the transition to ``cand``'s cell is provably safe, else why it is not.

        Each test runs in binary64 first and exactly where that is not clear by 1e-9.
        """
        cell, lo_f, hi_f = _located(cand)
        rho = self.rho[i]
        rho_f = float(rho)
        exact: tuple[Point, Point] | None = None

        def box() -> tuple[Point, Point]:
            nonlocal exact
            if exact is None:
                exact = self.ab.cells[i].box(cell)
            return exact

        scale = float(np.max(np.abs(hi_f))) + float(np.max(hi_f - lo_f))
        for k, (obstacle, (o_lo, o_hi, o_r)) in enumerate(
            zip(self.task.obstacles, self._obstacles, strict=True)
        ):
            quick = _quick(_gap(lo_f, hi_f, o_lo, o_hi), o_r + rho_f, scale)
            if quick is None:
                quick = clear_of(*box(), obstacle, rho)
            if not quick:
                return f"obstacles[{k}]"
        for j in self.neighbours[i]:
            other = chosen.get(j)
            if other is None:
                continue
            need = self.task.separation + rho + self.rho[j]
            quick = _quick(_gap(lo_f, hi_f, other.lo_f, other.hi_f), float(need), scale)
            if quick is None:
                quick = boxes_apart(*box(), other.lo, other.hi, need)
            if not quick:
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
                tried: set[Cell] = set()
                first = True
                for cand in options[i]:
                    if not self.locate(i, cand) or cand.cell in tried:
                        continue
                    assert cand.cell is not None  # noqa: S101 - located
                    tried.add(cand.cell)
                    reason = self._safe(i, cand, chosen)
                    if first and reason:
                        self.refused[i] = reason
                    first = False
                    if not reason:
                        pick = self._choice(i, cand, *balls[i])
                        if pick is not None:
                            break
                if pick is None:
                    failed = i
                    break
                chosen[i] = pick
            if failed < 0:
                return [chosen[i] for i in range(count)], ""
            located = [c for c in options[failed] if self.locate(failed, c)]
            reasons = sorted({self._safe(failed, c, chosen) for c in located} - {""})
            cells = len({c.cell for c in located})
            why = (
                f"agent {self.names[failed]} has no provably safe successor among "
                f"{cells} sampled cells of its post set (too close to "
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
