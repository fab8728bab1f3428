"""The local optimisation problems behind M(i), L_1(i) and L_2(i), in canonical variables.

Every bound of agent i is a supremum over (x_i, x_{j_1}, ..., x_{j_{N_i}}), stacked into
(N_i + 1) n canonical variables (own components first, then each neighbour's in order).
Agents whose f_i is the same function of these variables (all template agents of one
degree, or explicit agents written alike) share one :class:`LocalProblem`, so their bounds
are computed in the same vectorised evaluations.

The maximised quantity phi is smooth where possible and its square root is the bound:

- M: phi = |f_i|^2 (dynamics:bound);
- L_1: phi = lambda_max(A A^T) with A = D_{x_N} f_i (dynamics:bound1);
- L_2: phi = lambda_max(A A^T) with A = D_{x_i} f_i (dynamics:bound2).

For L the entries of G = A A^T (an n x n matrix) are the compiled outputs; sup of
lambda_max(G) is the square of the supremum of the spectral norm of A.

Every program carries the agents' domain conditions as guards, so no bound is stated on a
box where f is not known to be defined. Derivatives are taken on the real domain
(:func:`dynamics.real_diff`): ``abs(g)'`` is ``sign(g) g'`` for every g.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import sympy

from certify.kernel.interval_program import IntervalProgram
from dynamics import Agent, DomainCondition, Network, PairwiseCoupling, real_diff, real_jacobian
from dynamics.symbols import neighbor_symbols

__all__ = ["LocalProblem", "Quantity", "canonical_symbols", "group_agents"]


class Quantity(Enum):
    """The three per-agent bounds of the paper's setting."""

    M = "M"
    L1 = "L1"
    L2 = "L2"


def canonical_symbols(n: int, degree: int, parameters: int = 0) -> tuple[sympy.Symbol, ...]:
    """Canonical variables: own components ``_o0..``, then neighbour k's ``_n{k}_0..``, then
    the agent's uncertain parameters ``_p0..`` (in the order of their names)."""
    own = [sympy.Symbol(f"_o{c}", real=True) for c in range(n)]
    nbr = [sympy.Symbol(f"_n{k}_{c}", real=True) for k in range(degree) for c in range(n)]
    par = [sympy.Symbol(f"_p{k}", real=True) for k in range(parameters)]
    return tuple(own + nbr + par)


def _canonical_mapping(agent: Agent) -> dict[sympy.Symbol, sympy.Symbol]:
    params = agent.parameter_symbols
    canon = canonical_symbols(agent.n, len(agent.neighbors), len(params))
    return dict(zip(agent.symbols + params, canon, strict=True))


def _canonical_f(agent: Agent, network: Network) -> sympy.ImmutableMatrix:
    n, degree = agent.n, len(agent.neighbors)
    params = agent.parameter_symbols
    canon = canonical_symbols(n, degree, len(params))
    renamed = dict(zip(params, canon[n + degree * n :], strict=True))
    if isinstance(agent.dynamics, PairwiseCoupling):
        coupling = agent.dynamics
        own_map = {**dict(zip(agent.own_symbols, canon[:n], strict=True)), **renamed}
        total = sympy.Matrix(coupling.self_term.xreplace(own_map))
        template = neighbor_symbols(agent.state, "j")
        for k in range(degree):
            mapping = dict(own_map)
            mapping.update(zip(template, canon[n + k * n : n + (k + 1) * n], strict=True))
            total += coupling.pair.xreplace(mapping)
        return sympy.ImmutableMatrix(total)
    return agent.f.xreplace(_canonical_mapping(agent))


def _canonical_domain(agent: Agent) -> tuple[DomainCondition, ...]:
    mapping = _canonical_mapping(agent)
    return tuple(c.xreplace(mapping) for c in agent.domain)


_Key = tuple[sympy.ImmutableMatrix, int, int, tuple[DomainCondition, ...], int]
_COMPILED: dict[_Key, dict[Quantity, tuple[IntervalProgram, IntervalProgram, int]]] = {}
_POINTS: dict[_Key, dict[Quantity, tuple[IntervalProgram, int]]] = {}
_FLOWS: dict[_Key, IntervalProgram] = {}
_INVARIANT: dict[_Key, tuple[bool, ...]] = {}


@dataclass
class LocalProblem:
    """One canonical f shared by a group of agents, with its compiled interval programs.

    Attributes
    ----------
    f
        f_i in canonical variables.
    agents
        Indices (in the network) of the agents with this f.
    domain
        Its domain conditions, in canonical variables.
    blocks
        For each agent, the network indices of its variable blocks (itself, then its
        neighbours in order), computed once here for every later stage.
    parameters
        Number of uncertain parameters (variables after the states).
    parameter_names
        For each agent, the names of its uncertain parameters, in variable order.
    """

    f: sympy.ImmutableMatrix
    n: int
    degree: int
    agents: list[int] = field(default_factory=list)
    domain: tuple[DomainCondition, ...] = ()
    blocks: dict[int, tuple[int, ...]] = field(default_factory=dict)
    parameters: int = 0
    parameter_names: dict[int, tuple[str, ...]] = field(default_factory=dict)
    _programs: dict[Quantity, tuple[IntervalProgram, IntervalProgram, int]] = field(
        default_factory=dict, repr=False
    )
    _points: dict[Quantity, tuple[IntervalProgram, int]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        # Compiled programs are shared by every LocalProblem with the same canonical f, so
        # re-certifying a network (the next online horizon) does not compile them again.
        self._programs = _COMPILED.setdefault(self._key, {})
        self._points = _POINTS.setdefault(self._key, {})

    @property
    def _key(self) -> _Key:
        return (self.f, self.n, self.degree, self.domain, self.parameters)

    @property
    def key(self) -> _Key:
        """What the problem is: its canonical f, dimensions and domain (hashable)."""
        return self._key

    @property
    def shift_invariant(self) -> tuple[bool, ...]:
        """Per state coordinate c, whether f and its domain conditions are unchanged when
        coordinate c of the agent and of every neighbour is shifted by the same amount.

        Decided symbolically and conservatively: with every neighbour's coordinate c
        written as ``_o{c} + d_k``, the coordinate is invariant when ``_o{c}`` no longer
        occurs (SymPy's automatic simplification cancels it in differences such as
        ``sin(theta_j - theta)``). An expression that is invariant only after expansion or
        trigonometric identities is reported as not invariant, which only forgoes sharing.
        """
        if self._key not in _INVARIANT:
            _INVARIANT[self._key] = tuple(self._invariant_in(c) for c in range(self.n))
        return _INVARIANT[self._key]

    def _invariant_in(self, c: int) -> bool:
        own = sympy.Symbol(f"_o{c}", real=True)
        mapping = {
            sympy.Symbol(f"_n{k}_{c}", real=True): own + sympy.Symbol(f"_d{k}", real=True)
            for k in range(self.degree)
        }
        exprs = [*self.f, *(condition.expr for condition in self.domain)]
        return all(own not in e.xreplace(mapping).free_symbols for e in exprs)

    def flow_program(self) -> IntervalProgram:
        """The interval program of f itself (n outputs), compiled once."""
        if self._key not in _FLOWS:
            _FLOWS[self._key] = IntervalProgram(list(self.f), self.symbols, self.domain)
        return _FLOWS[self._key]

    @property
    def symbols(self) -> tuple[sympy.Symbol, ...]:
        """Canonical variables."""
        return canonical_symbols(self.n, self.degree, self.parameters)

    @property
    def state_variables(self) -> int:
        """Number of state variables, (degree + 1) n; the parameters come after them."""
        return self.n * (self.degree + 1)

    def entries(self, quantity: Quantity) -> list[sympy.Expr]:
        """The expressions whose ranges determine phi for ``quantity``."""
        syms = self.symbols
        if quantity is Quantity.M:
            return [sum((e**2 for e in self.f), sympy.Integer(0))]
        # The Lipschitz constants are in the states only; the parameters are searched over.
        block = syms[: self.n] if quantity is Quantity.L2 else syms[self.n : self.state_variables]
        A = real_jacobian(self.f, list(block))
        G = A * A.T
        return [G[a, b] for a in range(self.n) for b in range(a, self.n)]

    def programs(self, quantity: Quantity) -> tuple[IntervalProgram, IntervalProgram, int]:
        """(box program, point program, number of entries E), compiled once.

        The box program gives the E entries, their gradients (E x m, entry-major) and, for M,
        the upper triangle of the Hessian of phi (for the second-order Taylor form). The
        point program gives the entries and, for M, the gradient of phi. Shared
        subexpressions are computed once per evaluation.
        """
        if quantity not in self._programs:
            entries = self.entries(quantity)
            syms = self.symbols
            grads = [real_diff(e, s) for e in entries for s in syms]
            extra_box: list[sympy.Expr] = []
            if quantity is Quantity.M:
                m = len(syms)
                extra_box = [real_diff(grads[u], syms[v]) for u in range(m) for v in range(u, m)]
            box = IntervalProgram([*entries, *grads, *extra_box], syms, self.domain)
            point, _ = self.point_program(quantity)
            self._programs[quantity] = (box, point, len(entries))
        return self._programs[quantity]

    def point_program(self, quantity: Quantity) -> tuple[IntervalProgram, int]:
        """The point program of :meth:`programs` alone (the entries and, for M, the gradient
        of phi) and its number of entries: what a witness needs, compiled without the box
        program's gradients and Hessian."""
        if quantity not in self._points:
            entries = self.entries(quantity)
            syms = self.symbols
            extra = [real_diff(entries[0], s) for s in syms] if quantity is Quantity.M else []
            program = IntervalProgram([*entries, *extra], syms, self.domain)
            self._points[quantity] = (program, len(entries))
        return self._points[quantity]

    def is_trivial(self, quantity: Quantity) -> bool:
        """Whether phi is identically zero (for example L_1 without neighbours) and f has no
        domain conditions: only then does the quantity need no search (a condition of f must
        be proven on the sets even where phi vanishes, as for ``log(x) - log(x)``)."""
        if self.domain:
            return False
        if quantity is Quantity.L1 and self.degree == 0:
            return True
        return all(e == 0 for e in self.entries(quantity))


def group_agents(network: Network) -> list[LocalProblem]:
    """Group the agents of ``network`` by their canonical f_i (template agents by degree)."""
    groups: dict[object, LocalProblem] = {}
    for index, agent in enumerate(network.agents):
        if isinstance(agent.dynamics, PairwiseCoupling):
            key: object = ("template", id(agent.dynamics), len(agent.neighbors))
            if key not in groups:
                groups[key] = LocalProblem(
                    _canonical_f(agent, network),
                    agent.n,
                    len(agent.neighbors),
                    domain=_canonical_domain(agent),
                    parameters=len(agent.parameter_names),
                )
        else:
            f = _canonical_f(agent, network)
            domain = _canonical_domain(agent)
            key = ("explicit", f, domain, len(agent.neighbors))
            if key not in groups:
                groups[key] = LocalProblem(
                    f,
                    agent.n,
                    len(agent.neighbors),
                    domain=domain,
                    parameters=len(agent.parameter_names),
                )
        groups[key].agents.append(index)
        groups[key].parameter_names[index] = agent.parameter_names
        groups[key].blocks[index] = tuple(neighbor_blocks(network, index))
    return list(groups.values())


def neighbor_blocks(network: Network, index: int) -> Sequence[int]:
    """Agent indices of the variable blocks of agent ``index``: itself, then neighbours."""
    agent = network.agents[index]
    return [index, *(network.index(j) for j in agent.neighbors)]
