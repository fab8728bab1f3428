"""Branch and bound soundness: no sampled value above an upper bound, lower bounds attained."""

from __future__ import annotations

import numpy as np
import sympy
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from certify.bounds.search import BallDomain, SearchSettings, maximise
from certify.kernel.local_problem import LocalProblem, Quantity, canonical_symbols
from dynamics import ExpressionError, parse_expression
from tests.strategies import expression_text


def _problem(texts: list[str], n: int) -> LocalProblem:
    syms = canonical_symbols(n, 1)
    names = {"x": syms[0], "x_a": syms[n]}
    if n == 2:
        names.update({"y": syms[1], "y_a": syms[3]})
    exprs = [parse_expression(t, names) for t in texts]
    return LocalProblem(sympy.ImmutableMatrix(exprs), n, 1, [0])


def _sample_balls(
    center: np.ndarray, radius: np.ndarray, count: int, rng: np.random.Generator
) -> np.ndarray:
    blocks, n = center.shape
    parts = []
    for b in range(blocks):
        u = rng.normal(size=(count, n))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r = radius[b] * rng.uniform(0, 1, size=(count, 1)) ** (1 / n)
        parts.append(center[b] + u * r)
    pts = np.hstack(parts)
    # The boundary too: maxima of these functions often sit there.
    edge = np.hstack([center[b] + radius[b] * np.eye(n)[0] for b in range(blocks)])
    return np.vstack([pts, edge[None]])


@settings(max_examples=60)
@given(
    st.integers(1, 2).flatmap(
        lambda n: st.tuples(
            st.just(n),
            st.lists(expression_text(["x", "x_a", "y", "y_a"][: 2 * n], 3), min_size=n, max_size=n),
        )
    ),
    st.floats(-2, 2),
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
)
def test_no_sampled_value_above_upper(
    spec: tuple[int, list[str]], shift: float, r0: float, r1: float
) -> None:
    n, texts = spec
    try:
        problem = _problem(texts, n)
    except ExpressionError:
        assume(False)
        return
    center = np.array([[0.0] * n, [shift] * n])
    radius = np.array([r0, r1])
    domain = BallDomain(center[None], center[None], radius[None], radius[None])
    rng = np.random.default_rng(3)
    pts = _sample_balls(center, radius, 10_000, rng)
    syms = problem.symbols
    f = sympy.lambdify(syms, list(problem.f), "numpy")
    jac_own = sympy.lambdify(syms, problem.f.jacobian(list(syms[:n])), "numpy")
    jac_nbr = sympy.lambdify(syms, problem.f.jacobian(list(syms[n:])), "numpy")
    with np.errstate(all="ignore"):
        values = np.array([np.broadcast_to(np.asarray(v, float), (len(pts),)) for v in f(*pts.T)])
    norms = np.linalg.norm(values, axis=0)
    assume(np.isfinite(norms).all())
    result = maximise(problem, Quantity.M, domain, SearchSettings(tol=0.05, max_boxes=400))
    upper = np.sqrt(result.phi_upper[0])
    assert result.phi_lower[0] <= result.phi_upper[0]
    assert norms.max() <= upper * (1 + 1e-12) + 1e-300
    witness = result.witness[0]
    with np.errstate(all="ignore"):
        at_witness = np.linalg.norm(np.array(f(*witness), dtype=float))
    assert at_witness >= np.sqrt(max(result.phi_lower[0], 0)) * (1 - 1e-9)
    for quantity, jac in ((Quantity.L2, jac_own), (Quantity.L1, jac_nbr)):
        res = maximise(problem, quantity, domain, SearchSettings(tol=0.05, max_boxes=300))
        bound = np.sqrt(res.phi_upper[0])
        for p in pts[::200]:
            with np.errstate(all="ignore"):
                J = np.array(jac(*p), dtype=float).reshape(n, n)
            if np.isfinite(J).all():
                assert np.linalg.norm(J, 2) <= bound * (1 + 1e-9) + 1e-300


def test_tree_is_a_full_binary_tree() -> None:
    syms = canonical_symbols(2, 1)
    f = sympy.ImmutableMatrix([sympy.sin(syms[2] - syms[0]), syms[3] - syms[1]])
    problem = LocalProblem(f, 2, 1, [0])
    center = np.array([[[0.0, 0.0], [1.0, 0.5]]])
    radius = np.array([[0.7, 0.4]])
    result = maximise(
        problem,
        Quantity.M,
        BallDomain(center, center, radius, radius),
        SearchSettings(tol=0.001, max_boxes=3000),
    )
    tree = result.tree[0]
    tokens = []
    k = 0
    while k < len(tree):
        if tree[k] in "LP":
            tokens.append(tree[k])
            k += 1
        else:
            end = tree.index(".", k)
            tokens.append(int(tree[k:end]))
            k = end + 1
    splits = sum(isinstance(t, int) for t in tokens)
    assert len(tokens) - splits == splits + 1
    # Subtrees of boxes whose own bound already proves the claim are stated as leaves.
    assert len(tokens) <= result.boxes[0]
    assert all(0 <= t < 4 for t in tokens if isinstance(t, int))
    # Preorder of a full binary tree: the running count of open slots never hits 0 early.
    open_slots = 1
    for t in tokens:
        assert open_slots > 0
        open_slots += 1 if isinstance(t, int) else -1
    assert open_slots == 0


@settings(max_examples=40)
@given(st.integers(1, 4), st.integers(0, 2**31), st.floats(1e-8, 1.0))
def test_lambda_max_bound_is_sound_and_converges(n: int, seed: int, width: float) -> None:
    import ival

    from certify.bounds.forms import _lambda_max_upper

    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    S = A + A.T
    index = [(a, b) for a in range(n) for b in range(a, n)]
    lo = np.array([[S[a, b] - width for a, b in index]])
    hi = np.array([[S[a, b] + width for a, b in index]])
    bound = _lambda_max_upper(n, ival.Interval(lo, hi))[0]
    for _ in range(50):
        G = np.zeros((n, n))
        for k, (a, b) in enumerate(index):
            G[a, b] = G[b, a] = rng.uniform(lo[0, k], hi[0, k])
        assert np.linalg.eigvalsh(G)[-1] <= bound
    # Convergence: the overestimation is at most proportional to the width.
    assert bound - np.linalg.eigvalsh(S)[-1] <= 2 * n * width + 1e-9 * (1 + abs(bound))


@given(st.lists(st.floats(-1e300, 1e300) | st.floats(-1e-300, 1e-300), min_size=1, max_size=30))
def test_rigorous_sums_bracket_the_exact_sum(values: list[float]) -> None:
    from fractions import Fraction

    from certify.kernel.outward import sum_down, sum_up

    x = np.array([values])
    exact = sum(Fraction(v) for v in values)
    up, down = float(sum_up(x, axis=1)[0]), float(sum_down(x, axis=1)[0])
    assert up == np.inf or exact <= Fraction(up)
    assert down == -np.inf or Fraction(down) <= exact
