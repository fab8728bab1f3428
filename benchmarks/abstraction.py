"""Benchmark of the abstraction: sizes and build times, closed-loop runs, online horizons.

Run:  python benchmarks/abstraction.py [--transitions 10000] [--online 10 100 1000]

Prints, for each built-in example (and the small 1-D network line3, whose transition
systems are enumerated in full): cells per agent, the time to enumerate them with their
reference points, the number of configurations of the explicit transition systems, the
time per lazy post set, and a closed-loop simulation; then the time per online horizon on
the benchmark ring for each size.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from _rings import ring

import dynamics
from certify.abstraction.simulate import simulate
from certify.abstraction.transition_system import Abstraction
from certify.online import run_online
from certify.pipeline import certify_network

LINE = """
name: line3
state: [x]
horizon: {T: 0.5, tau: 0.2}
agents:
  - {name: a, x0: [0], v_max: 1, neighbors: [b], f: ["0.5*(x_b - x)"]}
  - {name: b, x0: [1], v_max: 0.5, neighbors: [a, c], f: ["0.2*(x_a - x) + 0.3*sin(x_c - x)"]}
  - {name: c, x0: [2], v_max: 1, neighbors: [], f: ["-0.1*x"]}
"""


def abstraction_line(label: str, net: dynamics.Network, transitions: int, sample: int) -> None:
    t0 = time.perf_counter()
    cert = certify_network(net).certificate
    t_cert = time.perf_counter() - t0
    ab = Abstraction.from_certificate(cert)
    N = len(net.agents)
    agents = list(range(N)) if sample >= N else list(range(0, N, N // sample))[:sample]
    t0 = time.perf_counter()
    counts = {}
    for i in agents:
        cells = ab.cells[i].cells()
        for c in cells:
            ab.reference(i, c)
        counts[i] = len(cells)
    t_cells = (time.perf_counter() - t0) * N / len(agents)
    total_cells = sum(counts.values()) * N / len(agents)
    log_configs = [
        math.log10(
            sum(1 for c in ab.cells[i].cells() if c.layer == 0)
            * math.prod(
                counts.get(j, ab.cells[j].count_estimate())
                for j in ab.configuration_agents(i)[1:]
            )
        )
        for i in agents[: min(len(agents), 20)]
    ]  # fmt: skip
    rng = np.random.default_rng(0)
    configs = []
    i = agents[0]
    blocks = ab.configuration_agents(i)
    for _ in range(200):
        config = []
        for j in blocks:
            d = ab.cells[j]
            u = rng.normal(size=net.n)
            p = (
                np.array([float(x) for x in d.center])
                + u / np.linalg.norm(u) * float(d.inner) * rng.random()
            )
            config.append(d.locate_float(tuple(p)) or d.locate(d.center))
        configs.append(tuple(config))
    t0 = time.perf_counter()
    lo, hi = ab.reference_enclosure(i, configs)
    sizes = [
        len(ab.cells[i].cells_meeting_ball(*ab.target_ball(i, a, b)))
        for a, b in zip(lo, hi, strict=True)
    ]
    t_post = (time.perf_counter() - t0) / len(configs)
    explicit = ""
    if max(log_configs) <= 5:
        t0 = time.perf_counter()
        ts = [ab.explicit_transitions(k) for k in range(N)]
        n_tr = sum(len(v) for t in ts for v in t.values())
        explicit = (
            f"; explicit TS built in {time.perf_counter() - t0:.1f} s: "
            f"{sum(len(t) for t in ts)} configurations, {n_tr} transitions"
        )
    sim = simulate(ab, transitions, seed=0)
    median = int(np.median(list(counts.values())))
    extrapolated = f" (extrapolated from {len(agents)} agents)" if len(agents) < N else ""
    print(
        f"{label:<14} N={N:>5} n={net.n}  certified in {t_cert:6.1f} s"
        f" | cells {total_cells:>10,.0f} (median {median} per agent), enumerated with"
        f" references in {t_cells:6.1f} s{extrapolated}"
        f" | configurations per TS_i 10^{min(log_configs):.1f}..10^{max(log_configs):.1f}"
        f" | lazy post {1000 * t_post:.1f} ms ({np.mean(sizes):.1f} cells){explicit}"
        f" | simulate {sim.transitions} transitions in {sim.seconds:.1f} s:"
        f" worst |v|/v_max {sim.worst_ratio:.4f}, {len(sim.violations)} violations",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--transitions", type=int, default=10_000)
    parser.add_argument("--large-transitions", type=int, default=20)
    parser.add_argument("--online", type=int, nargs="*", default=[10, 100, 1000])
    parser.add_argument("--horizons", type=int, default=3)
    parser.add_argument("--skip-examples", action="store_true")
    args = parser.parse_args()
    if not args.skip_examples:
        abstraction_line("line3", dynamics.parse_spec_text(LINE), args.transitions, 50)
        for name in dynamics.example_names():
            net = dynamics.load_network(f"example:{name}")
            k = args.transitions if len(net.agents) <= 50 else args.large_transitions
            abstraction_line(name, net, k, 50)
    for n in args.online:
        with tempfile.TemporaryDirectory() as folder:
            done = run_online(ring(n), args.horizons, Path(folder), seed=0)
        times = [h.seconds for h in done]
        later = times[1:] or times
        print(
            f"online ring N={n:>5}: {len(done)} horizons, "
            + ", ".join(f"{t:.2f} s" for t in times)
            + f"; first {times[0]:.2f} s, later {sum(later) / len(later):.2f} s on average, "
            + ("all certified" if all(h.verdict == "certified" for h in done) else "NOT all"),
            flush=True,
        )


if __name__ == "__main__":
    main()
