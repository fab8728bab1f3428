"""Where one horizon of a plan hands over to the next: the next spec's initial balls.

Sequentially, the next horizon starts from the states reached, known exactly (each binary64
state is its own x0, radius 0). Pipelined, it is certified before they are known, from the
cells the plan ends in: x0 a cell's reference point and x0_radius an exact upper bound of
the distance to the cell's farthest corner. The first horizon starts anywhere in the spec's
initial balls B[x0; x0_radius], and the plan's first step is proved for all of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from certify.abstraction.cells import Cell
from certify.abstraction.transition_system import Abstraction
from certify.numbers import sqrt_above
from dynamics import Network

__all__ = ["checked_start", "from_cells", "moved", "outside_start_balls", "start_balls"]

F0 = Fraction(0)


def moved(network: Network, states: np.ndarray) -> Network:
    """The network started at ``states`` exactly (each binary64 number is its own x0, and
    the state is known: x0_radius 0)."""
    agents = tuple(
        dataclasses.replace(a, x0=tuple(Fraction(float(v)) for v in s), x0_radius=F0)
        for a, s in zip(network.agents, states, strict=True)
    )
    return dataclasses.replace(network, agents=agents)


def from_cells(network: Network, ab: Abstraction, cells: Sequence[Cell]) -> Network:
    """The network started from the cells the plan ends in: x0 the cell's reference point,
    ``x0_radius`` an exact upper bound of its distance to the farthest corner of the cell's
    box, so B(x0; x0_radius) holds every state in the cell."""
    agents = []
    for i, (a, cell) in enumerate(zip(network.agents, cells, strict=True)):
        ref = ab.reference(i, cell)
        lo, hi = ab.cells[i].box(cell)
        far2 = sum((max(r - a_, b_ - r) ** 2 for r, a_, b_ in zip(ref, lo, hi, strict=True)), F0)
        agents.append(dataclasses.replace(a, x0=ref, x0_radius=sqrt_above(far2)))
    return dataclasses.replace(network, agents=tuple(agents))


def start_balls(
    network: Network, states: np.ndarray, k: int
) -> list[tuple[tuple[Fraction, ...], Fraction]]:
    """Where each agent may be when horizon k begins: the initial balls B[x0; x0_radius]
    of the first horizon (the plant's state is known only within them), the states reached
    (exactly) for the later ones."""
    if k == 1:
        return [(a.x0, a.x0_radius) for a in network.agents]
    return [(tuple(Fraction(float(x)) for x in s), F0) for s in states]


def checked_start(network: Network, start: np.ndarray) -> np.ndarray:
    """The plant's initial states, shown (exactly) to lie in the initial balls."""
    states = np.array(start, dtype=float)
    if states.shape != (len(network), network.n):
        raise ValueError(
            f"The plant's start has shape {states.shape}, expected {(len(network), network.n)}."
        )
    outside = outside_start_balls(network, states)
    if outside:
        a = network.agents[outside[0]]
        raise ValueError(
            f"The plant's start of agent {a.name} lies outside its initial ball "
            f"(x0_radius {float(a.x0_radius):.6g})."
        )
    return states


def outside_start_balls(network: Network, states: np.ndarray) -> list[int]:
    """The agents whose binary64 state is outside B(x0; x0_radius), decided exactly."""
    out = []
    for i, (a, s) in enumerate(zip(network.agents, states, strict=True)):
        d2 = sum(((Fraction(float(v)) - c) ** 2 for v, c in zip(s, a.x0, strict=True)), F0)
        if d2 > a.x0_radius**2:
            out.append(i)
    return out
