"""Benchmark of the design stage: convex solves over dt = T/ell, and SLSQP on the original form.

Run:  python benchmarks/design.py [--sizes 100 1000 10000]

For pairwise rings with chords of N agents (bounds set to representative values, so that only
the design is timed) prints the time per convex solve, the number of solves in the ell
search and the total design time; for N = 100 also the same optimum (at the chosen dt)
sought by scipy's SLSQP on the original nonconvex formulation over (d, mu), with its time
and objective, to show what the convex reformulation buys.
"""

from __future__ import annotations

import argparse
import math
import time
from fractions import Fraction

import numpy as np
from _rings import ring
from scipy.optimize import minimize

import dynamics
from certify.design.conditions import AgentData
from certify.design.program import design_network


def data_for(net: dynamics.Network, seed: int = 0) -> list[AgentData]:
    rng = np.random.default_rng(seed)
    out = []
    for agent in net.agents:
        wobble = Fraction(int(rng.integers(0, 200)), 1000)
        out.append(
            AgentData(
                name=agent.name,
                v_max=agent.v_max,
                lam=Fraction(1, 2),
                M=Fraction(6, 10) + wobble,
                L1=Fraction(35, 100) + wobble / 4,
                L2=Fraction(6, 10) + wobble / 4,
                neighbors=tuple(net.index(j) for j in agent.neighbors),
                radius=Fraction(8, 10),
            )
        )
    return out


def slsqp(net: dynamics.Network, data: list[AgentData], dt: float) -> tuple[float, float, bool]:
    """maximise sum log d over (d, mu) with the theorem's constraints, nonconvex in mu."""
    n = len(data)
    edges = [(j, i) for i, a in enumerate(data) for j in a.neighbors]
    m = len(edges)
    v = np.array([float(a.v_max) for a in data])
    lam = np.array([float(a.lam) for a in data])
    l1 = np.array([float(a.L1) for a in data])
    l2 = np.array([float(a.L2) for a in data])
    mb = np.array(
        [math.sqrt(sum(float(data[j].M + data[j].v_max) ** 2 for j in a.neighbors)) for a in data]
    )
    incoming = [[k for k, (_, i) in enumerate(edges) if i == a] for a in range(n)]

    def split(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return z[:n], z[n:]

    def cons(z: np.ndarray) -> np.ndarray:
        d, mu = split(z)
        mub = np.array([math.sqrt(sum(mu[k] ** 2 for k in incoming[i])) for i in range(n)])
        b1 = 2 * (1 - lam) * v * dt / (1 + (l1 * mub + l2) * dt) - d
        b2 = (2 * (1 - lam) * v * dt - 2 * (l1 * mb + l2 * lam * v) * dt**2) / (
            1 + l1 * mub * dt
        ) - d
        edge = np.array([mu[k] * d[i] - d[j] for k, (j, i) in enumerate(edges)])
        return np.concatenate([b1, b2, edge])

    z0 = np.concatenate([np.full(n, 1e-3), np.ones(m)])
    start = time.perf_counter()
    res = minimize(
        lambda z: -np.sum(np.log(z[:n])),
        z0,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": cons}],
        bounds=[(1e-9, None)] * n + [(1e-6, None)] * m,
        options={"maxiter": 500, "ftol": 1e-12},
    )
    return time.perf_counter() - start, -float(res.fun), bool(res.success)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="*", default=[100, 1000, 10000])
    args = parser.parse_args()
    for n in args.sizes:
        net = ring(n)
        data = data_for(net)
        result = design_network(net, data, "product")
        per_solve = np.median(result.solve_seconds)
        print(
            f"N={n:>6}: {result.solves} convex solves, median {per_solve * 1000:.1f} ms per "
            f"solve, design {result.seconds:.2f} s, best ell {result.point.ell}, "
            f"objective sum log d = {result.value:.4f}",
            flush=True,
        )
        if n == 100:
            t, value, ok = slsqp(net, data, float(result.point.dt))
            print(
                f"        SLSQP on the nonconvex (d, mu) form at the same dt: {t:.2f} s, "
                f"objective {value:.4f} ({'converged' if ok else 'did not converge'}); "
                f"one convex solve: {per_solve * 1000:.1f} ms",
                flush=True,
            )


if __name__ == "__main__":
    main()
