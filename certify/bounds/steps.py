"""How many steps the reach sets take: doubling while the balls still shrink (docs/theory.md).

The growth balls follow the ODE r' = M(r) + v_max with a step-wise constant rate, the
largest over each step, so coarse steps overshoot; finer steps converge to the ODE's
solution, roughly halving the excess with each doubling. :func:`choose_count` tries
S = 1, 2, 4, ... and compares the final radii of each count with the last one's; how a
count's radii are found (a cheap search, or a closed form) is the caller's ``attempt``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

from certify.errors import NotCertifiableError
from dynamics import Network

__all__ = [
    "MAX_STEPS",
    "STEP_BUDGET",
    "STEP_GAIN",
    "STEP_ORDERS",
    "STEP_ORDERS_NEGLIGIBLE",
    "StepChoice",
    "choose_count",
    "incurable",
    "plural",
]

#: A doubling of the steps is taken while it shrinks some agent's reach radius by more
#: than this factor: finer steps track the growth ODE r' = M(r) + v_max more closely, and the
#: radii converge as the steps double; beyond this the gain no longer pays for the cost.
STEP_GAIN = 1.05

#: A doubling whose smaller balls hold fewer than 10^STEP_ORDERS_NEGLIGIBLE times fewer
#: cells is not taken; one that gains less than 10^STEP_ORDERS is the last one taken.
STEP_ORDERS_NEGLIGIBLE = 0.1
STEP_ORDERS = 1.0

#: The most steps the automatic choice tries.
MAX_STEPS = 64

#: Wall-clock seconds the automatic choice may spend trying step counts (the chosen count is
#: then built with the tight bound, which is not counted here).
STEP_BUDGET = 60.0

#: predict(s, final radii, rates of s steps) -> the largest factor by which 2 s steps are
#: predicted to shrink a final radius.
Predict = Callable[[int, list[Fraction], list[list[Fraction]]], float]

#: attempt(s, known) -> (the final radii with s steps, per agent the rates of its steps),
#: ``known`` being the rates of the best count so far (None before one worked); raises
#: NotCertifiableError when s steps give no enclosure.
Attempt = Callable[[int, list[list[Fraction]] | None], tuple[list[Fraction], list[list[Fraction]]]]


def growth_gain(
    network: Network,
    start: Sequence[float],
    initial: Sequence[float],
    s: int,
    final: Sequence[Fraction],
    rates: Sequence[Sequence[Fraction]],
) -> float:
    """The factor by which 2 s steps would shrink the largest final radius, by the growth
    model r' = a + b r + v_max of each agent (a predicted gain, never a bound).

    a is the rate over the initial balls of radii r0 = ``initial`` (``start``), b the slope of
    the last step's rate in its radius: m(r) = a + b (r - r0) through the radius the step
    ends with. Each step's rate is the model's at the step's end, so a step of length h grows
    r to (r + h (a - b r0 + v)) / (1 - h b); the model's final radii for s and 2 s steps are
    compared. A model whose step has h b >= 1 predicts nothing (inf: the doubling is tried).
    """
    T = float(network.T)
    gain = 1.0
    for a_i, r0, r_end, row, agent in zip(
        start, initial, final, rates, network.agents, strict=True
    ):
        v = float(agent.v_max)
        b = max((float(row[-1]) - a_i) / max(float(r_end) - r0, 1e-300), 0.0)
        ends = []
        for count in (s, 2 * s):
            step = T / count
            if not step * b < 1:
                return math.inf
            r = r0
            for _ in range(count):
                r = (r + step * (a_i - b * r0 + v)) / (1 - step * b)
            ends.append(r)
        gain = max(gain, ends[0] / ends[1] if ends[1] > 0 else 1.0)
    return gain


def _predicted_stop(state: _Doubling, gain: float) -> str | None:
    """The reason to stop at the best count when the model predicts the next doubling to
    gain less than half of STEP_GAIN (None to try it)."""
    if state.best is None or not gain < 1 + (STEP_GAIN - 1) / 2:
        return None
    s = state.best[0]
    return (
        f"{plural(s)}; {plural(2 * s)} would shrink the radii by about {gain:.3g}x "
        "(predicted by the growth r' = a + b r + v_max of each agent)"
    )


@dataclass(frozen=True)
class StepChoice:
    """The number of steps chosen for the reach sets, and why, in one line."""

    steps: int
    reason: str
    #: (steps, largest final radius) of every count tried that worked.
    tried: tuple[tuple[int, float], ...] = ()
    #: guesses[k][i]: the attempt's rate of agent i on step k of the chosen count, which
    #: starts the construction's search for that step.
    guesses: tuple[tuple[Fraction, ...], ...] = ()


def plural(s: int) -> str:
    """``"1 step"``, ``"4 steps"``."""
    return f"{s} step" if s == 1 else f"{s} steps"


def incurable(exc: NotCertifiableError) -> bool:
    """A failure more steps cannot cure: f undefined or unbounded on the sets."""
    return "unbounded" in str(exc) or "not defined" in str(exc)


@dataclass
class _Doubling:
    """The state of the choice: the best count so far and the gain of the last doubling."""

    network: Network
    #: Take every doubling that makes the states 10^STEP_ORDERS_NEGLIGIBLE times fewer (a
    #: closed form, whose counts cost microseconds), not only those that also shrink some
    #: radius by STEP_GAIN and are not predicted to be nearly the last.
    patient: bool = False
    best: tuple[int, list[Fraction]] | None = None
    rates: list[list[Fraction]] | None = None
    gain_before: float | None = None

    def compare(self, s: int, final: list[Fraction], found: list[list[Fraction]]) -> str | None:
        """Take count ``s`` (final radii ``final``) if it is worth it; the reason to stop
        doubling after it, or None to go on."""
        if self.best is None:
            self.best, self.rates = (s, final), found
            return None
        ratios = [float(p / f) for p, f in zip(self.best[1], final, strict=True) if f > 0]
        gain = max(ratios, default=1.0)
        # log10 of how many times fewer cells the smaller balls hold (at equal cells)
        orders = self.network.n * sum(math.log10(r) for r in ratios if r > 0)
        if self.patient:
            if orders < STEP_ORDERS_NEGLIGIBLE:
                return (
                    f"{plural(self.best[0])}; {plural(s)} would make the states only "
                    f"10^{orders:.2g} times fewer"
                )
            self.best, self.rates, self.gain_before = (s, final), found, gain
            return None
        if gain <= STEP_GAIN or orders < STEP_ORDERS_NEGLIGIBLE:
            reason = f"{plural(self.best[0])}; {plural(s)} shrink the radii by only {gain:.3g}x"
            if self.gain_before is not None:
                reason += f", {plural(self.best[0] // 2)} gave radii {self.gain_before:.3g}x larger"
            return reason
        self.best, self.rates = (s, final), found
        if gain < 1 + 2 * (STEP_GAIN - 1):
            # The excess over the limit roughly halves with each doubling, so the next one
            # would shrink the radii by less than STEP_GAIN.
            return (
                f"{plural(s)}; {plural(s // 2)} gave radii {gain:.3g}x larger; "
                "another doubling would gain about half that"
            )
        if orders < STEP_ORDERS:
            # The radii converge geometrically (each doubling gains about half the last), so
            # more doublings together gain less than this one did.
            return (
                f"{plural(s)}; {plural(s // 2)} gave radii {gain:.3g}x larger "
                f"(10^{orders:.2g} times the states); more steps would gain less"
            )
        self.gain_before = gain
        return None

    def cut(self, limit: str) -> str:
        """Why the best count stands when no more counts are tried (``limit``)."""
        assert self.best is not None  # noqa: S101 - only once a count worked
        reason = f"{plural(self.best[0])} ({limit})"
        if limit.endswith("budget"):
            reason = f"{plural(self.best[0])} ({limit} for the choice)"
        if self.gain_before is not None:
            reason += f"; {plural(self.best[0] // 2)} gave radii {self.gain_before:.3g}x larger"
        return reason


def choose_count(
    network: Network,
    attempt: Attempt,
    announce: Callable[[int], None] | None = None,
    budget: float = STEP_BUDGET,
    most: int = MAX_STEPS,
    patient: bool = False,
    predict: Predict | None = None,
) -> StepChoice:
    """The number of steps whose reach sets are as small as doubling still makes them.

    Tries 1, 2, 4, ... ``most`` steps and keeps doubling while some agent's final radius
    shrinks by more than :data:`STEP_GAIN`, within ``budget`` seconds once a count works
    (the search for a first one is not cut short). With ``patient``, every doubling that
    makes the states 10^STEP_ORDERS_NEGLIGIBLE times fewer is taken. A count that fails is
    followed by twice as many. ``announce(s)`` is called before each attempt. With
    ``predict``, a doubling that the growth model predicts to shrink no radius by even half
    of STEP_GAIN is not attempted (:func:`growth_gain`).

    Raises
    ------
    NotCertifiableError
        When no count up to ``most`` (or within the budget) gives an enclosure.
    """
    clock = time.perf_counter()
    state = _Doubling(network, patient)
    tried: list[tuple[int, float]] = []
    last: NotCertifiableError | None = None
    s = 1
    reason = ""
    while True:
        if announce is not None:
            announce(s)
        started = time.perf_counter()
        try:
            final, found = attempt(s, state.rates)
        except NotCertifiableError as exc:
            # A failure is a search for a fixed point that ran the rates up to where f is
            # not defined, or a coupling that outgrew the step: finer steps may cure it.
            if state.best is not None:
                reason = f"{plural(state.best[0])}; {plural(s)} found no enclosure"
                break
            last = exc
        else:
            tried.append((s, float(max(final))))
            stop = state.compare(s, final, found)
            if stop is None and predict is not None and 2 * s <= most:
                stop = _predicted_stop(state, predict(s, final, found))
            if stop is not None:
                reason = stop
                break
        spent = time.perf_counter() - clock
        over = state.best is not None and spent + 2 * (time.perf_counter() - started) > budget
        if 2 * s > most or over:
            # The time budget bounds the refinement of a count that works, never the search
            # for one (which tries up to ``most`` steps).
            if state.best is None:
                break
            reason = state.cut("the most tried" if 2 * s > most else f"the {budget:.3g} s budget")
            break
        s *= 2
    if state.best is None or state.rates is None:
        assert last is not None  # noqa: S101 - no success means some attempt failed
        if incurable(last):
            raise last
        raise NotCertifiableError(
            f"{str(last).rstrip('.')} even with {plural(s)}: the coupling grows faster than "
            "the reach sets can contain; shorten the horizon T, lower v_max or weaken the "
            "coupling (or pass --steps to try more steps)."
        )
    rates = state.rates
    guesses = tuple(tuple(row[k] for row in rates) for k in range(state.best[0]))
    return StepChoice(state.best[0], reason, tuple(tried), guesses)
