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

import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from certify.bounds.reach_step import (
    POLISH_ROUNDS,
    RadiusBound,
    RadiusConfirm,
    Settled,
    SubsetBound,
    require_finite,
    step,
)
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
from dynamics import Network

__all__ = [
    "EPSILON",
    "POLISH_ROUNDS",
    "RadiusBound",
    "RadiusConfirm",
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
        return step(r, v, h, bound, network, guess=guess, quick=True)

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
    require_finite(values, faults, network, initial)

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


#: build(s, guesses) -> radii, rates, proof radii and proofs of s steps.
_Build = Callable[
    [int, tuple[tuple[Fraction, ...], ...]],
    tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[Any]],
]
_Built = tuple[
    tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[Any]],
    str,
    tuple[tuple[Fraction, ...], ...],
]


def _builder(
    network: Network,
    bound: RadiusBound,
    refine: RadiusBound | None,
    close: float,
    confirm: RadiusConfirm | None,
    estimate: RadiusBound | None,
    polish: RadiusBound | None,
    settle: float,
    settled: Settled | None,
) -> _Build:
    """build(s, guesses): the s steps of [0, T], each from its guess, the last polished."""
    v = [a.v_max for a in network.agents]

    def build(
        s: int, guesses: tuple[tuple[Fraction, ...], ...]
    ) -> tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[Any]]:
        def tight(
            r: list[Fraction], h: Fraction, k: int
        ) -> tuple[list[Fraction], list[Fraction], list[Any]]:
            guess = list(guesses[k]) if guesses else None
            last = polish if k == s - 1 else None
            return step(
                r, v, h, bound, network, refine, close, confirm, estimate, guess, last, settle,
                settled=settled,
            )  # fmt: skip

        radii, rates, proof_radii, proofs = _grow(network, s, tight)
        return radii, rates, proof_radii, proofs

    return build


def _warm_start(
    network: Network,
    bound: RadiusBound,
    hint: int,
    warm: tuple[tuple[Fraction, ...], ...] | None,
    build: _Build,
) -> _Built | None:
    """A warm start: the count an earlier horizon chose, without the choice's attempts
    beyond it (guessed from ``warm``, else from the choice's attempts up to it); None if it
    no longer gives an enclosure (the choice then runs as usual)."""
    reason = f"{plural(hint)} (the previous horizon's choice, kept)"
    for kept in (warm, None):
        if kept is not None and len(kept) != hint:
            continue
        try:
            guesses = kept if kept is not None else _chain_guesses(network, bound, hint)
            return build(hint, guesses), reason, guesses
        except NotCertifiableError as exc:
            if incurable(exc):
                raise
    return None


def _chosen(
    network: Network,
    bound: RadiusBound,
    steps: int | None,
    until: float | None,
    announce: Callable[[int], None] | None,
    build: _Build,
) -> _Built:
    """The sets with the count given, or chosen by :func:`choose_steps`."""
    guesses: tuple[tuple[Fraction, ...], ...] = ()
    if steps is None:
        budget = STEP_BUDGET if until is None else min(STEP_BUDGET, until - time.time())
        choice = choose_steps(network, bound, announce, budget)
        s, reason, guesses = choice.steps, choice.reason, choice.guesses
    else:
        s, reason = steps, f"{plural(steps)} (given)"
    try:
        return build(s, guesses), reason, guesses
    except NotCertifiableError as exc:
        if steps is None or incurable(exc):
            raise
        raise NotCertifiableError(
            f"{str(exc).rstrip('.')} with {plural(s)}: the coupling grows faster than the "
            "reach sets can contain; try more --steps (or leave it out to let the tool "
            "choose), shorten the horizon T, lower v_max or weaken the coupling."
        ) from None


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
    refine, close, confirm, estimate
        The tight bound, the fall of a rate that asks for another tight round, the
        confirmation of every stated cover, and a stand-in for the tight bound's first round
        (:class:`certify.bounds.reach_step.StepProblem`).
    steps
        Number of steps; ``None`` chooses it with :func:`choose_steps` (the reason is kept
        in :attr:`ReachSets.choice`).
    announce
        Called with the step count of each attempt of the choice.
    polish, settle
        A tight bound whose rounds bring the last step's proof balls onto the final sets
        (see :func:`certify.bounds.reach_step.step`), and the relative fall of the rates
        below which they stop.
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
    build = _builder(network, bound, refine, close, confirm, estimate, polish, settle, settled)
    got = None
    if steps is None and hint is not None:
        got = _warm_start(network, bound, hint, warm, build)
    if got is None:
        got = _chosen(network, bound, steps, until, announce, build)
    built, reason, guesses = got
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
