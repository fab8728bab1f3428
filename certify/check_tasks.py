"""The checker's cover proofs as executor tasks (the glue between the checker and a cluster).

:mod:`certify.check` knows nothing of executors: it accepts a ``prover(network, tasks)``
that must return exactly what :func:`certify.check.prove_covers` returns. This module is
that prover for an :class:`~certify.cluster.Executor`: it cuts the cover tasks into chunks
of a fixed size (in the checker's order, so a chunk holds the covers of neighbouring
agents, which share their arb programs), proves each chunk with ``prove_covers`` on a
worker, and concatenates the outcomes. Only plain data cross: the network (the checker's
own model object, read from the certificate), the tasks and the outcomes, whose arb balls
travel as the exact binary ends the checker compares (see :func:`_reduce_arb`).
"""

from __future__ import annotations

import copyreg
from collections.abc import Callable, Sequence

import flint

from certify.check import AgentPrograms, CoverOutcome, CoverProver, CoverTask, prove_covers
from certify.cluster import Executor, SharedNetwork
from dynamics import Network

__all__ = ["COVERS_PER_TASK", "cover_prover"]

#: Cover tasks proven per executor task.
COVERS_PER_TASK = 512


#: An arb ball's upper end as picklable data: (mantissa, exponent), or ("nan",), ("inf",).
_Parts = tuple[int, int] | tuple[str]


def _arb_from(parts: _Parts) -> flint.arb:
    if len(parts) == 1:
        return flint.arb.nan() if parts[0] == "nan" else flint.arb("inf")
    return flint.arb((int(parts[0]), int(parts[1])))


def _reduce_arb(x: flint.arb) -> tuple[Callable[[_Parts], flint.arb], tuple[_Parts]]:
    """An outcome's ball travels as its upper end, an exact binary number.

    The checker only ever asks of these balls whether they are finite, whether they are at
    most a claim squared (``value <= c``, which for a ball is ``upper <= c``), and their upper
    end. The upper end is rounded up at 256 bits: a claim is a binary64 number, so its square
    has at most 106 bits, and rounding up never crosses a number representable at the
    working precision, so every such comparison comes out as for the ball itself. (arb has
    no pickle support of its own.)
    """
    if x.is_nan():
        return _arb_from, (("nan",),)
    if not x.is_finite():
        return _arb_from, (("inf",),)
    saved = flint.ctx.prec
    flint.ctx.prec = 256
    try:
        man, exp = x.upper().man_exp()
    finally:
        flint.ctx.prec = saved
    return _arb_from, ((int(man), int(exp)),)


copyreg.pickle(flint.arb, _reduce_arb)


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


def _prove_chunk(context: _CheckContext, tasks: list[CoverTask]) -> list[CoverOutcome]:
    return prove_covers(context.network, tasks, context.programs)


def cover_prover(executor: Executor) -> CoverProver:
    """A ``prover`` for :func:`certify.check.check_certificate` that runs on ``executor``."""

    def prove(network: Network, tasks: Sequence[CoverTask]) -> list[CoverOutcome]:
        chunks = [
            list(tasks[k : k + COVERS_PER_TASK]) for k in range(0, len(tasks), COVERS_PER_TASK)
        ]
        context = _CheckContext(network)
        out: list[CoverOutcome] = []
        for part in executor.map(_prove_chunk, context, chunks):
            out.extend(part)
        return out

    return prove
