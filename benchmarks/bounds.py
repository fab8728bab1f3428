"""Benchmark of the bounds stage: wall time, boxes evaluated, median and maximum gaps.

Run:  python benchmarks/bounds.py [--sizes 100 1000 10000] [--tol 0.01] [--max-boxes 2000]

Prints one line per built-in example and per pairwise sin-coupled 2-D ring with chords,
then the speed of the vectorised enclosures against the same enclosures evaluated one box
at a time with python-flint arb balls.
"""

from __future__ import annotations

import argparse
import time

import flint
import numpy as np
import sympy
from _rings import ring

import dynamics
from certify.bounds.compute import BoundSettings, BoundsResult, _domain, compute_bounds
from certify.bounds.forms import entry_enclosures as _entry_enclosures
from certify.bounds.search import initial_boxes
from certify.kernel.local_problem import Quantity, group_agents


def summary(label: str, result: BoundsResult) -> str:
    gaps = np.array([[b.gap for b in (a.M, a.L1, a.L2)] for a in result.agents])
    med = np.median(gaps, axis=0)
    top = gaps.max(axis=0)
    return (
        f"{label:<16} N={len(result.agents):>6}  {result.seconds:8.2f} s  "
        f"boxes {int(result.stats['boxes']):>10}  steps {int(result.stats['steps'])}  "
        f"gap median M {100 * med[0]:5.2f}% L1 {100 * med[1]:5.2f}% L2 {100 * med[2]:5.2f}%  "
        f"max M {100 * top[0]:5.2f}% L1 {100 * top[1]:5.2f}% L2 {100 * top[2]:5.2f}%"
    )


_ARB = {
    sympy.sin: flint.arb.sin,
    sympy.cos: flint.arb.cos,
    sympy.exp: flint.arb.exp,
    sympy.log: flint.arb.log,
    sympy.tanh: flint.arb.tanh,
    sympy.atan: flint.arb.atan,
    sympy.sinh: flint.arb.sinh,
    sympy.cosh: flint.arb.cosh,
    sympy.tan: flint.arb.tan,
}


def arb_eval(expr: sympy.Expr, env: dict[sympy.Symbol, flint.arb]) -> flint.arb:
    if expr.is_Symbol:
        return env[expr]
    if expr.is_Rational:
        return flint.arb(int(expr.p)) / int(expr.q)
    args = [arb_eval(a, env) for a in expr.args]
    if isinstance(expr, sympy.Add):
        return sum(args[1:], args[0])
    if isinstance(expr, sympy.Mul):
        out = args[0]
        for a in args[1:]:
            out *= a
        return out
    if isinstance(expr, sympy.Pow):
        return args[0] ** int(expr.args[1]) if expr.args[1].is_Integer else args[0] ** args[1]
    return _ARB[type(expr)](args[0])


def arb_speed(network: dynamics.Network, boxes: int = 300) -> tuple[float, float]:
    """Boxes per second: vectorised ival enclosures vs arb one box at a time (M, same form)."""
    groups = group_agents(network)
    group = groups[0]
    from fractions import Fraction

    from certify.kernel.sets import Ball

    balls = [Ball(a.x0, Fraction(1, 2)) for a in network.agents]
    domain = _domain(network, group, balls, None)
    lo0, hi0 = initial_boxes(domain)
    rng = np.random.default_rng(0)
    rows = rng.integers(0, lo0.shape[0], size=boxes * 20)
    width = (hi0 - lo0)[rows]
    lo = lo0[rows] + rng.uniform(0, 0.9, size=width.shape) * width
    hi = lo + 0.1 * width
    owner = rows
    _entry_enclosures(group, Quantity.M, lo, hi, owner, domain)  # compile and warm up
    start = time.perf_counter()
    _entry_enclosures(group, Quantity.M, lo, hi, owner, domain)
    vec_rate = lo.shape[0] / (time.perf_counter() - start)
    entries = group.entries(Quantity.M)
    syms = group.symbols
    grads = [sympy.diff(e, s) for e in entries for s in syms]
    start = time.perf_counter()
    for b in range(boxes):
        box = {
            s: flint.arb(0.5 * (lo[b, k] + hi[b, k]), 0.5 * (hi[b, k] - lo[b, k]))
            for k, s in enumerate(syms)
        }
        mid = {s: flint.arb(0.5 * (lo[b, k] + hi[b, k])) for k, s in enumerate(syms)}
        natural = [arb_eval(e, box) for e in entries]
        at_c = [arb_eval(e, mid) for e in entries]
        g = [arb_eval(e, box) for e in grads]
        for e, value in enumerate(at_c):
            acc = value
            for k, s in enumerate(syms):
                acc = acc + g[e * len(syms) + k] * (box[s] - mid[s])
            _ = natural[e].intersection(acc) if hasattr(natural[e], "intersection") else acc
    arb_rate = boxes / (time.perf_counter() - start)
    return vec_rate, arb_rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="*", default=[100, 1000, 10000])
    parser.add_argument("--tol", type=float, default=0.01)
    parser.add_argument("--max-boxes", type=int, default=20_000)
    parser.add_argument("--skip-examples", action="store_true")
    args = parser.parse_args()
    settings = BoundSettings(tol=args.tol, max_boxes=args.max_boxes)
    print(f"bounds benchmark: tol {args.tol}, budget {args.max_boxes} boxes per agent and bound")
    if not args.skip_examples:
        for name in dynamics.example_names():
            net = dynamics.load_network(f"example:{name}")
            print(summary(name, compute_bounds(net, settings)), flush=True)
    times = {}
    for n in args.sizes:
        result = compute_bounds(ring(n), settings)
        times[n] = result.seconds
        print(summary("ring+chords", result), flush=True)
    if 1000 in times and 10000 in times:
        print(f"time ratio N=10000 / N=1000: {times[10000] / times[1000]:.2f} (target <= 12)")
    vec_rate, arb_rate = arb_speed(ring(100))
    print(
        f"enclosure speed on the N=100 ring: vectorised ival {vec_rate:,.0f} boxes/s, "
        f"python-flint arb one box at a time {arb_rate:,.0f} boxes/s, "
        f"ratio {vec_rate / arb_rate:,.0f}x"
    )


if __name__ == "__main__":
    main()
