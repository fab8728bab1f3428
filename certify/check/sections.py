"""The checks of a certificate, section by section, from its embedded spec and numbers.

1. the SHA-256 of the embedded normalised spec; agents, x0, x0_radius, v_max, neighbours
   against it; the parameter box P of the uncertain parameters against it; T, tau;
   dt = T / ell exactly and dt < tau;
2. the reach sets: radii r_{k+1} = r_k + (rate_k + v_max) h exactly from
   r_0 = eps + x0_radius with eps > 0 (the open ball of radius r_0 contains the closed ball
   of initial states), each
   step's rate (a norm bound: >= 0) proven over balls containing the step's sets by its
   recorded cover (sup |f_i| <= rate); R_i([0,T]) and the inflated set as stated
   (constant:ci);
3. each bound's ends >= 0 (norms) and its upper end over every box of its recorded cover
   (pruned boxes must miss the set; with uncertain parameters every cover spans P too), and
   its lower end at its witness point (whose parameters must lie in P);
4. (deltat:interval), (dmax:interval) B1 and B2 exactly, with the stated slacks no larger
   than the true ones, and with the recorded safety margin m in [0, 1) (missing: 0):
   dt <= (1 - m) dt_max(i), d_max(i) <= (1 - m) B1(i) and <= (1 - m) B2(i);
   d_max(i) > 0; one mu(j, i) > 0 per edge and none elsewhere; (diameters:restrictions) on
   every edge, and hence every cycle product >= 1 (the potentials p_i = d_max(i));
   r_i = lambda v_max dt.

The certificate's structure (the published schema) is validated before any of this
(:mod:`certify.check.structure`); ``docs/theory.md`` lists every field and its check.

Covers are collected from sections 2 and 3 and proven in one batched pass
(:func:`certify.check.covers.prove_covers`); identical covers (the last reach step's and
M's) are proven once, for the smaller claim.
"""

from __future__ import annotations

import hashlib
import json
import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import flint

from certify.check.covers import CoverOutcome, CoverTask, prove_covers
from certify.check.quantities import AgentPrograms
from certify.check.reading import ball, exact
from certify.check.report import CheckReport
from certify.check.witness import attained_phi
from dynamics import Agent, Network, SpecError, network_from_mapping

__all__ = ["CoverProver", "check_sections", "spec_hash"]


def spec_hash(spec: object) -> str:
    """SHA-256 of the canonical JSON text of the embedded spec (sorted keys, no spaces)."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _show(x: flint.arb) -> str:
    return f"{float(x.mid()):.17g}"


def _close(stated: object, true: flint.arb) -> bool:
    """An informative binary64 value within 8 ulps of the true one."""
    if isinstance(stated, bool) or not isinstance(stated, int | float):
        return False
    value = ball(Fraction(stated))
    tolerance = ball(Fraction(8 * math.ulp(max(float(true.mid()), 1e-300))))
    return bool(abs(value - true) <= tolerance)


def _fq(q: Fraction) -> flint.fmpq:
    """An exact rational as python-flint's (the conditions' arithmetic, several times faster
    than :class:`~fractions.Fraction`'s on the long binary64 denominators they meet)."""
    return flint.fmpq(q.numerator, q.denominator)


@dataclass(frozen=True)
class _Terms:
    """The exact quantities of one agent's conditions (M_bold^2 and mu_bold^2 squared)."""

    l1: flint.fmpq
    l2: flint.fmpq
    lm: flint.fmpq
    v: flint.fmpq
    dt: flint.fmpq
    mb2: flint.fmpq
    mub2: flint.fmpq

    def below_limit(self, cname: str, value: object) -> bool:
        """``value`` <= the limit of condition ``cname`` (dt's upper limit or d_max's), exactly."""
        if value is None:
            return True
        b = _fq(Fraction(value))  # type: ignore[call-overload]
        l1, l2, lm, v, dt = self.l1, self.l2, self.lm, self.v, self.dt
        zero = flint.fmpq(0)
        if cname == "dt_interval":
            return _sqrt_sum_is(
                operator.le, b * l1, self.mb2, zero, zero, (1 - lm) * v - b * l2 * lm * v
            )
        if cname == "d_max_B1":
            c = 2 * (1 - lm) * v * dt - b * (1 + l2 * dt)
            return _sqrt_sum_is(operator.le, b * l1 * dt, self.mub2, zero, zero, c)
        c = 2 * (1 - lm) * v * dt - 2 * l2 * lm * v * dt * dt - b
        return _sqrt_sum_is(operator.le, b * l1 * dt, self.mub2, 2 * l1 * dt * dt, self.mb2, c)


def _real(value: object) -> bool:
    """A finite JSON number (not a boolean)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _sqrt_sum_is(
    rel: Callable[[Any, Any], bool],
    x: flint.fmpq,
    A: flint.fmpq,
    y: flint.fmpq,
    B: flint.fmpq,
    C: flint.fmpq,
) -> bool:
    """x sqrt(A) + y sqrt(B) ``rel`` C exactly (rel is < or <=), for x, y, A, B >= 0.

    Both sides are squared after the sign checks: the left side is at most C iff C >= 0 and
    xA + yB + 2 sqrt(xA yB) <= C^2, i.e. the rest C^2 - xA - yB is >= 0 and 4 xA yB <= rest^2
    (strictly throughout for <).
    """
    zero = flint.fmpq(0)
    if not rel(zero, C):
        return False
    xa, yb = x * x * A, y * y * B
    remaining = C * C - xa - yb
    return bool(rel(zero, remaining) and rel(4 * xa * yb, remaining * remaining))


@dataclass(frozen=True)
class _Claim:
    """A stated upper bound to be proven by a cover, and where to report it."""

    agent: str
    label: str
    claim: Fraction


#: prove(network, tasks) -> one outcome per task, in order: where the covers are proven.
CoverProver = Callable[[Network, Sequence[CoverTask]], list[CoverOutcome]]


class _Covers:
    """Cover tasks collected from the sections, proven together, deduplicated."""

    def __init__(self, programs: AgentPrograms, prover: CoverProver | None = None) -> None:
        self.programs = programs
        self.prover = prover
        self.tasks: dict[tuple[int, str, tuple[Fraction, ...], str], Fraction] = {}
        self.claims: dict[tuple[int, str, tuple[Fraction, ...], str], list[_Claim]] = {}

    def add(
        self, index: int, kind: str, radii: tuple[Fraction, ...], tree: str, claim: _Claim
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


def check_sections(cert: dict[str, Any], prover: CoverProver | None = None) -> CheckReport:
    """Every check of ``cert``; the report lists each failure.

    The covers are proven by ``prover`` when given (the same proofs, run elsewhere), else
    here.
    """
    report = CheckReport()
    if spec_hash(cert["spec"]) != cert["spec_sha256"]:
        report.fail("", "spec_sha256", "the embedded spec does not match its hash.")
    try:
        network = network_from_mapping(cert["spec"], "the embedded spec")
    except SpecError as exc:
        report.fail("", "spec", f"the embedded spec is invalid: {exc}")
        return report
    T, tau = exact(cert["T"], "T"), exact(cert["tau"], "tau")
    dt, ell = exact(cert["dt"], "dt"), cert["ell"]
    if T != network.T or tau != network.tau:
        report.fail("", "horizon", f"T = {cert['T']}, tau = {cert['tau']} differ from the spec.")
    if not isinstance(ell, int) or ell < 1 or dt * ell != network.T:
        report.fail("", "T = ell dt", f"ell = {ell!r}, dt = {cert['dt']}: T = ell dt fails.")
    if not 0 < dt < network.tau:
        report.fail("", "dt < tau", f"dt = {float(dt):g}, tau = {float(network.tau):g}.")
    agents = cert["agents"]
    if not isinstance(agents, list) or [a.get("name") for a in agents] != list(network.names):
        report.fail("", "agents", "the agents differ from the spec's (names or order).")
        return report
    index = {name: k for k, name in enumerate(network.names)}
    _check_ranges(report, cert, network)
    margin = _margin(report, cert)
    _check_agents_fields(report, network, agents)
    if report.failures:
        return report
    d = [exact(a["d_max"], f"agents[{k}].d_max") for k, a in enumerate(agents)]
    M = [exact(a["M"]["upper"], f"agents[{k}].M.upper") for k, a in enumerate(agents)]
    L1 = [exact(a["L1"]["upper"], f"agents[{k}].L1.upper") for k, a in enumerate(agents)]
    L2 = [exact(a["L2"]["upper"], f"agents[{k}].L2.upper") for k, a in enumerate(agents)]
    lam = [exact(a["lambda"], f"agents[{k}].lambda") for k, a in enumerate(agents)]
    covers = _Covers(AgentPrograms(network), prover)
    radii_R, radii_inf = _check_reach(report, covers, cert, network, agents, M)
    mu = _check_edges(report, cert, network, d, index)
    _check_conditions(report, network, agents, d, M, L1, L2, lam, mu, dt, margin)
    tol = exact(cert["bounds_settings"]["tol"], "bounds_settings.tol")
    _check_bounds(report, covers, network, agents, radii_R, radii_inf, tol)
    covers.prove(report, network)
    _check_summary(report, cert, network, d, radii_R)
    if cert.get("verdict") != "certified":
        listed = len(cert.get("failed", []))
        report.fail(
            "",
            "verdict",
            f"the certificate's own verdict is {cert.get('verdict')!r} ({listed} failed "
            "condition(s) listed in it): it certifies nothing.",
        )
    return report


#: The fields a certificate may call informative (none of them states a property of f).
ALLOWED_INFORMATIVE = frozenset(
    {
        "created",
        "tool",
        "command",
        "objective",
        "boxes",
        "bounds_settings",
        "cycle_certificate",
        "design_search",
        "default_design",
        "nominal_design",
    }
)


def _margin(report: CheckReport, cert: dict[str, Any]) -> Fraction:
    """The recorded safety margin m (0 when the certificate has none); it must be in [0, 1).

    A margin outside [0, 1) is a failure, and the conditions are then checked without one.
    """
    if "margin" not in cert:
        return Fraction(0)
    m = exact(cert["margin"], "margin")
    if not 0 <= m < 1:
        report.fail(
            "",
            "margin",
            f"the safety margin {cert['margin']!r} is not in [0, 1): every condition must hold "
            "with relative slack m, 0 <= m < 1.",
        )
        return Fraction(0)
    return m


def _log10_states(n: int, radii: list[Fraction], d: list[Fraction]) -> flint.arb:
    """log10 of the product of per-agent cell counts, vol(R_i) / (d_i / sqrt(n))^n each."""
    half = flint.arb(n) / 2
    unit = flint.arb.pi() ** half / (half + 1).gamma()  # the volume of the unit ball
    total = flint.arb(0)
    for r, di in zip(radii, d, strict=True):
        cells = unit * (ball(r) * flint.arb(n).sqrt() / ball(di)) ** n
        total += cells.log().max(flint.arb(0)) / flint.arb(10).log()
    return total


def _check_summary(
    report: CheckReport,
    cert: dict[str, Any],
    network: Network,
    d: list[Fraction],
    radii_R: list[Fraction],
) -> None:
    """The run-level claims: no failed condition, the state count, the informative list."""
    if cert.get("verdict") == "certified" and cert.get("failed") != []:
        report.fail(
            "", "failed", f"a certified certificate lists failures: {cert.get('failed')!r}."
        )
    informative = cert.get("informative", [])
    if not isinstance(informative, list) or not set(informative) <= ALLOWED_INFORMATIVE:
        report.fail("", "informative", f"{informative!r} calls a checked field informative.")
    if len(radii_R) == len(d):
        true = _log10_states(network.n, radii_R, d)
        stated = cert.get("product_log10_states")
        if (
            not isinstance(stated, int | float)
            or isinstance(stated, bool)
            or not math.isfinite(stated)
            or not bool(abs(ball(Fraction(stated)) - true) <= 1e-9 * (1 + abs(true)))
        ):
            report.fail("", "product_log10_states", f"the stated {stated!r} is not {_show(true)}.")


def _check_agents_fields(
    report: CheckReport, network: Network, agents: list[dict[str, Any]]
) -> None:
    for a, spec_agent in zip(agents, network.agents, strict=True):
        name = spec_agent.name
        x0 = tuple(exact(v, f"{name}.x0") for v in a.get("x0", []))
        if x0 != spec_agent.x0:
            report.fail(name, "x0", f"{a.get('x0')} differs from the spec's X_0.")
        x0_radius = exact(a.get("x0_radius", 0), f"{name}.x0_radius")
        if x0_radius != spec_agent.x0_radius:
            report.fail(
                name,
                "x0_radius",
                f"the agent's radius of initial states {a.get('x0_radius', 0)} differs from the "
                f"spec's {spec_agent.x0_radius}.",
            )
        if exact(a.get("v_max"), f"{name}.v_max") != spec_agent.v_max:
            report.fail(name, "v_max", f"{a.get('v_max')} differs from the spec.")
        if list(a.get("neighbors", [])) != list(spec_agent.neighbors):
            report.fail(name, "neighbors", f"{a.get('neighbors')} differ from the spec.")


def _check_reach(
    report: CheckReport,
    covers: _Covers,
    cert: dict[str, Any],
    network: Network,
    agents: list[dict[str, Any]],
    M: list[Fraction],
) -> tuple[list[Fraction], list[Fraction]]:
    """The growth balls and their step rates (reach sets property 3 and (constant:ci))."""
    construction = cert.get("reach_construction", {})
    steps = int(construction.get("steps", 0))
    eps = exact(construction.get("epsilon"), "epsilon")
    h = network.T / steps if steps > 0 else Fraction(0)
    zero = [Fraction(0)] * len(agents)
    if steps < 1 or eps <= 0:
        report.fail("", "reach sets", "the growth-ball construction needs steps >= 1, eps > 0.")
        return zero, zero
    replayed = _replay_growth(report, network, agents, steps, eps, h, M)
    if replayed is None:
        return zero, zero
    radius_at, rates, proof, trees = replayed
    _claim_step_rates(report, covers, network, steps, rates, proof, trees)
    return _check_reach_radii(report, network, agents, radius_at, rates, M, h, steps)


#: Per agent and step: the growth balls' radii, the rates, the proof radii and the covers.
_Growth = tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[list[Any]]]


def _replay_growth(
    report: CheckReport, network: Network, agents: list[dict[str, Any]], steps: int,
    eps: Fraction, h: Fraction, M: list[Fraction],
) -> _Growth | None:  # fmt: skip
    """Every agent's growth balls replayed from its steps' rates: the radii, rates, proof
    radii and covers per step (None where the steps cannot be replayed)."""
    radius_at: list[list[Fraction]] = []
    rates: list[list[Fraction]] = []
    proof: list[list[Fraction]] = []
    trees: list[list[Any]] = []
    for k, (a, spec_agent) in enumerate(zip(agents, network.agents, strict=True)):
        rows = a.get("reach_steps", [])
        if len(rows) != steps:
            report.fail(
                spec_agent.name, "reach sets", f"{len(rows)} steps recorded, {steps} stated."
            )
            return None
        # The closed ball of initial states B(X_0; x0_radius) lies in the open growth ball.
        r = [eps + spec_agent.x0_radius]
        rr, pr, cv = [], [], []
        for s, row in enumerate(rows):
            if exact(row["radius_start"], "radius_start") != r[-1]:
                start = "eps + x0_radius" if s == 0 else "the end of the previous step"
                report.fail(
                    spec_agent.name,
                    "reach sets",
                    f"step {s} starts at r = {row['radius_start']}, not at {start} = {r[-1]}.",
                )
            rate = exact(row["rate"], "rate")
            if rate < 0:
                # A rate bounds |f_i|, a norm: a negative one would shrink the reach set.
                report.fail(
                    spec_agent.name,
                    f"reach step {s} rate",
                    f"the rate {float(rate):.17g} bounds the norm |f_i| and cannot be negative.",
                )
                return None
            r.append(r[-1] + (rate + spec_agent.v_max) * h)
            p = exact(row["proof_radius"], "proof_radius")
            if p < r[-1]:
                report.fail(
                    spec_agent.name,
                    "reach sets",
                    f"step {s}: the rate is proven over radius {float(p):g} < {float(r[-1]):g}.",
                )
            rr.append(rate)
            pr.append(p)
            cv.append(row.get("cover"))
        if M[k] < max(rr):
            report.fail(
                spec_agent.name,
                "M",
                f"M = {float(M[k]):.17g} is below a step rate {float(max(rr)):.17g} (eq. 3.6, the "
                "growth constant c_i).",
            )
        radius_at.append(r)
        rates.append(rr)
        proof.append(pr)
        trees.append(cv)
    return radius_at, rates, proof, trees


def _claim_step_rates(
    report: CheckReport, covers: _Covers, network: Network, steps: int,
    rates: list[list[Fraction]], proof: list[list[Fraction]], trees: list[list[Any]],
) -> None:  # fmt: skip
    """Each step's rate claimed as a bound of |f_i| over the proof balls (proven with the
    other covers)."""
    # Each step's rate is a bound of |f_i| over the proof balls of i and its neighbours.
    for k, spec_agent in enumerate(network.agents):
        blocks = [k, *(network.index(j) for j in spec_agent.neighbors)]
        for s in range(steps):
            cover = trees[k][s]
            radii = tuple(proof[b][s] for b in blocks)
            label = f"reach step {s} rate"
            if cover is None:
                # f_i = 0 on a domain that needs no proof: |f_i| = 0 <= rate, as rate >= 0.
                if covers.programs.programs(k, "M").trivial:
                    continue
                report.fail(spec_agent.name, label, "no cover over the proof balls.")
                continue
            stated = tuple(exact(x, "domain_radii") for x in cover.get("domain_radii", []))
            if stated != radii:
                report.fail(spec_agent.name, label, "the cover is not over the proof balls.")
                continue
            if not _over_ranges(report, spec_agent, network, cover, label):
                continue
            covers.add(
                k,
                "M",
                radii,
                str(cover.get("tree", "")),
                _Claim(spec_agent.name, label, rates[k][s]),
            )


def _check_reach_radii(
    report: CheckReport, network: Network, agents: list[dict[str, Any]],
    radius_at: list[list[Fraction]], rates: list[list[Fraction]], M: list[Fraction],
    h: Fraction, steps: int,
) -> tuple[list[Fraction], list[Fraction]]:  # fmt: skip
    """R_i([0,T]) and the inflated ball: their centres X_0 and radii as the growth balls and
    (eq. 3.6) give them."""
    T, tau = network.T, network.tau
    radii_R, radii_inf = [], []
    for k, (a, spec_agent) in enumerate(zip(agents, network.agents, strict=True)):
        r_T = radius_at[k][-1]
        j = min(int((T - tau) / h), steps - 1)
        r_before = radius_at[k][j] + (rates[k][j] + spec_agent.v_max) * (T - tau - j * h)
        inflated = r_before + (M[k] + spec_agent.v_max) * tau
        stored_R = exact(a["reach"]["R"]["radius"], "reach.R.radius")
        stored_inf = exact(a["reach"]["inflated"]["radius"], "reach.inflated.radius")
        centre = [exact(c, "center") for c in a["reach"]["R"]["center"]]
        if centre != list(spec_agent.x0):
            report.fail(
                spec_agent.name, "reach R([0,T])", "its centre differs from the agent's X_0."
            )
        centre_inf = [exact(c, "center") for c in a["reach"]["inflated"]["center"]]
        if centre_inf != list(spec_agent.x0):
            report.fail(
                spec_agent.name, "reach inflated", "its centre differs from the agent's X_0."
            )
        if stored_R != r_T:
            report.fail(
                spec_agent.name,
                "reach R([0,T])",
                f"radius {float(stored_R):.17g} but the growth balls give {float(r_T):.17g}.",
            )
        if stored_inf != inflated:
            report.fail(
                spec_agent.name,
                "reach inflated",
                f"radius {float(stored_inf):.17g} but (eq. 3.6, the growth constant c_i) gives "
                f"{float(inflated):.17g}.",
            )
        radii_R.append(r_T)
        radii_inf.append(inflated)
    return radii_R, radii_inf


def _check_edges(
    report: CheckReport,
    cert: dict[str, Any],
    network: Network,
    d: list[Fraction],
    index: dict[str, int],
) -> dict[tuple[int, int], Fraction]:
    mu: dict[tuple[int, int], Fraction] = {}
    edges = {
        (network.index(j), i) for i, agent in enumerate(network.agents) for j in agent.neighbors
    }
    for k, entry in enumerate(cert["mu"]):
        j, i = index.get(entry.get("from")), index.get(entry.get("to"))
        if j is None or i is None:
            report.fail("", "mu", f"an entry names unknown agents: {entry}.")
            continue
        if (j, i) not in edges:
            report.fail(
                entry["to"],
                "mu",
                f"mu[{k}] is for ({entry['from']}, {entry['to']}), which is not an edge: "
                f"{entry['to']} does not read {entry['from']}.",
            )
            continue
        value = exact(entry.get("value"), f"mu[{k}].value")
        if value <= 0:
            report.fail(
                entry["to"],
                "mu",
                f"mu({entry['from']}, {entry['to']}) = {float(value):.17g} is a ratio of "
                "diameters and must be positive.",
            )
            continue
        mu[(j, i)] = value
    for i, agent in enumerate(network.agents):
        if d[i] <= 0:
            report.fail(
                agent.name, "d_max", f"d_max = {float(d[i]):.17g} is a diameter; it must be > 0."
            )
    for i, agent in enumerate(network.agents):
        for j_name in agent.neighbors:
            j = network.index(j_name)
            if (j, i) not in mu:
                report.fail(
                    agent.name,
                    "diameters:restrictions",
                    f"no mu for edge ({j_name}, {agent.name}).",
                )
                continue
            if d[i] <= 0 or not d[j] <= mu[(j, i)] * d[i]:
                report.fail(
                    agent.name,
                    "diameters:restrictions",
                    f"d_max({j_name}) = {float(d[j]):.6g} > mu = {float(mu[(j, i)]):.6g} "
                    f"times d_max({agent.name}) = {float(d[i]):.6g}.",
                )
    return mu


def _check_conditions(
    report: CheckReport,
    network: Network,
    agents: list[dict[str, Any]],
    d: list[Fraction],
    M: list[Fraction],
    L1: list[Fraction],
    L2: list[Fraction],
    lam: list[Fraction],
    mu: dict[tuple[int, int], Fraction],
    dt: Fraction,
    margin: Fraction,
) -> None:
    speed = [_fq(m + a.v_max) for m, a in zip(M, network.agents, strict=True)]
    zero = flint.fmpq(0)
    dt_q = _fq(dt)
    for i, (a, agent) in enumerate(zip(agents, network.agents, strict=True)):
        v, lm, l1, l2 = _fq(agent.v_max), _fq(lam[i]), _fq(L1[i]), _fq(L2[i])
        di = _fq(d[i])
        name = agent.name
        if not 0 < lm < 1:
            report.fail(name, "lambda", f"lambda = {float(lm):g} is not in (0, 1).")
            continue
        if _fq(exact(a["r"], "r")) != lm * v * dt_q:
            report.fail(name, "distance:r", f"r = {a['r']} differs from lambda v_max dt.")
        nbrs = [network.index(j) for j in agent.neighbors]
        mb2 = sum((speed[j] ** 2 for j in nbrs), zero)
        mub2 = sum((_fq(mu.get((j, i), Fraction(0))) ** 2 for j in nbrs), zero)
        terms = _Terms(l1, l2, lm, v, dt_q, mb2, mub2)
        tests = _condition_tests(terms, di)
        mb, mub = ball(mb2).sqrt(), ball(mub2).sqrt()
        for field, true in (("M_bold", mb), ("mu_bold", mub)):
            if not _close(a.get(field), true):
                report.fail(name, field, f"the stated {a.get(field)!r} is not {_show(true)}.")
        slack = _condition_slacks(terms, di, mb, mub)
        stored = a.get("conditions", {})
        for cname, holds in tests.items():
            base = dt if cname == "dt_interval" else d[i]
            _check_condition(
                report, name, cname, holds, slack[cname], base, stored.get(cname, {}), terms,
                margin,
            )  # fmt: skip


def _condition_tests(t: _Terms, di: flint.fmpq) -> dict[str, bool]:
    """The three strict inequalities, decided exactly (eqs. 5.4-5.6)."""
    l1, l2, lm, v, dt_q, mb2, mub2 = t.l1, t.l2, t.lm, t.v, t.dt, t.mb2, t.mub2
    zero = flint.fmpq(0)
    return {
        "dt_interval": _sqrt_sum_is(
            operator.lt, l1 * dt_q, mb2, zero, zero, (1 - lm) * v - l2 * lm * v * dt_q
        ),
        "d_max_B1": di > 0
        and _sqrt_sum_is(
            operator.lt,
            l1 * dt_q * di,
            mub2,
            zero,
            zero,
            2 * (1 - lm) * v * dt_q - di * (1 + l2 * dt_q),
        ),
        "d_max_B2": di > 0
        and _sqrt_sum_is(
            operator.lt,
            l1 * dt_q * di,
            mub2,
            2 * l1 * dt_q * dt_q,
            mb2,
            2 * (1 - lm) * v * dt_q - 2 * l2 * lm * v * dt_q * dt_q - di,
        ),
    }


def _condition_slacks(
    t: _Terms, di: flint.fmpq, mb: flint.arb, mub: flint.arb
) -> dict[str, flint.arb | None]:
    """Each inequality's slack, limit - value, as an arb ball (None: no upper limit)."""
    l1, l2, lm, v, dt_q, mb2 = t.l1, t.l2, t.lm, t.v, t.dt, t.mb2
    return {
        "dt_interval": (ball((1 - lm) * v) / (ball(l1) * mb + ball(l2 * lm * v)) - ball(dt_q))
        if (l1 > 0 and mb2 > 0) or l2 > 0
        else None,
        "d_max_B1": ball(2 * (1 - lm) * v * dt_q) / (1 + (ball(l1) * mub + ball(l2)) * ball(dt_q))
        - ball(di),
        "d_max_B2": (
            ball(2 * (1 - lm) * v * dt_q)
            - 2 * (ball(l1) * mb + ball(l2 * lm * v)) * ball(dt_q * dt_q)
        )
        / (1 + ball(l1 * dt_q) * mub)
        - ball(di),
    }


def _check_condition(
    report: CheckReport, name: str, cname: str, holds: bool, s: flint.arb | None, base: Fraction,
    entry: dict[str, Any], terms: _Terms, margin: Fraction,
) -> None:  # fmt: skip
    """One condition: it holds (with the margin), and the certificate states it as it is."""
    shown = f"slack {float(s.mid()):.6g}" if s is not None else "no upper limit"
    if not holds:
        report.fail(name, cname, f"the strict inequality fails ({shown}).")
        return
    # value <= (1 - m) limit  iff  value / (1 - m) <= limit (no limit depends on the
    # value it bounds: dt_max not on dt, B1 and B2 not on d_max(i) at fixed dt and mu).
    if margin and not terms.below_limit(cname, base / (1 - margin)):
        report.fail(name, cname, _margin_failure(cname, margin, base, s))
    if entry.get("holds") is not True:
        report.fail(name, cname, f"the certificate states holds = {entry.get('holds')!r}.")
    bound = entry.get("bound")
    true_bound = None if s is None else s + ball(base)
    if (bound is None) != (true_bound is None) or (
        (bound is not None and not _real(bound)) or not terms.below_limit(cname, bound)
    ):
        report.fail(
            name,
            cname,
            f"the stated bound {bound!r} exceeds the true bound "
            f"{_show(true_bound) if true_bound is not None else 'none'}.",
        )
    claimed = entry.get("slack")
    if (
        claimed is not None
        and s is not None
        and (
            not _real(claimed)
            or not claimed > 0
            or not terms.below_limit(cname, Fraction(claimed) + base)
        )
    ):
        report.fail(name, cname, f"the stated slack {claimed} exceeds the true {shown}.")


#: What each condition bounds, and its limit, in the checker's messages.
_LIMIT_NAMES = {
    "dt_interval": ("dt", "dt_max"),
    "d_max_B1": ("d_max", "B1"),
    "d_max_B2": ("d_max", "B2"),
}


def _margin_failure(cname: str, margin: Fraction, value: Fraction, slack: flint.arb | None) -> str:
    """The message of a condition that holds, but not with relative slack ``margin``."""
    what, limit_name = _LIMIT_NAMES[cname]
    m = float(margin)
    if slack is None:  # no upper limit: not reached (the margin holds then)
        return f"the safety margin m = {m:g} is not kept by {what} = {float(value):.17g}."
    limit = slack + ball(value)
    relative = slack / limit
    return (
        f"the safety margin m = {m:g} is not kept: {what} = {float(value):.17g} exceeds "
        f"(1 - m) {limit_name} = {_show(ball(1 - margin) * limit)} ({limit_name} = "
        f"{_show(limit)}); its relative slack ({limit_name} - {what}) / {limit_name} is only "
        f"{float(relative.mid()):.6g}."
    )


def _check_bounds(
    report: CheckReport,
    covers: _Covers,
    network: Network,
    agents: list[dict[str, Any]],
    radii_R: list[Fraction],
    radii_inf: list[Fraction],
    tol: Fraction,
) -> None:
    for k, (a, agent) in enumerate(zip(agents, network.agents, strict=True)):
        blocks = [k, *(network.index(j) for j in agent.neighbors)]
        centers = [list(network.agents[b].x0) for b in blocks]
        for label in ("M", "L1", "L2"):
            b = a[label]
            upper = exact(b["upper"], f"{label}.upper")
            lower = exact(b["lower"], f"{label}.lower")
            if upper < 0 or lower < 0:
                # M bounds |f_i|, L_1 and L_2 bound operator norms: each end is >= 0.
                report.fail(
                    agent.name,
                    label,
                    f"the bounds [{float(lower):.17g}, {float(upper):.17g}] of a norm are not "
                    ">= 0.",
                )
                continue
            if lower > upper:
                report.fail(
                    agent.name, label, f"lower {float(lower):g} exceeds upper {float(upper):g}."
                )
            _check_gap(report, agent.name, label, b.get("gap"), lower, upper)
            if b.get("stopped") == "tol" and upper > lower * (1 + tol):
                report.fail(
                    agent.name,
                    label,
                    f"it claims to have stopped at tol {float(tol):g}, but upper / lower - 1 = "
                    f"{float(upper / lower - 1) if lower > 0 else float('inf'):.6g}.",
                )
            if covers.programs.programs(k, label).trivial:
                continue  # phi = 0 everywhere: every upper end >= 0 is proven
            needed = [
                radii_inf[k] if (label != "M" and n == 0) else radii_R[bk]
                for n, bk in enumerate(blocks)
            ]
            cover = b.get("cover") or {}
            radii = tuple(exact(x, "domain_radii") for x in cover.get("domain_radii", []))
            if len(radii) != len(needed) or any(
                r < nd for r, nd in zip(radii, needed, strict=True)
            ):
                report.fail(agent.name, label, "the cover's domain does not contain the sets.")
                continue
            if not _over_ranges(report, agent, network, cover, label):
                continue
            covers.add(
                k,
                label,
                radii,
                str(cover.get("tree", "")),
                _Claim(agent.name, f"{label} upper", upper),
            )
            _check_witness(
                report, covers.programs, k, label, lower, b.get("witness", []), centers, needed
            )


def _over_ranges(
    report: CheckReport, agent: Agent, network: Network, cover: dict[str, Any], label: str
) -> bool:
    """Whether the cover states exactly the spec's ranges of the agent's parameters.

    The checker proves every cover over the spec's parameter box whatever the cover states;
    a cover recorded over another box means the certificate was changed after it was made.
    """
    stated = cover.get("domain_parameters", {})
    expected = {p: network.ranges[p] for p in agent.parameter_names}
    ok = isinstance(stated, dict) and list(stated) == list(expected)
    if ok:
        for p, (lo, hi) in expected.items():
            pair = stated[p]
            if not (
                isinstance(pair, list)
                and len(pair) == 2
                and exact(pair[0], "domain_parameters") == lo
                and exact(pair[1], "domain_parameters") == hi
            ):
                ok = False
    if not ok:
        shown = {p: [float(lo), float(hi)] for p, (lo, hi) in expected.items()}
        report.fail(
            agent.name,
            label,
            f"the cover is over the parameter box {stated!r}, not the spec's ranges {shown}.",
        )
    return ok


def _check_ranges(report: CheckReport, cert: dict[str, Any], network: Network) -> None:
    """The stated parameter box P is the spec's (absent when every parameter is a number)."""
    stated = cert.get("parameter_ranges")
    if not network.ranges:
        if stated is not None:
            report.fail("", "parameter_ranges", "stated, but the spec has no parameter range.")
        return
    ok = isinstance(stated, dict) and list(stated) == list(network.ranges)
    for p, (lo, hi) in network.ranges.items():
        entry = stated.get(p) if isinstance(stated, dict) else None
        if not (
            ok
            and isinstance(entry, dict)
            and exact(entry.get("lo"), f"parameter_ranges.{p}.lo") == lo
            and exact(entry.get("hi"), f"parameter_ranges.{p}.hi") == hi
        ):
            report.fail(
                "",
                "parameter_ranges",
                f"the stated range of {p!r} is not the spec's [{float(lo):g}, {float(hi):g}].",
            )
            return
    if not ok:
        report.fail("", "parameter_ranges", "the stated ranges are not the spec's.")


def _check_gap(
    report: CheckReport, agent: str, label: str, gap: object, lower: Fraction, upper: Fraction
) -> None:
    """The stated gap is upper / lower - 1 (0 when both are equal, none when lower <= 0)."""
    if upper == lower:
        true: Fraction | None = Fraction(0)
    elif lower <= 0:
        true = None
    else:
        true = upper / lower - 1
    if true is None:
        ok = gap is None
    else:
        ok = _close(gap, ball(true)) or (
            isinstance(gap, int | float) and abs(Fraction(gap) - true) <= Fraction(1, 10**15)
        )
    if not ok:
        shown = "none" if true is None else f"{float(true):.17g}"
        report.fail(agent, label, f"the stated gap {gap!r} is not upper / lower - 1 = {shown}.")


def _check_witness(
    report: CheckReport,
    programs: AgentPrograms,
    k: int,
    label: str,
    lower: Fraction,
    witness: list[float],
    centers: list[list[Fraction]],
    radii: list[Fraction],
) -> None:
    """The lower end is attained: the witness lies in the set and phi there >= lower^2."""
    network = programs.network
    n = network.n
    agent = network.agents[k].name
    if lower <= 0:
        return
    box = programs.parameter_box(k)
    if len(witness) != n * len(centers) + len(box):
        report.fail(agent, label, "the lower bound has no witness point.")
        return
    point = [exact(w, f"{label}.witness") for w in witness]
    for b, (c, r) in enumerate(zip(centers, radii, strict=True)):
        if sum((point[b * n + j] - c[j]) ** 2 for j in range(n)) > r * r:
            report.fail(agent, label, "the witness of the lower bound lies outside the set.")
            return
    for p, (p_lo, p_hi) in zip(point[n * len(centers) :], box, strict=True):
        if not p_lo <= p <= p_hi:
            report.fail(
                agent, label, "the witness of the lower bound has a parameter outside its range."
            )
            return
    phi = attained_phi(network, k, label, point, programs)
    if phi is None:
        report.fail(agent, label, "the quantity is undefined at the witness.")
        return
    if not phi >= ball(lower) * ball(lower):
        report.fail(
            agent, label, f"the lower bound {float(lower):.17g} is not attained at its witness."
        )
