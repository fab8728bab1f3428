"""Reach sets in closed form where every f_i is affine with scalar blocks (docs/theory.md).

Where f_i(x) = sum_b a_ib x_b + g_i, each block a multiple a_ib of the identity (consensus
couplings, formation offsets, anchor pulls; no parameter ranges, no domain conditions), the
supremum of |f_i| over a product of balls B(c_b; p_b) is

    sup |f_i| = |f_i(c)| + sum_b |a_ib| p_b  =:  a_i + (S p)_i,

the triangle inequality, attained where every ball reaches out along f_i(c): x_b = c_b +
p_b sign(a_ib) f_i(c) / |f_i(c)|. It is affine in the radii, so a step's least post-fixed
point, m = a + S (r + (m + v) h) with r the radii it starts from, solves a linear system
(by fixed-point iteration, which converges where the spectral radius of h S is below 1;
otherwise the step is too long for any enclosure). The rates stated are that solution
raised by a relative 2^-30, so that they are post-fixed points with room for roundings.
Each is stated with a one-leaf cover over its proof balls, which the checker proves with
its norm form (:mod:`certify.check.enclosures`), and is confirmed by it before it is
stated, as every cover is: nothing computed here is trusted.

The number of steps is chosen by doubling (:func:`certify.bounds.steps.choose_count`),
each count's final radii in binary64 from these rates (a few microseconds a count): as a
count costs almost nothing here, every doubling that makes the product of the balls'
volumes 10^0.1 times smaller is taken (up to 64 steps and 256 agent-steps: each step of
each agent is a cover the checker proves), where the search stops once a doubling shrinks
no radius by 5%.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.sparse as sparse
import sympy

from certify.bounds.bound import Bound
from certify.bounds.reach import EPSILON, ReachSets
from certify.bounds.steps import MAX_STEPS, StepChoice, choose_count, plural
from certify.errors import NotCertifiableError
from certify.kernel.local_problem import LocalProblem
from certify.numbers import sqrt_above
from dynamics import Network

__all__ = ["AffineNetwork", "affine_network", "affine_reach_sets", "lipschitz_bounds"]

#: The rates stated are the least post-fixed point raised by this relative amount (then by
#: the larger ones, when the checker cannot prove the first: far from the origin the
#: roundings of the balls' binary64 boxes grow with the coordinates).
RAISES = (2.0**-30, 2.0**-20)

#: The most reach-step rows (agents x steps) the choice goes to: each is a cover that the
#: checker proves, validates and reads, about half a millisecond each.
MOST_ROWS = 256

#: confirm(agents, proofs, rates) -> per claim the rate the checker proves and its proof.
Confirm = Callable[[list[int], list[Any], list[Fraction]], list[tuple[float, Any]]]


@dataclass(frozen=True)
class AffineNetwork:
    """f_i = sum_b a_ib x_b + g_i for every agent, and what the closed form needs of it.

    Attributes
    ----------
    blocks
        Per agent, the network indices of its blocks (itself, then its neighbours).
    gains
        Per agent, a_ib per block (binary64 of the exact gains).
    at_centre
        Per agent, f_i at the centres X_0 of its blocks (binary64).
    a
        Per agent, an upper bound of |f_i(X_0)| (from the exact value).
    S
        S[i, j] = |a_ib| for block b of agent i being agent j (sparse, N x N).
    v
        v_max per agent (binary64).
    trivial
        Per agent, whether f_i is 0 (its rate is 0, with no cover).
    """

    blocks: tuple[tuple[int, ...], ...]
    gains: tuple[np.ndarray, ...]
    at_centre: tuple[np.ndarray, ...]
    a: np.ndarray
    S: sparse.csr_matrix
    v: np.ndarray
    trivial: tuple[bool, ...]
    #: Per agent, a_ib per block, exactly.
    exact_gains: tuple[tuple[Fraction, ...], ...] = ()

    def rates(self, r: np.ndarray, h: float) -> np.ndarray | None:
        """The least post-fixed point m = a + S (r + (m + v) h) (binary64), or None where
        the step is too long for one (h S has spectral radius near or above 1)."""
        base = self.a + self.S @ (r + self.v * h)
        m = base
        for _ in range(400):
            new = base + h * (self.S @ m)
            if not np.isfinite(new).all() or float(new.max(initial=0.0)) > 1e12:
                return None
            if np.all(np.abs(new - m) <= 1e-15 * np.abs(new)):
                return np.asarray(new)
            m = new
        return None

    def bound(self, p: np.ndarray) -> np.ndarray:
        """a + S p: the supremum of each |f_i| over the balls of radii ``p`` (binary64)."""
        return np.asarray(self.a + self.S @ p)

    def witness(self, i: int, centres: np.ndarray, radii: np.ndarray) -> tuple[float, ...]:
        """The point of agent i's balls (centres (blocks, n), radii per block) where |f_i|
        attains its supremum: every ball reached out along f_i(X_0)."""
        fc = self.at_centre[i]
        length = float(np.linalg.norm(fc))
        direction = fc / length if length > 0 else np.eye(fc.shape[0])[0]
        signs = np.sign(self.gains[i])
        points = centres + (radii * signs)[:, None] * direction[None, :]
        return tuple(float(x) for x in points.ravel())


def _scalar_blocks(jacobian: sympy.Matrix, n: int, blocks: int) -> list[Fraction] | None:
    """The gains a_b of a constant Jacobian whose blocks are multiples of the identity."""
    gains = []
    for b in range(blocks):
        block = jacobian[:, b * n : (b + 1) * n]
        if any(not e.is_Rational for e in block):
            return None
        if any(block[r, c] != (block[0, 0] if r == c else 0) for r in range(n) for c in range(n)):
            return None
        gains.append(Fraction(int(block[0, 0].p), int(block[0, 0].q)))
    return gains


def _group_gains(group: LocalProblem) -> tuple[list[Fraction], list[Fraction]] | None:
    """(a_b per block, g) of a group's canonical f, or None where it is not of that form."""
    if group.parameters or group.domain:
        return None
    syms = list(group.symbols[: group.state_variables])
    f = sympy.Matrix(group.f)
    gains = _scalar_blocks(f.jacobian(syms), group.n, group.degree + 1)
    if gains is None:
        return None
    g = f.xreplace(dict.fromkeys(syms, sympy.Integer(0)))
    if any(not e.is_Rational for e in g):
        return None
    return gains, [Fraction(int(e.p), int(e.q)) for e in g]


def affine_network(network: Network, groups: list[LocalProblem]) -> AffineNetwork | None:
    """The closed form of ``network``'s bounds, or None unless every f_i is affine with
    blocks that are multiples of the identity (and there are no parameter ranges)."""
    if network.ranges:
        return None
    count = len(network)
    per: list[tuple[tuple[int, ...], list[Fraction], list[Fraction]] | None] = [None] * count
    for group in groups:
        found = _group_gains(group)
        if found is None:
            return None
        for i in group.agents:
            per[i] = (group.blocks[i], *found)
    rows, cols, vals = [], [], []
    blocks, gains, at_centre, a, trivial = [], [], [], [], []
    for i, entry in enumerate(per):
        assert entry is not None  # noqa: S101 - every agent is in a group
        agent_blocks, block_gains, g = entry
        exact = [
            sum(
                (
                    k * network.agents[j].x0[c]
                    for k, j in zip(block_gains, agent_blocks, strict=True)
                ),
                g[c],
            )
            for c in range(network.n)
        ]
        blocks.append(agent_blocks)
        gains.append(np.array([float(k) for k in block_gains]))
        at_centre.append(np.array([float(x) for x in exact]))
        a.append(float(sqrt_above(sum((x * x for x in exact), Fraction(0)), 60)))
        trivial.append(all(k == 0 for k in block_gains) and all(x == 0 for x in g))
        for k, j in zip(block_gains, agent_blocks, strict=True):
            rows.append(i)
            cols.append(j)
            vals.append(abs(float(k)))
    S = sparse.csr_matrix((vals, (rows, cols)), shape=(count, count))
    v = np.array([float(ag.v_max) for ag in network.agents])
    exact_gains = tuple(tuple(entry[1]) for entry in per if entry is not None)
    return AffineNetwork(
        tuple(blocks),
        tuple(gains),
        tuple(at_centre),
        np.array(a),
        S,
        v,
        tuple(trivial),
        exact_gains,
    )


def _attempt(
    network: Network, model: AffineNetwork, s: int
) -> tuple[list[Fraction], list[list[Fraction]]]:
    """Final radii and rates of ``s`` steps, in binary64 (for the choice of the count)."""
    h = float(network.T / s)
    r = np.array([float(EPSILON + ag.x0_radius) for ag in network.agents])
    rates: list[list[Fraction]] = [[] for _ in network.agents]
    for _ in range(s):
        m = model.rates(r, h)
        if m is None:
            raise NotCertifiableError(
                f"The coupling outgrows a step of length {h:g}: no reach-set enclosure exists."
            )
        for i, x in enumerate(m):
            rates[i].append(Fraction(float(x)))
        r = r + (m + model.v) * h
    return [Fraction(float(x)) for x in r], rates


def _works(network: Network, model: AffineNetwork, s: int) -> bool:
    """Whether ``s`` steps give an enclosure."""
    try:
        _attempt(network, model, s)
    except NotCertifiableError:
        return False
    return True


def _build(
    network: Network, model: AffineNetwork, s: int, raise_by: float
) -> tuple[list[list[Fraction]], list[list[Fraction]], list[list[Fraction]], list[list[Bound]]]:
    """Radii, rates, proof radii and one-leaf proofs of ``s`` steps, exactly."""
    h = network.T / s
    radii = [[EPSILON + ag.x0_radius] for ag in network.agents]
    rates: list[list[Fraction]] = [[] for _ in network.agents]
    proof_radii: list[list[Fraction]] = [[] for _ in network.agents]
    proofs: list[list[Bound]] = [[] for _ in network.agents]
    v = [ag.v_max for ag in network.agents]
    centres = [
        np.array([[float(x) for x in network.agents[j].x0] for j in b]) for b in model.blocks
    ]
    for _ in range(s):
        start = [r[-1] for r in radii]
        found = model.rates(np.array([float(x) for x in start]), float(h))
        if found is None:
            raise NotCertifiableError(
                f"The coupling outgrows a step of length {float(h):g}: no reach-set enclosure "
                "exists."
            )
        m = np.nextafter(found * (1 + raise_by), np.inf)
        ends = [r0 + (Fraction(float(x)) + vi) * h for r0, x, vi in zip(start, m, v, strict=True)]
        if not np.all(model.bound(np.array([float(e) for e in ends])) * (1 + 1e-12) <= m):
            raise NotCertifiableError("The closed-form rates leave no room for roundings.")
        for i, (x, end) in enumerate(zip(m, ends, strict=True)):
            rate = Fraction(float(x))
            rates[i].append(rate)
            radii[i].append(end)
            block_radii = tuple(ends[j] for j in model.blocks[i])
            if model.trivial[i]:
                proofs[i].append(Bound(0.0, float(x), (), 0, "", None, block_radii))
            else:
                point = model.witness(i, centres[i], np.array([float(p) for p in block_radii]))
                proofs[i].append(Bound(0.0, float(x), point, 1, "L", None, block_radii))
            proof_radii[i].append(end)
    return radii, rates, proof_radii, proofs


def _confirmed(
    proofs: list[list[Bound]], rates: list[list[Fraction]], confirm: Confirm
) -> list[list[Bound]] | None:
    """Every step's proofs as the checker confirms them, or None if it proves some rate
    only above the rate its sets were built with."""
    agents = [i for i, row in enumerate(proofs) for _ in row]
    flat = [p for row in proofs for p in row]
    claims = [r for row in rates for r in row]
    out: list[list[Bound]] = [[] for _ in proofs]
    for i, claim, (proven, proof) in zip(
        agents, claims, confirm(agents, flat, claims), strict=True
    ):
        if not (math.isfinite(proven) and Fraction(proven) <= claim):
            return None
        out[i].append(proof)
    return out


def affine_reach_sets(
    network: Network,
    model: AffineNetwork,
    confirm: Confirm,
    steps: int | None = None,
    announce: Callable[[int], None] | None = None,
    hint: int | None = None,
) -> ReachSets | None:
    """Growth-ball reach sets whose step rates are the closed form's (see the module doc).

    ``steps`` None chooses the count by :func:`certify.bounds.steps.choose_count`, or
    keeps ``hint`` (an earlier horizon's choice) where it gives an enclosure; every
    rate is confirmed by ``confirm`` (the checker's pass) in one batch. Returns None when
    the checker does not prove the rates as built (the search then builds the sets).

    Raises
    ------
    NotCertifiableError
        When no count of steps (or not the given one) gives an enclosure.
    """
    if steps is None and hint is not None and _works(network, model, hint):
        choice = StepChoice(hint, f"{plural(hint)} (the previous horizon's choice, kept)")
    elif steps is None:
        most = max(1, 1 << (max(1, MOST_ROWS // len(network)).bit_length() - 1))
        choice = choose_count(
            network,
            lambda s, _: _attempt(network, model, s),
            announce,
            most=min(MAX_STEPS, most),
            patient=True,
        )
    else:
        choice = StepChoice(steps, f"{plural(steps)} (given)")
    for raise_by in RAISES:
        try:
            radii, rates, proof_radii, proofs = _build(network, model, choice.steps, raise_by)
        except NotCertifiableError as exc:
            if steps is None:
                return None  # the choice's binary64 count fails exactly: the search decides
            raise NotCertifiableError(
                f"{str(exc).rstrip('.')} with {plural(steps)}: the coupling grows faster than "
                "the reach sets can contain; try more --steps (or leave it out to let the tool "
                "choose), shorten the horizon T, lower v_max or weaken the coupling."
            ) from None
        stated = _confirmed(proofs, rates, confirm)
        if stated is not None:
            return ReachSets(
                centers=tuple(a.x0 for a in network.agents),
                radii=tuple(tuple(r) for r in radii),
                rates=tuple(tuple(r) for r in rates),
                v_max=tuple(a.v_max for a in network.agents),
                T=network.T,
                proof_radii=tuple(tuple(r) for r in proof_radii),
                proofs=tuple(tuple(p) for p in stated),
                epsilon=EPSILON,
                choice=f"{choice.reason}; every rate in closed form (f is affine)",
            )
    return None


def _norm_ends(square: Fraction) -> tuple[float, float]:
    """The binary64 numbers next to sqrt(square) below and above it (equal when exact)."""
    if square <= 0:
        return 0.0, 0.0
    low = math.sqrt(float(square))
    while low > 0 and Fraction(low) ** 2 > square:
        low = math.nextafter(low, -math.inf)
    while Fraction(math.nextafter(low, math.inf)) ** 2 <= square:
        low = math.nextafter(low, math.inf)
    high = low if Fraction(low) ** 2 == square else math.nextafter(low, math.inf)
    return low, high


def lipschitz_bounds(
    network: Network, model: AffineNetwork, own: list[Fraction], reach: list[Fraction]
) -> tuple[list[Bound], list[Bound]]:
    """L_1 and L_2 of every agent: the spectral norms of its constant Jacobian blocks.

    [a_i1 I, ..., a_ik I] has norm sqrt(sum_b a_ib^2) and a_i0 I has |a_i0|, attained at
    every point (the witness is the centre of the sets). ``own`` are the radii of the
    agents' own sets (the inflated ones) and ``reach`` those of their neighbours'; each
    cover is the one leaf over them, which the checker proves with its natural form.
    """
    out: tuple[list[Bound], list[Bound]] = ([], [])
    for i, blocks in enumerate(model.blocks):
        radii = tuple(own[i] if b == 0 else reach[j] for b, j in enumerate(blocks))
        centre = tuple(float(x) for j in blocks for x in network.agents[j].x0)
        gains = model.exact_gains[i]
        for quantity, square in enumerate(
            (sum((k * k for k in gains[1:]), Fraction(0)), gains[0] * gains[0])
        ):
            if square == 0:
                out[quantity].append(Bound(0.0, 0.0, (), 0, "", None, radii))
                continue
            low, high = _norm_ends(square)
            # Stated 2^-40 above the norm, so that the checker's enclosure of the one leaf
            # (a few roundings of a constant) proves it as it stands.
            claim = math.nextafter(high * (1 + 2.0**-40), math.inf)
            out[quantity].append(Bound(low, claim, centre, 1, "L", None, radii))
    return out
