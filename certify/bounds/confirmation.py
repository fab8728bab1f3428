"""State only what the independent checker reproduces: the checker's pass, run before writing.

The producer's enclosures (binary64 intervals) and the checker's (arb balls) are different
arithmetic, so on some box of a cover one may be a little looser than the other. Before a
bound is stated, :class:`CheckerConfirmation` runs the checker's own verification
(:mod:`certify.check`) on the cover the search recorded, over the network exactly as the
certificate embeds it, and

- raises the stated upper bound to what the checker proves from that cover, when the
  checker's enclosure is the looser one (by construction the checker then accepts it: its
  computation is deterministic and is repeated on the same data);
- repairs the cover where the checker cannot use a box: a pruned box that the checker does
  not see missing the set becomes a leaf, a leaf on which no checker form is finite is split;
- lowers a stated lower bound to what the checker evaluates at the witness.

The checker does not know this module exists: it only ever sees the certificate.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import flint

from certify.bounds.provable import proven_claim, proven_lower, repaired_tree
from certify.check import (
    AgentPrograms,
    CoverOutcome,
    CoverProver,
    CoverTask,
    attained_phi,
    cover_centers,
    prove_covers,
    root_box,
    spec_hash,
)
from dynamics import Network, network_from_mapping, network_to_mapping

__all__ = ["CheckerConfirmation", "ConfirmedCover", "CoverClaim", "ProvenCovers"]

#: Rounds of repair (splitting leaves) before a cover is given up as unprovable.
REPAIR_ROUNDS = 12

#: A claim the checker proves only above claim (1 + ACCEPT) has its unproven leaves split,
#: at most SPLIT_ROUNDS times, so that the checker's enclosures tighten on smaller boxes
#: before the claim is raised to what it proves.
ACCEPT = 2.0**-20
SPLIT_ROUNDS = 6


@dataclass(frozen=True)
class CoverClaim:
    """A cover the producer wants to state: agent ``agent``'s ``kind`` bound ``claim``."""

    agent: int
    kind: str
    radii: tuple[Fraction, ...]
    tree: str
    claim: float


@dataclass(frozen=True)
class ConfirmedCover:
    """What may be stated: ``upper`` (>= the claim; inf if unprovable) and its ``tree``."""

    upper: float
    tree: str
    repaired: int


class CheckerConfirmation:
    """The checker's view of ``network`` (as its certificate will embed it)."""

    def __init__(self, network: Network) -> None:
        spec = json.loads(json.dumps(network_to_mapping(network)))
        self.network = network_from_mapping(spec, "the embedded spec")
        self.programs = AgentPrograms(self.network)
        #: The spec hash of the network the covers were proven for.
        self.spec_sha256 = spec_hash(spec)
        #: (agent, kind, radii, tree) -> the smallest claim the checker's pass proved from
        #: that exact cover (a claim at least this is proven by it).
        self.proven: dict[tuple[int, str, tuple[Fraction, ...], str], float] = {}

    def covers(self, claims: Sequence[CoverClaim]) -> list[ConfirmedCover]:
        """Each claim raised to what the checker proves from its (repaired) cover."""
        trees = [c.tree for c in claims]
        repaired = [0] * len(claims)
        splits = [0] * len(claims)
        only: list[frozenset[int] | None] = [None] * len(claims)
        # The largest phi bound among leaves that were left unproven at the claim but were
        # not split (they stay in the cover unchanged, so their bound stays what it was).
        kept: list[flint.arb | None] = [None] * len(claims)
        pending = list(range(len(claims)))
        result: list[ConfirmedCover | None] = [None] * len(claims)
        for _ in range(REPAIR_ROUNDS + 1):
            if not pending:
                break
            tasks = [
                CoverTask(
                    claims[k].agent,
                    claims[k].kind,
                    claims[k].radii,
                    trees[k],
                    Fraction(claims[k].claim),
                    only[k],
                )
                for k in pending
            ]
            outcomes = prove_covers(self.network, tasks, self.programs)
            still = []
            for k, outcome in zip(pending, outcomes, strict=True):
                if outcome.problem is not None and not outcome.bad_leaves:
                    result[k] = ConfirmedCover(math.inf, trees[k], repaired[k])
                    continue
                lo0, hi0 = self._root(claims[k])
                if outcome.problem is not None:
                    # A problem stops the replay of the other leaves: replay them all again.
                    trees[k], _ = repaired_tree(trees[k], lo0, hi0, outcome.bad_leaves)
                    only[k], kept[k] = None, None
                    repaired[k] += len(outcome.bad_leaves)
                    still.append(k)
                    continue
                worst = _larger(kept[k], outcome.worst)
                upper = (
                    claims[k].claim if worst is None else max(claims[k].claim, proven_claim(worst))
                )
                limit = claims[k].claim * (1 + ACCEPT)
                if upper <= limit or splits[k] >= SPLIT_ROUNDS:
                    result[k] = ConfirmedCover(upper, trees[k], repaired[k])
                    continue
                square = flint.arb(limit) * flint.arb(limit)
                loose = [pos for pos, value in outcome.unproven if not value <= square]
                for _pos, value in outcome.unproven:
                    if value <= square:
                        kept[k] = _larger(kept[k], value)
                trees[k], only[k] = repaired_tree(trees[k], lo0, hi0, loose)
                # Leaves keep their boxes, so an unsplit leaf's position shifts but not its
                # bound: only the new halves need enclosing in the next round.
                repaired[k] += len(loose)
                splits[k] += 1
                still.append(k)
            pending = still
        for k in pending:
            result[k] = ConfirmedCover(math.inf, trees[k], repaired[k])
        out = [r for r in result if r is not None]
        for c, r in zip(claims, out, strict=True):
            if math.isfinite(r.upper):
                self.proven[(c.agent, c.kind, c.radii, r.tree)] = r.upper
        return out

    def lower(self, agent: int, kind: str, witness: Sequence[float], lower: float) -> float:
        """``lower``, lowered to what the checker evaluates at ``witness`` (0 if undefined)."""
        if lower <= 0 or not witness:
            return max(lower, 0.0) if math.isfinite(lower) else 0.0
        point = [Fraction(w) for w in witness]
        phi = attained_phi(self.network, agent, kind, point, self.programs)
        if phi is None:
            return 0.0
        return min(lower, proven_lower(phi))

    def _root(self, claim: CoverClaim) -> tuple[list[float], list[float]]:
        centers = cover_centers(self.network, claim.agent, claim.kind)
        return root_box(centers, claim.radii, self.programs.parameter_box(claim.agent))


def _larger(a: flint.arb | None, b: flint.arb | None) -> flint.arb | None:
    if a is None:
        return b
    if b is None:
        return a
    return a if a >= b else b


class ProvenCovers:
    """A cover prover that does not prove twice what this run's confirmation proved.

    ``certify run`` checks the certificate it wrote. The covers in it were already proven
    by the checker's own pass (:class:`CheckerConfirmation`) in this process, on exactly the
    same data: the same network (by its spec hash), agent, quantity, domain radii and tree.
    A task matching such a record with a claim at least the proven one is answered from the
    record; every other task (another network, a changed tree or radius, a lower claim) is
    proven by ``fallback`` (default: :func:`certify.check.prove_covers` here). ``certify
    check`` on the filed certificate never uses this: it proves every cover itself.
    """

    def __init__(
        self, confirmations: Sequence[CheckerConfirmation], fallback: CoverProver | None = None
    ) -> None:
        self.records = {c.spec_sha256: c.proven for c in confirmations}
        self.fallback = fallback
        #: Covers answered from the records by the last call.
        self.remembered = 0

    def __call__(self, network: Network, tasks: Sequence[CoverTask]) -> list[CoverOutcome]:
        proven = self.records.get(spec_hash(network_to_mapping(network)), {})
        out: list[CoverOutcome | None] = [None] * len(tasks)
        rest = []
        for k, t in enumerate(tasks):
            upper = proven.get((t.agent, t.kind, t.radii, t.tree))
            if upper is not None and t.only is None and t.claim >= Fraction(upper):
                out[k] = CoverOutcome(boxes=t.tree.count("L") + t.tree.count("P"))
            else:
                rest.append(k)
        self.remembered = len(tasks) - len(rest)
        if rest:
            subset = [tasks[k] for k in rest]
            done = (
                self.fallback(network, subset)
                if self.fallback is not None
                else prove_covers(network, subset)
            )
            for k, outcome in zip(rest, done, strict=True):
                out[k] = outcome
        return [o for o in out if o is not None]
