"""Benchmark networks written as spec files, the way a user writes them.

Run:  python benchmarks/networks.py DIR   (writes every network below into DIR)

Unlike the built-in examples, whose agents are congruent (one canonical f, one v_max, one
neighbourhood shape), the agents of these networks differ: per-agent costs that the
examples share show up here.

- ``hetring<N>``: a planar ring of N agents written with the coupling template
  (``k*sin(x_j - x)`` per coordinate), v_max drawn in [0.8, 1.2], positions on a circle of
  spacing 1 jittered by up to 0.05, every seventh agent with a chord to the agent seven
  ahead; T = 0.3, tau = 0.12.
- ``swing5``: five generators in a line, ``theta' = omega``,
  ``omega' = -d*omega + sum k*sin(theta_j - theta)``, T = 1, with per-generator damping.
- ``formation<R>x<C>``: a planar formation of R x C agents on a grid of spacing 1, each
  reading its (up to four) grid neighbours with the connectivity-maintaining attraction of
  example:formation, ``k (x_j - x) / (R2 - |x_j - x|^2)``; T = 0.5, tau = 0.25. Its
  neighbourhoods are translates of one another (corners, edges, interior), and
  ``offset`` moves the whole formation rigidly (the online benchmark's horizons).
- ``lattice3d``: a 3-D network of degree 6 (a 3 x 3 x 3 torus, each agent reading its six
  lattice neighbours) with linear coupling and a common drift (each bound is a search in
  21 dimensions), T = 0.2.
"""

from __future__ import annotations

import math
import random
import sys
from pathlib import Path
from typing import Any

import yaml

__all__ = ["formation", "heterogeneous_ring", "lattice3d", "swing5", "write_all"]


def heterogeneous_ring(n_agents: int, seed: int = 0) -> dict[str, Any]:
    """The spec mapping of the heterogeneous ring of ``n_agents`` agents."""
    rng = random.Random(seed)  # noqa: S311 - benchmark data, not secrets
    radius = n_agents / (2 * math.pi)
    names = [f"a{k:04d}" for k in range(n_agents)]
    agents = []
    for k, name in enumerate(names):
        angle = 2 * math.pi * k / n_agents
        x0 = [
            round(radius * math.cos(angle) + rng.uniform(-0.05, 0.05), 4),
            round(radius * math.sin(angle) + rng.uniform(-0.05, 0.05), 4),
        ]
        neighbors = [names[(k - 1) % n_agents], names[(k + 1) % n_agents]]
        if k % 7 == 0 and n_agents > 14:
            neighbors.append(names[(k + 7) % n_agents])
        agents.append(
            {
                "name": name,
                "x0": x0,
                "v_max": round(rng.uniform(0.8, 1.2), 3),
                "neighbors": neighbors,
            }
        )
    return {
        "name": f"hetring{n_agents}",
        "state": ["x", "y"],
        "horizon": {"T": 0.3, "tau": 0.12},
        "parameters": {"k": 0.2},
        "design": {"lambda": 0.5},
        "coupling": {"pair": ["k*sin(x_j - x)", "k*sin(y_j - y)"]},
        "agents": agents,
    }


def formation(rows: int, cols: int, offset: tuple[str, str] = ("0", "0")) -> dict[str, Any]:
    """The spec mapping of the ``rows`` x ``cols`` grid formation, moved by ``offset``
    (exact decimals: the relative positions stay exactly those of the grid)."""
    from fractions import Fraction

    def name(r: int, c: int) -> str:
        return f"f{r}{c}" if rows < 10 and cols < 10 else f"f{r:02d}_{c:02d}"

    agents = []
    for r in range(rows):
        for c in range(cols):
            near = [(r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)]
            neighbors = [name(a, b) for a, b in near if 0 <= a < rows and 0 <= b < cols]
            x0 = [str(Fraction(c) + Fraction(offset[0])), str(Fraction(r) + Fraction(offset[1]))]
            agents.append({"name": name(r, c), "x0": x0, "v_max": 0.2, "neighbors": neighbors})
    return {
        "name": f"formation{rows}x{cols}",
        "state": ["x", "y"],
        "horizon": {"T": 0.5, "tau": 0.25},
        "parameters": {"k": 0.05, "R2": 4},
        "design": {"lambda": 0.5},
        "coupling": {
            "pair": [
                "k*(x_j - x)/(R2 - (x_j - x)**2 - (y_j - y)**2)",
                "k*(y_j - y)/(R2 - (x_j - x)**2 - (y_j - y)**2)",
            ]
        },
        "agents": agents,
    }


def swing5() -> dict[str, Any]:
    """Five generators in a line (swing-like dynamics, per-generator damping), T = 1."""
    damping = [0.5, 0.6, 0.4, 0.55, 0.45]
    names = [f"g{k + 1}" for k in range(5)]
    agents = []
    for k, name in enumerate(names):
        nbrs = [names[j] for j in (k - 1, k + 1) if 0 <= j < 5]
        coupling = " + ".join(f"k*sin(theta_{j} - theta)" for j in nbrs)
        agents.append(
            {
                "name": name,
                "x0": [round(0.1 * k, 2), 0.0],
                "v_max": 0.5,
                "neighbors": nbrs,
                "f": ["omega", f"-{damping[k]}*omega + {coupling}"],
            }
        )
    return {
        "name": "swing5",
        "state": ["theta", "omega"],
        "horizon": {"T": 1, "tau": 0.25},
        "parameters": {"k": 1.5},
        "design": {"lambda": 0.5},
        "agents": agents,
    }


def lattice3d() -> dict[str, Any]:
    """A 3 x 3 x 3 torus of 3-D agents, each reading its six lattice neighbours."""
    side = 3

    def name(i: int, j: int, k: int) -> str:
        return f"p{i % side}{j % side}{k % side}"

    agents = []
    for i in range(side):
        for j in range(side):
            for k in range(side):
                nbrs = [
                    name(i + di, j + dj, k + dk)
                    for di, dj, dk in (
                        (1, 0, 0),
                        (-1, 0, 0),
                        (0, 1, 0),
                        (0, -1, 0),
                        (0, 0, 1),
                        (0, 0, -1),
                    )
                ]
                agents.append(
                    {
                        "name": name(i, j, k),
                        "x0": [2.0 * i, 2.0 * j, 2.0 * k],
                        "v_max": round(0.8 + 0.02 * (i + 3 * j + 9 * k), 3),
                        "neighbors": nbrs,
                    }
                )
    return {
        "name": "lattice3d",
        "state": ["x", "y", "z"],
        "horizon": {"T": 0.2, "tau": 0.08},
        "parameters": {"k": 0.1},
        "design": {"lambda": 0.5},
        "coupling": {
            "pair": ["k*(x_j - x)", "k*(y_j - y)", "k*(z_j - z)"],
            "self": ["1", "0", "0"],
        },
        "agents": agents,
    }


def write_all(directory: Path) -> list[Path]:
    """Write every benchmark network into ``directory``; the paths written."""
    directory.mkdir(parents=True, exist_ok=True)
    specs = [heterogeneous_ring(100), heterogeneous_ring(1000), swing5(), lattice3d()]
    paths = []
    for spec in specs:
        path = directory / f"{spec['name']}.yaml"
        path.write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
        paths.append(path)
    return paths


if __name__ == "__main__":
    for written in write_all(Path(sys.argv[1] if len(sys.argv) > 1 else "benchmark-networks")):
        print(written)
