"""The couplings engineers write: how tight M, L_1, L_2 are at the default budget.

Run:  python benchmarks/couplings.py [--only NAME ...] [--max-boxes 20000] [--tol 0.01]
      [--json FILE]

Networks (each certified by ``certify run``'s pipeline, in process):

- ``hexagon_gauss``: six agents on a hexagon, each reading its two ring neighbours through
  ``a (x_j - x) - b (x_j - x) exp(-|x_j - x|^2 / l2)`` (attraction with Gaussian repulsion);
- ``drones_distance``: six drones in 3-D keeping a distance d to their two ring neighbours,
  ``(|x_j - x| - d) (x_j - x) / |x_j - x|`` (the sets stay away from x_j = x);
- ``auv_saturating``: four AUVs in 3-D with a saturating spacing term
  ``k tanh(|x_j - x| - d) (x_j - x) / |x_j - x|``;
- ``knn3d_k3``, ``knn3d_k6``, ``knn3d_k12``: 40 agents at random points of a 3-D box, each
  reading its k nearest, with ``k tanh(x_j - x)`` per coordinate;
- ``ring_degree4``: a planar ring of 12 where each agent reads 4 neighbours, with
  ``k (x_j - x) / (1 + |x_j - x|^2)``;
- ``beacon3d``: one 3-D agent between two fixed beacons, its own term nonlinear in its
  state and theirs (a 9-variable L_2).

Per bound it prints the gap upper / lower - 1, the boxes, the form that proved the upper end
and the stage's CPU seconds; per network the states (log10) and the CPU seconds of the run.
``--json`` writes the figures, so two commits can be compared: run this script with
``PYTHONPATH=<other checkout>`` and ``--json`` for each, then ``--compare A.json B.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import dynamics
from certify.bounds import BoundSettings
from certify.errors import NotCertifiableError
from certify.pipeline import certify_network


def _network(name: str, state: list[str], coupling: dict[str, Any], agents: list[dict[str, Any]],
             parameters: dict[str, str]) -> dynamics.Network:  # fmt: skip
    return dynamics.network_from_mapping(
        {
            "name": name,
            "state": state,
            "horizon": {"T": "0.5", "tau": "0.25"},
            "parameters": parameters,
            "coupling": coupling,
            "agents": agents,
        },
        name,
    )


def _ring_agents(count: int, radius: float, offsets: list[int], dim: int = 2,
                 z: Callable[[int], float] | None = None) -> list[dict[str, Any]]:  # fmt: skip
    agents = []
    for k in range(count):
        angle = 2 * np.pi * k / count
        point = [radius * np.cos(angle), radius * np.sin(angle)]
        if dim == 3:
            point.append(z(k) if z is not None else 0.0)
        agents.append(
            {
                "name": f"a{k}",
                "x0": [f"{v:.4f}" for v in point],
                "v_max": 1,
                "neighbors": [f"a{(k + o) % count}" for o in offsets],
            }
        )
    return agents


def _norm(state: list[str]) -> str:
    return "sqrt(" + " + ".join(f"({c}_j - {c})**2" for c in state) + ")"


def hexagon_gauss() -> dynamics.Network:
    state = ["x", "y"]
    sq = " + ".join(f"({c}_j - {c})**2" for c in state)
    pair = [f"a*({c}_j - {c}) - b*({c}_j - {c})*exp(-({sq})/l2)" for c in state]
    return _network(
        "hexagon_gauss", state, {"pair": pair}, _ring_agents(6, 1.0, [1, -1]),
        {"a": "0.5", "b": "1", "l2": "0.5"},
    )  # fmt: skip


def drones_distance() -> dynamics.Network:
    state = ["x", "y", "z"]
    r = _norm(state)
    pair = [f"k*({r} - d)*({c}_j - {c})/{r}" for c in state]
    agents = _ring_agents(6, 5.0, [1, -1], 3, lambda k: 0.3 * (-1) ** k)
    return _network("drones_distance", state, {"pair": pair}, agents, {"k": "0.4", "d": "5"})


def auv_saturating() -> dynamics.Network:
    state = ["x", "y", "z"]
    r = _norm(state)
    pair = [f"k*tanh({r} - d)*({c}_j - {c})/{r}" for c in state]
    agents = _ring_agents(4, 3.0, [1, -1], 3, lambda k: 0.5 * k)
    return _network("auv_saturating", state, {"pair": pair}, agents, {"k": "0.5", "d": "4"})


def knn3d(k: int, count: int = 40) -> Callable[[], dynamics.Network]:
    def build() -> dynamics.Network:
        rng = np.random.default_rng(7)
        points = rng.uniform(0, 6, (count, 3))
        agents = []
        for i in range(count):
            order = np.argsort(np.linalg.norm(points - points[i], axis=1))
            agents.append(
                {
                    "name": f"a{i}",
                    "x0": [f"{v:.3f}" for v in points[i]],
                    "v_max": 1,
                    "neighbors": [f"a{j}" for j in order[1 : k + 1]],
                }
            )
        state = ["x", "y", "z"]
        coupling = {
            "pair": [f"g*tanh({c}_j - {c})" for c in state],
            "self": [f"-{c}/20" for c in state],
        }
        return _network(f"knn3d_k{k}", state, coupling, agents, {"g": "0.2"})

    return build


def ring_degree4() -> dynamics.Network:
    state = ["x", "y"]
    sq = " + ".join(f"({c}_j - {c})**2" for c in state)
    pair = [f"k*({c}_j - {c})/(1 + {sq})" for c in state]
    agents = _ring_agents(12, 3.0, [1, -1, 2, -2])
    return _network("ring_degree4", state, {"pair": pair}, agents, {"k": "0.3"})


def beacon3d() -> dynamics.Network:
    own = ["-sin(x)*cos(y_b1 - y) + 0.2*tanh(z_b2 - z)",
           "-sin(y)*cos(z_b2 - z) + 0.2*tanh(x_b1 - x)",
           "-sin(z)*cos(x_b1 - x + y_b2 - y)"]  # fmt: skip
    zero = ["0", "0", "0"]
    return dynamics.network_from_mapping(
        {
            "name": "beacon3d",
            "state": ["x", "y", "z"],
            "horizon": {"T": "0.5", "tau": "0.25"},
            "agents": [
                {"name": "a", "x0": [0.3, -0.2, 0.5], "v_max": 1, "neighbors": ["b1", "b2"],
                 "f": own},
                {"name": "b1", "x0": [1, 0, 0], "v_max": 0.5, "neighbors": [], "f": zero},
                {"name": "b2", "x0": [0, 1, 0], "v_max": 0.5, "neighbors": [], "f": zero},
            ],
        },
        "beacon3d",
    )  # fmt: skip


NETWORKS: dict[str, Callable[[], dynamics.Network]] = {
    "hexagon_gauss": hexagon_gauss,
    "drones_distance": drones_distance,
    "auv_saturating": auv_saturating,
    "knn3d_k3": knn3d(3),
    "knn3d_k6": knn3d(6),
    "knn3d_k12": knn3d(12),
    "ring_degree4": ring_degree4,
    "beacon3d": beacon3d,
}


def _form(bound: Any) -> str:
    return str(getattr(bound, "form", "") or "joint")


def measure(name: str, settings: BoundSettings) -> dict[str, Any]:
    """Certify network ``name``; its states, CPU seconds and per-bound figures."""
    network = NETWORKS[name]()
    cpu = time.process_time()
    try:
        run = certify_network(network, settings)
    except NotCertifiableError as exc:
        return {"network": name, "agents": len(network), "refused": str(exc)[:300],
                "cpu_seconds": time.process_time() - cpu}  # fmt: skip
    seconds = time.process_time() - cpu
    bounds: dict[str, list[dict[str, Any]]] = {"M": [], "L1": [], "L2": []}
    for agent in run.bounds.agents:
        for label in bounds:
            b = getattr(agent, label)
            if b.upper == 0:
                continue
            bounds[label].append(
                {"gap": b.gap, "boxes": b.boxes, "form": _form(b), "upper": b.upper}
            )
    return {
        "network": name,
        "agents": len(network),
        "verdict": run.certificate["verdict"],
        "log10_states": run.certificate["product_log10_states"],
        "cpu_seconds": seconds,
        "stage_cpu": dict(run.cpu_seconds),
        "bounds": bounds,
    }


def _summary(m: dict[str, Any]) -> list[str]:
    if "refused" in m:
        return [f"{m['network']}: REFUSED after {m['cpu_seconds']:.1f} s: {m['refused']}"]
    lines = [
        f"{m['network']}: {m['agents']} agents, {m['verdict']}, states 10^{m['log10_states']:.2f},"
        f" CPU {m['cpu_seconds']:.1f} s (reach {m['stage_cpu'].get('reach', 0):.1f}, bounds "
        f"{m['stage_cpu'].get('bounds', 0):.1f}, design {m['stage_cpu'].get('design', 0):.1f})"
    ]
    for label, rows in m["bounds"].items():
        if not rows:
            continue
        gaps = [r["gap"] for r in rows]
        forms = sorted({r["form"] for r in rows})
        boxes = statistics.median(r["boxes"] for r in rows)
        lines.append(
            f"  {label:3} gap median {100 * statistics.median(gaps):6.2f}%  worst "
            f"{100 * max(gaps):6.2f}%  boxes median {boxes:7.0f}  forms {','.join(forms)}"
        )
    return lines


def _compare(a: Path, b: Path) -> None:
    old = {m["network"]: m for m in json.loads(a.read_text())}
    new = {m["network"]: m for m in json.loads(b.read_text())}
    head = ["worst gap", "median gap", "states"]
    print(f"{'network':16} {'bound':5} " + " ".join(f"{h:>19}" for h in head) + f" {'CPU s':>15}")
    for name in new:
        if name not in old:
            continue
        o, n = old[name], new[name]
        if "refused" in o or "refused" in n:
            print(f"{name:16} refused: {'start' if 'refused' in o else 'now'}")
            continue
        for label in ("M", "L1", "L2"):
            if not n["bounds"][label]:
                continue
            og = [r["gap"] for r in o["bounds"][label]]
            ng = [r["gap"] for r in n["bounds"][label]]
            print(
                f"{name:16} {label:5} {100 * max(og):8.2f}->{100 * max(ng):7.2f}% "
                f"{100 * statistics.median(og):8.2f}->{100 * statistics.median(ng):7.2f}%"
            )
        print(
            f"{name:16} {'':5} {'':>19} {'':>19} {o['log10_states']:8.2f}->{n['log10_states']:8.2f}"
            f" {o['cpu_seconds']:6.1f}->{n['cpu_seconds']:6.1f}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None)
    parser.add_argument("--tol", type=float, default=0.01)
    parser.add_argument("--max-boxes", type=int, default=20_000)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--compare", nargs=2, type=Path, default=None)
    args = parser.parse_args(argv)
    if args.compare:
        _compare(*args.compare)
        return 0
    settings = BoundSettings(tol=args.tol, max_boxes=args.max_boxes)
    figures = []
    for name in args.only or list(NETWORKS):
        m = measure(name, settings)
        figures.append(m)
        print("\n".join(_summary(m)), flush=True)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
