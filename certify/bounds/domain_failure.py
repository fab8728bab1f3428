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
from certify.numbers import binary64_enclosure
from dynamics import DomainCondition, Network, expression_text

__all__ = ["is_domain_fault", "undefined_message"]

#: Pseudo-random points tried per search (fixed seed: the message does not change).
SAMPLES = 256

_ADVICE = "shorten the horizon T or lower v_max so that the reach sets stay where f is defined."
_ADVICE_RANGES = "narrow the parameter ranges so that f is defined for every value in them."


def is_domain_fault(fault: str | None) -> bool:
    """Whether a fault label is a domain condition that was not proven."""
    return fault is not None and DOMAIN_FAULT in fault


def _candidates(
    centers: list[np.ndarray], radii: Sequence[float], box: np.ndarray | None = None
) -> np.ndarray:
    """Points of the product of balls: centre, axis ends, pseudo-random points inside.

    With uncertain parameters (``box``: rows lo, hi of the binary64 numbers inside P), each
    state point is taken at the centre of P, at P's corners (the first points) and at
    pseudo-random points of P.
    """
    rng = np.random.default_rng(0)
    states = _state_candidates(centers, radii, rng)
    if box is None or not box.shape[1]:
        return states
    lo, hi = box
    corners = [
        np.where(np.array(bits, dtype=bool), hi, lo) for bits in np.ndindex(*([2] * lo.shape[0]))
    ]
    params = [0.5 * (lo + hi), *corners[:64]]
    params += [lo + (hi - lo) * rng.random(lo.shape[0]) for _ in range(16)]
    return np.array([np.concatenate([x, p]) for p in params for x in states])


def _state_candidates(
    centers: list[np.ndarray], radii: Sequence[float], rng: np.random.Generator
) -> np.ndarray:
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
    its neighbours, in order; ``fault`` the label of the condition that was not proven. With
    uncertain parameters the points range over P as well, and the message names the
    parameter values where f fails.
    """
    agent = network.agents[index]
    blocks = [index, *(network.index(j) for j in agent.neighbors)]
    centers = [np.array([float(v) for v in network.agents[b].x0]) for b in blocks]
    box = np.array(
        [
            [binary64_enclosure(network.ranges[p][0])[1] for p in agent.parameter_names],
            [binary64_enclosure(network.ranges[p][1])[0] for p in agent.parameter_names],
        ]
    ).reshape(2, -1)
    points = _candidates(centers, [float(r) for r in radii], box)
    conditions: tuple[DomainCondition, ...] = agent.domain
    symbols = agent.symbols + agent.parameter_symbols
    program = IntervalProgram([c.expr for c in conditions], symbols)
    out = program.evaluate(points, points)
    head = f"Agent {agent.name!r}: f is not defined on {what}"
    if agent.parameter_names:
        head += " for every parameter value in its ranges"

    def advice(c: DomainCondition) -> str:
        used = c.expr.free_symbols
        if not used & set(agent.parameter_symbols):
            return _ADVICE
        if used & set(agent.symbols):
            return f"{_ADVICE_RANGES[:-1]}, or {_ADVICE}"
        return _ADVICE_RANGES

    def at(p: np.ndarray, c: DomainCondition) -> str:
        return ", ".join(
            f"{s} = {p[m]:.9g}" for m, s in enumerate(symbols) if s in c.expr.free_symbols
        )

    valid = ~out.output_invalid
    for k, c in enumerate(conditions):
        bad = _fails(c.relation, out.lo[:, k], out.hi[:, k]) & valid[:, k]
        if bad.any():
            first = int(np.argmax(bad))
            p = points[first]
            if first == 0 and not agent.parameter_names:  # the centre: the initial states
                return (
                    f"{head}: {c.source} needs {c.text()}, which fails at the initial state "
                    f"({at(p, c)}); change x0 or f so that f is defined there."
                )
            return f"{head}: {c.source} needs {c.text()}, which fails at {at(p, c)}; {advice(c)}"
    for k, c in enumerate(conditions):
        # A quantity that must not vanish rarely vanishes at a sampled point (cos(x) at a pole
        # of tan is irrational); that it takes both signs on the set is shown instead.
        positive = (out.lo[:, k] > 0) & valid[:, k]
        negative = (out.hi[:, k] < 0) & valid[:, k]
        if c.relation == "!=" and positive.any() and negative.any():
            p, q = points[int(np.argmax(positive))], points[int(np.argmax(negative))]
            return (
                f"{head}: {c.source} needs {c.text()}, but {expression_text(c.expr)} takes both "
                f"signs there (at {at(p, c)} and at {at(q, c)}); {advice(c)}"
            )
    return f"{head}: {fault}, which cannot be shown there; {_ADVICE}"
