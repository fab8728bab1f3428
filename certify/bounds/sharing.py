"""Searches shared by congruent neighbourhoods, within a run and from one horizon to the next.

An agent's bound is a supremum over the product of its own ball and its neighbours' balls.
Where f_i is unchanged by a common shift of coordinate c of the agent and of all its
neighbours (:attr:`certify.kernel.local_problem.LocalProblem.shift_invariant`; differences
x_j - x_i do this), the supremum depends on those coordinates only through the centres
*relative* to the agent's own. Two agents of one group whose neighbourhoods agree exactly
(the same radii, the same relative centres in the invariant coordinates, the same absolute
centres in the others, the same parameter ranges) have the same supremum: an upper bound
proven for one is, as a number, a bound for the other. Such agents share one search:

- the upper end, the cover tree and the box count are the representative's (the tree is a
  sequence of bisections of the root box, so it applies to any translate of it);
- the witness is the representative's, translated by the difference of the two centres,
  moved into the agent's own balls and evaluated there (a lower end is a value at a point
  of the agent's own set, never borrowed);
- where the bound is stated in a certificate, the checker's confirmation runs on the
  agent's own data as for any other bound, so what is stated is what the checker proves
  for that agent from the shared tree.

:class:`SearchMemory` keeps the searches of one bounds run for the next (the next online
horizon): a formation that moves rigidly has every neighbourhood congruent to the one it
had, and its bounds are then found without any search.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from certify.kernel.local_problem import LocalProblem
from dynamics import Network

__all__ = ["SearchMemory", "neighbourhood_shapes"]


@dataclass(frozen=True)
class Shape:
    """The exact data of one agent's neighbourhood that its bounds depend on, besides radii.

    ``key`` holds, per block (the agent, then its neighbours) and coordinate, the centre
    minus the agent's own centre where the group's f is shift-invariant in that coordinate
    and the absolute centre elsewhere, then the agent's parameter ranges; ``offset`` is the
    agent's own centre in the invariant coordinates (0 elsewhere), by which a shared witness
    is translated.
    """

    key: Hashable
    offset: tuple[Fraction, ...]


def neighbourhood_shapes(network: Network, group: LocalProblem) -> dict[int, Shape] | None:
    """Each member's :class:`Shape`, or None when no coordinate of f is shift-invariant.

    Without an invariant coordinate two neighbourhoods are congruent only when they are the
    same balls, which agents of one network practically never share; the keys are then not
    worth computing.
    """
    invariant = group.shift_invariant
    if not any(invariant):
        return None
    ranges = network.ranges
    out: dict[int, Shape] = {}
    for index in group.agents:
        blocks = group.blocks[index]
        own = network.agents[index].x0
        relative = tuple(
            tuple(
                (x - o) if inv else x
                for x, o, inv in zip(network.agents[j].x0, own, invariant, strict=True)
            )
            for j in blocks
        )
        params = tuple(ranges[name] for name in group.parameter_names[index])
        offset = tuple(o if inv else Fraction(0) for o, inv in zip(own, invariant, strict=True))
        out[index] = Shape((relative, params), offset)
    return out


@dataclass(frozen=True)
class Shared:
    """A search's outcome as kept for congruent neighbourhoods: the bound and where it was
    found (the representative's offset, from which a witness is translated)."""

    bound: Any
    offset: tuple[Fraction, ...]


class SearchMemory:
    """Searches of the current bounds run and of the one before it, by exact key.

    Keys carry everything a search's outcome depends on (the group's canonical f and
    domain, the quantity, the search's tolerance and budget, the radii and the shape of the
    neighbourhood), so a hit is the outcome the search would find again, up to the
    translation :class:`Shape` records. Only the last two runs are kept: an online loop
    needs the horizon before, not all of them.
    """

    def __init__(self) -> None:
        self._current: dict[Hashable, Shared] = {}
        self._previous: dict[Hashable, Shared] = {}
        #: Outcomes found here rather than searched, since the last :meth:`begin`.
        self.hits = 0
        #: Per agent name, the reach-step rates of the last run that built reach sets, and
        #: the guesses its steps started from (empty when they started from scratch).
        self._rates: dict[str, tuple[Fraction, ...]] = {}
        self._guesses: dict[str, tuple[Fraction, ...]] = {}

    def begin(self) -> None:
        """Start a new run: the last run's outcomes become the previous ones."""
        self._previous, self._current = self._current, {}
        self.hits = 0

    def get(self, key: Hashable) -> Shared | None:
        """The outcome stored under ``key`` (carried over into the current run), if any."""
        hit = self._current.get(key)
        if hit is None:
            hit = self._previous.get(key)
            if hit is not None:
                self._current[key] = hit
        return hit

    def put(self, key: Hashable, shared: Shared) -> None:
        """Store an outcome of the current run."""
        self._current[key] = shared

    def remember_rates(
        self,
        names: Sequence[str],
        rates: Sequence[Sequence[Fraction]],
        guesses: Sequence[Sequence[Fraction]] = (),
    ) -> None:
        """Keep each agent's reach-step rates, and the guesses its steps started from
        (``guesses[k][i]``, agent i on step k), for the guesses of the next run's steps."""
        self._rates = {name: tuple(row) for name, row in zip(names, rates, strict=True)}
        self._guesses = (
            {name: tuple(step[i] for step in guesses) for i, name in enumerate(names)}
            if guesses
            else {}
        )

    def rate_guesses(
        self, names: Sequence[str], steps: int, raise_by: Fraction
    ) -> tuple[tuple[Fraction, ...], ...] | None:
        """Guesses for ``steps`` steps from the last run of the same agents, or None when some
        agent has no rates of that count.

        An agent's step starts again from the guess it started from last time where that
        guess was at least the rate found and at most a quarter above it (so a network that
        moved rigidly repeats its construction, every search found in this memory), and
        otherwise from the rate found raised by the factor ``1 + raise_by``. A guess is only
        where a step's search starts: it is verified like any.
        """
        rows = [self._rates.get(name) for name in names]
        if any(row is None or len(row) != steps for row in rows):
            return None
        factor = 1 + raise_by
        out: list[list[Fraction]] = [[] for _ in range(steps)]
        for name, row in zip(names, rows, strict=True):
            assert row is not None  # noqa: S101 - checked above
            before = self._guesses.get(name, ())
            for k in range(steps):
                old = before[k] if len(before) == steps else None
                keep = old is not None and row[k] <= old <= row[k] * Fraction(5, 4)
                out[k].append(old if keep and old is not None else row[k] * factor)
        return tuple(tuple(step) for step in out)


def shift_of(target: Sequence[Fraction], source: Sequence[Fraction]) -> tuple[float, ...]:
    """The translation from a representative's offset to an agent's, in binary64 (a shared
    witness is moved by it and then verified in the agent's own balls)."""
    return tuple(float(t - s) for t, s in zip(target, source, strict=True))
