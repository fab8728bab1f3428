"""The parts of L_1 and L_2 a bound by parts is over, found again by the checker.

A certificate may prove L_1 by block rows (upper^2 >= sum_k of its blocks' squares: each
block A_k = D_{x_k} f_i bounded over the agent's and neighbour k's sets alone) and L_2 by
term sums (upper >= sum_k sup ||P_k|| over D_{x_i} f_i = sum_k P_k). Which parts there are
is decided here, on the checker's own derivative: a part must read the own state, neighbour
k's and the parameters only; over the difference d = x_k - x_i (kind ``~``), it must read
(x_i, x_k) through d alone, and its set is then the ball B(x0_k - x0_i; r_i + r_k).
"""

from __future__ import annotations

from fractions import Fraction

import sympy

from dynamics import DomainCondition, Network, real_jacobian

__all__ = ["block_kind", "canonical_symbols", "cover_centers", "part"]


def canonical_symbols(n: int, degree: int, parameters: int = 0) -> tuple[sympy.Symbol, ...]:
    """The variables of a bound: ``o0..`` for the own state, ``n{k}_{c}`` for neighbour k,
    then ``p0..`` for the agent's uncertain parameters in the order of their names."""
    own = [sympy.Symbol(f"o{c}", real=True) for c in range(n)]
    nbr = [sympy.Symbol(f"n{k}_{c}", real=True) for k in range(degree) for c in range(n)]
    par = [sympy.Symbol(f"p{k}", real=True) for k in range(parameters)]
    return tuple(own + nbr + par)


def cover_centers(network: Network, index: int, kind: str) -> list[list[Fraction]]:
    """The centres of the balls a cover of agent ``index``'s ``kind`` is over: the agent's
    X_0, then its neighbours' (``L1#k``: neighbour k's alone; ``L1~k``: the one ball of the
    difference x_k - x_i, centred at x0_k - x0_i)."""
    agent = network.agents[index]
    found = block_kind(kind, len(agent.neighbors))
    if found is None:
        return [list(network.agents[b].x0) for b in [index, *map(network.index, agent.neighbors)]]
    _, k, difference = found
    other = network.agent(agent.neighbors[k]).x0
    if difference:
        return [[b - a for a, b in zip(agent.x0, other, strict=True)]]
    return [list(agent.x0), list(other)]


def block_kind(kind: str, degree: int) -> tuple[str, int, bool] | None:
    """(quantity, k, in the difference) for a part ``L1#k``, ``L1~k``, ``L2#k`` or ``L2~k``
    with 0 <= k < degree; None for a quantity that is not a part.

    Raises
    ------
    ValueError
        For any other name with a ``#`` or a ``~``.
    """
    mark = "~" if "~" in kind else "#" if "#" in kind else ""
    if not mark:
        return None
    head, _, tail = kind.partition(mark)
    if head not in ("L1", "L2") or not tail.isdigit() or not int(tail) < degree:
        raise ValueError(f"{kind!r} names no part of L1 or L2 (the agent has {degree} neighbours).")
    return head, int(tail), mark == "~"


def _term_part(
    f: sympy.ImmutableMatrix, syms: tuple[sympy.Symbol, ...], n: int, K: int, k: int
) -> sympy.ImmutableMatrix | None:
    """P_k = J_0 / K + J_k of D_{x_i} f (see :func:`part`); None when a term
    of an entry reads two neighbours."""
    blocks = [set(syms[n + m * n : n + (m + 1) * n]) for m in range(K)]
    J = real_jacobian(f, list(syms[:n]))
    out = sympy.zeros(n, n)
    for a in range(n):
        for b in range(n):
            for term in sympy.Add.make_args(J[a, b]):
                reads = [m for m in range(K) if term.free_symbols & blocks[m]]
                if len(reads) > 1:
                    return None
                if not reads:
                    out[a, b] += term / K
                elif reads[0] == k:
                    out[a, b] += term
    return sympy.ImmutableMatrix(out)


def part(
    f: sympy.ImmutableMatrix, domain: tuple[DomainCondition, ...], n: int, degree: int,
    parameters: int, quantity: str, k: int, difference: bool = False,
) -> tuple[sympy.ImmutableMatrix, tuple[DomainCondition, ...]] | None:  # fmt: skip
    """Neighbour k's part of L_1 or L_2 in the variables of the agent and neighbour k
    alone (own, ``n0_*``, parameters), with f's domain conditions in those variables;
    None when it depends on another neighbour's state (decided on the checker's own
    derivative). The part of L_1 is the block D_{x_k} f_i; that of L_2 is
    P_k = J_0 / K + J_k, with J_k the terms (SymPy's ``Add`` arguments) of the entries
    of D_{x_i} f_i that read neighbour k and J_0 those that read none, so that
    D_{x_i} f_i = sum_k P_k (None when a term reads two neighbours).

    With ``difference``, the same in the variables (d, parameters) of d = x_k - x_i
    (d named ``o*``), None unless the block and those conditions depend on (x_i, x_k)
    through d alone: with x_k written as x_i + d, x_i must no longer occur.
    """
    syms = canonical_symbols(n, degree, parameters)
    one = canonical_symbols(n, 1, parameters)
    block = syms[n + k * n : n + (k + 1) * n]
    states = n * (degree + 1)
    A = real_jacobian(f, list(block)) if quantity == "L1" else _term_part(f, syms, n, degree, k)
    allowed = set(syms[:n]) | set(block) | set(syms[states:])
    if A is None or not A.free_symbols <= allowed:
        return None
    rename = dict(zip(block, one[n : 2 * n], strict=True))
    rename.update(zip(syms[states:], one[2 * n :], strict=True))
    row = sympy.ImmutableMatrix(A.xreplace(rename))
    row_domain = tuple(c.xreplace(rename) for c in domain if c.expr.free_symbols <= allowed)
    if not difference:
        return row, row_domain
    own, other = one[:n], one[n : 2 * n]
    shift = {b: a + sympy.Symbol(f"d{c}", real=True) for c, (a, b) in
             enumerate(zip(own, other, strict=True))}  # fmt: skip
    if any(
        e.xreplace(shift).free_symbols & set(own) for e in [*row, *(c.expr for c in row_domain)]
    ):
        return None
    to_d = {a: sympy.Integer(0) for a in own} | dict(zip(other, own, strict=True))
    return (
        sympy.ImmutableMatrix(row.xreplace(to_d)),
        tuple(c.xreplace(to_d) for c in row_domain),
    )
