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
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from certify.bounds.domain_failure import is_domain_fault, undefined_message
from certify.errors import NotCertifiableError
from certify.kernel.sets import Ball
from certify.numbers import fraction_above
from dynamics import Network

__all__ = ["EPSILON", "ReachSets", "construct_reach_sets"]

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
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """A verified post-fixed point M of one step starting from ``radii``.

    ``bound`` (a cheap, looser bound) finds a post-fixed point M_c: the bound over the balls
    of radii ``ends(M_c)`` is at most M_c. ``refine`` (the tight bound) then bounds |f| over
    those same balls by B; where B <= M_c, B is a post-fixed point as well, because the sets
    built from B lie inside the balls B was proven over, and the agent states B with the
    refined cover; elsewhere it keeps M_c with the cover that proved it. Refining once more,
    over ``ends(B)``, brings the proof domain close to the final sets; that round is kept
    only if its confirmed rates B' satisfy B' <= B for every agent (its domain depends on
    all of them: the sets built from B' then lie inside the balls B' was proven over, so
    the first round's covers are not needed and are never confirmed). Every stated cover is
    confirmed with ``confirm`` (the checker's pass, which may raise a rate); a refined rate
    the confirmation raises above M_c falls back to M_c. With ``estimate`` (a cheaper bound
    than ``refine``), the first refinement is the estimate's, the second always runs, and
    when it is not kept the tight bound over ``ends(M_c)`` is stated instead. Returns
    (M, proof radii, proofs).
    """

    def ends(m: list[Fraction]) -> list[Fraction]:
        return [r + (mi + vi) * h for r, mi, vi in zip(radii, m, v, strict=True)]

    start, faults, _ = bound(list(radii))
    _require_finite(start, faults, network, list(radii))
    m = [fraction_above(float(x) * 1.1 + 1e-6) for x in start]
    verified: list[Fraction] | None = None
    verified_proofs: list[Any] = []
    worst: tuple[int, float] = (0, 0.0)
    tightenings = 0
    for _ in range(40):
        values, faults, found = bound(ends(m))
        _require_finite(values, faults, network, ends(m))
        ok = all(Fraction(float(b)) <= mi for b, mi in zip(values, m, strict=True))
        if ok:
            # A verified post-fixed point; lower it a couple of times while that is cheap
            # (the tight bound refines it afterwards, so the loose one need not converge).
            verified, verified_proofs = m, list(found)
            tighter = [fraction_above(float(b) * (1 + 1e-6)) for b in values]
            tightenings += 1
            if tightenings > 2 or all(
                t >= mi * Fraction(99, 100) for t, mi in zip(tighter, m, strict=True)
            ):
                break
            m = tighter
            continue
        if verified is not None:
            break
        growth = [float(b) / float(mi) for b, mi in zip(values, m, strict=True)]
        i = int(np.argmax(growth))
        worst = (i, growth[i])
        # Raise the rates of the agents whose bound exceeded their rate (their neighbours
        # follow on the next round if their sets grew too much).
        m = [
            fraction_above(max(float(mi), float(b)) * 1.2) if Fraction(float(b)) > mi else mi
            for b, mi in zip(values, m, strict=True)
        ]
        if max(float(x) for x in m) > 1e12:
            break
    if verified is None:
        name = network.agents[worst[0]].name
        raise NotCertifiableError(
            f"Agent {name!r}: no reach-set enclosure exists on a step of length {float(h):g}."
        )
    rates, proof_radii, proofs = list(verified), ends(verified), list(verified_proofs)
    coarse = list(range(len(rates)))
    if refine is None:
        return _confirm_coarse(network, coarse, rates, proofs, verified, confirm, proof_radii)
    stated = confirm or _as_found

    def tight_round(base: list[Fraction]) -> tuple[list[Fraction], list[Any]] | None:
        """The refined rates over ends(base), confirmed, if every one is at most its base."""
        radii_now = ends(base)
        values, _, found = refine(radii_now)
        again = [Fraction(float(b)) if math.isfinite(float(b)) else None for b in values]
        if not all(b is not None and b <= r for b, r in zip(again, base, strict=True)):
            return None
        claimed = [b for b in again if b is not None]
        confirmed = stated(list(range(len(base))), list(found), claimed)
        if not all(
            math.isfinite(c) and Fraction(c) <= r for (c, _), r in zip(confirmed, base, strict=True)
        ):
            return None
        return [Fraction(c) for c, _ in confirmed], [p for _, p in confirmed]

    def refine_below_coarse(search: RadiusBound) -> list[int]:
        """Take ``search``'s rate over ends(M_c) wherever it is at most M_c; those agents."""
        values, _, found = search(proof_radii)
        taken = []
        for i, (b, mi) in enumerate(zip(values, verified, strict=True)):
            if math.isfinite(float(b)) and Fraction(float(b)) <= mi:
                rates[i], proofs[i] = Fraction(float(b)), found[i]
                taken.append(i)
        return taken

    # The covers are confirmed only once it is known which round is stated: the round over
    # ends(B), when kept, proves its rates over its own balls by itself.
    refined = refine_below_coarse(estimate or refine)
    shrink = min(
        (float(r / mi) for r, mi in zip(rates, verified, strict=True) if mi > 0), default=1.0
    )
    if len(refined) == len(rates) and (estimate is not None or shrink < 1 - close):
        # Over the smaller balls (M's lower end is re-attained inside the final sets, so a
        # loose domain would widen its gap); kept only if it holds everywhere.
        kept = tight_round(rates)
        if kept is not None:
            return kept[0], ends(rates), kept[1]
    if estimate is not None:
        # The estimate's covers are too loose to state: refine over ends(M_c) instead.
        rates[:], proofs[:] = verified, verified_proofs
        refined = refine_below_coarse(refine)
    if refined:
        confirmed = stated(refined, [proofs[i] for i in refined], [rates[i] for i in refined])
        for i, (rate, proof) in zip(refined, confirmed, strict=True):
            if math.isfinite(rate) and Fraction(rate) <= verified[i]:
                rates[i], proofs[i] = Fraction(rate), proof
                coarse.remove(i)
            else:  # the refined cover does not confirm: state the coarse one
                rates[i], proofs[i] = verified[i], verified_proofs[i]
    return _confirm_coarse(network, coarse, rates, proofs, verified, confirm, proof_radii)


def _confirm_coarse(
    network: Network,
    coarse: list[int],
    rates: list[Fraction],
    proofs: list[Any],
    verified: list[Fraction],
    confirm: RadiusConfirm | None,
    proof_radii: list[Fraction],
) -> tuple[list[Fraction], list[Fraction], list[Any]]:
    """State the coarse post-fixed point M_c for the agents in ``coarse``, confirmed."""
    if coarse and confirm is not None:
        confirmed = confirm(coarse, [proofs[i] for i in coarse], [rates[i] for i in coarse])
        for i, (rate, proof) in zip(coarse, confirmed, strict=True):
            if not (math.isfinite(rate) and Fraction(rate) <= verified[i]):
                raise NotCertifiableError(
                    f"Agent {network.agents[i].name!r}: the independent checker does not confirm "
                    f"the speed bound {float(verified[i]):.6g} of a reach-set step; raise "
                    "--max-boxes so the bound is proven on smaller boxes."
                )
            rates[i], proofs[i] = max(rates[i], Fraction(rate)), proof
    return rates, proof_radii, proofs


def construct_reach_sets(
    network: Network,
    bound: RadiusBound,
    steps: int | None = None,
    refine: RadiusBound | None = None,
    close: float = 0.0,
    confirm: RadiusConfirm | None = None,
    estimate: RadiusBound | None = None,
) -> ReachSets:
    """Growth-ball reach sets with verified post-fixed points, subdividing [0, T] as needed.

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
        Number of steps; ``None`` tries 1, 2, 4, ... 64 and keeps the first that works.

    Raises
    ------
    NotCertifiableError
        When no enclosure exists, naming the agent and what to change.
    """
    v = [a.v_max for a in network.agents]
    tries = [steps] if steps else [1, 2, 4, 8, 16, 32, 64]
    last: NotCertifiableError | None = None
    for s in tries:
        h = network.T / s
        radii = [[EPSILON + a.x0_radius] for a in network.agents]
        rates: list[list[Fraction]] = [[] for _ in network.agents]
        proof_radii: list[list[Fraction]] = [[] for _ in network.agents]
        proofs: list[list[Any]] = [[] for _ in network.agents]
        try:
            for _ in range(s):
                current = [r[-1] for r in radii]
                m, pr, pf = _step(current, v, h, bound, network, refine, close, confirm, estimate)
                for i, mi in enumerate(m):
                    rates[i].append(mi)
                    radii[i].append(current[i] + (mi + v[i]) * h)
                    proof_radii[i].append(pr[i])
                    proofs[i].append(pf[i])
        except NotCertifiableError as exc:
            last = exc
            continue
        return ReachSets(
            centers=tuple(a.x0 for a in network.agents),
            radii=tuple(tuple(r) for r in radii),
            rates=tuple(tuple(r) for r in rates),
            v_max=tuple(v),
            T=network.T,
            proof_radii=tuple(tuple(r) for r in proof_radii),
            proofs=tuple(tuple(p) for p in proofs),
            epsilon=EPSILON,
        )
    if last is None:  # pragma: no cover - tries is never empty
        raise NotCertifiableError("No reach-set enclosure was attempted.")
    if "unbounded" in str(last) or "not defined" in str(last):
        raise last
    raise NotCertifiableError(
        f"{str(last).rstrip('.')} even with {tries[-1]} steps: the coupling grows faster than "
        "the reach sets can contain; shorten the horizon T, lower v_max or weaken the coupling."
    )
