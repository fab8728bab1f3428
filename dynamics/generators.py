"""Python construction of large networks from a pairwise-coupling template."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from fractions import Fraction

from dynamics.agent import Agent
from dynamics.coupling import PairwiseCoupling
from dynamics.network import Network
from dynamics.numbers import ExactNumber, to_exact

__all__ = ["pairwise_ring"]


def pairwise_ring(
    n_agents: int,
    coupling: PairwiseCoupling,
    *,
    name: str = "ring",
    T: ExactNumber = Fraction(1, 2),
    tau: ExactNumber = Fraction(1, 4),
    v_max: ExactNumber = 1,
    radius: ExactNumber = 10,
    chords: Sequence[int] = (),
    parameters: Mapping[str, ExactNumber] | None = None,
    lam: ExactNumber | None = None,
    ranges: Mapping[str, tuple[ExactNumber, ExactNumber]] | None = None,
) -> Network:
    """A directed ring of agents coupled by one template, optionally with chords.

    Agent ``a<k>`` (k = 0..N-1) reads ``a<k-1>`` and ``a<k+1>`` and, for every offset c in
    ``chords``, ``a<k+c>`` (indices modulo N). Initial states lie on a circle of the given
    radius in the first two components (on a line for n = 1), rounded to exact thousandths.

    Parameters
    ----------
    n_agents
        Number of agents, at least 3.
    coupling
        The template f_i = s(x_i) + sum_j p(x_i, x_j) shared by all agents.
    name, T, tau, v_max, parameters, lam, ranges
        As in :class:`Network` and :class:`Agent`; a range's parameter must be one the
        template keeps as a symbol (``PairwiseCoupling.from_text(..., uncertain=[...])``).
    radius
        Radius of the circle of initial states.
    chords
        Extra neighbour offsets.

    Examples
    --------
    >>> c = PairwiseCoupling.from_text(["x"], ["(x_j - x)/4"])
    >>> len(pairwise_ring(10, c, chords=[3]).edges)
    30
    """
    if n_agents < 3:
        raise ValueError(f"A ring needs at least 3 agents, got {n_agents}.")
    state = coupling.state
    width = len(str(n_agents - 1))
    names = [f"a{k:0{width}d}" for k in range(n_agents)]
    offsets: list[int] = []
    for c in (-1, 1, *chords):
        if c % n_agents != 0 and c % n_agents not in [o % n_agents for o in offsets]:
            offsets.append(c)
    r = to_exact(radius)
    agents = []
    for k, agent_name in enumerate(names):
        angle = 2 * math.pi * k / n_agents
        point = [Fraction(round(float(r) * math.cos(angle) * 1000), 1000)]
        if len(state) >= 2:
            point.append(Fraction(round(float(r) * math.sin(angle) * 1000), 1000))
        else:
            point = [Fraction(round(float(r) * 2 * k / n_agents * 1000), 1000)]
        point += [Fraction(0)] * (len(state) - len(point))
        agents.append(
            Agent(
                name=agent_name,
                state=state,
                x0=tuple(point),
                v_max=to_exact(v_max),
                neighbors=tuple(names[(k + o) % n_agents] for o in offsets),
                dynamics=coupling,
            )
        )
    return Network(
        name=name,
        state=state,
        agents=tuple(agents),
        T=to_exact(T),
        tau=to_exact(tau),
        parameters={k: to_exact(v) for k, v in (parameters or {}).items()},
        lam=None if lam is None else to_exact(lam),
        coupling=coupling,
        ranges={k: (to_exact(lo), to_exact(hi)) for k, (lo, hi) in (ranges or {}).items()},
    )
