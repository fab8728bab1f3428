"""The benchmark network family shared by the benchmark scripts."""

from __future__ import annotations

import dynamics


def ring(n_agents: int) -> dynamics.Network:
    """A sin-coupled 2-D ring with chords (offset 7), initial states on a circle of radius 20.

    The radius is the same for every N, so each agent's local problem (its self term
    -c x and the offsets to its neighbours, which are far inside the reach balls of radius
    about 1) is of the same difficulty at N = 100, 1000 and 10000, and the benchmark measures
    how the bounds scale with the number of agents. (On a circle whose radius grows with N,
    |c x| and hence M and the reach sets grow with N too, and the N = 10000 member is a harder
    problem rather than a larger one.)
    """
    coupling = dynamics.PairwiseCoupling.from_text(
        ["x", "y"],
        ["k*sin(x_j - x)", "k*sin(y_j - y)"],
        ["-c*x", "-c*y"],
        parameters={"k": "0.2", "c": "0.05"},
    )
    return dynamics.pairwise_ring(
        n_agents,
        coupling,
        name=f"ring{n_agents}",
        T="0.5",
        tau="0.25",
        v_max=1,
        radius=20,
        chords=[7],
        lam="0.5",
    )
