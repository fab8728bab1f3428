"""Cover claims collected from the sections, deduplicated, and proven in one batched pass.

Sections 2 and 3 (step rates, the upper ends of M, L_1, L_2) each claim that a recorded cover
bounds sqrt(phi) by a stated number; :class:`Covers` keeps one task per distinct cover (the
smallest claim of identical covers, e.g. the last reach step's and M's) and proves them all
by :func:`certify.check.covers.prove_covers`, or by a ``CoverProver`` that runs the same
function elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

from certify.check.covers import CoverOutcome, CoverTask, prove_covers
from certify.check.quantities import AgentPrograms
from certify.check.reading import ball
from certify.check.report import CheckReport
from dynamics import Network

__all__ = ["Claim", "CoverProver", "Covers"]


@dataclass(frozen=True)
class Claim:
    """A stated upper bound to be proven by a cover, and where to report it."""

    agent: str
    label: str
    claim: Fraction


#: prove(network, tasks) -> one outcome per task, in order: where the covers are proven.
CoverProver = Callable[[Network, Sequence[CoverTask]], list[CoverOutcome]]


class Covers:
    """Cover tasks collected from the sections, proven together, deduplicated."""

    def __init__(self, programs: AgentPrograms, prover: CoverProver | None = None) -> None:
        self.programs = programs
        self.prover = prover
        self.tasks: dict[tuple[int, str, tuple[Fraction, ...], str], Fraction] = {}
        self.claims: dict[tuple[int, str, tuple[Fraction, ...], str], list[Claim]] = {}

    def add(
        self, index: int, kind: str, radii: tuple[Fraction, ...], tree: str, claim: Claim
    ) -> None:
        key = (index, kind, radii, tree)
        self.tasks[key] = min(self.tasks.get(key, claim.claim), claim.claim)
        self.claims.setdefault(key, []).append(claim)

    def prove(self, report: CheckReport, network: Network) -> None:
        keys = list(self.tasks)
        tasks = [CoverTask(k[0], k[1], k[2], k[3], self.tasks[k]) for k in keys]
        if self.prover is None:
            outcomes = prove_covers(network, tasks, self.programs)
        else:
            outcomes = self.prover(network, tasks)
        for key, outcome in zip(keys, outcomes, strict=True):
            report.boxes += outcome.boxes
            report.shared_covers += outcome.shared
            for c in self.claims[key]:
                if outcome.problem is not None:
                    report.fail(c.agent, c.label, outcome.problem)
                elif outcome.worst is not None and not outcome.worst <= ball(c.claim) * ball(
                    c.claim
                ):
                    shown = outcome.worst.sqrt().upper()
                    report.fail(
                        c.agent,
                        c.label,
                        f"the claimed upper bound {float(c.claim):.17g} is not proven: a box of "
                        f"the cover has sqrt(phi) up to {float(shown.mid()):.17g} "
                        f"(slack {float(c.claim) - float(shown.mid()):.3g}).",
                    )
