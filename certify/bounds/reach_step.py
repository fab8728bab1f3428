"""One step of the reach sets: a verified post-fixed point of the speed bounds on it.

A step of length h starts from balls of radii r_i; its rates M_i are a post-fixed point when
the rigorous bound of |f_i| over the balls r_i + (M_i + v_max(i)) h (of i and its
neighbours) is at most M_i: then the sets the step builds lie inside the balls the bound was
proven over (:mod:`certify.bounds.reach`). A step is found from a guess where one holds, else
as a fixed point of a cheap bound, then refined with the tight one, and (the step whose rate
is M(i)) polished onto its own sets. Every stated rate's cover is confirmed by the checker's
arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Any, Protocol

import numpy as np

from certify.bounds.domain_failure import is_domain_fault, undefined_message
from certify.errors import NotCertifiableError
from certify.numbers import fraction_above
from dynamics import Network

__all__ = [
    "GUESS_TRIES",
    "POLISH_ROUNDS",
    "RadiusBound",
    "RadiusConfirm",
    "Settled",
    "StepProblem",
    "SubsetBound",
    "require_finite",
    "step",
]

#: bound(radii) -> per-agent rigorous upper bounds of |f_i| over balls of the given radii,
#: the subexpression at fault where a bound is infinite, and per agent an opaque proof
#: object (the cover behind the bound) or None.
RadiusBound = Callable[[list[Fraction]], tuple[np.ndarray, list[str | None], list[Any]]]

#: confirm(agents, proofs, rates) -> per agent the rate the proof is confirmed to prove (at
#: least the given one; inf if none) and the proof object to state with it.
RadiusConfirm = Callable[[list[int], list[Any], list[Fraction]], list[tuple[float, Any]]]


class SubsetBound:
    """A :data:`RadiusBound` that can also search only some agents: ``bound(radii,
    agents)`` gives the others infinite values and no proof."""

    def __init__(
        self,
        search: Callable[
            [list[Fraction], list[int] | None], tuple[np.ndarray, list[str | None], list[Any]]
        ],
    ) -> None:
        self.search = search

    def __call__(
        self, radii: list[Fraction], agents: list[int] | None = None
    ) -> tuple[np.ndarray, list[str | None], list[Any]]:
        return self.search(radii, agents)


class Settled(Protocol):
    """Whether the last step's proofs can be stated as they are (its polish rounds stop)."""

    def __call__(self, final_radii: list[Fraction], proofs: list[Any]) -> bool:
        """Whether every bound these proofs state, with the sets of ``final_radii`` they
        build, is within tol against a lower end attained inside those sets; a proof whose
        search ran out of boxes, and a None in place of one, take no part."""
        ...

    def reached(self, proof: Any) -> bool:
        """Whether the search behind ``proof`` stopped at its tolerance (not its budget)."""
        ...


#: Tight searches over a step's guessed rates, each raising the guesses of the agents
#: whose bound exceeded them, before the coarse search takes over: an earlier horizon's rates
#: on a step whose balls are still small (the first) are off by up to 2x where the agents
#: moved relative to each other; each try lowers the excess about tenfold.
GUESS_TRIES = 3

#: The most rounds that bring the last step's proof balls onto its sets (each stops early
#: once no rate falls by more than the settle fraction: a close guess takes one or two, a
#: loose one, from a count whose sets are much larger, up to this many).
POLISH_ROUNDS = 8


@dataclass(frozen=True)
class StepProblem:
    """One step to find rates for: where it starts, how it is searched and confirmed.

    Attributes
    ----------
    radii, v, h
        The radii the step starts with, v_max per agent, the step's length.
    bound, refine, estimate
        The cheap bound, the tight one (None: the cheap one's rates are stated) and a
        cheaper stand-in for the tight one's first round.
    network
        The network (for messages).
    close
        A rate that falls by more than this fraction brings more tight rounds.
    confirm
        The checker's confirmation of every stated cover (None: as found).
    guess
        Rates expected to be a post-fixed point, tried first.
    quick
        Keep the first cheap round that holds (for the choice of steps).
    """

    radii: list[Fraction]
    v: list[Fraction]
    h: Fraction
    bound: RadiusBound
    network: Network
    refine: RadiusBound | None = None
    close: float = 0.0
    confirm: RadiusConfirm | None = None
    estimate: RadiusBound | None = None
    guess: list[Fraction] | None = None
    quick: bool = False

    def ends(self, m: list[Fraction]) -> list[Fraction]:
        """The radii the step ends with under rates ``m``."""
        return [r + (mi + vi) * self.h for r, mi, vi in zip(self.radii, m, self.v, strict=True)]

    def stated(
        self, agents: list[int], proofs: list[Any], rates: list[Fraction]
    ) -> list[tuple[float, Any]]:
        """The rates and covers as stated: confirmed, or as found without a confirmation."""
        return (self.confirm or _as_found)(agents, proofs, rates)


def require_finite(
    values: np.ndarray, faults: list[str | None], network: Network, radii: list[Fraction]
) -> None:
    """Refuse, naming the agent and the subexpression, where a bound of |f| is not finite.

    ``radii`` are the agents' ball radii the bound was taken over (centres X_0).
    """
    bad = ~np.isfinite(np.asarray(values, dtype=float))
    if bad.any():
        i = int(np.argmax(bad))
        fault = faults[i]
        if fault is not None and is_domain_fault(fault):
            agent = network.agents[i]
            blocks = [i, *(network.index(j) for j in agent.neighbors)]
            raise NotCertifiableError(
                undefined_message(network, i, [radii[b] for b in blocks], fault)
            )
        raise NotCertifiableError(
            f"Agent {network.agents[i].name!r}: |f| is unbounded on its reach set "
            f"({faults[i] or 'a singular subexpression'}); shorten the horizon T or "
            "lower v_max so the reach sets stay where f is defined."
        )


def _as_found(
    agents: list[int], proofs: list[Any], rates: list[Fraction]
) -> list[tuple[float, Any]]:
    """No confirmation: each rate as the bound found it (binary64 values, exactly)."""
    return [(float(r), p) for r, p in zip(rates, proofs, strict=True)]


def _tight_rounds(
    p: StepProblem, base: list[Fraction]
) -> tuple[list[Fraction], list[Fraction], list[Any]] | None:
    """Rounds of the tight bound, each over the balls the last one's rates end with, while
    some rate still falls by more than ``close`` (at most four): the last round whose
    confirmed rates are at most the rates its balls were built from is stated (rates, proof
    radii, proofs); None when the first round does not hold."""
    refine = p.refine
    assert refine is not None  # noqa: S101 - only called with a tight bound
    rounds: list[tuple[list[Fraction], list[Fraction], list[Any], list[Fraction]]] = []
    current = base
    for _ in range(4):
        radii_now = p.ends(current)
        values, _, found = refine(radii_now)
        again = [Fraction(float(b)) if math.isfinite(float(b)) else None for b in values]
        if not all(b is not None and b <= r for b, r in zip(again, current, strict=True)):
            break
        lowered = [b for b in again if b is not None]
        rounds.append((lowered, radii_now, list(found), current))
        if all(b >= r * Fraction(1 - p.close) for b, r in zip(lowered, current, strict=True)):
            break
        current = lowered
    for lowered, radii_now, found, source in reversed(rounds):
        confirmed = p.stated(list(range(len(base))), found, lowered)
        if all(
            math.isfinite(c) and Fraction(c) <= r
            for (c, _), r in zip(confirmed, source, strict=True)
        ):
            return [Fraction(c) for c, _ in confirmed], radii_now, [q for _, q in confirmed]
    return None


def _from_guess(
    p: StepProblem,
) -> tuple[tuple[list[Fraction], list[Fraction], list[Any]] | None, list[Fraction] | None]:
    """The step from ``p.guess`` where the guess holds (None otherwise), and the guess as
    the tries left it (raised where the balls outgrew it)."""
    guess = p.guess
    for attempt in range(GUESS_TRIES if guess is not None and p.refine is not None else 0):
        assert guess is not None  # noqa: S101 - the range says so
        assert p.refine is not None  # noqa: S101
        # The guess is a post-fixed point when the refined (or estimated) bound over its
        # balls is at most it, and no coarse search is needed: without an estimate those
        # rates are stated, confirmed; with one the tight round starts from them.
        values, _, found = (p.estimate or p.refine)(p.ends(guess))
        placed = [Fraction(float(b)) if math.isfinite(float(b)) else None for b in values]
        if (
            attempt < GUESS_TRIES - 1
            and all(b is not None for b in placed)
            and not all(b is not None and b <= g for b, g in zip(placed, guess, strict=True))
        ):
            # An earlier horizon's guess the balls outgrew here and there: again, with those
            # agents' guesses raised above their bounds, before any coarse search.
            guess = [
                g if b is None or b <= g else fraction_above(float(b) * 1.05)
                for b, g in zip(placed, guess, strict=True)
            ]
            continue
        if all(b is not None and b <= g for b, g in zip(placed, guess, strict=True)):
            base = [b for b in placed if b is not None]
            loose = any(b < g * Fraction(1 - p.close) for b, g in zip(base, guess, strict=True))
            if p.estimate is None and loose:
                # The guess was well above the bound: again over the smaller balls.
                kept = _tight_rounds(p, base)
                if kept is not None:
                    return kept, guess
            if p.estimate is None:
                confirmed = p.stated(list(range(len(base))), list(found), base)
                if all(
                    math.isfinite(c) and Fraction(c) <= g
                    for (c, _), g in zip(confirmed, guess, strict=True)
                ):
                    stated = [Fraction(c) for c, _ in confirmed]
                    return (stated, p.ends(guess), [q for _, q in confirmed]), guess
            else:
                kept = _tight_rounds(p, base)
                if kept is not None:
                    return kept, guess
        break
    return None, guess


def _coarse_fixed_point(
    p: StepProblem, guess: list[Fraction] | None
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """A post-fixed point of the cheap bound: the rates whose balls its covers are proven
    over (the domain), the bounds found there, and their covers."""
    if guess is None:
        start, faults, _ = p.bound(list(p.radii))
        require_finite(start, faults, p.network, list(p.radii))
        m = [fraction_above(float(x) * 1.1 + 1e-6) for x in start]
        tightenings = 0
    else:
        # A guess is already close to the bound over its own balls: tighten it once.
        m = list(guess)
        tightenings = 1
    # domain: the rates m of the last round that held (b <= m for every agent), whose balls
    # ends(m) the coarse covers are proven over; coarse: the bounds b that round found.
    # Every b is itself a post-fixed point: the sets built from b lie inside ends(m), since
    # b <= m. So each round that holds lowers the rates, and a round that fails (the loose
    # search is not monotone in the balls) loses nothing.
    domain: list[Fraction] | None = None
    coarse_rates: list[Fraction] = []
    coarse_proofs: list[Any] = []
    worst: tuple[int, float] = (0, 0.0)
    stalled = 0
    for _ in range(40):
        values, faults, found = p.bound(p.ends(m))
        require_finite(values, faults, p.network, p.ends(m))
        bounds = [Fraction(float(b)) for b in values]
        if all(b <= mi for b, mi in zip(bounds, m, strict=True)):
            domain, coarse_rates, coarse_proofs = m, bounds, list(found)
            tightenings += 1
            # Lower them a couple of times while that is cheap (the tight bound refines them
            # afterwards, so the loose one need not converge); the choice of steps, which
            # compares the sets the way it always has, keeps the first round that holds.
            if (
                p.quick
                or tightenings > 2
                or all(b >= mi * Fraction(99, 100) for b, mi in zip(bounds, m, strict=True))
            ):
                break
            m = bounds
            continue
        if domain is not None:
            break
        growth = [float(b) / float(mi) for b, mi in zip(values, m, strict=True)]
        i = int(np.argmax(growth))
        # Raising the rates by 1.2 shrinks bound / rate towards the bound's slope in the
        # rate while the constant part dominates; when the ratio stops falling, the slope is
        # above 1 and no rate is a post-fixed point: more rounds only cost searches.
        stalled = stalled + 1 if growth[i] >= 0.98 * worst[1] > 0 else 0
        worst = (i, growth[i])
        if stalled >= 4:
            break
        # Raise the rates of the agents whose bound exceeded their rate (their neighbours
        # follow on the next round if their sets grew too much).
        m = [
            fraction_above(max(float(mi), float(b)) * 1.2) if Fraction(float(b)) > mi else mi
            for b, mi in zip(values, m, strict=True)
        ]
        if max(float(x) for x in m) > 1e12:
            break
    if domain is None:
        name = p.network.agents[worst[0]].name
        raise NotCertifiableError(
            f"Agent {name!r}: no reach-set enclosure exists on a step of length {float(p.h):g}."
        )
    return domain, coarse_rates, coarse_proofs


def _refined(
    p: StepProblem,
    domain: list[Fraction],
    coarse_rates: list[Fraction],
    coarse_proofs: list[Any],
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """The coarse post-fixed point refined by the tight bound where it is lower, confirmed."""
    rates, proof_radii, proofs = list(coarse_rates), p.ends(domain), list(coarse_proofs)
    coarse = list(range(len(rates)))
    if p.refine is None:
        return _confirm_coarse(p.network, coarse, rates, proofs, domain, p.confirm, proof_radii)

    def refine_below_coarse(search: RadiusBound) -> list[int]:
        """Take ``search``'s rate over ends(M_c) wherever it is below the coarse bound (every
        rate at most M_c is proven over balls containing the sets); those agents."""
        values, _, found = search(proof_radii)
        taken = []
        for i, (b, mi) in enumerate(zip(values, coarse_rates, strict=True)):
            if math.isfinite(float(b)) and Fraction(float(b)) <= mi:
                rates[i], proofs[i] = Fraction(float(b)), found[i]
                taken.append(i)
        return taken

    # The covers are confirmed only once it is known which round is stated: the round over
    # ends(B), when kept, proves its rates over its own balls by itself.
    refined = refine_below_coarse(p.estimate or p.refine)
    shrink = min(
        (float(r / mi) for r, mi in zip(rates, domain, strict=True) if mi > 0), default=1.0
    )
    if len(refined) == len(rates) and (p.estimate is not None or shrink < 1 - p.close):
        # Over the smaller balls (M's lower end is re-attained inside the final sets, so a
        # loose domain would widen its gap); kept only if it holds everywhere.
        kept = _tight_rounds(p, rates)
        if kept is not None:
            return kept
    if p.estimate is not None:
        # The estimate's covers are too loose to state: refine over ends(M_c) instead.
        rates[:], proofs[:] = coarse_rates, coarse_proofs
        refined = refine_below_coarse(p.refine)
    if refined:
        confirmed = p.stated(refined, [proofs[i] for i in refined], [rates[i] for i in refined])
        for i, (rate, proof) in zip(refined, confirmed, strict=True):
            if math.isfinite(rate) and Fraction(rate) <= domain[i]:
                rates[i], proofs[i] = Fraction(rate), proof
                coarse.remove(i)
            else:  # the refined cover does not confirm: state the coarse one
                rates[i], proofs[i] = coarse_rates[i], coarse_proofs[i]
    return _confirm_coarse(p.network, coarse, rates, proofs, domain, p.confirm, proof_radii)


def _step_once(p: StepProblem) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """A verified post-fixed point M of one step starting from ``radii``.

    ``guess`` (rates expected to be a post-fixed point, from a coarser construction) is
    tried first; without it the search starts from the bound over the balls ``radii``.

    ``bound`` (a cheap, looser bound) finds rates m whose bound over the balls of radii
    ``ends(m)`` is some M_c <= m: M_c is a post-fixed point proven over balls containing the
    sets it builds (a round or two lower it; with ``quick``, for the choice of steps, the
    first that holds is kept). ``refine`` (the tight bound) then bounds |f| over those same
    balls by B; where B <= M_c, B is a post-fixed point as well, because the sets built from
    B lie inside the balls B was proven over, and the agent states B with the refined cover;
    elsewhere it keeps M_c with the cover that proved it. Where B fell by more than
    ``close``, rounds over ``ends(B)`` (then over the ends of each round's rates, while some
    rate still falls by more than ``close``, at most four) bring the proof domain close to
    the final sets; a round is kept only if its confirmed rates B' satisfy B' <= B for every
    agent (its domain depends on all of them: the sets built from B' then lie inside the
    balls B' was proven over, so the earlier rounds' covers are not needed and are never
    confirmed). Every stated cover is
    confirmed with ``confirm`` (the checker's pass, which may raise a rate); a refined rate
    the confirmation raises above m falls back to M_c. With ``estimate`` (a cheaper bound
    than ``refine``), the first refinement is the estimate's, the second always runs, and
    when it is not kept the tight bound over ``ends(M_c)`` is stated instead. Returns
    (M, proof radii, proofs).
    """
    kept, guess = _from_guess(p)
    if kept is not None:
        return kept
    domain, coarse_rates, coarse_proofs = _coarse_fixed_point(p, guess)
    return _refined(p, domain, coarse_rates, coarse_proofs)


def step(
    radii: list[Fraction],
    v: list[Fraction],
    h: Fraction,
    bound: RadiusBound,
    network: Network,
    refine: RadiusBound | None = None,
    close: float = 0.0,
    confirm: RadiusConfirm | None = None,
    estimate: RadiusBound | None = None,
    guess: list[Fraction] | None = None,
    polish: RadiusBound | None = None,
    settle: float = 0.0,
    quick: bool = False,
    settled: Settled | None = None,
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """One reach-set step (:class:`StepProblem`), then, with ``polish``, the rounds of
    :func:`_polished`."""
    problem = StepProblem(
        radii, v, h, bound, network, refine, close, confirm, estimate, guess, quick
    )
    if polish is None:
        return _step_once(problem)
    return _polished(problem, polish, settle, settled)


def _polished(
    p: StepProblem, polish: RadiusBound, settle: float, settled: Settled | None
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """:func:`_step_once`, then rounds of ``polish`` (a tight bound) that bring the proof
    balls onto the step's own sets.

    Each round bounds |f| with ``polish`` over the balls the current rates R end with; the
    round is kept when every new rate is at most R, which makes it a post-fixed point proven
    over balls just containing the sets. Rounds stop when no rate falls by more than the
    fraction ``settle`` (at most :data:`POLISH_ROUNDS`), or, with ``settled``, as soon as
    the round's proofs would be stated within tol against the sets it builds. Only the
    round that is stated is confirmed. The step whose rate is M(i) needs this: M's lower
    end is attained inside the final sets, and a cover over wider balls leaves its gap
    above tol.
    """
    # The rounds are searched first and only the one that is stated is confirmed: the last
    # whose confirmed rates c still satisfy ends(c) <= its proof radii (then c is a
    # post-fixed point proven over balls containing the step's sets), else the one before.
    # The step's own second refinement is left out (close = 1): the polish rounds bring
    # the proof balls onto the sets, tighter.
    rates, proof_radii, proofs = _step_once(replace(p, close=1.0, confirm=None, quick=False))
    rounds = [(rates, proof_radii, proofs)]
    done = settled is not None and settled(p.ends(rates), proofs)

    def below(values: Any, found: list[Any]) -> list[tuple[Fraction, Any] | None]:
        out: list[tuple[Fraction, Any] | None] = []
        for value, q, r in zip(values, found, rates, strict=True):
            b = Fraction(float(value)) if math.isfinite(float(value)) else None
            out.append((b, q) if b is not None and b <= r else None)
        return out

    # Agents whose tight search could not bound them below their rate in some round (its
    # budget ran out first): their bound is the steps' own looser one, which no round
    # brings within tol, so they take no part in deciding whether the rounds go on.
    stuck: set[int] = set()
    for _ in range(0 if done else POLISH_ROUNDS):
        values, _, found = polish(p.ends(rates))
        picked = below(values, list(found))
        missing = [i for i, x in enumerate(picked) if x is None]
        if missing and p.refine is not None:
            # An agent whose tight search ran out of boxes over these balls may still be
            # bounded below its rate by the steps' own (looser) search over them.
            values, _, found = _only(p.refine, p.ends(rates), missing)
            again = below(values, list(found))
            picked = [x if x is not None else y for x, y in zip(picked, again, strict=True)]
            stuck.update(missing)
        if any(x is None for x in picked):
            break
        new = [x[0] for x in picked if x is not None]
        found = [x[1] for x in picked if x is not None]
        # Only the rates whose search reached its tolerance tell whether the balls still
        # move: one stopped by its box budget moves by the search's noise, round after round.
        fell = max(
            (
                float(1 - b / r)
                for i, (b, r, q) in enumerate(zip(new, rates, found, strict=True))
                if r and i not in stuck and (settled is None or settled.reached(q))
            ),
            default=0,
        )
        rounds.append((new, p.ends(rates), list(found)))
        rates = new
        if fell <= settle:
            break
        if settled is not None:
            counted = [None if i in stuck else q for i, q in enumerate(found)]
            if settled(p.ends(rates), counted):
                break
    for rates, proof_radii, proofs in reversed(rounds):
        confirmed = p.stated(list(range(len(rates))), list(proofs), list(rates))
        held = [Fraction(c) if math.isfinite(c) else None for c, _ in confirmed]
        if all(c is not None for c in held):
            final = [c for c in held if c is not None]
            if all(e <= p for e, p in zip(p.ends(final), proof_radii, strict=True)):
                return final, proof_radii, [q for _, q in confirmed]
    # No round confirms as it stands: the step as it is built without polishing.
    return _step_once(replace(p, quick=False))


def _only(
    bound: RadiusBound, radii: list[Fraction], agents: list[int]
) -> tuple[np.ndarray, list[str | None], list[Any]]:
    """``bound`` over ``radii`` for ``agents`` only where it can search a subset (a
    :class:`SubsetBound`), else for every agent; the others' values are infinite."""
    if isinstance(bound, SubsetBound):
        return bound(radii, agents)
    return bound(radii)


def _confirm_coarse(
    network: Network,
    coarse: list[int],
    rates: list[Fraction],
    proofs: list[Any],
    domain: list[Fraction],
    confirm: RadiusConfirm | None,
    proof_radii: list[Fraction],
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """State the coarse rates for the agents in ``coarse``, confirmed.

    The covers are proven over the balls ``proof_radii`` = ends(``domain``); a confirmed
    rate up to ``domain`` keeps the sets inside them.
    """
    if coarse and confirm is not None:
        confirmed = confirm(coarse, [proofs[i] for i in coarse], [rates[i] for i in coarse])
        for i, (rate, proof) in zip(coarse, confirmed, strict=True):
            if not (math.isfinite(rate) and Fraction(rate) <= domain[i]):
                raise NotCertifiableError(
                    f"Agent {network.agents[i].name!r}: the independent checker does not confirm "
                    f"the speed bound {float(rates[i]):.6g} of a reach-set step; raise "
                    "--max-boxes so the bound is proven on smaller boxes."
                )
            rates[i], proofs[i] = max(rates[i], Fraction(rate)), proof
    return rates, proof_radii, proofs
