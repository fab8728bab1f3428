"""One synchronous step of a discrete plan: every agent picks a certified, safe successor cell.

Under the configuration the network is in (every agent's cell), agent i's guaranteed
successors are the cells that meet the ball B(c_i; r_i - w_i) around the enclosure of its
reference trajectory's end chi_i(dt) (:meth:`certify.abstraction.Abstraction.post`). The
planner samples points of that open ball (its centre, and points at 0.4, 0.7 and 0.95 of its
radius in a fixed set of directions), each an exact binary64 point shown to lie strictly
inside the ball in rational arithmetic; the cell containing a sample meets the ball, so it is
a certified successor, and the sample (or the cell's reference point, when that is inside the
ball too) is the transition's target point for the feedback law.

Agents choose in priority order: nearest its goal first (an agent that found no safe choice
moves to the front on a retry), each kept apart from the cells already chosen and from the
least-effort cell (waiting, in effect) of every agent still to choose, so that one still to
choose keeps a way to go. Each ranks its candidates - an agent with a goal by (cell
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

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import overload

import numpy as np

from certify.abstraction.cells import Cell
from certify.abstraction.transition_system import Abstraction
from certify.planning.field import DistanceField
from certify.planning.geometry import (
    Box,
    box_in_region,
    boxes_apart,
    clear_of,
    enclose,
    inside_ball,
    obstacle_box,
)
from certify.planning.proximity import ProximityGrid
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
    (exact, with the float enclosures of the pre-tests)."""

    cell: Cell
    target: Point
    box: Box

    @property
    def lo(self) -> Point:
        """The box's low corner."""
        return self.box.lo

    @property
    def hi(self) -> Point:
        """The box's high corner."""
        return self.box.hi


@dataclass
class Candidate:
    """A sampled successor: its ranking key and sample point; its cell and box are found
    when it is considered (:meth:`StepPlanner.locate`)."""

    key: tuple[float, ...]
    point: np.ndarray
    cell: Cell | None = None
    box: Box | None = None


class Candidates(Sequence[Candidate]):
    """An agent's ranked sample points, made :class:`Candidate` objects only when read (a
    step mostly reads the first one or two of about fifty)."""

    def __init__(
        self, keys: list[tuple[float, ...]], points: np.ndarray, stay: tuple[float, ...] = ()
    ) -> None:
        self._keys, self._points = keys, points
        self._made: dict[int, Candidate] = {}
        #: The key of staying put (the ball's centre): a candidate ranked before it moves
        #: the agent on.
        self.stay = stay

    def better_than_staying(self) -> Sequence[Candidate]:
        """The candidates ranked strictly before staying put (a prefix: the keys are
        sorted)."""
        if not self.stay:
            return self
        n = bisect.bisect_left(self._keys, self.stay)
        prefix = Candidates(self._keys[:n], self._points[:n])
        prefix._made = self._made  # the same indices: candidates located once
        return prefix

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


def _located(cand: Candidate) -> tuple[Cell, Box]:
    """The cell and box of a located candidate (:meth:`StepPlanner.locate`)."""
    if cand.cell is None or cand.box is None:
        raise ValueError("The candidate has not been located.")
    return cand.cell, cand.box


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
        The pairs that keep the separation (i < j), or None for every pair (found through
        a :class:`~certify.planning.proximity.ProximityGrid`, not by testing all N^2).
    """

    def __init__(
        self,
        ab: Abstraction,
        task: Task,
        fields: dict[str, DistanceField],
        rho: Sequence[Fraction],
        pairs: Sequence[tuple[int, int]] | None,
    ) -> None:
        self.ab, self.task, self.fields, self.rho = ab, task, fields, list(rho)
        self.names = list(ab.network.names)
        self.goal: list[Region | None] = [task.goals.get(name) for name in self.names]
        #: Per agent, the agents it keeps apart from (None: every agent, through the grid).
        self.neighbours: list[list[int]] | None = None
        if pairs is not None:
            self.neighbours = [[] for _ in self.names]
            for i, j in pairs:
                self.neighbours[i].append(j)
                self.neighbours[j].append(i)
        #: Bucket side and reach of the proximity grids (floats, rounded up).
        self.reach = enclose(task.separation + 2 * max(self.rho, default=Fraction(0)))[1]
        self.side = self.reach + max(float(d.h) for d in ab.cells) * 1.01
        self.dirs = directions(ab.network.n)
        #: Every obstacle's box (a ball: its centre), with its float enclosures.
        self._obstacles = [obstacle_box(o) for o in task.obstacles]
        #: Per agent, why its best-ranked candidate was last refused (for a stuck report).
        self.refused: list[str] = ["" for _ in self.names]

    def in_goal(self, i: int, cell: Cell) -> bool:
        """Whether agent i's cell lies inside its goal (exactly; False without a goal)."""
        goal = self.goal[i]
        if goal is None:
            return False
        return box_in_region(Box.of(*self.ab.cells[i].box(cell)), goal)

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
        stay = (float(arrived[0]), float(values[0]), float(effort[0]))  # the centre
        return Candidates(list(zip(*keys, strict=True)), points[order], stay)

    def locate(self, i: int, cand: Candidate) -> bool:
        """Find the candidate's cell and box; False outside the reach set."""
        if cand.cell is None:
            cell = self.ab.cells[i].locate_float(cand.point.tolist())
            if cell is None:
                return False
            cand.cell = cell
            cand.box = Box.of(*self.ab.cells[i].box(cell))
        return True

    def _choice(self, i: int, cand: Candidate, center: Point, radius: Fraction) -> Choice | None:
        """The candidate as a transition: its sample shown strictly inside the ball exactly
        (None if it is not), and the target point."""
        cell, box = _located(cand)
        exact = tuple(Fraction(x) for x in cand.point.tolist())
        if not inside_ball(exact, center, radius):
            return None
        ref = self.ab.reference(i, cell)
        target = ref if inside_ball(ref, center, radius) else exact
        return Choice(cell, target, box)

    def _safe(
        self, i: int, cand: Candidate, chosen: dict[int, Choice], held: _Held, roomy: bool = False
    ) -> str:
        """'' when the transition to ``cand``'s cell is provably safe, else why it is not
        (every test exact, :mod:`certify.planning.geometry`): clear of every obstacle by
        rho_i, apart from every chosen cell and every cell held for an agent still to choose
        by sep + rho_i + rho_j. ``roomy`` asks besides (a preference, not a proof) for
        d_max_i + d_max_j more, room for the next steps' cells, or at least no less room
        than waiting would leave."""
        _, box = _located(cand)
        rho = self.rho[i]
        for k, (obstacle, shape) in enumerate(
            zip(self.task.obstacles, self._obstacles, strict=True)
        ):
            if not clear_of(box, obstacle, rho, shape):
                return f"obstacles[{k}]"
        if self.task.separation == 0:
            return ""  # |x_i - x_j| >= 0 holds for every pair
        own = held.boxes.get(i)
        for j, other in held.near(i, box, chosen):
            need = self.task.separation + rho + self.rho[j]
            if not boxes_apart(box, other, need):
                return f"agent {self.names[j]}"
            room = need + self.ab.d_max[i] + self.ab.d_max[j]
            if roomy and not _roomy(box, own, other, float(room)):
                return f"agent {self.names[j]}"
        return ""

    def _priorities(self, options: list[Candidates]) -> list[int]:
        """The order in which agents choose: nearest its goal first (by the distance
        field at the centre of its guaranteed ball), agents without a goal last. In a
        queue the front moves first and makes room for those behind it."""
        value = [
            o.stay[1] if len(o.stay) == 3 and self.goal[i] is not None else math.inf
            for i, o in enumerate(options)
        ]
        return sorted(range(len(options)), key=lambda i: (value[i], i))

    def _fallbacks(self, balls: Sequence[tuple[Point, Fraction]]) -> list[Candidate | None]:
        """Per agent, its least-effort successor (the centre of its guaranteed ball, where
        the reference trajectory's end leads: waiting, in effect), located; its cell is
        held for it while the agents before it choose, so that one still to choose keeps a
        way to go."""
        out: list[Candidate | None] = []
        for i, (center, _) in enumerate(balls):
            cand = Candidate((0.0,), np.array([float(x) for x in center]))
            out.append(cand if self.locate(i, cand) else None)
        return out

    def _pick(
        self, i: int, options: Candidates, ball: tuple[Point, Fraction],
        chosen: dict[int, Choice], held: _Held, fallback: Candidate | None,
    ) -> Choice | None:  # fmt: skip
        """Agent i's best safe candidate that moves it on and leaves room to the others (a
        cell diameter each), else waiting (its least-effort cell) if that is safe, else its
        best safe candidate; None if none is safe. Moving closer than the roomy distance only as the
        last resort keeps crowds from packing so tight that the next horizon's cells leave
        no safe step."""
        passes: list[tuple[bool, Sequence[Candidate]]] = [(True, options.better_than_staying())]
        if fallback is not None:
            passes.append((False, [fallback]))
        passes.append((False, options))
        for roomy, cands in passes:
            tried: set[Cell] = set()
            for cand in cands:
                if not self.locate(i, cand) or cand.cell in tried:
                    continue
                tried.add(_located(cand)[0])
                reason = self._safe(i, cand, chosen, held, roomy)
                if roomy and len(tried) == 1:
                    self.refused[i] = reason  # what held the best candidate back, if any
                if not reason:
                    pick = self._choice(i, cand, *ball)
                    if pick is not None:
                        return pick
        return None

    def step(self, balls: Sequence[tuple[Point, Fraction]]) -> tuple[list[Choice] | None, str]:
        """Every agent's choice for one step, given its guaranteed ball (centre, radius).

        Agents choose in priority order; each is kept apart from the chosen cells and from
        the least-effort cells of those still to choose. One that finds no safe choice goes
        first on the next try. Returns (choices, "") or (None, why no safe choice was found
        for some agent).
        """
        count = len(self.names)
        options = [self.candidates(i, c, r) for i, (c, r) in enumerate(balls)]
        fallbacks = self._fallbacks(balls)
        order = self._priorities(options)
        why = ""
        for _ in range(RETRIES):
            chosen: dict[int, Choice] = {}
            held = _Held(self, fallbacks)
            failed = -1
            for i in order:
                pick = self._pick(i, options[i], balls[i], chosen, held, fallbacks[i])
                if pick is None:
                    failed = i
                    break
                chosen[i] = pick
                held.choose(i, pick.box)
            if failed < 0:
                return [chosen[i] for i in range(count)], ""
            located = [c for c in options[failed] if self.locate(failed, c)]
            reasons = sorted({self._safe(failed, c, chosen, held) for c in located} - {""})
            cells = len({c.cell for c in located})
            why = (
                f"agent {self.names[failed]} has no provably safe successor among "
                f"{cells} sampled cells of its post set (too close to "
                f"{', '.join(reasons) or 'nothing: no cell was sampled'})"
            )
            order.remove(failed)
            order.insert(0, failed)
        return None, why

    def start_problem(self, balls: Sequence[tuple[Point, Fraction]]) -> str:
        """'' when every start the horizon allows leaves room for a safe first step, else
        why. Agent i starts anywhere in the closed ball B[x0_i; r0_i] (r0_i = 0: at x0_i),
        so during the first half step it stays within rho_i + r0_i of x0_i."""
        starts = [Box.point(p) for p, _ in balls]
        for i, (_, r0) in enumerate(balls):
            for k, obstacle in enumerate(self.task.obstacles):
                if not clear_of(starts[i], obstacle, self.rho[i] + r0):
                    ball = f" plus its initial ball's radius {float(r0):.3g}" if r0 else ""
                    return (
                        f"agent {self.names[i]} starts within rho = {float(self.rho[i]):.3g} "
                        f"(its speed bound times dt/2){ball} of obstacles[{k}]"
                    )
        if self.task.separation == 0:
            return ""
        reach = enclose(self.task.separation + 2 * max(self.rho) + 2 * max(r for _, r in balls))
        grid = ProximityGrid(reach[1], reach[1] + 1.0)
        for i, box in enumerate(starts):
            grid.add(i, box)
        for i, (_, r_i) in enumerate(balls):
            near = self.neighbours[i] if self.neighbours is not None else grid.near(starts[i])
            for j in sorted(near):
                if j <= i:
                    continue
                need = self.task.separation + self.rho[i] + self.rho[j] + r_i + balls[j][1]
                if not boxes_apart(starts[i], starts[j], need):
                    who = "neighbours" if self.neighbours is not None else "agents"
                    return (
                        f"{who} {self.names[i]} and {self.names[j]} start closer than the "
                        f"separation plus their rho and initial radii ({float(need):.3g})"
                    )
        return ""


def _gap(p: Box, q: Box) -> float:
    """dist(p, q) in binary64 (for preferences only)."""
    total = 0.0
    for a, b, c, d in zip(p.lo_up, p.hi_dn, q.lo_up, q.hi_dn, strict=True):
        g = max(c - b, a - d, 0.0)
        total += g * g
    return math.sqrt(total)


def _roomy(box: Box, own: Box | None, other: Box, room: float) -> bool:
    """Whether ``box`` leaves ``room`` to ``other``, or no less than the agent's waiting
    cell ``own`` does (binary64: a preference between safe choices)."""
    gap = _gap(box, other)
    if gap >= room:
        return True
    return own is not None and gap >= min(room, _gap(own, other)) * (1 - 1e-9)


class _Held:
    """The cells a step's agents hold: the chosen ones, and the least-effort ones of the
    agents still to choose, each indexed in a :class:`ProximityGrid` (every pair) or looked
    up among the agent's neighbours (separation between neighbours only)."""

    def __init__(self, planner: StepPlanner, fallbacks: list[Candidate | None]) -> None:
        self.neighbours = planner.neighbours
        self.boxes: dict[int, Box] = {
            i: c.box for i, c in enumerate(fallbacks) if c is not None and c.box is not None
        }
        self.chosen: dict[int, Box] = {}
        self.grid = ProximityGrid(planner.reach, planner.side)
        for i, box in self.boxes.items():
            self.grid.add(i, box)

    def choose(self, i: int, box: Box) -> None:
        """Agent i chose ``box``: it holds that cell from now on."""
        self.chosen[i] = box
        self.grid.add(i, box)

    def near(self, i: int, box: Box, chosen: dict[int, Choice]) -> list[tuple[int, Box]]:
        """The cells held near ``box`` by agents other than i (chosen, or still to choose)."""
        if self.neighbours is not None:
            others: Sequence[int] = self.neighbours[i]
        else:
            others = sorted(self.grid.near(box))
        out = []
        for j in others:
            if j == i:
                continue
            held = self.chosen.get(j) if j in chosen else self.boxes.get(j)
            if held is not None:
                out.append((j, held))
        return out
