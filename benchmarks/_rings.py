"""The benchmark network family shared by the benchmark scripts."""

from __future__ import annotations

import dynamics


def ring(n_agents: int) -> dynamics.Network:
    """A sin-coupled 2-D ring with chords (offset 7), agents 0.126 apart on a circle."""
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
        radius=n_agents / 50,
        chords=[7],
        lam="0.5",
    )
