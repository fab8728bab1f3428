"""Every agent's f_i, evaluated in floating point (simulation) and in interval arithmetic.

Agents that share a canonical f (all agents of a pairwise template with the same number of
neighbours) share one compiled numeric function and one interval program; a batch of
points for many agents of a group is one vectorised call.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction

import numpy as np
import sympy

from certify.kernel.interval_program import IntervalProgram
from certify.kernel.local_problem import LocalProblem, group_agents
from certify.numbers import binary64_enclosure, next_down, next_up
from dynamics import Network

__all__ = ["AgentFlows", "enclose_flow"]

FloatArray = np.ndarray

_NUMERIC: dict[tuple[sympy.ImmutableMatrix, int], Callable[..., list[object]]] = {}


class AgentFlows:
    """f_i of every agent of a network, grouped by canonical form.

    Attributes
    ----------
    groups
        The agent groups (see :func:`certify.kernel.local_problem.group_agents`).
    blocks
        blocks[i]: agent indices of the variable blocks of f_i (i, then its neighbours).
    """

    def __init__(self, network: Network) -> None:
        self.network = network
        self.n = network.n
        self.groups: list[LocalProblem] = group_agents(network)
        self.group_of: dict[int, LocalProblem] = {i: g for g in self.groups for i in g.agents}
        blocks = {i: g.blocks[i] for g in self.groups for i in g.agents}
        self.blocks: list[list[int]] = [list(blocks[i]) for i in range(len(network.agents))]

    def _numeric(self, group: LocalProblem) -> Callable[..., list[object]]:
        # SymPy prints the (whitelisted, parsed) expressions as NumPy code; no spec text is
        # ever evaluated.
        key = (group.f, group.degree)
        if key not in _NUMERIC:
            _NUMERIC[key] = sympy.lambdify(list(group.symbols), list(group.f), modules="numpy")
        return _NUMERIC[key]

    def evaluate(self, states: FloatArray, neighbours: FloatArray | None = None) -> FloatArray:
        """f_i(x_i, x_j) for every agent: states (S, N, n) -> (S, N, n).

        With ``neighbours`` (S, N, n), agent i's own state is read from ``states`` and its
        neighbours' from ``neighbours`` (as for the reference trajectories).
        """
        out = np.empty_like(states)
        others = states if neighbours is None else neighbours
        for g in self.groups:
            idx = np.array(g.agents)
            blocks = np.array([self.blocks[i] for i in g.agents])  # (A, D + 1)
            own = states[:, idx, None, :]
            rest = others[:, blocks[:, 1:], :]
            z = np.concatenate([own, rest], axis=2).reshape(states.shape[0], len(idx), -1)
            cols = [z[..., k] for k in range(z.shape[-1])]
            values = self._numeric(g)(*cols)
            for c, v in enumerate(values):
                out[:, idx, c] = np.broadcast_to(np.asarray(v, dtype=float), z.shape[:2])
        return out

    def evaluate_agent(self, i: int, own: FloatArray, neighbours: FloatArray) -> FloatArray:
        """f_i at a batch of points: own (B, n), neighbours (B, D n) -> (B, n)."""
        g = self.group_of[i]
        z = np.concatenate([own, neighbours], axis=1)
        values = self._numeric(g)(*[z[:, k] for k in range(z.shape[1])])
        return np.stack(
            [np.broadcast_to(np.asarray(v, dtype=float), (z.shape[0],)) for v in values], axis=1
        )

    def program(self, i: int) -> IntervalProgram:
        """The interval program of f_i (canonical variables: own, then neighbours)."""
        return self.group_of[i].flow_program()


def enclose_flow(
    program: IntervalProgram,
    x_lo: FloatArray,
    x_hi: FloatArray,
    y_lo: FloatArray,
    y_hi: FloatArray,
    duration: Fraction,
    steps: int = 128,
) -> tuple[FloatArray, FloatArray]:
    """A validated enclosure of chi(duration) for d chi/dt = f(chi, y), chi(0) in [x_lo, x_hi].

    Neighbour states y are constant boxes (the reference points of their cells, as in
    (reference:trajectory)). Each step of length h finds an a-priori box B with
    X + [0, h] F(B) inside B (Picard-Lindelöf: the solution stays in B over the step), then
    encloses chi(t + h) in (X + h F(B)) ∩ B. Every operation rounds outward.

    Parameters
    ----------
    program
        Interval program of f (variables: chi, then y).
    x_lo, x_hi
        Initial boxes, shape (B, n).
    y_lo, y_hi
        Neighbour boxes, shape (B, D n).
    duration
        The time dt, exactly.
    steps
        Number of steps.

    Returns
    -------
    lo, hi
        Boxes of shape (B, n) that contain chi(duration) for every initial state and y.

    Raises
    ------
    ArithmeticError
        When f is undefined on an a-priori box or no a-priori box is found.
    """
    h_lo, h_hi = binary64_enclosure(duration / steps)
    X_lo, X_hi = np.array(x_lo, dtype=float), np.array(x_hi, dtype=float)

    def f(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
        batch = program.evaluate(np.concatenate([lo, y_lo], 1), np.concatenate([hi, y_hi], 1))
        if batch.invalid.any():
            label = program.labels[int(batch.fault[batch.invalid][0])]
            raise ArithmeticError(f"f is not defined on an enclosure box (at {label}).")
        return batch.lo, batch.hi

    F_lo: FloatArray | None = None
    F_hi: FloatArray | None = None
    for _ in range(steps):
        if F_lo is None or F_hi is None:
            F_lo, F_hi = f(X_lo, X_hi)
        # After the first step, f's range over the previous a-priori box serves as the guess
        # of its range over the next one (f changes little in one step): one evaluation of f
        # per step instead of two, and the guess is verified below like any other.
        A_lo = next_down(X_lo + np.minimum(0.0, next_down(h_hi * F_lo)))
        A_hi = next_up(X_hi + np.maximum(0.0, next_up(h_hi * F_hi)))
        pad = 0.5 * (A_hi - A_lo) + 1e-12 * (1.0 + np.abs(A_lo) + np.abs(A_hi))
        B_lo, B_hi = A_lo - pad, A_hi + pad
        for _attempt in range(30):
            G_lo, G_hi = f(B_lo, B_hi)
            C_lo = next_down(X_lo + np.minimum(0.0, next_down(h_hi * G_lo)))
            C_hi = next_up(X_hi + np.maximum(0.0, next_up(h_hi * G_hi)))
            ok = (C_lo >= B_lo) & (C_hi <= B_hi)
            if ok.all():
                break
            grow = 0.5 * (B_hi - B_lo)
            B_lo = np.where(ok, B_lo, np.minimum(B_lo, C_lo) - grow)
            B_hi = np.where(ok, B_hi, np.maximum(B_hi, C_hi) + grow)
        else:
            raise ArithmeticError("No a-priori enclosure found; the step is too long for f.")
        # chi(t + h) = chi(t) + integral of f over the step, in X + [h_lo, h_hi] * F(B).
        P_lo = np.minimum(next_down(h_lo * G_lo), next_down(h_hi * G_lo))
        P_hi = np.maximum(next_up(h_lo * G_hi), next_up(h_hi * G_hi))
        X_lo = np.maximum(next_down(X_lo + P_lo), B_lo)
        X_hi = np.minimum(next_up(X_hi + P_hi), B_hi)
        F_lo, F_hi = G_lo, G_hi
    return X_lo, X_hi
