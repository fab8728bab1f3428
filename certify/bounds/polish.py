"""Local maximisation of phi over each agent's balls, to raise the attained lower bounds.

A projected gradient ascent with derivatives from CasADi: phi and its gradient in the
variables (for L, phi = lambda_max(G(x)) and its gradient u^T (dG/dx) u at the leading
eigenvector u) are one CasADi function, compiled once per canonical f and quantity and
mapped over the agents of a group. Each iteration tries several step lengths along the
gradient at once, each point moved radially back into its balls and its parameters into
their box, and keeps the best. A constrained solver (IPOPT) found the same points, but
building and solving its program cost 20 to 50 ms a search, more than the searches of a
small network themselves.

The points are only candidates: the branch and bound checks rigorously that they lie in the
set and encloses phi there in interval arithmetic before using them. All agents of a group
are polished together.
"""

from __future__ import annotations

import casadi
import numpy as np

from certify.kernel.casadi_expr import to_casadi
from certify.kernel.local_problem import LocalProblem, Quantity

__all__ = ["polish"]

#: Iterations of the ascent, and the step lengths tried in each (relative to the current one).
ITERATIONS = 24
STEPS = (4.0, 1.0, 0.25, 1 / 16, 1 / 256)

_FUNCTIONS: dict[tuple[object, Quantity], casadi.Function] = {}


def _entries_and_jacobian(problem: LocalProblem, quantity: Quantity) -> casadi.Function:
    """x -> (the entries of phi, their Jacobian in x): for M the one entry |f|^2, for L the
    upper triangle of G = A A^T (compiled once per canonical f and quantity)."""
    key = (problem.key, quantity)
    if key not in _FUNCTIONS:
        syms = problem.symbols
        x = casadi.SX.sym("x", len(syms))
        env = {s: x[k] for k, s in enumerate(syms)}
        entries = casadi.vertcat(*[to_casadi(e, env) for e in problem.entries(quantity)])
        _FUNCTIONS[key] = casadi.Function("phi", [x], [entries, casadi.jacobian(entries, x)])
    return _FUNCTIONS[key]


def _phi_and_gradient(
    problem: LocalProblem, quantity: Quantity, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """phi at each point (rows of ``points``) and its gradient (NaN where undefined)."""
    count, m = points.shape
    function = _entries_and_jacobian(problem, quantity).map(count)
    with np.errstate(all="ignore"):
        entries, jacobian = function(points.T)
    values = np.asarray(entries).T  # (count, E)
    grads = np.asarray(jacobian).reshape(values.shape[1], count, m).transpose(1, 0, 2)
    if quantity is Quantity.M:
        return values[:, 0], grads[:, 0, :]
    n = problem.n
    G = np.zeros((count, n, n))
    D = np.zeros((count, n, n, m))
    k = 0
    for a in range(n):
        for b in range(a, n):
            G[:, a, b] = G[:, b, a] = values[:, k]
            D[:, a, b] = D[:, b, a] = grads[:, k]
            k += 1
    finite = np.asarray(np.isfinite(G).all(axis=(1, 2)))
    _, vectors = np.linalg.eigh(np.where(finite[:, None, None], G, 0.0))
    u = vectors[:, :, -1]
    phi = np.einsum("ka,kab,kb->k", u, G, u)
    grad = np.einsum("ka,kabm,kb->km", u, D, u)
    return np.where(finite, phi, np.nan), grad


def _project(
    points: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    parameter_box: tuple[np.ndarray, np.ndarray] | None,
) -> np.ndarray:
    """Each block moved radially into its ball (just inside), the parameters into the box."""
    agents, blocks, n = centers.shape
    sm = blocks * n
    reps = points.shape[0] // agents
    c = np.tile(centers, (reps, 1, 1))
    r = np.tile(radii, (reps, 1)) * (1 - 1e-12)
    v = points[:, :sm].reshape(-1, blocks, n) - c
    with np.errstate(all="ignore"):
        norm = np.sqrt((v * v).sum(axis=-1))
        scale = np.where(norm > r, r / np.maximum(norm, 1e-300), 1.0)
    out = points.copy()
    out[:, :sm] = (c + v * scale[..., None]).reshape(-1, sm)
    if parameter_box is not None and parameter_box[0].shape[1]:
        lo, hi = (np.tile(b, (reps, 1)) for b in parameter_box)
        out[:, sm:] = np.minimum(np.maximum(out[:, sm:], lo), hi)
    return out


def polish(
    problem: LocalProblem,
    quantity: Quantity,
    centers: np.ndarray,
    radii: np.ndarray,
    starts: np.ndarray,
    parameter_box: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Locally maximise phi from ``starts`` (shape (A, m)) within each agent's balls.

    ``centers`` has shape (A, blocks, n), ``radii`` shape (A, blocks); ``parameter_box``
    (lo, hi), each of shape (A, P), bounds the uncertain parameters (the variables after
    the states). Returns the points found (shape (A, m)); a start whose phi is not finite
    is returned unchanged.
    """
    with np.errstate(all="ignore"):  # an overflowing gradient only ends its agent's ascent
        return _ascend(problem, quantity, centers, radii, starts, parameter_box)


def _ascend(
    problem: LocalProblem,
    quantity: Quantity,
    centers: np.ndarray,
    radii: np.ndarray,
    starts: np.ndarray,
    parameter_box: tuple[np.ndarray, np.ndarray] | None,
) -> np.ndarray:
    agents = starts.shape[0]
    x = _project(starts, centers, radii, parameter_box)
    phi, grad = _phi_and_gradient(problem, quantity, x)
    # The first step moves a distance of a tenth of the balls' size.
    size = np.maximum(radii.max(axis=1), 1e-300)
    length = 0.1 * size / np.maximum(np.linalg.norm(np.nan_to_num(grad), axis=1), 1e-300)
    steps = np.array(STEPS)
    idle = 0
    for _ in range(ITERATIONS):
        usable = np.isfinite(phi) & np.isfinite(grad).all(axis=1)
        if not usable.any():
            break
        trial_length = (length[None, :] * steps[:, None]).ravel()  # (steps * agents,)
        direction = np.where(usable[:, None], np.nan_to_num(grad), 0.0)
        repeat = (len(STEPS), 1)
        trials = np.tile(x, repeat) + trial_length[:, None] * np.tile(direction, repeat)
        trials = _project(trials, centers, radii, parameter_box)
        values, gradients = _phi_and_gradient(problem, quantity, trials)
        values = np.where(np.isfinite(values), values, -np.inf).reshape(len(STEPS), agents)
        best = np.argmax(values, axis=0)
        better = values[best, np.arange(agents)] > np.where(np.isfinite(phi), phi, -np.inf)
        pick = best * agents + np.arange(agents)
        x = np.where(better[:, None], trials[pick], x)
        phi = np.where(better, values[best, np.arange(agents)], phi)
        grad = np.where(better[:, None], gradients.reshape(len(STEPS) * agents, -1)[pick], grad)
        length = np.where(better, trial_length[pick], length / 16)
        # Two rounds in which no agent rose end it: the steps are then down to 2^-16 of
        # the last successful one.
        idle = 0 if better.any() else idle + 1
        if idle >= 2:
            break
    return np.where(np.isfinite(x), x, starts)
