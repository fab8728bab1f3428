"""Baseline of the bounds for agents that read many neighbours (the joint search).

Run:  python benchmarks/neighbourhoods.py [--large] [--tol 0.01] [--max-boxes 20000]

Each bound is a supremum over the product of the agent's set and every neighbour's, so the
search runs in n (1 + degree) dimensions. For each network this prints the search dimension,
the bounds' time and boxes, the median and worst gaps of M, L_1 and L_2, and the product-state
count of the design the bounds give. ``--large`` adds the 1000-agent planar ring with chords
and positions off any lattice.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import dynamics
from certify.bounds import BoundSettings
from certify.pipeline import certify_network


def _template(
    name: str, state: list[str], pair: list[str], agents: list[dict[str, Any]], T: str = "0.5"
) -> dynamics.Network:
    return dynamics.network_from_mapping(
        {
            "name": name,
            "state": state,
            "horizon": {"T": T, "tau": "0.25"},
            "parameters": {"k": "0.3"},
            "coupling": {"pair": pair, "self": [f"-{c}/20" for c in state]},
            "agents": agents,
        },
        name,
    )


def planar_ring_degree4() -> dynamics.Network:
    """k sin(x_j - x) on a ring of 12 where each agent reads 4 neighbours (10 dimensions)."""
    coupling = dynamics.PairwiseCoupling.from_text(
        ["x", "y"], ["k*sin(x_j - x)", "k*sin(y_j - y)"], parameters={"k": "0.3"}
    )
    return dynamics.pairwise_ring(12, coupling, name="ring_deg4", chords=[2, -2], radius=3)


def complete_3d(count: int = 7) -> dynamics.Network:
    """k tanh(x_j - x) in 3-D, every agent reads every other (21 dimensions for 7)."""
    rng = np.random.default_rng(1)
    names = [f"a{k}" for k in range(count)]
    agents = [
        {
            "name": a,
            "x0": [f"{v:.3f}" for v in rng.uniform(-2, 2, 3)],
            "v_max": 1,
            "neighbors": [b for b in names if b != a],
        }
        for a in names
    ]
    return _template(
        f"complete3d_{count}", ["x", "y", "z"], [f"k*tanh({c}_j - {c})" for c in "xyz"], agents
    )


def mixed_3d() -> dynamics.Network:
    """A 3-D agent reading two neighbours through tanh and cos couplings (9 dimensions)."""
    f = [
        "0.4*tanh(x_b - x) + 0.3*cos(y_c - y) - x/10",
        "0.4*tanh(y_b - y) + 0.3*cos(z_c - x) - y/10",
        "0.4*tanh(z_b - z) + 0.3*cos(x_c - z) - z/10",
    ]
    return dynamics.network_from_mapping(
        {
            "name": "mixed3d",
            "state": ["x", "y", "z"],
            "horizon": {"T": "0.5", "tau": "0.25"},
            "agents": [
                {"name": "a", "x0": [0, 0, 0], "v_max": 1, "neighbors": ["b", "c"], "f": f},
                {"name": "b", "x0": [1, 0, 0], "v_max": 1, "f": ["-x/10", "-y/10", "-z/10"]},
                {"name": "c", "x0": [0, 1, 0], "v_max": 1, "f": ["-x/10", "-y/10", "-z/10"]},
            ],
        },
        "mixed3d",
    )


def star_3d(degree: int = 12) -> dynamics.Network:
    """One 3-D agent reading 12 neighbours with tanh couplings (39 dimensions)."""
    rng = np.random.default_rng(2)
    others = [f"b{k}" for k in range(degree)]
    agents = [{"name": "hub", "x0": [0, 0, 0], "v_max": 1, "neighbors": others}]
    agents += [
        {"name": b, "x0": [f"{v:.3f}" for v in rng.uniform(-2, 2, 3)], "v_max": 1} for b in others
    ]
    return _template(
        f"star3d_{degree}", ["x", "y", "z"], [f"k*tanh({c}_j - {c})" for c in "xyz"], agents
    )


def planar_ring_1000() -> dynamics.Network:
    """k sin(x_j - x) on 1000 agents with chords 7 and 31, positions jittered off the circle."""
    coupling = dynamics.PairwiseCoupling.from_text(
        ["x", "y"], ["k*sin(x_j - x)", "k*sin(y_j - y)"], ["-c*x", "-c*y"],
        parameters={"k": "0.2", "c": "0.05"},
    )  # fmt: skip
    ring = dynamics.pairwise_ring(1000, coupling, name="ring1000_jitter", chords=[7, 31])
    rng = np.random.default_rng(3)
    spec = dynamics.network_to_mapping(ring)
    for a in spec["agents"]:
        a["x0"] = [f"{float(v) + rng.uniform(-0.3, 0.3):.4f}" for v in a["x0"]]
    return dynamics.network_from_mapping(spec, "ring1000_jitter")


def measure(make: Callable[[], dynamics.Network], settings: BoundSettings) -> None:
    network = make()
    dims = max(a.n * (1 + len(a.neighbors)) for a in network.agents)
    start = time.perf_counter()
    run = certify_network(network, settings)
    seconds = time.perf_counter() - start
    result = run.bounds
    gaps = np.array([[b.gap for b in (a.M, a.L1, a.L2)] for a in result.agents])
    med, top = np.median(gaps, axis=0), gaps.max(axis=0)
    states = run.certificate["product_log10_states"]
    print(
        f"{network.name:<16} dims {dims:>3}  bounds {result.seconds:7.2f} s (run {seconds:6.1f} s)"
        f"  boxes {int(result.stats['boxes']):>9}  gap median M {100 * med[0]:5.2f}% "
        f"L1 {100 * med[1]:5.2f}% L2 {100 * med[2]:5.2f}%  worst M {100 * top[0]:5.2f}% "
        f"L1 {100 * top[1]:5.2f}% L2 {100 * top[2]:5.2f}%  states 10^{states:.2f}  "
        f"{'certified' if run.check.ok else 'not certified'}",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tol", type=float, default=0.01)
    parser.add_argument("--max-boxes", type=int, default=20_000)
    parser.add_argument("--large", action="store_true")
    args = parser.parse_args()
    settings = BoundSettings(tol=args.tol, max_boxes=args.max_boxes)
    nets = [planar_ring_degree4, complete_3d, mixed_3d, star_3d]
    if args.large:
        nets.append(planar_ring_1000)
    for make in nets:
        measure(make, settings)


if __name__ == "__main__":
    main()
