"""The maximised quantities phi of M, L_1 and L_2, with their derivatives, compiled once.

The checker's own account (independent of the producer's): for an agent with canonical
variables (own components first, then each neighbour's in order),

- M: phi = |f_i|^2, whose square root bounds |f_i| (dynamics:bound);
- L_1: the entries of G = A A^T with A = D_{x_N} f_i, lambda_max(G) = ||A||^2 (dynamics:bound1);
- L_2: the same with A = D_{x_i} f_i (dynamics:bound2);
- ``L1#k``, neighbour k's block row of L_1: the same with A = D_{x_k} f_i, in the variables
  of the agent and that neighbour alone, for an f whose block depends on no other
  neighbour's state (:meth:`AgentPrograms.part`; L_1^2 <= sum_k sup ||A_k||^2), over
  (x_i, x_k) or, in ``L1~k``, over the difference x_k - x_i;
- ``L2#k``, ``L2~k``: neighbour k's term part P_k of D_{x_i} f_i = sum_k P_k
  (L_2 <= sum_k sup ||P_k||).

Agents whose f_i is the same function of the canonical variables (every template agent of one
degree) share one :class:`QuantityPrograms`, so their boxes are evaluated in one batch.

f is defined only where its domain conditions hold (:mod:`dynamics.domain`, read from f as
the user wrote it); their expressions are compiled too, and a box of a cover counts only
if every condition is proven on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property, lru_cache

import sympy

from certify.check.arb_program import ArbProgram
from certify.check.congruence import shift_invariance
from certify.check.parts import block_kind, canonical_symbols, part
from dynamics import Agent, DomainCondition, Network, PairwiseCoupling, real_diff, real_jacobian

__all__ = [
    "AgentPrograms",
    "DomainPrograms",
    "QuantityPrograms",
    "canonical_domain",
    "canonical_f",
    "canonical_symbols",
    "quantity_programs",
]


def _mapping(agent: Agent) -> dict[sympy.Symbol, sympy.Symbol]:
    params = agent.parameter_symbols
    canon = canonical_symbols(agent.n, len(agent.neighbors), len(params))
    return dict(zip(agent.symbols + params, canon, strict=True))


def canonical_f(agent: Agent) -> sympy.ImmutableMatrix:
    """f_i of ``agent`` in canonical variables (agents written alike give equal matrices)."""
    return sympy.ImmutableMatrix(agent.f.xreplace(_mapping(agent)))


def canonical_domain(agent: Agent) -> tuple[DomainCondition, ...]:
    """The domain conditions of ``agent``'s f_i in canonical variables."""
    mapping = _mapping(agent)
    return tuple(c.xreplace(mapping) for c in agent.domain)


@dataclass(frozen=True)
class DomainPrograms:
    """The domain conditions of one canonical f, compiled.

    Attributes
    ----------
    conditions
        The conditions, in canonical variables.
    values
        Their expressions' enclosures (one output per condition).
    """

    conditions: tuple[DomainCondition, ...]
    values: ArbProgram


class QuantityPrograms:
    """The compiled programs of one quantity of one canonical f.

    The entries and the domain conditions are compiled at once; the derivatives each form
    needs on first use, so that covers proven by the natural and norm forms (an affine f's)
    never differentiate phi twice.

    Attributes
    ----------
    kind
        ``"M"``, ``"L1"`` or ``"L2"``.
    n, blocks
        State dimension and number of variable blocks (1 + degree).
    parameters
        Number of uncertain parameters, the variables after the n * blocks states.
    entries
        The E entries (phi for M; the upper triangle of G for L), row by row.
    domain
        The domain conditions of f (none when f is defined everywhere).
    trivial
        phi is identically zero (L_1 without neighbours, or f constant in the block) and f
        has no domain condition: no cover is needed.
    """

    def __init__(
        self,
        f: sympy.ImmutableMatrix,
        n: int,
        degree: int,
        kind: str,
        domain: tuple[DomainCondition, ...],
        parameters: int,
        row: sympy.ImmutableMatrix | None = None,
    ) -> None:
        self.kind, self.n, self.blocks, self.parameters = kind, n, degree + 1, parameters
        self._f = f
        self._syms = canonical_symbols(n, degree, parameters)
        if row is not None:  # one block row of L_1, over (x_i, x_k): degree 1
            G = row * row.T
            exprs = [G[a, b] for a in range(n) for b in range(a, n)]
        elif kind == "M":
            exprs = [sum((e**2 for e in f), sympy.Integer(0))]
        else:
            block = self._syms[:n] if kind == "L2" else self._syms[n : n * (degree + 1)]
            if not block:
                exprs = [sympy.Integer(0)] * (n * (n + 1) // 2)
            else:
                A = real_jacobian(f, list(block))
                G = A * A.T
                exprs = [G[a, b] for a in range(n) for b in range(a, n)]
        self._exprs = exprs
        self.entries = ArbProgram(exprs, self._syms)
        self.domain = (
            DomainPrograms(domain, ArbProgram([c.expr for c in domain], self._syms))
            if domain
            else None
        )
        # A domain condition is proven on the boxes of a cover even where phi vanishes.
        self.trivial = not domain and all(e == 0 for e in exprs)

    @property
    def m(self) -> int:
        """Number of variables."""
        return self.n * self.blocks + self.parameters

    @cached_property
    def _gradient_exprs(self) -> list[sympy.Expr]:
        return [real_diff(e, s) for e in self._exprs for s in self._syms]

    @cached_property
    def gradients(self) -> ArbProgram:
        """The entries' gradients, entry-major (E * m outputs)."""
        return ArbProgram(self._gradient_exprs, self._syms)

    @cached_property
    def hessian(self) -> ArbProgram | None:
        """M only: the upper triangle of the Hessian of phi (m (m + 1) / 2 outputs)."""
        if self.kind != "M":
            return None
        grads, syms, m = self._gradient_exprs, self._syms, len(self._syms)
        return ArbProgram(
            [real_diff(grads[u], syms[v]) for u in range(m) for v in range(u, m)], syms
        )

    @cached_property
    def phi_and_gradient(self) -> ArbProgram | None:
        """M only: phi and its gradient (1 + m outputs), for the Taylor form's centre."""
        if self.kind != "M":
            return None
        return ArbProgram([self._exprs[0], *self._gradient_exprs], self._syms)

    @cached_property
    def values(self) -> ArbProgram | None:
        """M only: the n components of f (for the norm form's centre)."""
        return ArbProgram(list(self._f), self._syms) if self.kind == "M" else None

    @cached_property
    def block_grams(self) -> ArbProgram | None:
        """M only: per variable block b, the upper triangle of J_b J_b^T with J_b =
        D_{x_b} f (blocks * n (n + 1) / 2 outputs, block by block), for the norm form."""
        if self.kind != "M":
            return None
        n = self.n
        grams: list[sympy.Expr] = []
        for b in range(self.blocks):
            J = real_jacobian(self._f, list(self._syms[b * n : (b + 1) * n]))
            G = J * J.T
            grams.extend(G[a, c] for a in range(n) for c in range(a, n))
        return ArbProgram(grams, self._syms)


@lru_cache(maxsize=256)
def quantity_programs(
    f: sympy.ImmutableMatrix,
    n: int,
    degree: int,
    kind: str,
    domain: tuple[DomainCondition, ...] = (),
    parameters: int = 0,
    row: sympy.ImmutableMatrix | None = None,
) -> QuantityPrograms:
    """Compile phi's entries (and, on first use, its derivatives) for ``kind`` of the
    canonical ``f`` (or of one block ``row`` of L_1, over one neighbour).

    The Jacobian blocks of L_1 and L_2 are taken in the states only; the parameters are
    variables of the supremum like the states.
    """
    return QuantityPrograms(f, n, degree, kind, domain, parameters, row)


_Canonical = tuple[sympy.ImmutableMatrix, tuple[DomainCondition, ...]]


class AgentPrograms:
    """The compiled quantities of every agent of one network, each canonical f compiled once.

    Template agents with the same coupling and degree have the same canonical f by
    construction (f_i = s(x_i) + sum_k p(x_i, x_{j_k})), so it is derived once for them.
    """

    def __init__(self, network: Network) -> None:
        self.network = network
        self._f: dict[int, _Canonical] = {}
        self._template: dict[tuple[int, int], _Canonical] = {}

    def _canonical(self, index: int) -> _Canonical:
        if index not in self._f:
            agent = self.network.agents[index]
            if isinstance(agent.dynamics, PairwiseCoupling):
                key = (id(agent.dynamics), len(agent.neighbors))
                if key not in self._template:
                    self._template[key] = (canonical_f(agent), canonical_domain(agent))
                self._f[index] = self._template[key]
            else:
                self._f[index] = (canonical_f(agent), canonical_domain(agent))
        return self._f[index]

    def f(self, index: int) -> sympy.ImmutableMatrix:
        """Agent ``index``'s f in canonical variables."""
        return self._canonical(index)[0]

    def key(self, index: int) -> tuple[object, ...]:
        """Agents with equal keys have the same f on the same domain (one batch)."""
        f, domain = self._canonical(index)
        agent = self.network.agents[index]
        return (f, domain, len(agent.neighbors), len(agent.parameter_names))

    def invariance(self, index: int) -> tuple[bool, ...]:
        """Per state coordinate, whether agent ``index``'s f and domain are unchanged by a
        common shift of that coordinate of all its blocks (:mod:`certify.check.congruence`)."""
        f, domain = self._canonical(index)
        blocks = len(self.network.agents[index].neighbors) + 1
        return shift_invariance(f, domain, self.network.n, blocks)

    def programs(self, index: int, kind: str) -> QuantityPrograms:
        """The compiled programs of agent ``index``'s quantity ``kind`` (``M``, ``L1``, ``L2``,
        or a part ``L1#k``, ``L1~k``, ``L2#k``, ``L2~k``, which must be one: :meth:`part`).

        Raises
        ------
        ValueError
            For ``L1#k`` when neighbour k's block depends on another neighbour's state.
        """
        f, domain = self._canonical(index)
        agent = self.network.agents[index]
        n, degree, parameters = self.network.n, len(agent.neighbors), len(agent.parameter_names)
        which = block_kind(kind, degree)
        if which is None:
            return quantity_programs(f, n, degree, kind, domain, parameters)
        head, k, difference = which
        found = self.part(index, head, k, difference)
        if found is None:
            how = (
                "does not depend on the two states through x_j - x_i alone"
                if difference
                else "depends on another neighbour's state"
            )
            raise ValueError(f"the part of neighbour {agent.neighbors[k]!r} in {head} {how}.")
        row, row_domain = found
        return quantity_programs(f, n, 0 if difference else 1, head, row_domain, parameters, row)

    def part(
        self, index: int, quantity: str, k: int, difference: bool = False
    ) -> tuple[sympy.ImmutableMatrix, tuple[DomainCondition, ...]] | None:
        """Neighbour k's part of agent ``index``'s L_1 or L_2 (:func:`certify.check.parts.part`)."""
        f, domain = self._canonical(index)
        agent = self.network.agents[index]
        n, degree, parameters = self.network.n, len(agent.neighbors), len(agent.parameter_names)
        return part(f, domain, n, degree, parameters, quantity, k, difference)

    def parameter_box(self, index: int) -> list[tuple[Fraction, Fraction]]:
        """The exact ranges of agent ``index``'s uncertain parameters, in variable order."""
        network = self.network
        return [network.ranges[p] for p in network.agents[index].parameter_names]
