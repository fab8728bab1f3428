"""Reach-avoid task files: goals per agent, shared obstacles, a separation, a horizon budget.

A task is read with the spec files' exact reading of numbers (YAML, JSON or TOML; decimals
become exact rationals, nothing in the file is executed) and checked against the network it
is for. Every problem is a :class:`~certify.errors.TaskError` naming the file and the field::

    network: swap4                 # must match the spec's name
    goals:                         # every agent that has a task
      a1: {center: [3, 3], radius: 0.4}
      a2: {lo: [-3.5, 2.5], hi: [-2.5, 3.5]}
    obstacles:                     # shared by all agents: balls and boxes
      - {center: [0, 0], radius: 1}
      - {lo: [1, -4], hi: [1.5, -1]}
    separation: 0.3                # optional: every two agents keep at least this distance
    separation_scope: all          # optional: all (default) or neighbours (graph edges only)
    horizons: 20                   # give up after this many

Regions are closed: a ball {x : |x - c| <= radius} or a box {lo <= x <= hi}. A goal is
reached when the agent's cell lies inside it; an obstacle is avoided when no point of the
agent's trajectory lies in it. Obstacles are fixed (moving ones are not supported).
Coordinates, radii and the separation lie within +-1e12 (:data:`MAX_COORDINATE`), as do
the agents' starts: the workspace grid that steers the planner computes in binary64.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from certify.errors import TaskError
from dynamics import ModelError, Network, SpecError, as_written, did_you_mean, read_mapping
from dynamics.numbers import to_exact

__all__ = [
    "Region",
    "Task",
    "load_task",
    "neighbour_pairs",
    "separation_pairs",
    "task_from_mapping",
    "task_names",
    "task_text",
]

Point = tuple[Fraction, ...]

#: Prefix of the built-in tasks (``example:swap4``).
EXAMPLE_PREFIX = "example:"

_KEYS = ("network", "goals", "obstacles", "separation", "separation_scope", "horizons")

#: Who keeps the separation: every pair of agents, or only graph neighbours.
SCOPES = ("all", "neighbours")

#: Largest magnitude of a task's coordinates and radii (and of the agents' starts).
MAX_COORDINATE = Fraction(10**12)


@dataclass(frozen=True)
class Region:
    """A closed ball (``center``, ``radius``) or a closed box (``lo``, ``hi``), exactly."""

    kind: str
    a: Point
    b: Point
    radius: Fraction = Fraction(0)

    @classmethod
    def ball(cls, center: Sequence[Fraction], radius: Fraction) -> Region:
        """The closed ball B[center; radius]."""
        return cls("ball", tuple(center), tuple(center), radius)

    @classmethod
    def box(cls, lo: Sequence[Fraction], hi: Sequence[Fraction]) -> Region:
        """The closed box [lo, hi]."""
        return cls("box", tuple(lo), tuple(hi))

    @property
    def n(self) -> int:
        """The dimension."""
        return len(self.a)

    def contains(self, p: Sequence[Fraction]) -> bool:
        """Whether the point lies in the closed region."""
        if self.kind == "box":
            return all(lo <= x <= hi for x, lo, hi in zip(p, self.a, self.b, strict=True))
        d2 = sum(((x - c) ** 2 for x, c in zip(p, self.a, strict=True)), Fraction(0))
        return d2 <= self.radius**2

    def contains_box(self, lo: Sequence[Fraction], hi: Sequence[Fraction]) -> bool:
        """Whether the box [lo, hi] lies in the region (for a ball: its farthest corner)."""
        if self.kind == "box":
            return all(a <= x and y <= b for x, y, a, b in zip(lo, hi, self.a, self.b, strict=True))
        far = sum(
            (max(abs(x - c), abs(y - c)) ** 2 for x, y, c in zip(lo, hi, self.a, strict=True)),
            Fraction(0),
        )
        return far <= self.radius**2

    def meets_ball(self, center: Sequence[Fraction], radius: Fraction) -> bool:
        """Whether the region meets the closed ball B[center; radius], exactly."""
        if self.kind == "box":
            gaps = (
                max(a - x, x - b, Fraction(0))
                for x, a, b in zip(center, self.a, self.b, strict=True)
            )
            gap2 = sum((g * g for g in gaps), Fraction(0))
            return gap2 <= radius**2
        d2 = sum(((x - c) ** 2 for x, c in zip(center, self.a, strict=True)), Fraction(0))
        return d2 <= (self.radius + radius) ** 2

    def bounding_box(self) -> tuple[Point, Point]:
        """The smallest box containing the region."""
        if self.kind == "box":
            return self.a, self.b
        return tuple(c - self.radius for c in self.a), tuple(c + self.radius for c in self.a)

    def describe(self) -> str:
        """The region as the task file writes it, e.g. ``ball [0, 0] r 1``."""
        if self.kind == "ball":
            return f"ball {_shown(self.a)} r {_num(self.radius)}"
        return f"box {_shown(self.a)}..{_shown(self.b)}"

    def to_json(self) -> dict[str, Any]:
        """The region as a task file (and ``plan.json``) writes it, numbers as strings."""
        if self.kind == "ball":
            return {"center": [_num(x) for x in self.a], "radius": _num(self.radius)}
        return {"lo": [_num(x) for x in self.a], "hi": [_num(x) for x in self.b]}


def _num(x: Fraction) -> str:
    return str(x.numerator) if x.denominator == 1 else f"{float(x):.12g}"


def _shown(p: Sequence[Fraction]) -> str:
    return "[" + ", ".join(_num(x) for x in p) + "]"


@dataclass(frozen=True)
class Task:
    """A reach-avoid task for a network.

    Attributes
    ----------
    network
        The name of the network it is for (the spec's ``name``).
    goals
        Agent name -> its goal region (agents without one just keep moving safely).
    obstacles
        Regions no agent may enter.
    separation
        The least distance every two agents keep (with ``separation_scope`` "neighbours":
        only neighbours, an edge in either direction of the graph).
    horizons
        The most horizons the plan may take.
    source
        The file (or ``example:NAME``) the task was read from, for messages.
    """

    network: str
    goals: Mapping[str, Region]
    obstacles: tuple[Region, ...]
    separation: Fraction = Fraction(0)
    horizons: int = 20
    source: str = "<task>"
    separation_scope: str = "all"

    def to_json(self) -> dict[str, Any]:
        """The task as data (for ``plan.json``)."""
        return {
            "network": self.network,
            "goals": {k: v.to_json() for k, v in self.goals.items()},
            "obstacles": [o.to_json() for o in self.obstacles],
            "separation": _num(self.separation),
            "separation_scope": self.separation_scope,
            "horizons": self.horizons,
        }


def _folder() -> Any:
    return resources.files("certify.planning") / "tasks"


def task_names() -> list[str]:
    """Names of the built-in tasks (each for the built-in network of the same name)."""
    return sorted(p.name[:-5] for p in _folder().iterdir() if p.name.endswith(".yaml"))


def task_text(name: str) -> str:
    """The text of built-in task ``name``."""
    text: str = (_folder() / f"{name}.yaml").read_text("utf-8")
    return text


def load_task(task: str | Path, network: Network) -> Task:
    """Read and check a task file (or ``example:NAME``) for ``network``.

    Raises
    ------
    TaskError
        For an unreadable file or an invalid task, naming the file and the field.
    """
    text = str(task)
    if text.startswith(EXAMPLE_PREFIX):
        name = text[len(EXAMPLE_PREFIX) :]
        if name not in task_names():
            raise TaskError(
                text, "", f"there is no built-in task {name!r}; available: "
                f"{', '.join(task_names())}."
            )  # fmt: skip
        with resources.as_file(_folder() / f"{name}.yaml") as path:
            data = _read(path, text)
        return task_from_mapping(data, network, text)
    return task_from_mapping(_read(Path(task), text), network, text)


def _read(path: Path, source: str) -> object:
    try:
        return read_mapping(path)
    except SpecError as exc:
        raise TaskError(source, exc.location, exc.message) from None


def task_from_mapping(data: object, network: Network, source: str = "<task>") -> Task:
    """Build and check a task from parsed data (numbers exact) for ``network``.

    Raises
    ------
    TaskError
        Naming ``source`` and the offending field.
    """
    try:
        return _build(data, network, source)
    except ModelError as exc:
        raise TaskError(source, exc.field, exc.message) from None


def _build(data: object, network: Network, source: str) -> Task:
    if not isinstance(data, Mapping):
        raise ModelError("", "a task file holds a mapping with keys " + ", ".join(_KEYS) + ".")
    for key in data:
        if key not in _KEYS:
            raise ModelError(
                str(key),
                f"unknown key {key!r}{did_you_mean(str(key), _KEYS)}; expected one of "
                f"{', '.join(_KEYS)}.",
            )
    for key in ("network", "goals"):
        if key not in data:
            raise ModelError("", f"the required key {key!r} is missing.")
    name = data["network"]
    if name != network.name:
        raise ModelError(
            "network", f"the task is for the network {name!r}, the spec is {network.name!r}."
        )
    n = network.n
    goals_raw = data["goals"]
    if not isinstance(goals_raw, Mapping) or not goals_raw:
        raise ModelError("goals", "expected a mapping from agent names to regions.")
    goals: dict[str, Region] = {}
    for agent, region in goals_raw.items():
        if agent not in network.names:
            raise ModelError(f"goals.{agent}", f"{agent!r} is not an agent of {network.name}.")
        goals[str(agent)] = _region(region, f"goals.{agent}", n)
    obstacles_raw = data.get("obstacles", [])
    if not isinstance(obstacles_raw, list):
        raise ModelError("obstacles", "expected a list of regions.")
    obstacles = tuple(_region(o, f"obstacles[{k}]", n) for k, o in enumerate(obstacles_raw))
    separation = _coordinate(data.get("separation", 0), "separation")
    if separation < 0:
        raise ModelError("separation", f"must be >= 0, got {_num(separation)}.")
    scope = data.get("separation_scope", "all")
    if scope not in SCOPES:
        raise ModelError(
            "separation_scope",
            f"expected one of {', '.join(SCOPES)}, got {as_written(scope)}"
            f"{did_you_mean(str(scope), SCOPES)}.",
        )
    horizons = data.get("horizons", 20)
    if isinstance(horizons, bool) or not isinstance(horizons, int) or horizons < 1:
        raise ModelError("horizons", f"expected a whole number >= 1, got {as_written(horizons)}.")
    task = Task(str(name), goals, obstacles, separation, horizons, source, str(scope))
    _check_geometry(task, network)
    return task


def _region(value: object, where: str, n: int) -> Region:
    if not isinstance(value, Mapping):
        raise ModelError(where, "expected a ball {center, radius} or a box {lo, hi}.")
    keys = set(value)
    if keys == {"center", "radius"}:
        center = _point(value["center"], f"{where}.center", n)
        radius = _coordinate(value["radius"], f"{where}.radius")
        if radius <= 0:
            raise ModelError(f"{where}.radius", f"must be > 0, got {_num(radius)}.")
        return Region.ball(center, radius)
    if keys == {"lo", "hi"}:
        lo = _point(value["lo"], f"{where}.lo", n)
        hi = _point(value["hi"], f"{where}.hi", n)
        for k, (a, b) in enumerate(zip(lo, hi, strict=True)):
            if not a < b:
                raise ModelError(
                    f"{where}.hi[{k}]", f"must be above lo[{k}] = {_num(a)}, got {_num(b)}."
                )
        return Region.box(lo, hi)
    raise ModelError(where, _region_keys_problem(keys))


def _region_keys_problem(keys: set[Any]) -> str:
    """Why a region's keys are not those of a ball or a box, with a hint where one helps."""
    words = sorted(map(str, keys))
    if any(w in ("moving", "velocity", "path", "trajectory") for w in words):
        return (
            "moving obstacles are not supported: a region is a fixed ball {center, radius} "
            f"or box {{lo, hi}}, got the keys {', '.join(words)}."
        )
    hints = "".join(
        did_you_mean(w, ("center", "radius", "lo", "hi"))
        for w in words
        if w not in ("center", "radius", "lo", "hi")
    )
    return (
        "expected the keys center and radius (a ball) or lo and hi (a box), got "
        f"{', '.join(words) or 'none'}{hints}."
    )


def _coordinate(value: object, where: str) -> Fraction:
    """A task number, exact, within +-:data:`MAX_COORDINATE`."""
    x = to_exact(value, where)
    if abs(x) > MAX_COORDINATE:
        raise ModelError(
            where,
            f"{as_written(value)} is too large: task coordinates and radii must lie within "
            "+-1e12 (the planner's workspace grid computes in binary64).",
        )
    return x


def _point(value: object, where: str, n: int) -> Point:
    if not isinstance(value, list):
        raise ModelError(where, f"expected a list of {n} numbers.")
    if len(value) != n:
        raise ModelError(where, f"expected {n} numbers (the spec's state), got {len(value)}.")
    return tuple(_coordinate(v, f"{where}[{k}]") for k, v in enumerate(value))


def _check_geometry(task: Task, network: Network) -> None:
    """Starts within the planner's range, initial balls clear of the obstacles and apart,
    goals not inside an obstacle."""
    for agent in network.agents:
        if max(abs(x) for x in agent.x0) + agent.x0_radius > MAX_COORDINATE:
            raise ModelError(
                "network",
                f"agent {agent.name} starts at {_shown(agent.x0)}, beyond +-1e12 (the "
                "planner's workspace grid computes in binary64).",
            )
    for k, obstacle in enumerate(task.obstacles):
        for agent in network.agents:
            if obstacle.meets_ball(agent.x0, agent.x0_radius):
                who = (
                    f"agent {agent.name} starts inside this obstacle (x0 = {_shown(agent.x0)})"
                    if agent.x0_radius == 0
                    else f"the initial ball of agent {agent.name} (x0 = {_shown(agent.x0)}, "
                    f"x0_radius = {_num(agent.x0_radius)}) meets this obstacle"
                )
                raise ModelError(f"obstacles[{k}]", f"{who} ({obstacle.describe()}).")
        _check_goals_outside(task, k, obstacle)
    for i, j in _close_starts(task, network):
        a, b = network.agents[i], network.agents[j]
        d2 = sum(((x - y) ** 2 for x, y in zip(a.x0, b.x0, strict=True)), Fraction(0))
        who = "neighbours" if task.separation_scope == "neighbours" else "agents"
        balls = " (less their x0_radius)" if a.x0_radius or b.x0_radius else ""
        raise ModelError(
            "separation",
            f"{who} {a.name} and {b.name} start {float(d2) ** 0.5:.6g} apart{balls}, closer "
            f"than the separation {_num(task.separation)}.",
        )


def _check_goals_outside(task: Task, k: int, obstacle: Region) -> None:
    for name, goal in task.goals.items():
        lo, hi = goal.bounding_box()
        inside = (
            obstacle.contains_box(lo, hi)
            if goal.kind == "box"
            else obstacle.contains(goal.a) and _ball_in(goal, obstacle)
        )
        if inside:
            raise ModelError(
                f"goals.{name}",
                f"the goal lies inside obstacles[{k}] ({obstacle.describe()}).",
            )


def separation_pairs(task: Task, network: Network) -> list[tuple[int, int]] | None:
    """The pairs that keep the separation: the neighbour pairs for the scope "neighbours",
    None (every pair) otherwise."""
    return neighbour_pairs(network) if task.separation_scope == "neighbours" else None


def _close_starts(task: Task, network: Network) -> list[tuple[int, int]]:
    """The pairs (that keep the separation) whose initial balls may come closer than it:
    |x0_i - x0_j| - r0_i - r0_j < sep, decided exactly.

    Every pair is screened in binary64 first: the computed distance is within
    1e-12 (|x|_max + d) of the exact one for coordinates within +-1e12 (a few roundings
    of relative 2^-53 each), so a pair whose float distance exceeds the need by more than
    that is apart; the exact test decides the rest.
    """
    pairs = separation_pairs(task, network)
    if task.separation == 0:
        return []
    x = np.array([[float(v) for v in a.x0] for a in network.agents])
    r = np.array([float(a.x0_radius) for a in network.agents])
    sep = float(task.separation)
    if pairs is None:
        i_idx, j_idx = np.triu_indices(len(x), 1)
    else:
        i_idx = np.array([p[0] for p in pairs], dtype=int)
        j_idx = np.array([p[1] for p in pairs], dtype=int)
    d = np.linalg.norm(x[i_idx] - x[j_idx], axis=1) if len(i_idx) else np.zeros(0)
    scale = float(np.max(np.abs(x))) if x.size else 0.0
    need = sep + r[i_idx] + r[j_idx]
    unsure = d <= need + 1e-12 * (scale + d + need) + 1e-300
    out = []
    for i, j in zip(i_idx[unsure].tolist(), j_idx[unsure].tolist(), strict=True):
        a, b = network.agents[i], network.agents[j]
        d2 = sum(((p - q) ** 2 for p, q in zip(a.x0, b.x0, strict=True)), Fraction(0))
        gap = task.separation + a.x0_radius + b.x0_radius
        if d2 < gap * gap:
            out.append((i, j))
    return out


def _ball_in(goal: Region, obstacle: Region) -> bool:
    """Whether the ball ``goal`` lies inside ``obstacle`` (a ball or a box)."""
    if obstacle.kind == "box":
        lo, hi = goal.bounding_box()
        return obstacle.contains_box(lo, hi)
    d2 = sum(((x - c) ** 2 for x, c in zip(goal.a, obstacle.a, strict=True)), Fraction(0))
    gap = obstacle.radius - goal.radius
    return gap >= 0 and d2 <= gap**2


def neighbour_pairs(network: Network) -> list[tuple[int, int]]:
    """Every unordered pair of neighbours (an edge in either direction), i < j."""
    out = set()
    for i, agent in enumerate(network.agents):
        for name in agent.neighbors:
            j = network.index(name)
            out.add((min(i, j), max(i, j)))
    return sorted(out)
