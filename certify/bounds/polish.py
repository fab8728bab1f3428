"""Local maximisation with CasADi (IPOPT) to raise the attained lower bounds.

The polished points are only candidates: the branch and bound checks rigorously that they
lie in the set and encloses phi there in interval arithmetic before using them. All agents
of a group are polished in one NLP: the objective is the sum of their phi, which separates,
so its local maximisers are the agents' own.
"""

from __future__ import annotations

from typing import Any

import casadi
import numpy as np

from certify.kernel.casadi_expr import to_casadi
from certify.kernel.local_problem import LocalProblem, Quantity

__all__ = ["polish"]


def _phi_function(problem: LocalProblem, quantity: Quantity) -> tuple[casadi.Function, int]:
    """phi as a CasADi function of (x, u); u is unused for M (kept for one signature)."""
    n = problem.n
    syms = problem.symbols
    x = casadi.SX.sym("x", len(syms))
    u = casadi.SX.sym("u", n)
    env = {s: x[k] for k, s in enumerate(syms)}
    entries = [to_casadi(e, env) for e in problem.entries(quantity)]
    if quantity is Quantity.M:
        phi = entries[0] + 0 * casadi.sum1(u)
    else:
        phi = 0
        k = 0
        for a in range(n):
            for b in range(a, n):
                phi += entries[k] * u[a] * u[b] * (1 if a == b else 2)
                k += 1
    return casadi.Function("phi", [x, u], [phi]), n


def polish(
    problem: LocalProblem,
    quantity: Quantity,
    centers: np.ndarray,
    radii: np.ndarray,
    starts: np.ndarray,
    max_iter: int = 60,
    parameter_box: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Locally maximise phi from ``starts`` (shape (A, m)) within each agent's balls.

    ``centers`` has shape (A, blocks, n), ``radii`` shape (A, blocks); ``parameter_box``
    (lo, hi), each of shape (A, P), bounds the uncertain parameters (the variables after
    the states). Returns the points found (shape (A, m)); on solver failure the starts are
    returned unchanged.
    """
    agents, blocks, n = centers.shape
    m = starts.shape[1]
    phi, _ = _phi_function(problem, quantity)
    X = casadi.MX.sym("X", m, agents)
    has_u = quantity is not Quantity.M
    U = casadi.MX.sym("U", n, agents) if has_u else casadi.DM.zeros(n, agents)
    values = phi.map(agents)(X, U)
    constraints = []
    for b in range(blocks):
        c = casadi.DM(centers[:, b, :].T)
        d = X[b * n : (b + 1) * n, :] - c
        constraints.append(casadi.sum1(d * d) - casadi.DM(radii[:, b] ** 2).T)
    if has_u:
        constraints.append(casadi.sum1(U * U) - 1)
    g = casadi.vec(casadi.vertcat(*constraints))
    variables = casadi.vertcat(casadi.vec(X), casadi.vec(U)) if has_u else casadi.vec(X)
    x0 = starts.ravel()
    lbx = np.full(m * agents, -np.inf)
    ubx = np.full(m * agents, np.inf)
    if parameter_box is not None and parameter_box[0].shape[1]:
        sm = blocks * n
        lbx.reshape(agents, m)[:, sm:] = parameter_box[0]
        ubx.reshape(agents, m)[:, sm:] = parameter_box[1]
    if has_u:
        x0 = np.concatenate([x0, np.full(n * agents, 1 / np.sqrt(n))])
        lbx = np.concatenate([lbx, np.full(n * agents, -np.inf)])
        ubx = np.concatenate([ubx, np.full(n * agents, np.inf)])
    nlp = {"x": variables, "f": -casadi.sum2(values), "g": g}
    options: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.max_iter": max_iter,
        "ipopt.tol": 1e-10,
        "ipopt.sb": "yes",
        # A NaN on the way (a singular point met while polishing) only ends the polish; the
        # start points are kept, so CasADi need not print a warning about it.
        "show_eval_warnings": False,
    }
    try:
        solver = casadi.nlpsol("polish", "ipopt", nlp, options)
        lbg = -np.inf * np.ones(g.shape[0])
        result = solver(x0=x0, lbg=lbg, ubg=np.zeros(g.shape[0]), lbx=lbx, ubx=ubx)
    except RuntimeError:
        return starts
    sol = np.asarray(result["x"]).ravel()[: m * agents]
    points = sol.reshape(agents, m)
    return np.where(np.isfinite(points), points, starts)
