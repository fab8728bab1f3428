"""Distance-to-goal fields: how far a point is from an agent's goal around the obstacles.

The planner ranks an agent's candidate successor cells by this field, so it only steers;
safety never depends on it (every transition is checked exactly, see
:mod:`certify.planning.geometry`). For states of dimension n <= 3 the field is the length of
the shortest path on a grid over the workspace (8 or 26 neighbours per node, edge lengths
exact in binary64), from the grid nodes inside the goal, avoiding the nodes within
``inflate`` of an obstacle: scipy's Dijkstra on the grid graph, computed once per goal. Between
nodes it is min over the corners of the point's grid cell of (node's value + distance to
the node). For n > 3 (no grid) it is the Euclidean distance to the goal's centre.

Inside the goal the field is minus the depth (the distance to the goal's boundary), so
deeper is better: an agent a drift holds at the goal's edge keeps going in until its cell
lies inside.

A start whose field value is infinite cannot reach its goal around the inflated obstacles;
:func:`certify.planning.plan` refuses such a task before certifying anything.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from certify.planning.task import Region

__all__ = ["DistanceField", "Workspace", "distance_fields", "signed_distance"]

#: Grid nodes per axis of the workspace's longest side.
NODES_PER_AXIS = {1: 2000, 2: 160, 3: 48}


def signed_distance(points: np.ndarray, region: Region) -> np.ndarray:
    """Euclidean distance (binary64) of points (..., n) to a closed region, and minus the
    depth (the distance to its boundary) inside it."""
    a = np.array([float(x) for x in region.a])
    if region.kind == "ball":
        ball: np.ndarray = np.linalg.norm(points - a, axis=-1) - float(region.radius)
        return ball
    b = np.array([float(x) for x in region.b])
    outside = np.linalg.norm(np.maximum(np.maximum(a - points, points - b), 0.0), axis=-1)
    inside = np.min(np.minimum(points - a, b - points), axis=-1)
    signed: np.ndarray = np.where(outside > 0, outside, -inside)
    return signed


def _region_distance(points: np.ndarray, region: Region) -> np.ndarray:
    """Distance of points to the region, 0 inside."""
    out: np.ndarray = np.maximum(signed_distance(points, region), 0.0)
    return out


@dataclass
class Workspace:
    """A grid over the box [lo, hi] with spacing ``h`` and the nodes near obstacles blocked."""

    lo: np.ndarray
    h: float
    shape: tuple[int, ...]
    free: np.ndarray

    @classmethod
    def around(
        cls, points: np.ndarray, regions: Sequence[Region], obstacles: Sequence[Region],
        inflate: float,
    ) -> Workspace:  # fmt: skip
        """The grid over every point and region (with a margin), nodes within ``inflate``
        of an obstacle blocked."""
        n = points.shape[1]
        boxes = [points.min(axis=0), points.max(axis=0)]
        for r in (*regions, *obstacles):
            lo, hi = r.bounding_box()
            boxes.append(np.array([float(x) for x in lo]))
            boxes.append(np.array([float(x) for x in hi]))
        stack = np.array(boxes)
        lo, hi = stack.min(axis=0), stack.max(axis=0)
        margin = 0.1 * float(np.max(hi - lo)) + 2 * inflate + 1e-9
        lo, hi = lo - margin, hi + margin
        h = float(np.max(hi - lo)) / NODES_PER_AXIS.get(n, 2)
        shape = tuple(int(np.ceil((b - a) / h)) + 1 for a, b in zip(lo, hi, strict=True))
        nodes = cls._nodes(lo, h, shape)
        free = np.ones(nodes.shape[0], dtype=bool)
        for o in obstacles:
            free &= _region_distance(nodes, o) > inflate
        return cls(lo, h, shape, free)

    @staticmethod
    def _nodes(lo: np.ndarray, h: float, shape: tuple[int, ...]) -> np.ndarray:
        axes = [lo[k] + h * np.arange(s) for k, s in enumerate(shape)]
        grid = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grid], axis=1)

    @property
    def nodes(self) -> np.ndarray:
        """Coordinates of every node (row-major over ``shape``)."""
        return self._nodes(self.lo, self.h, self.shape)

    def graph(self) -> csr_matrix:
        """The grid graph between free nodes (each neighbour offset in {-1, 0, 1}^n)."""
        idx = np.arange(int(np.prod(self.shape))).reshape(self.shape)
        rows, cols, weights = [], [], []
        n = len(self.shape)
        for off in itertools.product((-1, 0, 1), repeat=n):
            if not any(off) or off < tuple([0] * n):
                continue  # each undirected edge once
            src = idx[
                tuple(
                    slice(max(0, -o), s - max(0, o)) for o, s in zip(off, self.shape, strict=True)
                )
            ]
            dst = idx[
                tuple(
                    slice(max(0, o), s - max(0, -o)) for o, s in zip(off, self.shape, strict=True)
                )
            ]
            src, dst = src.ravel(), dst.ravel()
            keep = self.free[src] & self.free[dst]
            rows.append(src[keep])
            cols.append(dst[keep])
            weights.append(
                np.full(int(keep.sum()), self.h * float(np.sqrt(sum(o * o for o in off))))
            )
        size = int(np.prod(self.shape))
        return csr_matrix(
            coo_matrix(
                (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                shape=(size, size),
            )
        )


class DistanceField:
    """Shortest-path distance to ``goal`` on ``workspace`` (Euclidean beyond 3 dimensions)."""

    def __init__(self, goal: Region, workspace: Workspace | None, graph: csr_matrix | None) -> None:
        self.goal = goal
        self.workspace = workspace
        self.values: np.ndarray | None = None
        if workspace is None or graph is None:
            return
        nodes = workspace.nodes
        inside = np.flatnonzero((_region_distance(nodes, goal) <= 0) & workspace.free)
        if inside.shape[0] == 0:
            # A goal smaller than the grid: start from the free node nearest to it.
            d = np.where(workspace.free, _region_distance(nodes, goal), np.inf)
            inside = np.array([int(np.argmin(d))])
        values = dijkstra(graph, directed=False, indices=inside, min_only=True)
        self.values = np.asarray(values, dtype=float)
        self._offsets = np.array(list(itertools.product((0, 1), repeat=len(workspace.shape))))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """The field at each point (rows): the path length outside the goal, inf where no
        free path leads, and inside the goal minus the depth (so that deeper is better: an
        agent held at the goal's edge by a drift keeps going in until its cell is inside)."""
        points = np.atleast_2d(points)
        base = _region_distance(points, self.goal)
        inside = np.minimum(signed_distance(points, self.goal), 0.0)
        if self.values is None or self.workspace is None:
            plain: np.ndarray = np.where(base <= 0, inside, base)
            return plain
        ws = self.workspace
        shape = np.array(ws.shape)
        rel = (points - ws.lo) / ws.h
        cell = np.clip(np.floor(rel).astype(int), 0, shape - 2)
        best = np.full(points.shape[0], np.inf)
        for off in self._offsets:
            k = cell + off
            flat = np.ravel_multi_index(k.T, ws.shape)
            node = ws.lo + k * ws.h
            value = self.values[flat] + np.linalg.norm(points - node, axis=1)
            best = np.minimum(best, value)
        out: np.ndarray = np.where(base <= 0, inside, best)
        return out


def distance_fields(
    goals: dict[str, Region], starts: np.ndarray, obstacles: Sequence[Region], inflate: float
) -> dict[str, DistanceField]:
    """One field per agent with a goal (agents with the same goal share it)."""
    n = starts.shape[1]
    if n > 3 or not goals:
        return {k: DistanceField(g, None, None) for k, g in goals.items()}
    ws = Workspace.around(starts, list(goals.values()), obstacles, inflate)
    graph = ws.graph()
    cache: dict[Region, DistanceField] = {}
    out = {}
    for name, goal in goals.items():
        if goal not in cache:
            cache[goal] = DistanceField(goal, ws, graph)
        out[name] = cache[goal]
    return out
