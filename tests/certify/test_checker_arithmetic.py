"""The checker's arithmetic on its own, against mpmath at 50 digits.

Its spectral bounds, its mean-value and Taylor forms, its pruning test, its cover-tree
reader and its domain guards, and the model's real derivatives that define L_1 and L_2 for
both sides: each is compared with an independent high-precision computation at sampled
points, or with exact rational arithmetic.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from fractions import Fraction

import flint
import mpmath
import numpy as np
import pytest
import sympy
from hypothesis import assume, example, given
from hypothesis import strategies as st

from certify.check.cover_trees import MalformedCoverError, leaves_of
from certify.check.cover_trees import misses as _misses
from certify.check.enclosures import FORMS, BoxBatch, form_upper
from certify.check.enclosures import domain_holds as _domain_holds
from certify.check.quantities import canonical_symbols, quantity_programs
from certify.check.spectral import lambda_max_lower, lambda_max_upper
from dynamics import real_diff
from dynamics.errors import ExpressionError
from dynamics.expressions import parse_expression
from tests.strategies import full_expression_text

mpmath.mp.dps = 50
_REFERENCE_ERROR = mpmath.mpf(10) ** -45

OWN, NBR = canonical_symbols(1, 1)


@pytest.fixture(autouse=True)
def _working_precision() -> Iterator[None]:
    saved = flint.ctx.prec
    flint.ctx.prec = 96
    yield
    flint.ctx.prec = saved


def _mp(x: float | Fraction) -> mpmath.mpf:
    if isinstance(x, Fraction):
        return mpmath.mpf(x.numerator) / x.denominator
    return mpmath.mpf(x)


def _upper(x: flint.arb) -> mpmath.mpf:
    """The upper end of an arb ball, exactly."""
    man, exp = x.upper().man_exp()
    return mpmath.ldexp(mpmath.mpf(int(man)), int(exp))


def _value(expr: sympy.Expr, point: dict[sympy.Symbol, float]) -> mpmath.mpf | None:
    """expr at the point, at 50 digits (None where it is not a finite real)."""
    value = expr.xreplace({s: sympy.Float(v, 60) for s, v in point.items()}).evalf(50)
    if not value.is_real or not value.is_finite:
        return None
    return mpmath.mpf(str(value))


# -- spectral bounds ---------------------------------------------------------------------

_ENTRY = st.floats(-3, 3, allow_nan=False)


@given(
    n=st.integers(1, 4),
    entries=st.lists(_ENTRY, min_size=16, max_size=16),
    radius=st.floats(0, 0.5),
    picks=st.lists(st.lists(st.floats(0, 1), min_size=16, max_size=16), min_size=1, max_size=4),
)
def test_lambda_max_upper_bounds_every_matrix_of_the_interval_matrix(
    n: int, entries: list[float], radius: float, picks: list[list[float]]
) -> None:
    A = np.array(entries[: n * n]).reshape(n, n)
    G = A @ A.T  # symmetric positive semidefinite, as the checker's G = A A^T
    lo, up, ends = [], [], []
    for a in range(n):
        for b in range(a, n):
            low, high = G[a, b] - radius, G[a, b] + radius  # the interval matrix, in binary64
            lo.append(np.array([low]))
            up.append(np.array([high]))
            ends.append((_mp(low), _mp(high)))
    bound = float(lambda_max_upper(n, lo, up)[0])
    assert math.isfinite(bound)
    for pick in picks:  # symmetric matrices inside the interval matrix
        H = mpmath.matrix(n, n)
        k = 0
        for a in range(n):
            for b in range(a, n):
                low, high = ends[k]
                H[a, b] = H[b, a] = low + (high - low) * _mp(pick[k])
                k += 1
        top = max(mpmath.eigsy(H)[0])
        assert top <= _mp(bound), (n, G, radius, top, bound)


@given(n=st.integers(1, 4), entries=st.lists(_ENTRY, min_size=16, max_size=16))
def test_lambda_max_lower_is_below_the_true_eigenvalue(n: int, entries: list[float]) -> None:
    A = np.array(entries[: n * n]).reshape(n, n)
    G = A @ A.T
    balls = [flint.arb(G[a, b]) for a in range(n) for b in range(a, n)]
    low = lambda_max_lower(n, balls)
    H = mpmath.matrix(n, n)
    for a in range(n):
        for b in range(n):
            H[a, b] = _mp(G[a, b])
    top = max(mpmath.eigsy(H)[0])
    assert -_upper(-low) <= top  # the ball's lower end


# -- enclosure forms and domain guards ---------------------------------------------------


@st.composite
def _boxes(draw: st.DrawFn) -> tuple[float, float, float, float, float, float]:
    """(centre, radius) of each block's ball (own, neighbour) and a box inside it."""
    out = []
    for _ in range(2):
        c = draw(st.floats(-3, 3))
        r = draw(st.floats(0.01, 1.5))
        u, v = sorted((draw(st.floats(0, 1)), draw(st.floats(0, 1))))
        out.append((c, r, c - r + 2 * r * u, c - r + 2 * r * v))
    return out[0] + out[1]  # type: ignore[return-value]


def _batch(box: tuple[float, ...]) -> BoxBatch:
    c0, r0, lo0, hi0, c1, r1, lo1, hi1 = box
    centers = np.array([[c0, c1]])  # binary64 numbers: their own enclosures
    radii = np.array([[r0, r1]])
    return BoxBatch(np.array([[lo0, lo1]]), np.array([[hi0, hi1]]), centers, centers, radii, radii)


def _parsed(text: str) -> tuple[sympy.Expr, tuple[object, ...]]:
    conditions: list[object] = []
    try:
        expr = parse_expression(text, {"x": OWN, "y": NBR}, field="f", domain=conditions)  # type: ignore[arg-type]
    except ExpressionError:
        assume(False)
    return expr, tuple(conditions)


@given(
    text=full_expression_text(["x", "y"], 3),
    box=_boxes(),
    kind=st.sampled_from(["M", "L1", "L2"]),
    samples=st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=6),
)
@example(  # phi exact at 2^-72, a bound equal to it
    text="(((4)**3)**-2)**3",
    box=(0.0, 1.0, -1.0, -1.0, 0.0, 1.0, -1.0, -1.0),
    kind="M",
    samples=[(0.0, 0.0)],
)
def test_every_form_bounds_phi_where_the_domain_is_proven(
    text: str,
    box: tuple[float, ...],
    kind: str,
    samples: list[tuple[float, float]],
) -> None:
    expr, conditions = _parsed(text)
    q = quantity_programs(sympy.ImmutableMatrix([expr]), 1, 1, kind, conditions)  # type: ignore[arg-type]
    batch = _batch(box)
    defined = _domain_holds(q, batch)[0] < 0
    phi = expr**2 if kind == "M" else real_diff(expr, NBR if kind == "L1" else OWN) ** 2
    forms = ["natural", "mean_value"] + (["taylor", "norm"] if kind == "M" else [])
    bounds = {form: float(form_upper(q, form, batch)[0]) for form in forms}
    lo0, hi0, lo1, hi1 = box[2], box[3], box[6], box[7]
    for u, v in samples:
        point = {OWN: lo0 + (hi0 - lo0) * u, NBR: lo1 + (hi1 - lo1) * v}
        # A claim is over the box met with the balls (rounding may leave a box's corner
        # just outside its ball): only such points are bounded.
        if any(
            abs(Fraction(point[s]) - Fraction(c)) > Fraction(r)
            for s, c, r in ((OWN, box[0], box[1]), (NBR, box[4], box[5]))
        ) or not (lo0 <= point[OWN] <= hi0 and lo1 <= point[NBR] <= hi1):
            continue
        if defined:
            for c in conditions:
                value = _value(c.expr, point)  # type: ignore[attr-defined]
                assert value is not None
                relation = c.relation  # type: ignore[attr-defined]
                assert {">": value > 0, ">=": value >= 0, "!=": value != 0}[relation], (
                    text,
                    c,
                    point,
                )
        else:
            continue  # the prover uses no form on such a box
        true = _value(phi, point)
        if true is None:
            continue  # a kink of abs or sign: phi is a generalised derivative there
        for form, bound in bounds.items():
            if math.isfinite(bound):
                # The reference is phi at 50 digits, read back from its decimal string: it
                # may sit 1e-50 (relative) above an exact value that a tight bound equals.
                assert true <= _mp(bound) * (1 + _REFERENCE_ERROR), (
                    text,
                    kind,
                    form,
                    point,
                    true,
                    bound,
                )


@given(
    gains=st.lists(st.fractions(-2, 2, max_denominator=16), min_size=3, max_size=3),
    centres=st.lists(st.fractions(-4, 4, max_denominator=16), min_size=4, max_size=4),
    radii=st.lists(st.fractions(Fraction(1, 16), 2, max_denominator=16), min_size=2, max_size=2),
)
def test_the_norm_form_is_the_supremum_of_a_consensus_term_over_its_balls(
    gains: list[Fraction], centres: list[Fraction], radii: list[Fraction]
) -> None:
    # f = a (y - x) + b x + c in the plane (blocks multiples of the identity): its supremum
    # over the two balls is |f(C)| + |b - a| R_own + |a| R_nbr, attained where both balls
    # reach out along f(C). One leaf over the box around the balls states it.
    a, b, c = gains
    syms = canonical_symbols(2, 1)
    own, nbr = syms[:2], syms[2:]
    f = sympy.ImmutableMatrix(
        [
            sympy.Rational(a) * (nbr - own) + sympy.Rational(b) * own + sympy.Rational(c)
            for own, nbr in zip(own, nbr, strict=True)
        ]
    )
    q = quantity_programs(f, 2, 1, "M", ())
    cx = [float(v) for v in centres]
    lo = np.array(
        [
            [
                cx[0] - float(radii[0]),
                cx[1] - float(radii[0]),
                cx[2] - float(radii[1]),
                cx[3] - float(radii[1]),
            ]
        ]
    )
    hi = np.array(
        [
            [
                cx[0] + float(radii[0]),
                cx[1] + float(radii[0]),
                cx[2] + float(radii[1]),
                cx[3] + float(radii[1]),
            ]
        ]
    )
    lo, hi = np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)
    r = np.array([[float(radii[0]), float(radii[1])]])
    centre = np.array([cx])
    bound = float(form_upper(q, "norm", BoxBatch(lo, hi, centre, centre, r, r))[0])
    fc = [a * (centres[2 + k] - centres[k]) + b * centres[k] + c for k in range(2)]
    length = mpmath.sqrt(_mp(fc[0] ** 2 + fc[1] ** 2))
    supremum = length + abs(_mp(b - a)) * _mp(radii[0]) + abs(_mp(a)) * _mp(radii[1])
    assert supremum**2 <= _mp(bound)
    assert _mp(bound) <= supremum**2 * (1 + mpmath.mpf(2) ** -40) + mpmath.mpf(2) ** -60


# -- the pruning test --------------------------------------------------------------------


@given(
    centre=st.lists(st.fractions(-5, 5, max_denominator=64), min_size=2, max_size=2),
    radius=st.fractions(Fraction(1, 64), 3, max_denominator=64),
    corner=st.lists(st.floats(-8, 8), min_size=2, max_size=2),
    size=st.lists(st.floats(0, 4), min_size=2, max_size=2),
)
def test_a_pruned_box_really_misses_the_ball(
    centre: list[Fraction], radius: Fraction, corner: list[float], size: list[float]
) -> None:
    lo = np.array([corner])
    hi = np.array([[corner[0] + size[0], corner[1] + size[1]]])
    missed = bool(_misses(lo, hi, [centre], [radius], 2)[0])
    # The exact distance from the centre to the box, in rationals.
    dist2 = Fraction(0)
    for k in range(2):
        a, b = Fraction(float(lo[0, k])), Fraction(float(hi[0, k]))
        gap = max(Fraction(0), a - centre[k], centre[k] - b)
        dist2 += gap * gap
    if missed:
        assert dist2 > radius * radius
    if dist2 <= radius * radius:
        assert not missed


# -- the cover-tree reader ---------------------------------------------------------------


@given(st.text(alphabet="LP0123.", max_size=30), st.integers(1, 3))
def test_the_cover_reader_refuses_or_partitions_the_root_box(tree: str, m: int) -> None:
    lo0, hi0 = [-1.0] * m, [1.0] * m
    try:
        lo, hi, pruned = leaves_of(tree, lo0, hi0)
    except MalformedCoverError:
        return
    # Accepted only when it is a complete tree over the m variables...
    assert re.fullmatch(r"(\d+\.|L|P)*", tree)
    assert lo.shape == hi.shape == (pruned.shape[0], m)
    # ... whose leaves tile the root box: the volumes add up, exactly (dyadic sides).
    volume = sum(
        math.prod(Fraction(float(h)) - Fraction(float(low)) for low, h in zip(a, b, strict=True))
        for a, b in zip(lo, hi, strict=True)
    )
    assert volume == Fraction(2) ** m
    assert ((lo >= -1) & (hi <= 1) & (lo <= hi)).all()


@pytest.mark.parametrize("tree", ["", "0.", "0.L", "L L", "1.LL", "0.LLL", "x", "0.0.LL", "-1.LL"])
def test_malformed_cover_trees_are_refused(tree: str) -> None:
    with pytest.raises(MalformedCoverError):
        leaves_of(tree, [-1.0], [1.0])


# -- the model's real derivatives ----------------------------------------------------------


@given(text=full_expression_text(["x", "y"], 3), x=st.floats(-3, 3), y=st.floats(-3, 3))
def test_real_derivatives_agree_with_numerical_differentiation(
    text: str, x: float, y: float
) -> None:
    expr, conditions = _parsed(text)
    point = {OWN: x, NBR: y}
    for c in conditions:  # only where f is defined, away from the boundary
        value = _value(c.expr, point)  # type: ignore[attr-defined]
        assume(value is not None and abs(value) > mpmath.mpf(10) ** -6)
        assume({">": value > 0, ">=": value > 0, "!=": True}[c.relation])  # type: ignore[attr-defined]
    for kink in expr.atoms(sympy.Abs):  # away from the kinks of abs, by more than h
        value = _value(kink.args[0], point)
        assume(value is not None and abs(value) > mpmath.mpf(10) ** -10)
    for symbol in (OWN, NBR):
        derivative = real_diff(expr, symbol)
        assert not derivative.has(sympy.Derivative), (text, derivative)
        exact = _value(derivative, point)
        if exact is None or derivative.has(sympy.DiracDelta):
            continue
        numeric = _numerical(expr, point, symbol)
        if numeric is None:
            continue
        scale = 1 + abs(exact)
        assert abs(numeric - exact) <= mpmath.mpf(10) ** -12 * scale, (text, symbol, exact)


def _numerical(
    expr: sympy.Expr, point: dict[sympy.Symbol, float], symbol: sympy.Symbol
) -> mpmath.mpf | None:
    """A central difference at 50 digits (None where f is not smooth enough nearby)."""
    fn = sympy.lambdify([OWN, NBR], expr, "mpmath")
    h = mpmath.mpf(10) ** -20
    base = [mpmath.mpf(point[OWN]), mpmath.mpf(point[NBR])]
    k = 0 if symbol is OWN else 1
    values = []
    for step in (h, -h):
        shifted = list(base)
        shifted[k] += step
        try:
            value = fn(*shifted)
        except (ValueError, ZeroDivisionError, TypeError):
            return None
        if not isinstance(value, mpmath.mpf):
            return None  # a complex value: outside the real domain
        values.append(value)
    return (values[0] - values[1]) / (2 * h)


# -- the claim and radius squares ---------------------------------------------------------


@given(st.fractions(0, 10**200, max_denominator=10**6))
def test_squares_bracket_q_squared_exactly(q: Fraction) -> None:
    from certify.check.cover_trees import _square_above
    from certify.check.cover_trees import square_below as _square_below

    below, above = _square_below(q), _square_above(q)
    assert Fraction(below) <= q * q
    assert above == math.inf or Fraction(above) >= q * q
    assert math.isfinite(below)  # a claim too large to square still compares, never raises


def test_a_leaf_no_form_proves_whole_is_proven_in_parts() -> None:
    from certify.check.covers import _bound_in_parts

    (own,) = canonical_symbols(1, 0)
    q = quantity_programs(sympy.ImmutableMatrix([own * (1 - own)]), 1, 0, "M")
    centre, radius = np.array([[0.5]]), np.array([[0.5]])
    batch = BoxBatch(np.array([[0.0]]), np.array([[1.0]]), centre, centre, radius, radius)
    whole = min(float(form_upper(q, form, batch)[0]) for form in FORMS)
    parts = float(_bound_in_parts(q, batch, 3)[0])
    # sup of phi = (x (1 - x))^2 on [0, 1] is 1/16: every bound holds, the parts' is tighter.
    assert Fraction(1, 16) <= Fraction(parts) <= Fraction(1, 10) < Fraction(whole)
