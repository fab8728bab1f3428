"""The checker's cover proofs as executor tasks (the glue between the checker and a cluster).

:mod:`certify.check` knows nothing of executors: it accepts a ``prover(network, tasks)``
that must return exactly what :func:`certify.check.prove_covers` returns. This module is
that prover for an :class:`~certify.cluster.Executor`: it cuts the cover tasks into chunks
of a fixed size (in the checker's order, so a chunk holds the covers of neighbouring
agents, which share their arb programs), proves each chunk with ``prove_covers`` on a
worker, and concatenates the outcomes. Only plain data cross: the network (the checker's
own model object, read from the certificate), the tasks (exact fractions and tree text), and
per cover its box count, its problem and the *upper* end of its worst phi as an exact binary
number (:func:`_upper_parts`): no arb ball is pickled, so no lower end can travel where an
upper one is meant.
"""

from __future__ import annotations

from collections.abc import Sequence

import flint

from certify.check import AgentPrograms, CoverOutcome, CoverProver, CoverTask, prove_covers
from certify.cluster import Executor, SharedNetwork
from dynamics import Network

__all__ = ["COVERS_PER_TASK", "cover_prover"]

#: Cover tasks proven per executor task.
COVERS_PER_TASK = 512


#: What a worker sends back for one cover: (boxes, problem, worst), with ``worst`` the upper
#: end of the largest unproven phi as an exact binary number (mantissa, exponent), or
#: ("nan",) / ("inf",), or None when every leaf is proven.
_Parts = tuple[int, int] | tuple[str]
_Shipped = tuple[int, str | None, _Parts | None]


def _upper_parts(x: flint.arb) -> _Parts:
    """The upper end of ``x``, rounded up, as exact data.

    The checker asks of an outcome's ``worst`` only whether it is finite, whether it is at
    most a claim squared (for a ball: its upper end is), and its upper end for messages: so
    the upper end is all a proof needs, and rounding it *up* (at 256 bits, above every claim
    squared, which has at most 106 bits) keeps every such comparison as for the ball.
    """
    if x.is_nan():
        return ("nan",)
    if not x.is_finite():
        return ("inf",)
    saved = flint.ctx.prec
    flint.ctx.prec = 256
    try:
        man, exp = x.upper().man_exp()
    finally:
        flint.ctx.prec = saved
    return (int(man), int(exp))


def _from_upper(parts: _Parts) -> flint.arb:
    """The exact point ball at a shipped upper end (infinite or NaN as shipped)."""
    if len(parts) == 1:
        return flint.arb.nan() if parts[0] == "nan" else flint.arb("inf")
    return flint.arb((int(parts[0]), int(parts[1])))


def _ship(outcome: CoverOutcome) -> _Shipped:
    worst = None if outcome.worst is None else _upper_parts(outcome.worst)
    return (outcome.boxes, outcome.problem, worst)


def _unship(data: _Shipped) -> CoverOutcome:
    boxes, problem, worst = data
    return CoverOutcome(
        boxes=int(boxes),
        worst=None if worst is None else _from_upper(worst),
        problem=problem,
    )


class _CheckContext(SharedNetwork):
    """The network a worker proves covers of, with its arb programs compiled once."""

    network: Network

    def __init__(self, network: Network) -> None:
        super().__init__(network)
        self._programs: AgentPrograms | None = None

    @property
    def programs(self) -> AgentPrograms:
        if self._programs is None:
            self._programs = AgentPrograms(self.network)
        return self._programs


def _prove_chunk(context: _CheckContext, tasks: list[CoverTask]) -> list[_Shipped]:
    return [_ship(o) for o in prove_covers(context.network, tasks, context.programs)]


def cover_prover(executor: Executor) -> CoverProver:
    """A ``prover`` for :func:`certify.check.check_certificate` that runs on ``executor``."""

    def prove(network: Network, tasks: Sequence[CoverTask]) -> list[CoverOutcome]:
        chunks = [
            list(tasks[k : k + COVERS_PER_TASK]) for k in range(0, len(tasks), COVERS_PER_TASK)
        ]
        context = _CheckContext(network)
        out: list[CoverOutcome] = []
        for part in executor.map(_prove_chunk, context, chunks):
            out.extend(_unship(item) for item in part)
        return out

    return prove
