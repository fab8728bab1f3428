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
from certify.kernel.sets import Ball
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
    #: For one part of L_1 or L_2 (:meth:`block_rows`, :meth:`term_sums`): its matrix, in
    #: the canonical variables of one neighbour (or of the difference); phi = ||row||^2.
    row: sympy.ImmutableMatrix | None = None
    #: Which neighbour's part this problem is (its position among the neighbours), as a
    #: cover's quantity names it: ``L1#k``, ``L2~k``.
    row_of: int | None = None
    #: A block row in the difference d = x_k - x_i alone (degree 0, variables d then the
    #: parameters): its set is the ball B(x0_k - x0_i; r_i + r_k), the exact range of d.
    difference: bool = False
    _programs: dict[Quantity, tuple[IntervalProgram, IntervalProgram, int]] = field(
        default_factory=dict, repr=False
    )
    _points: dict[Quantity, tuple[IntervalProgram, int]] = field(default_factory=dict, repr=False)
    #: block_rows() and term_sums(), derived once (every neighbour's search reads them).
    _parts: dict[Quantity, list[LocalProblem] | None] = field(
        default_factory=dict, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        # Compiled programs are shared by every LocalProblem with the same canonical f, so
        # re-certifying a network (the next online horizon) does not compile them again.
        self._programs = _COMPILED.setdefault(self._key, {})
        self._points = _POINTS.setdefault(self._key, {})

    @property
    def _key(self) -> _Key:
        if self.row is not None:
            return (self.row, self.n, -2 if self.difference else -1, self.domain, self.parameters)
        return (self.f, self.n, self.degree, self.domain, self.parameters)

    def cover_kind(self, quantity: Quantity) -> str:
        """The quantity as a cover names it: ``L1``, ``L2``, or for neighbour k's part
        ``L1#k``, ``L2#k`` (over the two states) and ``L1~k``, ``L2~k`` (over the difference)."""
        if self.row_of is None:
            return quantity.value
        return f"{quantity.value}{'~' if self.difference else '#'}{self.row_of}"

    def block_balls(
        self, index: int, balls: Sequence[Ball], own: Sequence[Ball] | None
    ) -> list[Ball]:
        """The balls agent ``index``'s variable blocks range over: its own (``own``, the
        inflated set, when given) then its neighbours'; for a block row in the difference,
        the one ball B(c_k - c_i; r_i + r_k) of x_k - x_i."""
        mine = own[index] if own is not None else balls[index]
        if not self.difference:
            return [mine, *(balls[j] for j in self.blocks[index][1:])]
        other = balls[self.blocks[index][1]]
        center = tuple(b - a for a, b in zip(mine.center, other.center, strict=True))
        return [Ball(center, mine.radius + other.radius)]

    def block_rows(self) -> list[LocalProblem] | None:
        """One problem per neighbour k whose L_1 is sup ||D_{x_k} f_i|| over (x_i, x_k) alone.

        ||[A_1 ... A_K]||^2 = lambda_max(sum_k A_k A_k^T) <= sum_k ||A_k||^2, so
        L_1 <= (sum_k sup ||A_k||^2)^(1/2); when each block A_k = D_{x_k} f_i depends on the
        own state, neighbour k's and the parameters only, its supremum is over the 2n
        dimensions of (x_i, x_k), or the n of x_k - x_i (dynamics:bound1). None when some
        block depends on another neighbour's state.
        """
        if self.degree < 1 or self.row is not None:
            return None
        if Quantity.L1 not in self._parts:
            n = self.n
            blocks = [
                real_jacobian(self.f, list(self.symbols[n + k * n : n + (k + 1) * n]))
                for k in range(self.degree)
            ]
            self._parts[Quantity.L1] = self._problems_of(blocks)
        return self._parts[Quantity.L1]

    def term_sums(self) -> list[LocalProblem] | None:
        """One problem per neighbour k whose L_2 is sup ||P_k|| over (x_i, x_k) alone, where
        D_{x_i} f_i = sum_k P_k.

        Each entry of D_{x_i} f_i is split into its terms (SymPy's ``Add`` arguments, as
        differentiated): J_0, the terms in no neighbour's state, and J_k, those in neighbour
        k's alone; P_k = J_0 / K + J_k. Then L_2 <= sum_k sup ||P_k|| (the triangle
        inequality; exact when the P_k align, as for a pair coupling's terms), each over
        (x_i, x_k) or x_k - x_i (dynamics:bound2). None when a term reads two neighbours.
        """
        if self.degree < 1 or self.row is not None:
            return None
        if Quantity.L2 not in self._parts:
            self._parts[Quantity.L2] = self._term_parts()
        return self._parts[Quantity.L2]

    def _term_parts(self) -> list[LocalProblem] | None:
        """The problems of :meth:`term_sums`, derived."""
        n, K = self.n, self.degree
        neighbours = [set(self.symbols[n + k * n : n + (k + 1) * n]) for k in range(K)]
        J = real_jacobian(self.f, list(self.symbols[:n]))
        parts = [sympy.zeros(n, n) for _ in range(K)]
        for a in range(n):
            for b in range(n):
                for term in sympy.Add.make_args(J[a, b]):
                    reads = [k for k in range(K) if term.free_symbols & neighbours[k]]
                    if len(reads) > 1:
                        return None
                    for k in reads or range(K):
                        parts[k][a, b] += term if reads else term / K
        return self._problems_of([sympy.ImmutableMatrix(m) for m in parts])

    def _problems_of(self, matrices: list[sympy.ImmutableMatrix]) -> list[LocalProblem] | None:
        """The problems of ``matrices[k]`` (in the own, neighbour k's and the parameters'
        variables only, else None) over agent and neighbour k."""
        syms, n = self.symbols, self.n
        own, params = set(syms[:n]), set(syms[self.state_variables :])
        one = canonical_symbols(n, 1, self.parameters)
        out = []
        for k, A in enumerate(matrices):
            block = syms[n + k * n : n + (k + 1) * n]
            allowed = own | set(block) | params
            if not A.free_symbols <= allowed:
                return None
            rename = dict(zip(block, one[n : 2 * n], strict=True))
            rename.update(zip(syms[self.state_variables :], one[2 * n :], strict=True))
            domain = tuple(
                c.xreplace(rename) for c in self.domain if c.expr.free_symbols <= allowed
            )
            blocks: dict[int, tuple[int, ...]] = {
                i: (b[0], b[1 + k]) for i, b in self.blocks.items()
            }
            row = sympy.ImmutableMatrix(A.xreplace(rename))
            out.append(_row_problem(self, row, domain, blocks, k))
        return out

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
        rows = [] if self.row is None else list(self.row)
        exprs = [*self.f, *rows, *(condition.expr for condition in self.domain)]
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
        # A part problem (block_rows, term_sums) states its matrix: phi = ||row||^2.
        A = self.row if self.row is not None else real_jacobian(self.f, list(block))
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
        if quantity is Quantity.L1 and self.degree == 0 and self.row is None:
            return True
        return all(e == 0 for e in self.entries(quantity))


def _row_problem(
    parent: LocalProblem, row: sympy.ImmutableMatrix, domain: tuple[DomainCondition, ...],
    blocks: dict[int, tuple[int, ...]], k: int,
) -> LocalProblem:  # fmt: skip
    """Neighbour k's block row of ``parent``, in the difference d = x_k - x_i when the block
    and its domain conditions depend on (x_i, x_k) only through it (the common case of pair
    couplings: the range of d over the two balls is one ball, and d carries no dependency
    between the two), else over (x_i, x_k).

    Decided symbolically: with x_k written as x_i + d, x_i must no longer occur.
    """
    n, parameters = parent.n, parent.parameters
    one = canonical_symbols(n, 1, parameters)
    own, other = one[:n], one[n : 2 * n]
    pairs = enumerate(zip(own, other, strict=True))
    step = {b: a + sympy.Symbol(f"_d{c}", real=True) for c, (a, b) in pairs}
    exprs = [*row, *(c.expr for c in domain)]
    zeros = sympy.ImmutableMatrix.zeros(n, 1)
    names = dict(parent.parameter_names)
    if all(not (e.xreplace(step).free_symbols & set(own)) for e in exprs):
        # d takes the own variables' names; the parameters keep theirs.
        to_d = {a: sympy.Integer(0) for a in own} | dict(zip(other, own, strict=True))
        d_row = sympy.ImmutableMatrix(row.xreplace(to_d))
        d_domain = tuple(c.xreplace(to_d) for c in domain)
        return LocalProblem(zeros, n, 0, list(parent.agents), d_domain, blocks, parameters,
                            names, d_row, k, True)  # fmt: skip
    return LocalProblem(zeros, n, 1, list(parent.agents), domain, blocks, parameters, names,
                        row, k)  # fmt: skip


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
