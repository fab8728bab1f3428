"""Over-approximated reach sets: balls growing at each agent's speed bound (docs/theory.md).

R_i([0, t]) = int B(X_i0; r_i(t)) with r_i(0) = eps + x0_radius(i) and r_i growing at rate
rho_i = M_i + v_max(i) on each of S equal steps of [0, T]: the closed ball of initial states
B(X_i0; x0_radius(i)) lies in the open ball of radius eps + x0_radius(i). On step k the rates
must be a post-fixed point: the rigorous bound of |f_i| over the balls the step ends with must
not exceed M_{i,k}. Then while every agent is inside its ball, |dx_i/dt| <= rho_i, so no agent
can be the first to leave (first-exit-time argument): the sets contain every trajectory from
every initial state under every admissible input. More steps reach longer horizons, each with
its own enclosure.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Protocol

import numpy as np

from certify.bounds.domain_failure import is_domain_fault, undefined_message
from certify.bounds.steps import (
    MAX_STEPS,
    STEP_BUDGET,
    StepChoice,
    choose_count,
    growth_gain,
    incurable,
    plural,
)
from certify.errors import NotCertifiableError
from certify.kernel.sets import Ball
from certify.numbers import fraction_above
from dynamics import Network

__all__ = [
    "EPSILON",
    "POLISH_ROUNDS",
    "ReachSets",
    "Settled",
    "StepChoice",
    "SubsetBound",
    "choose_steps",
    "construct_reach_sets",
]

#: The margin eps > 0 of every reach set over its initial states (exact: 2^-20): r_i(0) is
#: eps + x0_radius(i).
EPSILON = Fraction(1, 2**20)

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


@dataclass(frozen=True)
class ReachSets:
    """Growth balls of all agents over S steps of [0, T].

    Attributes
    ----------
    centers
        X_i0 per agent.
    radii
        radii[i][k] = r_i(t_k), k = 0..S, t_k = k T / S; r_i(0) = eps + x0_radius(i).
    rates
        rates[i][k] = M_{i,k}, the verified speed bound of f_i on step k.
    v_max
        v_max(i) per agent.
    T
        The horizon.
    proof_radii
        proof_radii[i][k] >= radii[i][k + 1]: M_{j,k} bounds |f_j| over the product of the
        balls B(X_l0; proof_radii[l][k]) of j and its neighbours l, which contain every set of
        step k, so M_{j,k} is a post-fixed point (a bound over larger sets is one too).
    proofs
        proofs[i][k]: the proof object behind rates[i][k] (the cover), or None.
    epsilon
        The margin eps of the open balls over the closed balls of initial states.
    """

    centers: tuple[tuple[Fraction, ...], ...]
    radii: tuple[tuple[Fraction, ...], ...]
    rates: tuple[tuple[Fraction, ...], ...]
    v_max: tuple[Fraction, ...]
    T: Fraction
    proof_radii: tuple[tuple[Fraction, ...], ...] = ()
    proofs: tuple[tuple[Any, ...], ...] = ()
    epsilon: Fraction = EPSILON
    #: Why this number of steps (one line, for the run's output and the certificate).
    choice: str = ""
    #: guesses[k][i]: the rate agent i's search on step k started from (none: from scratch).
    guesses: tuple[tuple[Fraction, ...], ...] = ()

    @property
    def steps(self) -> int:
        """Number S of steps of [0, T]."""
        return len(self.radii[0]) - 1

    def radius_at(self, i: int, t: Fraction) -> Fraction:
        """r_i(t), exactly (piecewise linear in t)."""
        h = self.T / self.steps
        k = min(int(t / h), self.steps - 1)
        return self.radii[i][k] + (self.rates[i][k] + self.v_max[i]) * (t - k * h)

    def over(self, i: int, t: Fraction) -> Ball:
        """R_i([0, t]) in closed form (the balls are nested, so the last one)."""
        return Ball(self.centers[i], self.radius_at(i, t))

    def inflated(self, i: int, tau: Fraction, m: Fraction) -> Ball:
        """R_i^{c_i(tau)}([0, T - tau]) with c_i(tau) = (M(i) + v_max(i)) tau (constant:ci)."""
        return Ball(self.centers[i], self.radius_at(i, self.T - tau) + (m + self.v_max[i]) * tau)


def _require_finite(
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


def _step_once(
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
    quick: bool = False,
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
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

    def ends(m: list[Fraction]) -> list[Fraction]:
        return [r + (mi + vi) * h for r, mi, vi in zip(radii, m, v, strict=True)]

    stated = confirm or _as_found

    def tight_rounds(
        base: list[Fraction],
    ) -> tuple[list[Fraction], list[Fraction], list[Any]] | None:
        """Rounds of the tight bound, each over the balls the last one's rates end with,
        while some rate still falls by more than ``close`` (at most four): the last round
        whose confirmed rates are at most the rates its balls were built from is stated
        (rates, proof radii, proofs); None when the first round does not hold."""
        assert refine is not None  # noqa: S101 - only called with a tight bound
        rounds: list[tuple[list[Fraction], list[Fraction], list[Any], list[Fraction]]] = []
        current = base
        for _ in range(4):
            radii_now = ends(current)
            values, _, found = refine(radii_now)
            again = [Fraction(float(b)) if math.isfinite(float(b)) else None for b in values]
            if not all(b is not None and b <= r for b, r in zip(again, current, strict=True)):
                break
            lowered = [b for b in again if b is not None]
            rounds.append((lowered, radii_now, list(found), current))
            if all(b >= r * Fraction(1 - close) for b, r in zip(lowered, current, strict=True)):
                break
            current = lowered
        for lowered, radii_now, found, source in reversed(rounds):
            confirmed = stated(list(range(len(base))), found, lowered)
            if all(
                math.isfinite(c) and Fraction(c) <= r
                for (c, _), r in zip(confirmed, source, strict=True)
            ):
                return [Fraction(c) for c, _ in confirmed], radii_now, [p for _, p in confirmed]
        return None

    for attempt in range(GUESS_TRIES if guess is not None and refine is not None else 0):
        assert guess is not None  # noqa: S101 - the range says so
        assert refine is not None  # noqa: S101
        # The guess is a post-fixed point when the refined (or estimated) bound over its
        # balls is at most it, and no coarse search is needed: without an estimate those
        # rates are stated, confirmed; with one the tight round starts from them.
        values, _, found = (estimate or refine)(ends(guess))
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
            loose = any(b < g * Fraction(1 - close) for b, g in zip(base, guess, strict=True))
            if estimate is None and loose:
                # The guess was well above the bound: again over the smaller balls.
                kept = tight_rounds(base)
                if kept is not None:
                    return kept
            if estimate is None:
                confirmed = stated(list(range(len(base))), list(found), base)
                if all(
                    math.isfinite(c) and Fraction(c) <= g
                    for (c, _), g in zip(confirmed, guess, strict=True)
                ):
                    return (
                        [Fraction(c) for c, _ in confirmed],
                        ends(guess),
                        [p for _, p in confirmed],
                    )
            else:
                kept = tight_rounds(base)
                if kept is not None:
                    return kept
        break

    if guess is None:
        start, faults, _ = bound(list(radii))
        _require_finite(start, faults, network, list(radii))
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
        values, faults, found = bound(ends(m))
        _require_finite(values, faults, network, ends(m))
        bounds = [Fraction(float(b)) for b in values]
        if all(b <= mi for b, mi in zip(bounds, m, strict=True)):
            domain, coarse_rates, coarse_proofs = m, bounds, list(found)
            tightenings += 1
            # Lower them a couple of times while that is cheap (the tight bound refines them
            # afterwards, so the loose one need not converge); the choice of steps, which
            # compares the sets the way it always has, keeps the first round that holds.
            if (
                quick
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
        name = network.agents[worst[0]].name
        raise NotCertifiableError(
            f"Agent {name!r}: no reach-set enclosure exists on a step of length {float(h):g}."
        )
    rates, proof_radii, proofs = list(coarse_rates), ends(domain), list(coarse_proofs)
    coarse = list(range(len(rates)))
    if refine is None:
        return _confirm_coarse(network, coarse, rates, proofs, domain, confirm, proof_radii)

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
    refined = refine_below_coarse(estimate or refine)
    shrink = min(
        (float(r / mi) for r, mi in zip(rates, domain, strict=True) if mi > 0), default=1.0
    )
    if len(refined) == len(rates) and (estimate is not None or shrink < 1 - close):
        # Over the smaller balls (M's lower end is re-attained inside the final sets, so a
        # loose domain would widen its gap); kept only if it holds everywhere.
        kept = tight_rounds(rates)
        if kept is not None:
            return kept
    if estimate is not None:
        # The estimate's covers are too loose to state: refine over ends(M_c) instead.
        rates[:], proofs[:] = coarse_rates, coarse_proofs
        refined = refine_below_coarse(refine)
    if refined:
        confirmed = stated(refined, [proofs[i] for i in refined], [rates[i] for i in refined])
        for i, (rate, proof) in zip(refined, confirmed, strict=True):
            if math.isfinite(rate) and Fraction(rate) <= domain[i]:
                rates[i], proofs[i] = Fraction(rate), proof
                coarse.remove(i)
            else:  # the refined cover does not confirm: state the coarse one
                rates[i], proofs[i] = coarse_rates[i], coarse_proofs[i]
    return _confirm_coarse(network, coarse, rates, proofs, domain, confirm, proof_radii)


def _step(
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
    """:func:`_step_once`, then, with ``polish`` (a tight bound), rounds that bring the proof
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
    if polish is None:
        return _step_once(
            radii, v, h, bound, network, refine, close, confirm, estimate, guess, quick
        )
    stated = confirm or _as_found

    def ends(m: list[Fraction]) -> list[Fraction]:
        return [r + (mi + vi) * h for r, mi, vi in zip(radii, m, v, strict=True)]

    # The rounds are searched first and only the one that is stated is confirmed: the last
    # whose confirmed rates c still satisfy ends(c) <= its proof radii (then c is a
    # post-fixed point proven over balls containing the step's sets), else the one before.
    # The step's own second refinement is left out (close = 1): the polish rounds bring
    # the proof balls onto the sets, tighter.
    rates, proof_radii, proofs = _step_once(
        radii, v, h, bound, network, refine, 1.0, None, estimate, guess
    )
    rounds = [(rates, proof_radii, proofs)]
    done = settled is not None and settled(ends(rates), proofs)

    def below(values: Any, found: list[Any]) -> list[tuple[Fraction, Any] | None]:
        out: list[tuple[Fraction, Any] | None] = []
        for value, p, r in zip(values, found, rates, strict=True):
            b = Fraction(float(value)) if math.isfinite(float(value)) else None
            out.append((b, p) if b is not None and b <= r else None)
        return out

    # Agents whose tight search could not bound them below their rate in some round (its
    # budget ran out first): their bound is the steps' own looser one, which no round
    # brings within tol, so they take no part in deciding whether the rounds go on.
    stuck: set[int] = set()
    for _ in range(0 if done else POLISH_ROUNDS):
        values, _, found = polish(ends(rates))
        picked = below(values, list(found))
        missing = [i for i, x in enumerate(picked) if x is None]
        if missing and refine is not None:
            # An agent whose tight search ran out of boxes over these balls may still be
            # bounded below its rate by the steps' own (looser) search over them.
            values, _, found = _only(refine, ends(rates), missing)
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
                for i, (b, r, p) in enumerate(zip(new, rates, found, strict=True))
                if r and i not in stuck and (settled is None or settled.reached(p))
            ),
            default=0,
        )
        rounds.append((new, ends(rates), list(found)))
        rates = new
        if fell <= settle:
            break
        if settled is not None:
            counted = [None if i in stuck else p for i, p in enumerate(found)]
            if settled(ends(rates), counted):
                break
    for rates, proof_radii, proofs in reversed(rounds):
        confirmed = stated(list(range(len(rates))), list(proofs), list(rates))
        held = [Fraction(c) if math.isfinite(c) else None for c, _ in confirmed]
        if all(c is not None for c in held):
            final = [c for c in held if c is not None]
            if all(e <= p for e, p in zip(ends(final), proof_radii, strict=True)):
                return final, proof_radii, [p for _, p in confirmed]
    # No round confirms as it stands: the step as it is built without polishing.
    return _step_once(radii, v, h, bound, network, refine, close, confirm, estimate, guess)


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


#: Tight searches over a step's guessed rates, each raising the guesses of the agents
#: whose bound exceeded them, before the coarse search takes over: an earlier horizon's rates
#: on a step whose balls are still small (the first) are off by up to 2x where the agents
#: moved relative to each other; each try lowers the excess about tenfold.
GUESS_TRIES = 3

#: The most rounds that bring the last step's proof balls onto its sets (each stops early
#: once no rate falls by more than the settle fraction: a close guess takes one or two, a
#: loose one, from a count whose sets are much larger, up to this many).
POLISH_ROUNDS = 8


def _grow(
    network: Network,
    s: int,
    step: Callable[
        [list[Fraction], Fraction, int], tuple[list[Fraction], list[Fraction], list[Any]]
    ],
) -> tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[list[Any]]]:
    """Radii, rates, proof radii and proofs of ``s`` steps of [0, T]; ``step(radii, h, k)``
    finds step k's rates from the radii it starts with."""
    v = [a.v_max for a in network.agents]
    h = network.T / s
    radii = [[EPSILON + a.x0_radius] for a in network.agents]
    rates: list[list[Fraction]] = [[] for _ in network.agents]
    proof_radii: list[list[Fraction]] = [[] for _ in network.agents]
    proofs: list[list[Any]] = [[] for _ in network.agents]
    for k in range(s):
        current = [r[-1] for r in radii]
        m, pr, pf = step(current, h, k)
        for i, mi in enumerate(m):
            rates[i].append(mi)
            radii[i].append(current[i] + (mi + v[i]) * h)
            proof_radii[i].append(pr[i])
            proofs[i].append(pf[i])
    return radii, rates, proof_radii, proofs


def _attempt(
    network: Network, bound: RadiusBound, s: int, known: list[list[Fraction]] | None
) -> tuple[list[list[Fraction]], list[list[Fraction]]]:
    """Radii and rates of the choice's attempt with ``s`` steps (cheap bound, first round
    that holds), seeded by ``known``, the rates of the attempt with s / 2 steps."""
    v = [a.v_max for a in network.agents]

    def cheap(
        r: list[Fraction], h: Fraction, k: int
    ) -> tuple[list[Fraction], list[Fraction], list[Any]]:
        # Step k of s lies inside step k // 2 of s / 2, whose rates were proven over
        # larger sets: they are the guess.
        guess = None if known is None else [row[k // 2] for row in known]
        return _step(r, v, h, bound, network, guess=guess, quick=True)

    return _grow(network, s, cheap)[:2]


def _chain_guesses(
    network: Network, bound: RadiusBound, s: int
) -> tuple[tuple[Fraction, ...], ...]:
    """The guesses the choice gives the construction when it chooses ``s`` steps: the rates
    of its attempts 1, 2, 4, ..., s (each seeded by the one before where that one found an
    enclosure; from the largest odd divisor of s when s is not a power of 2).

    Raises
    ------
    NotCertifiableError
        When the attempt with ``s`` steps finds no enclosure.
    """
    counts = [s]
    while counts[-1] % 2 == 0:
        counts.append(counts[-1] // 2)
    known: list[list[Fraction]] | None = None
    for t in reversed(counts[1:]):
        try:
            known = _attempt(network, bound, t, known)[1]
        except NotCertifiableError:
            known = None  # as in the choice, the next attempt starts unseeded
    found = _attempt(network, bound, s, known)[1]
    return tuple(tuple(row[k] for row in found) for k in range(s))


def choose_steps(
    network: Network,
    bound: RadiusBound,
    announce: Callable[[int], None] | None = None,
    budget: float = STEP_BUDGET,
    most: int = MAX_STEPS,
) -> StepChoice:
    """The number of steps whose reach sets are as small as doubling still makes them.

    Tries 1, 2, 4, ... ``most`` steps (:func:`certify.bounds.steps.choose_count`) with the
    cheap bound ``bound`` alone (no tight round, no confirmation: only the radii are
    compared), each count's guesses the rates of the best count before it. Where f is
    undefined or unbounded on the initial balls the search stops at once (no number of
    steps helps).

    Raises
    ------
    NotCertifiableError
        When no count up to ``most`` (or within the budget) gives an enclosure.
    """
    # Where f is undefined or unbounded on the initial balls themselves, no number of steps
    # helps: say so at once.
    initial = [EPSILON + a.x0_radius for a in network.agents]
    values, faults, _ = bound(initial)
    _require_finite(values, faults, network, initial)

    def attempt(
        s: int, known: list[list[Fraction]] | None
    ) -> tuple[list[Fraction], list[list[Fraction]]]:
        radii, rates = _attempt(network, bound, s, known)
        return [r[-1] for r in radii], rates

    start = [float(x) for x in values]
    radii0 = [float(r) for r in initial]

    def predict(s: int, final: list[Fraction], rates: list[list[Fraction]]) -> float:
        return growth_gain(network, start, radii0, s, final, rates)

    return choose_count(network, attempt, announce, budget, most, predict=predict)


def construct_reach_sets(
    network: Network,
    bound: RadiusBound,
    steps: int | None = None,
    refine: RadiusBound | None = None,
    close: float = 0.0,
    confirm: RadiusConfirm | None = None,
    estimate: RadiusBound | None = None,
    announce: Callable[[int], None] | None = None,
    polish: RadiusBound | None = None,
    settle: float = 0.0,
    until: float | None = None,
    hint: int | None = None,
    settled: Settled | None = None,
    warm: tuple[tuple[Fraction, ...], ...] | None = None,
) -> ReachSets:
    """Growth-ball reach sets with verified post-fixed points over ``steps`` steps of [0, T].

    Parameters
    ----------
    network
        The network.
    bound
        Rigorous per-agent upper bounds of |f_i| over balls of given radii around X_0.
    refine
        A tighter (costlier) such bound, used to lower each verified post-fixed point.
    close
        Refine a second time only when the first refinement lowers some rate by more than
        this fraction.
    confirm
        Confirms (and may raise) the rates of the covers that are stated.
    estimate
        A bound between ``bound`` and ``refine`` in cost and tightness, used to place the
        balls of the tight round; its covers are never stated.
    steps
        Number of steps; ``None`` chooses it with :func:`choose_steps` (the reason is kept
        in :attr:`ReachSets.choice`).
    announce
        Called with the step count of each attempt of the choice.
    polish, settle
        A tight bound whose rounds bring the last step's proof balls onto the final sets
        (see :func:`_step`), and the relative fall of the rates below which they stop.
    settled
        Stops the polish rounds as soon as the last step's bounds are within tol against
        its own sets (see :class:`Settled`); the fall measured for ``settle`` is then only
        that of the rates whose search reached its tolerance.
    until
        A deadline (``time.time()``): the choice of steps tries no finer count after it.
    hint
        With ``steps`` None, a count to try first without the choice (a warm start from an
        earlier horizon): its guesses come from the choice's own attempts up to it (1, 2,
        4, ..., ``hint`` steps, each seeded by the one before), so the sets are the ones
        the choice would build if it chose that count, without the attempts beyond it; the
        choice runs only if it gives no enclosure.
    warm
        With ``hint``, guesses for its steps (``warm[k][i]``: agent i on step k) from an
        earlier horizon's rates, tried before the choice's attempts: each step's search
        starts from them, and a guess that is not a post-fixed point is searched as usual.
    Raises
    ------
    NotCertifiableError
        When no enclosure exists, naming the agent and what to change.
    """
    v = [a.v_max for a in network.agents]

    def build(
        s: int, guesses: tuple[tuple[Fraction, ...], ...]
    ) -> tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[Any]]:
        def tight(
            r: list[Fraction], h: Fraction, k: int
        ) -> tuple[list[Fraction], list[Fraction], list[Any]]:
            guess = list(guesses[k]) if guesses else None
            last = polish if k == s - 1 else None
            return _step(
                r,
                v,
                h,
                bound,
                network,
                refine,
                close,
                confirm,
                estimate,
                guess,
                last,
                settle,
                settled=settled,
            )

        radii, rates, proof_radii, proofs = _grow(network, s, tight)
        return radii, rates, proof_radii, proofs

    built = None
    guesses: tuple[tuple[Fraction, ...], ...] = ()
    if steps is None and hint is not None:
        # A warm start: the count an earlier horizon chose, without the choice's attempts
        # beyond it; if it no longer gives an enclosure, the choice runs as usual.
        s, reason = hint, f"{plural(hint)} (the previous horizon's choice, kept)"
        for kept in (warm, None):
            if kept is not None and len(kept) != hint:
                continue
            try:
                guesses = kept if kept is not None else _chain_guesses(network, bound, hint)
                built = build(hint, guesses)
                break
            except NotCertifiableError as exc:
                if incurable(exc):
                    raise
    if built is None:
        guesses = ()
        if steps is None:
            budget = STEP_BUDGET if until is None else min(STEP_BUDGET, until - time.time())
            choice = choose_steps(network, bound, announce, budget)
            s, reason, guesses = choice.steps, choice.reason, choice.guesses
        else:
            s, reason = steps, f"{plural(steps)} (given)"
        try:
            built = build(s, guesses)
        except NotCertifiableError as exc:
            if steps is None or incurable(exc):
                raise
            raise NotCertifiableError(
                f"{str(exc).rstrip('.')} with {plural(s)}: the coupling grows faster than the "
                "reach sets can contain; try more --steps (or leave it out to let the tool "
                "choose), shorten the horizon T, lower v_max or weaken the coupling."
            ) from None
    radii, rates, proof_radii, proofs = built
    return ReachSets(
        centers=tuple(a.x0 for a in network.agents),
        radii=tuple(tuple(r) for r in radii),
        rates=tuple(tuple(r) for r in rates),
        v_max=tuple(v),
        T=network.T,
        proof_radii=tuple(tuple(r) for r in proof_radii),
        proofs=tuple(tuple(p) for p in proofs),
        epsilon=EPSILON,
        choice=reason,
        guesses=guesses,
    )
