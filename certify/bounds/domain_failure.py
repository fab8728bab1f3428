"""Where f is not defined: a point of a set at which a domain condition fails, for messages.

When a bound stops because a domain condition of f (:mod:`dynamics.domain`) cannot be
proven on a reach set, the user is told which operation, which condition, and a point of
the set where it fails. The point is searched among the centre of the product of balls, the
ends of its axes and a fixed set of pseudo-random points; a failure is reported only when it
is proven at the point in interval arithmetic.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from certify.kernel.interval_program import DOMAIN_FAULT, IntervalProgram
from dynamics import DomainCondition, Network, expression_text

__all__ = ["is_domain_fault", "undefined_message"]

#: Pseudo-random points tried per search (fixed seed: the message does not change).
SAMPLES = 256

_ADVICE = "shorten the horizon T or lower v_max so that the reach sets stay where f is defined."


def is_domain_fault(fault: str | None) -> bool:
    """Whether a fault label is a domain condition that was not proven."""
    return fault is not None and DOMAIN_FAULT in fault


def _candidates(centers: list[np.ndarray], radii: Sequence[float]) -> np.ndarray:
    """Points of the product of balls: centre, axis ends, pseudo-random points inside."""
    rng = np.random.default_rng(0)
    centre = np.concatenate(centers)
    points = [centre]
    offset = 0
    for c, r in zip(centers, radii, strict=True):
        for d in range(c.shape[0]):
            for sign in (-1.0, 1.0):
                p = centre.copy()
                p[offset + d] += sign * r * (1 - 1e-9)
                points.append(p)
        offset += c.shape[0]
    for _ in range(SAMPLES):
        parts: list[np.ndarray] = []
        for c, r in zip(centers, radii, strict=True):
            u = rng.normal(size=c.shape[0])
            u *= r * (1 - 1e-9) * rng.random() ** (1 / c.shape[0]) / max(np.linalg.norm(u), 1e-300)
            parts.append(c + u)
        points.append(np.concatenate(parts))
    return np.array(points)


def _fails(relation: str, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    if relation == ">":
        return hi <= 0
    if relation == ">=":
        return hi < 0
    return (lo >= 0) & (hi <= 0)


def undefined_message(
    network: Network,
    index: int,
    radii: Sequence[Fraction],
    fault: str,
    what: str = "its reach set",
) -> str:
    """The refusal for agent ``index`` whose f is not shown to be defined on a set.

    ``radii`` are the radii of the balls (centred at the initial states) of the agent and of
    its neighbours, in order; ``fault`` the label of the condition that was not proven.
    """
    agent = network.agents[index]
    blocks = [index, *(network.index(j) for j in agent.neighbors)]
    centers = [np.array([float(v) for v in network.agents[b].x0]) for b in blocks]
    points = _candidates(centers, [float(r) for r in radii])
    conditions: tuple[DomainCondition, ...] = agent.domain
    program = IntervalProgram([c.expr for c in conditions], agent.symbols)
    out = program.evaluate(points, points)
    head = f"Agent {agent.name!r}: f is not defined on {what}"

    def at(p: np.ndarray, c: DomainCondition) -> str:
        symbols = agent.symbols
        return ", ".join(
            f"{s} = {p[m]:.9g}" for m, s in enumerate(symbols) if s in c.expr.free_symbols
        )

    valid = ~out.output_invalid
    for k, c in enumerate(conditions):
        bad = _fails(c.relation, out.lo[:, k], out.hi[:, k]) & valid[:, k]
        if bad.any():
            first = int(np.argmax(bad))
            p = points[first]
            if first == 0:  # the centre: the initial states themselves
                return (
                    f"{head}: {c.source} needs {c.text()}, which fails at the initial state "
                    f"({at(p, c)}); change x0 or f so that f is defined there."
                )
            return f"{head}: {c.source} needs {c.text()}, which fails at {at(p, c)}; {_ADVICE}"
    for k, c in enumerate(conditions):
        # A quantity that must not vanish rarely vanishes at a sampled point (cos(x) at a pole
        # of tan is irrational); that it takes both signs on the set is shown instead.
        positive = (out.lo[:, k] > 0) & valid[:, k]
        negative = (out.hi[:, k] < 0) & valid[:, k]
        if c.relation == "!=" and positive.any() and negative.any():
            p, q = points[int(np.argmax(positive))], points[int(np.argmax(negative))]
            return (
                f"{head}: {c.source} needs {c.text()}, but {expression_text(c.expr)} takes both "
                f"signs there (at {at(p, c)} and at {at(q, c)}); {_ADVICE}"
            )
    return f"{head}: {fault}, which cannot be shown there; {_ADVICE}"
