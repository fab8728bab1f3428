"""Closed-loop validation of a certificate: integrate the feedback law, check the promises.

For each sampled transition every agent starts in a cell of R_i([0,T-dt]) at a point x_i0
of it, and aims at a target point x in the guaranteed ball B(c; r_i - w) around its
reference trajectory's end chi_i(dt) (see :mod:`certify.abstraction.transition_system`).
All agents then run the hybrid feedback law of Section 4 at the same time
(feedback:ki1..3, vector:wi)

    v_i = f_i(chi_i(t), x_{l_j,G}) - f_i(x_i, x_j) + (x_{l_i,G} - x_i0)/dt + lambda(i) w_i,
    w_i = (x - chi_i(dt)) / (lambda(i) dt),

and the coupled system is integrated with scipy's DOP853 (relative tolerance 1e-10; the
reference trajectories alone at 1e-12, and their difference estimates the integration
error). The theorem promises, and the simulation checks at 201 equally spaced times of the
step: |v_i(t)| < v_max(i), x_i stays in R_i([0,T]), and x_i(dt) = x, in the target cell.
Half of the samples are adversarial: x_i0 at the cell corner farthest from the reference
point and targets at the edge of the ball, so neighbours move about as fast as allowed.

This is evidence, not proof: |v_i| is checked at sampled times along trajectories.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np
from scipy.integrate import solve_ivp

from certify.abstraction.cells import Cell
from certify.abstraction.transition_system import Abstraction
from certify.cluster import Executor, InProcess

__all__ = ["ClosedLoop", "Simulation", "Violation", "closed_loop", "simulate"]


@dataclass(frozen=True)
class Violation:
    """A broken promise: which transition (with the run's seed), agent, what, by how much.

    ``parameters`` spells the plant's parameter point of the transition (empty when the
    network has no uncertain parameters).
    """

    transition: int
    agent: str
    kind: str
    value: float
    detail: str
    parameters: str = ""


@dataclass
class Simulation:
    """What a closed-loop simulation observed."""

    transitions: int
    seed: int
    adversarial: int
    worst_ratio: float = 0.0
    worst_at: tuple[int, str] = (-1, "")
    max_target_error: float = 0.0
    integration_error: float = 0.0
    min_reach_margin: float = math.inf
    violations: list[Violation] = field(default_factory=list)
    seconds: float = 0.0
    points: list[dict[str, float]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Whether no promise was broken."""
        return not self.violations


def _unit(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    u = rng.normal(size=shape)
    out: np.ndarray = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return out


_Boxes = dict[tuple[int, Cell], tuple[np.ndarray, ...]]

#: Nodes of a step whose promises are checked with one evaluation of f.
NODES_PER_EVALUATION = 16


def _cell_box(ab: Abstraction, i: int, cell: Cell, cache: _Boxes) -> tuple[np.ndarray, ...]:
    """Cell box lo, hi, reference point (nearest) and its outward-rounded box, as floats.

    The box is only where points are sampled (each sample is located again), so a whole
    cube's box is computed in floating point; the reference point is exact.
    """
    key = (i, cell)
    if key not in cache:
        d = ab.cells[i]
        if cell.sub is None:
            center = np.array([float(x) for x in d.center])
            k = np.array(cell.cube, dtype=float)
            lo_f, hi_f = center + (k - 0.5) * float(d.h), center + (k + 0.5) * float(d.h)
        else:
            lo, hi = d.box(cell)
            lo_f = np.array([float(x) for x in lo])
            hi_f = np.array([float(x) for x in hi])
        ref_lo, ref_hi = ab.reference_box(i, cell)
        cache[key] = (
            lo_f,
            hi_f,
            np.array([float(x) for x in ab.reference(i, cell)]),
            np.array(ref_lo),
            np.array(ref_hi),
        )
    return cache[key]


def _point_in_cell(
    ab: Abstraction, i: int, cell: Cell, rng: np.random.Generator, corner: bool, cache: _Boxes
) -> tuple[float, ...]:
    d = ab.cells[i]
    lo, hi, ref = _cell_box(ab, i, cell, cache)[:3]
    if corner:
        # The corner farthest from the reference point, pulled 1e-6 of the way inwards.
        best: tuple[float, tuple[float, ...]] | None = None
        for bits in np.ndindex(*([2] * d.n)):
            q = np.where(np.array(bits, dtype=bool), hi, lo)
            p = tuple(float(v) for v in q + (ref - q) * 1e-6)
            if d.locate_float(p) == cell:
                dist = float(np.sum((np.array(p) - ref) ** 2))
                if best is None or dist > best[0]:
                    best = (dist, p)
        if best is not None:
            return best[1]
    for _ in range(64):
        p = tuple(float(v) for v in lo + (hi - lo) * rng.random(d.n))
        if d.locate_float(p) == cell:
            return p
    return tuple(float(v) for v in ref)


def _integrate(
    f: Callable[[float, np.ndarray], np.ndarray],
    y0: np.ndarray,
    dt: float,
    nodes: np.ndarray,
    rtol: float,
) -> np.ndarray:
    """Solve y' = f(t, y) over [0, dt] for a whole batch with scipy's DOP853; y at ``nodes``."""
    shape = y0.shape
    sol = solve_ivp(
        lambda t, z: f(t, z.reshape(shape)).ravel(),
        (0.0, dt),
        y0.ravel(),
        method="DOP853",
        rtol=rtol,
        atol=1e-13,
        t_eval=nodes,
    )
    if not sol.success:
        raise ArithmeticError(f"The integrator failed: {sol.message}")
    out: np.ndarray = sol.y.T.reshape((len(nodes), *shape))
    return out


@dataclass(frozen=True)
class _BatchTask:
    """Transitions ``first`` .. ``first + count - 1``, sampled from their own random stream."""

    index: int
    first: int
    count: int
    seed: int
    adversarial: float
    steps: int
    values: tuple[tuple[str, Fraction], ...] = ()


def _run_batch(ab: Abstraction, task: _BatchTask) -> Simulation:
    """One batch's observations (its own stream: ``default_rng([seed, index])``).

    With a parameter point, the plant (and the controller, which knows it) is realised at
    it; realised plants are kept with ``ab`` for the batches that share the point.
    """
    part = Simulation(task.count, task.seed, 0)
    rng = np.random.default_rng([task.seed, task.index])
    boxes = _worker_boxes(ab)
    plant = ab
    if task.values:
        cache: dict[tuple[tuple[str, Fraction], ...], Abstraction]
        cache = ab.__dict__.setdefault("_realised", {})
        if task.values not in cache:
            cache[task.values] = ab.realised(dict(task.values))
        plant = cache[task.values]
        part.points.append({k: float(v) for k, v in task.values})
    _batch(plant, task.count, task.first, rng, task.adversarial, task.steps, part, boxes)
    if task.values:
        where = ", ".join(f"{k} = {float(v):.6g}" for k, v in task.values)
        part.violations = [replace(v, parameters=where) for v in part.violations]
    return part


def _worker_boxes(ab: Abstraction) -> _Boxes:
    """The cell boxes this process has computed for ``ab`` (kept with it, not pickled)."""
    boxes: _Boxes = ab.__dict__.setdefault("_simulation_boxes", {})
    return boxes


def _merge(result: Simulation, part: Simulation) -> None:
    """Add a batch's observations to ``result`` (batches merged in order)."""
    result.adversarial += part.adversarial
    if part.worst_ratio > result.worst_ratio:
        result.worst_ratio, result.worst_at = part.worst_ratio, part.worst_at
    result.max_target_error = max(result.max_target_error, part.max_target_error)
    result.integration_error = max(result.integration_error, part.integration_error)
    result.min_reach_margin = min(result.min_reach_margin, part.min_reach_margin)
    result.violations.extend(part.violations)
    result.points.extend(p for p in part.points if p not in result.points)


def simulate(
    ab: Abstraction,
    transitions: int = 1000,
    seed: int = 0,
    adversarial: float = 0.5,
    steps: int = 200,
    batch: int = 2000,
    executor: Executor | None = None,
    parameters: Mapping[str, Fraction] | None = None,
) -> Simulation:
    """Sample and integrate ``transitions`` closed-loop transitions; see the module doc.

    The transitions are integrated in batches (all agents of all transitions of a batch at
    once), each batch with its own random stream derived from ``seed`` and its number, so
    the batches can run anywhere (``executor``, default this process) and the result is the
    same.

    When the certified network has parameter ranges, each batch draws the plant's true
    parameters: the corners of the box P first (at most 16), then uniform points of P
    (at least 4 such batches when there are enough transitions); ``parameters`` fixes them
    instead (values outside P are allowed: they test a plant the certificate does not
    cover). The controller uses the realised values too.
    """
    start = time.perf_counter()
    result = Simulation(transitions, seed, 0)
    # At most about 50,000 states per batch keep the stored path (201 nodes) small.
    per_batch = max(1, min(batch, 50_000 // (len(ab.network.agents) * ab.network.n)))
    draws = _parameter_points(ab, seed, parameters)
    if len(draws) > 1:  # at least one batch per drawn point, of even sizes
        count = max(-(-transitions // per_batch), min(transitions, len(draws)))
        edges = [transitions * k // count for k in range(count + 1)]
    else:
        edges = [*range(0, transitions, per_batch), transitions]
        count = len(edges) - 1
    tasks = [
        _BatchTask(
            k,
            edges[k],
            edges[k + 1] - edges[k],
            seed,
            adversarial,
            steps,
            draws[k] if k < len(draws) else _uniform_point(ab, seed, k),
        )
        for k in range(count)
        if edges[k + 1] > edges[k]
    ]
    if not ab.certified_network.ranges and parameters is None:
        tasks = [replace(t, values=()) for t in tasks]
    for part in (executor or InProcess()).map(_run_batch, ab, tasks):
        _merge(result, part)
    result.seconds = time.perf_counter() - start
    return result


_Point = tuple[tuple[str, Fraction], ...]

#: Corners of the parameter box drawn at most, and uniform points after them.
MAX_CORNERS = 16
UNIFORM_DRAWS = 4


def _parameter_points(
    ab: Abstraction, seed: int, fixed: Mapping[str, Fraction] | None
) -> list[_Point]:
    """The plant's parameter points of the first batches (one each)."""
    ranges = ab.certified_network.ranges
    if fixed is not None:
        return [tuple(sorted((k, Fraction(v)) for k, v in fixed.items()))]
    if not ranges:
        return [()]
    names = list(ranges)
    corners = [
        tuple((k, ranges[k][b]) for k, b in zip(names, bits, strict=True))
        for bits in itertools.product((0, 1), repeat=len(names))
    ]
    if len(corners) > MAX_CORNERS:
        rng = np.random.default_rng([seed, 1 << 20])
        chosen = rng.choice(len(corners), MAX_CORNERS, replace=False)
        corners = [corners[int(c)] for c in sorted(chosen)]
    return corners + [_uniform_point(ab, seed, len(corners) + k) for k in range(UNIFORM_DRAWS)]


def _uniform_point(ab: Abstraction, seed: int, index: int) -> _Point:
    """A uniform point of the parameter box, from the stream of batch ``index``."""
    ranges = ab.certified_network.ranges
    if not ranges:
        return ()
    rng = np.random.default_rng([seed, index, 1 << 20])
    point = []
    for k, (lo, hi) in ranges.items():
        x = Fraction(float(lo + (hi - lo) * Fraction(float(rng.random()))))
        point.append((k, min(max(x, lo), hi)))
    return tuple(point)


def _sample_starts(
    ab: Abstraction, S: int, rng: np.random.Generator, hard: np.ndarray, boxes: _Boxes
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each transition's start points x_i0 and reference points (with boxes).

    When some agent's initial state is uncertain (x0_radius > 0), a quarter of the
    non-adversarial transitions start the whole network in its initial sets: each x_i0
    uniform in the closed ball B(X_i0; x0_radius(i)).
    """
    N, n = len(ab.network.agents), ab.network.n
    centers = np.array([[float(x) for x in d.center] for d in ab.cells])
    X0 = np.empty((S, N, n))
    REF = np.empty((S, N, n))
    REF_LO = np.empty((S, N, n))
    REF_HI = np.empty((S, N, n))
    radii = [float(a.x0_radius) for a in ab.network.agents]
    initial = (~hard) & (rng.random(S) < 0.25) if any(radii) else np.zeros(S, dtype=bool)
    for i in range(N):
        d = ab.cells[i]
        u = _unit(rng, (S, n)) * (rng.random((S, 1)) ** (1 / n))
        pts = centers[i] + u * float(d.inner) * (1 - 1e-9)
        starts = pts
        if initial.any():  # (no draws otherwise: runs of point starts stay as they were)
            x0 = np.array([float(x) for x in ab.network.agents[i].x0])
            starts = x0 + _unit(rng, (S, n)) * (rng.random((S, 1)) ** (1 / n)) * radii[i]
        home = d.locate(d.center)
        for s in range(S):
            if initial[s]:
                cell = d.locate_float(tuple(float(x) for x in starts[s])) or home
                X0[s, i] = starts[s]
            else:
                cell = d.locate_float(tuple(float(x) for x in pts[s])) or home
                if cell.layer != 0:
                    cell = home
                X0[s, i] = _point_in_cell(ab, i, cell, rng, bool(hard[s]), boxes)
            _, _, REF[s, i], REF_LO[s, i], REF_HI[s, i] = _cell_box(ab, i, cell, boxes)
    return X0, REF, REF_LO, REF_HI


def _sample_targets(
    ab: Abstraction,
    S: int,
    done: int,
    rng: np.random.Generator,
    hard: np.ndarray,
    LO: np.ndarray,
    HI: np.ndarray,
    result: Simulation,
) -> tuple[np.ndarray, list[list[Cell | None]]]:
    """Each transition's target points in the guaranteed balls, and their cells."""
    net = ab.network
    N, n = len(net.agents), net.n
    centers = np.array([[float(x) for x in d.center] for d in ab.cells])
    TARGET = np.empty((S, N, n))
    target_cells: list[list[Cell | None]] = [[None] * S for _ in range(N)]
    for i in range(N):
        lo, hi = LO[:, i], HI[:, i]
        # The guaranteed ball B(c; r_i - w): c the box centre, w its half-diagonal. In
        # floating point with a relative margin of 1e-3 (rho <= 0.999) the target stays
        # strictly inside it.
        rho = np.where(hard, 0.999, 0.999 * rng.random(S) ** (1 / n))
        u = _unit(rng, (S, n))
        c = (lo + hi) / 2
        w = np.linalg.norm(hi - lo, axis=1) / 2 * (1 + 1e-12)
        radius = np.maximum(float(ab.r[i]) - w, 0.0)
        TARGET[:, i] = c + (rho * radius)[:, None] * u
        for s in range(S):
            x = tuple(float(v) for v in TARGET[s, i])
            target_cells[i][s] = ab.cells[i].locate_float(x)
            if target_cells[i][s] is None:
                result.violations.append(
                    Violation(done + s, net.agents[i].name, "target outside R_i([0,T])",
                              float(np.linalg.norm(TARGET[s, i] - centers[i])),
                              "the guaranteed ball leaves the reach set"))  # fmt: skip
    return TARGET, target_cells


@dataclass
class ClosedLoop:
    """One closed-loop step of S network states: what :func:`closed_loop` integrated.

    Attributes
    ----------
    path
        (steps + 1, 2, S, N, n): at each node, the states x (index 0) and the reference
        trajectories chi (index 1).
    worst
        (S, N): the largest |v_i(t)| / v_max(i) over the nodes.
    chi_end
        (S, N, n): chi_i(dt) integrated alone at the tight tolerance.
    """

    path: np.ndarray
    worst: np.ndarray
    chi_end: np.ndarray


def closed_loop(
    ab: Abstraction, X0: np.ndarray, REF: np.ndarray, TARGET: np.ndarray, steps: int
) -> ClosedLoop:
    """Integrate every agent under its feedback law for one step, for S network states.

    ``X0`` (S, N, n) are the start points, ``REF`` the reference points of their cells and
    ``TARGET`` the target points; the law is (feedback:ki1..3) with the neighbours'
    references frozen (see the module docstring). The inputs are evaluated at ``steps`` + 1
    equally spaced nodes of [0, dt].
    """
    v_max = np.array([float(a.v_max) for a in ab.network.agents])
    dt = float(ab.dt)
    S = X0.shape[0]
    N = X0.shape[1]
    # Pass 1: the reference trajectories chi_i (neighbours frozen at their references).
    nodes = np.linspace(0.0, dt, steps + 1)

    def chi_rhs(_t: float, chi: np.ndarray) -> np.ndarray:
        return ab.flows.evaluate(chi, REF)

    chi_T = _integrate(chi_rhs, REF, dt, nodes[-1:], rtol=1e-12)[-1]
    drift = (REF - X0) / dt + (TARGET - chi_T) / dt

    def joint_rhs(_t: float, y: np.ndarray) -> np.ndarray:
        g = ab.flows.evaluate(y[1], REF)
        return np.stack([g + drift, g])

    # Pass 2: every agent under its feedback law at once; the checks run at every node.
    path = _integrate(joint_rhs, np.stack([X0, REF]), dt, nodes, rtol=1e-10)
    worst = np.zeros((S, N))
    # NODES_PER_EVALUATION nodes at once: that many times S network states per call of f.
    for first in range(0, path.shape[0], NODES_PER_EVALUATION):
        x = path[first : first + NODES_PER_EVALUATION, 0]
        chi = path[first : first + NODES_PER_EVALUATION, 1]
        k = x.shape[0]
        refs = np.broadcast_to(REF, (k, *REF.shape)).reshape(k * S, N, -1)
        v = ab.flows.evaluate(chi.reshape(k * S, N, -1), refs) - ab.flows.evaluate(
            x.reshape(k * S, N, -1)
        )
        v = v.reshape(x.shape) + drift
        np.maximum(worst, np.max(np.linalg.norm(v, axis=3), axis=0) / v_max, out=worst)
    return ClosedLoop(path, worst, chi_T)


def _batch(
    ab: Abstraction,
    S: int,
    done: int,
    rng: np.random.Generator,
    adversarial: float,
    steps: int,
    result: Simulation,
    boxes: _Boxes,
) -> None:
    """Sample, integrate and check S transitions (numbered from ``done``) into ``result``."""
    net = ab.network
    N = len(net.agents)
    centers = np.array([[float(x) for x in d.center] for d in ab.cells])
    outer = np.array([float(d.outer) for d in ab.cells])
    hard = rng.random(S) < adversarial
    result.adversarial += int(hard.sum())
    X0, REF, REF_LO, REF_HI = _sample_starts(ab, S, rng, hard, boxes)
    LO, HI = ab.enclose_all(REF_LO, REF_HI)
    TARGET, target_cells = _sample_targets(ab, S, done, rng, hard, LO, HI, result)
    loop = closed_loop(ab, X0, REF, TARGET, steps)
    outside = (loop.chi_end < LO - 1e-12) | (loop.chi_end > HI + 1e-12)
    for s, i in zip(*np.nonzero(outside.any(axis=2)), strict=True):
        result.violations.append(
            Violation(done + int(s), net.agents[int(i)].name, "enclosure",
                      float(np.max(np.abs(loop.chi_end[s, i] - (LO[s, i] + HI[s, i]) / 2))),
                      "the integrated chi_i(dt) left its validated enclosure"))  # fmt: skip
    path, worst, chi_T = loop.path, loop.worst, loop.chi_end
    margin = np.min(outer - np.linalg.norm(path[:, 0] - centers, axis=3), axis=0)
    final = path[-1]
    # The joint pass integrates chi again at the looser tolerance: the difference estimates
    # its integration error.
    err = float(np.max(np.abs(final[1] - chi_T)))
    result.integration_error = max(result.integration_error, err)
    x_T = final[0]
    miss = np.linalg.norm(x_T - TARGET, axis=2)
    tol = 1e-8 * (1 + float(np.max(np.abs(TARGET)))) + 100 * err
    for s, i in zip(*np.nonzero(worst >= 1.0), strict=True):
        result.violations.append(
            Violation(done + int(s), net.agents[int(i)].name, "|v| >= v_max",
                      float(worst[s, i]), "|v_i(t)| / v_max(i) along the step"))  # fmt: skip
    for s, i in zip(*np.nonzero(margin <= 0), strict=True):
        result.violations.append(
            Violation(done + int(s), net.agents[int(i)].name, "left R_i([0,T])",
                      float(-margin[s, i]), "distance outside the reach ball"))  # fmt: skip
    for s, i in zip(*np.nonzero(miss > tol), strict=True):
        result.violations.append(
            Violation(done + int(s), net.agents[int(i)].name, "missed target",
                      float(miss[s, i]), "|x_i(dt) - target|"))  # fmt: skip
    for i in range(N):
        for s in range(S):
            want = target_cells[i][s]
            if want is None or miss[s, i] <= tol:
                continue
            got = ab.cells[i].locate_float(tuple(float(v) for v in x_T[s, i]))
            if got != want:
                result.violations.append(
                    Violation(done + s, net.agents[i].name, "wrong cell", float(miss[s, i]),
                              f"ended in {got.key() if got else 'no cell'}, "
                              f"target {want.key()}"))  # fmt: skip
    k = np.unravel_index(int(np.argmax(worst)), worst.shape)
    if worst[k] > result.worst_ratio:
        result.worst_ratio = float(worst[k])
        result.worst_at = (done + int(k[0]), net.agents[int(k[1])].name)
    result.max_target_error = max(result.max_target_error, float(miss.max()))
    result.min_reach_margin = min(result.min_reach_margin, float(margin.min()))
