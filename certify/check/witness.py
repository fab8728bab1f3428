"""Lower ends of bounds: phi evaluated in arb at the witness point a certificate states."""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import flint
import numpy as np

from certify.check.quantities import AgentPrograms
from certify.check.spectral import lambda_max_lower
from dynamics import Network

__all__ = ["attained_phi"]


def attained_phi(
    network: Network,
    agent: int,
    kind: str,
    point: Sequence[Fraction],
    programs: AgentPrograms | None = None,
) -> flint.arb | None:
    """A lower bound (an exact point) of phi at ``point``; None where phi is undefined there.

    Evaluated at arb precision 96 bits whatever the caller's.
    """
    saved = flint.ctx.prec
    flint.ctx.prec = 96
    try:
        q = (programs or AgentPrograms(network)).programs(agent, kind)
        inputs = []
        for p in point:
            column = np.empty(1, dtype=object)
            column[0] = flint.arb(p.numerator) / p.denominator
            inputs.append(column)
        values = [v[0] for v in q.entries.evaluate(inputs)]
        if not all(v.is_finite() for v in values):
            return None
        return values[0].lower() if kind == "M" else lambda_max_lower(network.n, values)
    finally:
        flint.ctx.prec = saved
