"""The independent checker: re-verify a certificate from its embedded spec and stored numbers.

This module is the trusted core. It shares no code with the producer (bounds, reach sets,
design): it imports only the model (``dynamics``, to read the embedded spec), SymPy (to
differentiate f_i) and python-flint (arb ball arithmetic); decisions are made in exact
rational arithmetic wherever no transcendental function is involved. Slow is fine.

What is checked (every failure is reported with agent, condition, values and slack):

1. the format, and the SHA-256 of the embedded normalised spec;
2. agents, x0, v_max, neighbours against the spec; T, tau; dt = T / ell exactly, dt < tau;
3. the reach sets: radii r_{k+1} = r_k + (rate_k + v_max) h exactly from r_0 = eps > 0,
   each step's rate proven over balls containing the step's sets by its recorded cover
   (sup |f_i| <= rate); R_i([0,T]) and the inflated set as stated (constant:ci);
4. each bound's upper end, by an arb enclosure over every box of its recorded cover (pruned
   boxes must miss the set), and its lower end at its witness point;
5. (deltat:interval), (dmax:interval) B1 and B2 exactly, with the stated slacks no larger
   than the true ones; (diameters:restrictions) on every edge, and hence every cycle
   product >= 1 (the potentials p_i = d_max(i)); r_i = lambda v_max dt.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import flint
import numpy as np
import sympy

from dynamics import Network, SpecError, network_from_mapping

__all__ = ["CertificateError", "CheckReport", "Failure", "check_certificate", "load_certificate"]

FORMAT = "certify-certificate/1"


class CertificateError(ValueError):
    """The certificate file cannot be read or is not a certificate (exit code 2)."""


@dataclass(frozen=True)
class Failure:
    """One failed check."""

    agent: str
    condition: str
    detail: str

    def __str__(self) -> str:
        who = f"agent {self.agent}: " if self.agent else ""
        return f"FAILED {who}{self.condition}: {self.detail}"


@dataclass
class CheckReport:
    """Outcome of a check; ``ok`` when nothing failed."""

    failures: list[Failure] = field(default_factory=list)
    boxes: int = 0

    @property
    def ok(self) -> bool:
        """Whether every check passed."""
        return not self.failures

    def fail(self, agent: str, condition: str, detail: str) -> None:
        """Record a failure."""
        self.failures.append(Failure(agent, condition, detail))


def load_certificate(path: str | Path) -> dict[str, Any]:
    """Read a certificate file, raising :class:`CertificateError` if it is unreadable."""
    try:
        text = Path(path).read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateError(f"{path}: cannot read the certificate ({exc}).") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CertificateError(f"{path}: malformed JSON at line {exc.lineno}: {exc.msg}.") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CertificateError(f"{path}: not a certificate of format {FORMAT!r}.")
    for key in ("spec", "spec_sha256", "agents", "mu", "T", "tau", "dt", "ell", "verdict"):
        if key not in data:
            raise CertificateError(f"{path}: the certificate has no {key!r} field.")
    return data


# -- exact numbers --------------------------------------------------------------------------


def _q(value: object, where: str) -> Fraction:
    """A stored number, exactly: JSON numbers are binary64, strings are Fractions."""
    if isinstance(value, bool) or value is None:
        raise CertificateError(f"{where}: expected a number, got {value!r}.")
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise CertificateError(f"{where}: expected a finite number, got {value!r}.")
        return Fraction(value)
    if isinstance(value, str):
        try:
            return Fraction(value)
        except (ValueError, ZeroDivisionError):
            raise CertificateError(f"{where}: {value!r} is not a number.") from None
    raise CertificateError(f"{where}: expected a number, got {type(value).__name__}.")


def _a(q: Fraction) -> flint.arb:
    return flint.arb(q.numerator) / q.denominator


def _lt_sqrt_sum(x: Fraction, A: Fraction, y: Fraction, B: Fraction, C: Fraction) -> bool:
    """x sqrt(A) + y sqrt(B) < C exactly, for x, y, A, B >= 0 (squared with sign checks)."""
    if C <= 0:
        return False
    xa, yb = x * x * A, y * y * B
    remaining = C * C - xa - yb
    return remaining > 0 and 4 * xa * yb < remaining * remaining


# -- arb enclosures of SymPy expressions over boxes --------------------------------------------


class _UnboundedError(ArithmeticError):
    pass


def _ball(lo: float, hi: float) -> flint.arb:
    a, b = _a(Fraction(lo)), _a(Fraction(hi))
    return (a + b) / 2 + flint.arb(0, 1) * ((b - a) / 2)


Interval = tuple[flint.arb, flint.arb]


def _lo(x: flint.arb) -> flint.arb:
    return x.lower()


def _hi(x: flint.arb) -> flint.arb:
    return x.upper()


def _min(values: Sequence[flint.arb]) -> flint.arb:
    best = _lo(values[0])
    for v in values[1:]:
        low = _lo(v)
        best = low if low < best else best
    return best


def _max(values: Sequence[flint.arb]) -> flint.arb:
    best = _hi(values[0])
    for v in values[1:]:
        high = _hi(v)
        best = high if high > best else best
    return best


def _contains_point(x: Interval, offset: flint.arb, period: flint.arb) -> bool:
    """Whether [lo, hi] may contain offset + k period for an integer k (True if unsure)."""
    first = ((x[0] - offset) / period).ceil()
    last = ((x[1] - offset) / period).floor()
    return not bool(first > last)


def _monotone(fn: str, x: Interval, increasing: bool = True) -> Interval:
    a, b = getattr(x[0], fn)(), getattr(x[1], fn)()
    return (_lo(a), _hi(b)) if increasing else (_lo(b), _hi(a))


def _sin(x: Interval) -> Interval:
    if not bool(x[1] - x[0] < 2 * flint.arb.pi()):
        return (flint.arb(-1), flint.arb(1))
    a, b = x[0].sin(), x[1].sin()
    low, high = _min([a, b]), _max([a, b])
    half = flint.arb.pi() / 2
    if _contains_point(x, half, 2 * flint.arb.pi()):
        high = flint.arb(1)
    if _contains_point(x, -half, 2 * flint.arb.pi()):
        low = flint.arb(-1)
    return (low, high)


def _power(x: Interval, k: int, expr: sympy.Basic) -> Interval:
    if k == 0:
        return (flint.arb(1), flint.arb(1))
    if k < 0:
        if not (x[0] > 0 or x[1] < 0):
            raise _UnboundedError(str(expr))
        p = _power(x, -k, expr)
        return (_lo(1 / p[1]), _hi(1 / p[0]))
    a, b = x[0] ** k, x[1] ** k
    if k % 2 == 1 or x[0] >= 0:
        return (_lo(a), _hi(b)) if k % 2 == 1 or x[0] >= 0 else (_lo(b), _hi(a))
    if x[1] <= 0:
        return (_lo(b), _hi(a))
    return (flint.arb(0), _max([a, b]))


def _ieval(
    expr: sympy.Basic, env: dict[sympy.Basic, Interval], memo: dict[sympy.Basic, Interval]
) -> Interval:
    """Interval arithmetic with exact arb end points, every operation rounded outward.

    Endpoint-based (like IEEE 1788 intervals), not midpoint-radius: a wide ball would
    overestimate the range of sin, cos or a product far more than the producer does.
    """
    if expr in memo:
        return memo[expr]
    if expr.is_Symbol:
        out = env[expr]
    elif expr.is_Rational:
        q = flint.arb(int(expr.p)) / int(expr.q)
        out = (_lo(q), _hi(q))
    elif expr == sympy.pi:
        out = (_lo(flint.arb.pi()), _hi(flint.arb.pi()))
    elif expr == sympy.E:
        e = flint.arb(1).exp()
        out = (_lo(e), _hi(e))
    else:
        args = [_ieval(a, env, memo) for a in expr.args]
        if isinstance(expr, sympy.Add):
            low, high = args[0]
            for a in args[1:]:
                low, high = _lo(low + a[0]), _hi(high + a[1])
            out = (low, high)
        elif isinstance(expr, sympy.Mul):
            out = args[0]
            for a in args[1:]:
                p = [out[0] * a[0], out[0] * a[1], out[1] * a[0], out[1] * a[1]]
                out = (_min(p), _max(p))
        elif isinstance(expr, sympy.Pow):
            e = expr.args[1]
            if e.is_Integer:
                out = _power(args[0], int(e), expr)
            else:
                if not args[0][0] >= 0 or (e < 0 and not args[0][0] > 0):
                    raise _UnboundedError(str(expr))
                ex = flint.arb(int(e.p)) / int(e.q)
                pa, pb = args[0][0] ** ex, args[0][1] ** ex
                out = (_lo(pa), _hi(pb)) if e > 0 else (_lo(pb), _hi(pa))
        elif isinstance(expr, sympy.Abs):
            low, high = args[0]
            if low >= 0:
                out = (low, high)
            elif high <= 0:
                out = (-high, -low)
            else:
                out = (flint.arb(0), _max([abs(low), abs(high)]))
        elif isinstance(expr, sympy.sign):
            low, high = args[0]
            out = (
                flint.arb(1 if low > 0 else -1 if high < 0 or low < 0 else 0),
                flint.arb(-1 if high < 0 else 1 if low > 0 or high > 0 else 0),
            )
        elif isinstance(expr, sympy.DiracDelta):
            if not (args[0][0] > 0 or args[0][1] < 0):
                raise _UnboundedError(str(expr))
            out = (flint.arb(0), flint.arb(0))
        elif isinstance(expr, sympy.log):
            if not args[0][0] > 0:
                raise _UnboundedError(str(expr))
            out = _monotone("log", args[0])
        elif isinstance(expr, sympy.sin):
            out = _sin(args[0])
        elif isinstance(expr, sympy.cos):
            half = flint.arb.pi() / 2
            out = _sin((_lo(args[0][0] + half), _hi(args[0][1] + half)))
        elif isinstance(expr, sympy.tan):
            if _contains_point(args[0], flint.arb.pi() / 2, flint.arb.pi()):
                raise _UnboundedError(str(expr))
            out = _monotone("tan", args[0])
        elif isinstance(expr, sympy.cosh):
            low, high = args[0]
            if low >= 0:
                out = _monotone("cosh", args[0])
            elif high <= 0:
                out = _monotone("cosh", args[0], increasing=False)
            else:
                out = (flint.arb(1), _max([low.cosh(), high.cosh()]))
        elif type(expr).__name__ in ("exp", "atan", "tanh", "sinh"):
            out = _monotone(type(expr).__name__, args[0])
        else:
            raise _UnboundedError(f"unsupported {type(expr).__name__}")
    if not (out[0].is_finite() and out[1].is_finite()):
        raise _UnboundedError(str(expr))
    memo[expr] = out
    return out


def _eval(
    expr: sympy.Basic, env: dict[sympy.Basic, flint.arb], memo: dict[sympy.Basic, Interval]
) -> flint.arb:
    """The enclosure of ``expr`` over the balls of ``env``, as an arb ball."""
    ienv = {k: (_lo(v), _hi(v)) for k, v in env.items()}
    low, high = _ieval(expr, ienv, memo)
    return (low + high) / 2 + flint.arb(0, 1) * ((high - low) / 2)


@dataclass
class _Quantity:
    """phi's entries for one bound of one agent, with gradients (and Hessian for M)."""

    entries: list[sympy.Expr]
    grads: list[list[sympy.Expr]]
    hessian: list[list[sympy.Expr]] | None
    n: int
    is_m: bool


def _quantity(
    agent_f: sympy.ImmutableMatrix, syms: Sequence[sympy.Symbol], n: int, kind: str
) -> _Quantity:
    if kind == "M":
        phi = sum((e**2 for e in agent_f), sympy.Integer(0))
        grads = [[sympy.diff(phi, s) for s in syms]]
        hess = [[sympy.diff(g, s) for s in syms] for g in grads[0]]
        return _Quantity([phi], grads, hess, n, True)
    block = list(syms[:n]) if kind == "L2" else list(syms[n:])
    A = agent_f.jacobian(block)
    G = A * A.T
    entries = [G[a, b] for a in range(n) for b in range(a, n)]
    grads = [[sympy.diff(e, s) for s in syms] for e in entries]
    return _Quantity(entries, grads, None, n, False)


def _entry_bounds(
    q: _Quantity,
    lo: np.ndarray,
    hi: np.ndarray,
    centers: list[list[Fraction]],
    radii: list[Fraction],
    level: int = 2,
    memo_box: dict[sympy.Basic, Interval] | None = None,
) -> list[tuple[flint.arb, flint.arb]]:
    """(lower, upper) arb bounds of each entry over the box meet the balls.

    ``level`` 0 is the natural interval extension alone, 1 adds the mean-value form with
    ball terms, 2 (for M) the second-order Taylor form; cheaper levels are tried first.
    """
    m = len(lo)
    syms = q.syms  # type: ignore[attr-defined]
    box = {s: _ball(float(lo[k]), float(hi[k])) for k, s in enumerate(syms)}
    c = [(Fraction(float(lo[k])) + Fraction(float(hi[k]))) / 2 for k in range(m)]
    point = {s: _a(c[k]) for k, s in enumerate(syms)}
    dx = [box[s] - point[s] for s in syms]
    dx_mag = [abs(d).upper() for d in dx]
    n = q.n
    out = []
    memo_box = {} if memo_box is None else memo_box
    memo_pt: dict[sympy.Basic, Interval] = {}
    for e, expr in enumerate(q.entries):
        natural = _eval(expr, box, memo_box)
        best_up, best_lo = natural.upper(), natural.lower()
        if level == 0:
            out.append((best_lo, best_up))
            continue
        try:
            at_c = _eval(expr, point, memo_pt)
            grads = [_eval(g, box, memo_box) for g in q.grads[e]]
        except _UnboundedError:
            out.append((best_lo, best_up))
            continue
        g_mid = [flint.arb(g.mid()) for g in grads]
        remainder = sum(
            (flint.arb(g.rad()) * dm for g, dm in zip(grads, dx_mag, strict=True)), flint.arb(0)
        )
        lin_up = flint.arb(0)
        lin_lo = flint.arb(0)
        for b in range(len(radii)):
            idx = range(b * n, (b + 1) * n)
            box_term = sum((g_mid[v] * dx[v] for v in idx), flint.arb(0))
            shift = sum(
                (g_mid[v] * (_a(centers[b][v - b * n]) - point[syms[v]]) for v in idx), flint.arb(0)
            )
            norm = sum((g_mid[v] ** 2 for v in idx), flint.arb(0)).sqrt()
            ball_up = shift + _a(radii[b]) * norm
            ball_lo = shift - _a(radii[b]) * norm
            lin_up = lin_up + _min_up(box_term.upper(), ball_up.upper())
            lin_lo = lin_lo + _max_lo(box_term.lower(), ball_lo.lower())
        mv_up = (at_c + lin_up + remainder).upper()
        mv_lo = (at_c + lin_lo - remainder).lower()
        best_up = _min_up(best_up, mv_up)
        best_lo = _max_lo(best_lo, mv_lo)
        if q.hessian is not None and level >= 2:
            with contextlib.suppress(_UnboundedError):
                best_up = _min_up(
                    best_up,
                    _taylor_up(q, syms, box, point, dx, dx_mag, centers, radii, memo_box, memo_pt),
                )
        out.append((best_lo, best_up))
    return out


def _min_up(a: flint.arb, b: flint.arb) -> flint.arb:
    """The smaller of two upper bounds (as exact points)."""
    a, b = a.upper(), b.upper()
    return a if a <= b else b


def _max_lo(a: flint.arb, b: flint.arb) -> flint.arb:
    """The larger of two lower bounds (as exact points)."""
    a, b = a.lower(), b.lower()
    return a if a >= b else b


def _taylor_up(
    q: _Quantity,
    syms: Sequence[sympy.Symbol],
    box: dict[sympy.Basic, flint.arb],
    point: dict[sympy.Basic, flint.arb],
    dx: list[flint.arb],
    dx_mag: list[flint.arb],
    centers: list[list[Fraction]],
    radii: list[Fraction],
    memo_box: dict[sympy.Basic, Interval],
    memo_pt: dict[sympy.Basic, Interval],
) -> flint.arb:
    assert q.hessian is not None  # noqa: S101 - only called for M
    n = q.n
    at_c = _eval(q.entries[0], point, memo_pt)
    g = [_eval(e, point, memo_pt) for e in q.grads[0]]
    total = at_c
    for b in range(len(radii)):
        idx = range(b * n, (b + 1) * n)
        box_term = sum((g[v] * dx[v] for v in idx), flint.arb(0))
        shift = sum(
            (g[v] * (_a(centers[b][v - b * n]) - point[syms[v]]) for v in idx), flint.arb(0)
        )
        norm = sum((g[v] ** 2 for v in idx), flint.arb(0)).sqrt()
        total = total + _min_up(box_term.upper(), (shift + _a(radii[b]) * norm).upper())
    m = len(syms)
    for u in range(m):
        for v in range(u, m):
            h = _eval(q.hessian[u][v], box, memo_box)
            if u == v:
                coeff = h.upper() / 2
                total = total + (coeff if coeff > 0 else flint.arb(0)) * dx_mag[u] ** 2
            else:
                total = total + abs(h).upper() * dx_mag[u] * dx_mag[v]
    return total.upper()


def _phi_upper(q: _Quantity, bounds: list[tuple[flint.arb, flint.arb]]) -> flint.arb:
    n = q.n
    if q.is_m:
        return bounds[0][1]

    def entry(a: int, b: int) -> tuple[flint.arb, flint.arb]:
        a, b = min(a, b), max(a, b)
        return bounds[a * n - a * (a - 1) // 2 + (b - a)]

    def mag(a: int, b: int) -> flint.arb:
        lo, up = entry(a, b)
        x, y = abs(lo).upper(), abs(up).upper()
        return x if x >= y else y

    if n == 1:
        return entry(0, 0)[1]
    if n == 2:
        ga, gb, gc = entry(0, 0)[1], mag(0, 1), entry(1, 1)[1]
        return ((ga + gc) / 2 + (((ga - gc) / 2) ** 2 + gb**2).sqrt()).upper()
    rows = [
        entry(a, a)[1] + sum((mag(a, b) for b in range(n) if b != a), flint.arb(0))
        for a in range(n)
    ]
    best = rows[0].upper()
    for r in rows[1:]:
        best = r.upper() if r.upper() > best else best
    # Collatz-Wielandt on H (nonnegative off-diagonal): lambda_max(H) <= max (Hx)_i / x_i.
    H = np.array(
        [
            [float(entry(a, a)[1].mid()) if a == b else float(mag(a, b).mid()) for b in range(n)]
            for a in range(n)
        ]
    )
    shift = abs(min(0.0, float(H.diagonal().min()))) + 1.0
    _, vecs = np.linalg.eigh(H + shift * np.eye(n))
    x = np.abs(vecs[:, -1]) + 1e-12
    cw = None
    for a in range(n):
        hx = (entry(a, a)[1] + shift) * _a(Fraction(float(x[a])))
        for b in range(n):
            if b != a:
                hx = hx + mag(a, b) * _a(Fraction(float(x[b])))
        ratio = ((hx / _a(Fraction(float(x[a])))) - shift).upper()
        cw = ratio if cw is None or ratio > cw else cw
    return _min_up(best, cw) if cw is not None else best


def _replay(
    tree: str, lo0: np.ndarray, hi0: np.ndarray
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Leaves of a preorder bisection tree: (mark, lo, hi) for every 'L' and 'P' node."""
    leaves = []
    stack = [(lo0, hi0)]
    k = 0
    while k < len(tree):
        if not stack:
            raise CertificateError("the cover's tree has more nodes than a binary tree allows.")
        lo, hi = stack.pop()
        ch = tree[k]
        if ch in "LP":
            leaves.append((ch, lo, hi))
            k += 1
            continue
        end = tree.find(".", k)
        if end < 0 or not tree[k:end].isdigit():
            raise CertificateError(f"malformed cover tree at position {k}.")
        d = int(tree[k:end])
        if d >= lo.size:
            raise CertificateError(f"the cover tree splits variable {d} of {lo.size}.")
        k = end + 1
        mid = 0.5 * (lo[d] + hi[d])
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[d] = mid
        right_lo[d] = mid
        stack.append((right_lo, hi))
        stack.append((lo, left_hi))
    if stack:
        raise CertificateError("the cover's tree is incomplete.")
    return leaves


def _root_box(
    centers: list[list[Fraction]], radii: list[Fraction]
) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = [], []
    for c, r in zip(centers, radii, strict=True):
        for x in c:
            lo.append(math.nextafter(float(x - r), -math.inf))
            hi.append(math.nextafter(float(x + r), math.inf))
    # The producer rounds the same exact ends outward; either way the root contains the balls.
    return np.array(lo), np.array(hi)


def _misses(
    lo: np.ndarray, hi: np.ndarray, centers: list[list[Fraction]], radii: list[Fraction], n: int
) -> bool:
    for b, (c, r) in enumerate(zip(centers, radii, strict=True)):
        dist2 = Fraction(0)
        for k in range(n):
            low, high = Fraction(float(lo[b * n + k])), Fraction(float(hi[b * n + k]))
            gap = max(Fraction(0), low - c[k], c[k] - high)
            dist2 += gap * gap
        if dist2 > r * r:
            return True
    return False


def _verify_cover(
    report: CheckReport,
    agent: str,
    label: str,
    q: _Quantity,
    claim: Fraction,
    centers: list[list[Fraction]],
    radii: list[Fraction],
    tree: str,
) -> None:
    """Every leaf's enclosure of phi must be <= claim^2; pruned boxes must miss the set."""
    lo0, hi0 = _root_box(centers, radii)
    try:
        leaves = _replay(tree, lo0, hi0)
    except CertificateError as exc:
        report.fail(agent, label, f"the recorded cover is invalid: {exc}")
        return
    target = _a(claim) ** 2
    worst: flint.arb | None = None
    for mark, lo, hi in leaves:
        report.boxes += 1
        if mark == "P":
            if not _misses(lo, hi, centers, radii, q.n):
                report.fail(agent, label, "a box marked pruned meets the set.")
                return
            continue
        try:
            memo: dict[sympy.Basic, Interval] = {}
            for level in (0, 1, 2):
                try:
                    up = _phi_upper(q, _entry_bounds(q, lo, hi, centers, radii, level, memo))
                except _UnboundedError:
                    if level == 2:
                        raise
                    continue
                if up <= target:
                    break
        except _UnboundedError as exc:
            report.fail(agent, label, f"unbounded on a box of the cover ({exc}).")
            return
        if not up <= target:
            worst = up
            break
    if worst is not None:
        report.fail(
            agent,
            label,
            f"the claimed upper bound {float(claim):.17g} is not proven: a box of the cover "
            f"has sqrt(phi) up to {float(worst.sqrt().upper()):.17g} "
            f"(slack {float(claim) - float(worst.sqrt().upper()):.3g}).",
        )


# -- the whole certificate --------------------------------------------------------------------


def _spec_hash(spec: object) -> str:
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def check_certificate(cert: dict[str, Any]) -> CheckReport:
    """Re-verify ``cert``; the report lists every failed condition."""
    saved = flint.ctx.prec
    flint.ctx.prec = 96  # above binary64, so stated floats are compared sharply
    try:
        return _check(cert)
    finally:
        flint.ctx.prec = saved


def _check(cert: dict[str, Any]) -> CheckReport:
    report = CheckReport()
    if _spec_hash(cert["spec"]) != cert["spec_sha256"]:
        report.fail("", "spec_sha256", "the embedded spec does not match its hash.")
    try:
        network = network_from_mapping(cert["spec"], "certificate spec")
    except SpecError as exc:
        report.fail("", "spec", f"the embedded spec is invalid: {exc}")
        return report
    T, tau = _q(cert["T"], "T"), _q(cert["tau"], "tau")
    dt, ell = _q(cert["dt"], "dt"), cert["ell"]
    if T != network.T or tau != network.tau:
        report.fail("", "horizon", f"T = {cert['T']}, tau = {cert['tau']} differ from the spec.")
    if not isinstance(ell, int) or ell < 1 or dt * ell != network.T:
        report.fail("", "T = ell dt", f"ell = {ell!r}, dt = {cert['dt']}: T = ell dt fails.")
    if not 0 < dt < network.tau:
        report.fail("", "dt < tau", f"dt = {float(dt):g}, tau = {float(network.tau):g}.")
    agents = cert["agents"]
    if not isinstance(agents, list) or [a.get("name") for a in agents] != list(network.names):
        report.fail("", "agents", "the agents differ from the spec's (names or order).")
        return report
    index = {name: k for k, name in enumerate(network.names)}
    _check_agents_fields(report, network, agents)
    if report.failures:
        return report
    d = [_q(a["d_max"], f"agents[{k}].d_max") for k, a in enumerate(agents)]
    M = [_q(a["M"]["upper"], f"agents[{k}].M.upper") for k, a in enumerate(agents)]
    L1 = [_q(a["L1"]["upper"], f"agents[{k}].L1.upper") for k, a in enumerate(agents)]
    L2 = [_q(a["L2"]["upper"], f"agents[{k}].L2.upper") for k, a in enumerate(agents)]
    lam = [_q(a["lambda"], f"agents[{k}].lambda") for k, a in enumerate(agents)]
    radii_R, radii_inf = _check_reach(report, cert, network, agents, M)
    mu = _check_edges(report, cert, network, d, index)
    _check_conditions(report, network, agents, d, M, L1, L2, lam, mu, dt)
    _check_bounds(report, network, agents, radii_R, radii_inf)
    if cert.get("verdict") != "certified":
        report.fail("", "verdict", f"the certificate's verdict is {cert.get('verdict')!r}.")
    return report


def _check_agents_fields(
    report: CheckReport, network: Network, agents: list[dict[str, Any]]
) -> None:
    for a, spec_agent in zip(agents, network.agents, strict=True):
        name = spec_agent.name
        x0 = tuple(_q(v, f"{name}.x0") for v in a.get("x0", []))
        if x0 != spec_agent.x0:
            report.fail(name, "x0", f"{a.get('x0')} differs from the spec's X_0.")
        if _q(a.get("v_max"), f"{name}.v_max") != spec_agent.v_max:
            report.fail(name, "v_max", f"{a.get('v_max')} differs from the spec.")
        if list(a.get("neighbors", [])) != list(spec_agent.neighbors):
            report.fail(name, "neighbors", f"{a.get('neighbors')} differ from the spec.")


def _check_reach(
    report: CheckReport,
    cert: dict[str, Any],
    network: Network,
    agents: list[dict[str, Any]],
    M: list[Fraction],
) -> tuple[list[Fraction], list[Fraction]]:
    """The growth balls and their step rates (reach sets property 3 and (constant:ci))."""
    steps = int(cert.get("reach_construction", {}).get("steps", 0))
    eps = _q(cert.get("reach_construction", {}).get("epsilon"), "epsilon")
    T, tau = network.T, network.tau
    h = T / steps if steps > 0 else Fraction(0)
    radius_at: list[list[Fraction]] = []
    rates: list[list[Fraction]] = []
    proof: list[list[Fraction]] = []
    covers: list[list[Any]] = []
    if steps < 1 or eps <= 0:
        report.fail("", "reach sets", "the growth-ball construction needs steps >= 1, eps > 0.")
        return [Fraction(0)] * len(agents), [Fraction(0)] * len(agents)
    for k, (a, spec_agent) in enumerate(zip(agents, network.agents, strict=True)):
        rows = a.get("reach_steps", [])
        if len(rows) != steps:
            report.fail(
                spec_agent.name, "reach sets", f"{len(rows)} steps recorded, {steps} stated."
            )
            return [Fraction(0)] * len(agents), [Fraction(0)] * len(agents)
        r = [eps]
        rr, pr, cv = [], [], []
        for s, row in enumerate(rows):
            if _q(row["radius_start"], "radius_start") != r[-1]:
                report.fail(
                    spec_agent.name, "reach sets", f"step {s} does not start at r = {r[-1]}."
                )
            rate = _q(row["rate"], "rate")
            r.append(r[-1] + (rate + spec_agent.v_max) * h)
            p = _q(row["proof_radius"], "proof_radius")
            if p < r[-1]:
                report.fail(
                    spec_agent.name,
                    "reach sets",
                    f"step {s}: the rate is proven over radius {float(p):g} < {float(r[-1]):g}.",
                )
            rr.append(rate)
            pr.append(p)
            cv.append(row.get("cover"))
        if M[k] < max(rr):
            report.fail(
                spec_agent.name,
                "M",
                f"M = {float(M[k]):.17g} is below a step rate {float(max(rr)):.17g} (constant:ci).",
            )
        radius_at.append(r)
        rates.append(rr)
        proof.append(pr)
        covers.append(cv)
    # Each step's rate is a bound of |f_i| over the proof balls of i and its neighbours.
    for k, spec_agent in enumerate(network.agents):
        blocks = [k, *(network.index(j) for j in spec_agent.neighbors)]
        centers = [list(network.agents[b].x0) for b in blocks]
        q = _quantity(spec_agent.f, spec_agent.symbols, network.n, "M")
        q.syms = spec_agent.symbols  # type: ignore[attr-defined]
        for s in range(steps):
            cover = covers[k][s]
            radii = [proof[b][s] for b in blocks]
            if cover is None or [_q(x, "domain_radii") for x in cover["domain_radii"]] != radii:
                report.fail(spec_agent.name, f"reach step {s}", "no cover over the proof balls.")
                continue
            _verify_cover(
                report,
                spec_agent.name,
                f"reach step {s} rate",
                q,
                rates[k][s],
                centers,
                radii,
                cover["tree"],
            )
    radii_R, radii_inf = [], []
    for k, (a, spec_agent) in enumerate(zip(agents, network.agents, strict=True)):
        r_T = radius_at[k][-1]
        j = min(int((T - tau) / h), steps - 1)
        r_before = radius_at[k][j] + (rates[k][j] + spec_agent.v_max) * (T - tau - j * h)
        inflated = r_before + (M[k] + spec_agent.v_max) * tau
        stored_R = _q(a["reach"]["R"]["radius"], "reach.R.radius")
        stored_inf = _q(a["reach"]["inflated"]["radius"], "reach.inflated.radius")
        centre = [_q(c, "center") for c in a["reach"]["R"]["center"]]
        if centre != list(spec_agent.x0) or stored_R != r_T:
            report.fail(
                spec_agent.name,
                "reach R([0,T])",
                f"radius {float(stored_R):.17g} but the growth balls give {float(r_T):.17g}.",
            )
        if stored_inf != inflated:
            report.fail(
                spec_agent.name,
                "reach inflated",
                f"radius {float(stored_inf):.17g} but (constant:ci) gives {float(inflated):.17g}.",
            )
        radii_R.append(r_T)
        radii_inf.append(inflated)
    return radii_R, radii_inf


def _check_edges(
    report: CheckReport,
    cert: dict[str, Any],
    network: Network,
    d: list[Fraction],
    index: dict[str, int],
) -> dict[tuple[int, int], Fraction]:
    mu: dict[tuple[int, int], Fraction] = {}
    for entry in cert["mu"]:
        j, i = index.get(entry.get("from")), index.get(entry.get("to"))
        if j is None or i is None:
            report.fail("", "mu", f"an entry names unknown agents: {entry}.")
            continue
        mu[(j, i)] = _q(entry.get("value"), "mu.value")
    for i, agent in enumerate(network.agents):
        for j_name in agent.neighbors:
            j = network.index(j_name)
            if (j, i) not in mu:
                report.fail(
                    agent.name,
                    "diameters:restrictions",
                    f"no mu for edge ({j_name}, {agent.name}).",
                )
                continue
            if d[i] <= 0 or not d[j] <= mu[(j, i)] * d[i]:
                report.fail(
                    agent.name,
                    "diameters:restrictions",
                    f"d_max({j_name}) = {float(d[j]):.6g} > mu = {float(mu[(j, i)]):.6g} "
                    f"times d_max({agent.name}) = {float(d[i]):.6g}.",
                )
    return mu


def _check_conditions(
    report: CheckReport,
    network: Network,
    agents: list[dict[str, Any]],
    d: list[Fraction],
    M: list[Fraction],
    L1: list[Fraction],
    L2: list[Fraction],
    lam: list[Fraction],
    mu: dict[tuple[int, int], Fraction],
    dt: Fraction,
) -> None:
    for i, (a, agent) in enumerate(zip(agents, network.agents, strict=True)):
        v, lm, l1, l2 = agent.v_max, lam[i], L1[i], L2[i]
        name = agent.name
        if not 0 < lm < 1:
            report.fail(name, "lambda", f"lambda = {float(lm):g} is not in (0, 1).")
            continue
        if _q(a["r"], "r") != lm * v * dt:
            report.fail(name, "distance:r", f"r = {a['r']} differs from lambda v_max dt.")
        nbrs = [network.index(j) for j in agent.neighbors]
        mb2 = sum(((M[j] + network.agents[j].v_max) ** 2 for j in nbrs), Fraction(0))
        mub2 = sum((mu.get((j, i), Fraction(0)) ** 2 for j in nbrs), Fraction(0))
        tests = {
            "dt_interval": _lt_sqrt_sum(
                l1 * dt, mb2, Fraction(0), Fraction(0), (1 - lm) * v - l2 * lm * v * dt
            ),
            "d_max_B1": d[i] > 0
            and _lt_sqrt_sum(
                l1 * dt * d[i],
                mub2,
                Fraction(0),
                Fraction(0),
                2 * (1 - lm) * v * dt - d[i] * (1 + l2 * dt),
            ),
            "d_max_B2": d[i] > 0
            and _lt_sqrt_sum(
                l1 * dt * d[i],
                mub2,
                2 * l1 * dt * dt,
                mb2,
                2 * (1 - lm) * v * dt - 2 * l2 * lm * v * dt * dt - d[i],
            ),
        }
        mb, mub = _a(mb2).sqrt(), _a(mub2).sqrt()
        slack = {
            "dt_interval": (_a((1 - lm) * v) / (_a(l1) * mb + _a(l2 * lm * v)) - _a(dt))
            if (l1 > 0 and mb2 > 0) or l2 > 0
            else None,
            "d_max_B1": _a(2 * (1 - lm) * v * dt) / (1 + (_a(l1) * mub + _a(l2)) * _a(dt))
            - _a(d[i]),
            "d_max_B2": (
                _a(2 * (1 - lm) * v * dt) - 2 * (_a(l1) * mb + _a(l2 * lm * v)) * _a(dt * dt)
            )
            / (1 + _a(l1 * dt) * mub)
            - _a(d[i]),
        }
        stored = a.get("conditions", {})
        for cname, holds in tests.items():
            s = slack[cname]
            shown = f"slack {float(s.mid()):.6g}" if s is not None else "no upper limit"
            if not holds:
                report.fail(name, cname, f"the strict inequality fails ({shown}).")
                continue
            claimed = stored.get(cname, {}).get("slack")
            if (
                claimed is not None
                and s is not None
                and (not claimed > 0 or _a(Fraction(claimed)) > s)
            ):
                report.fail(name, cname, f"the stated slack {claimed} exceeds the true {shown}.")


def _check_bounds(
    report: CheckReport,
    network: Network,
    agents: list[dict[str, Any]],
    radii_R: list[Fraction],
    radii_inf: list[Fraction],
) -> None:
    for k, (a, agent) in enumerate(zip(agents, network.agents, strict=True)):
        blocks = [k, *(network.index(j) for j in agent.neighbors)]
        centers = [list(network.agents[b].x0) for b in blocks]
        for label in ("M", "L1", "L2"):
            b = a[label]
            upper = _q(b["upper"], f"{label}.upper")
            lower = _q(b["lower"], f"{label}.lower")
            if lower > upper:
                report.fail(
                    agent.name, label, f"lower {float(lower):g} exceeds upper {float(upper):g}."
                )
            if label == "L1" and not agent.neighbors:
                if upper < 0:
                    report.fail(agent.name, label, "a norm bound is negative.")
                continue
            q = _quantity(agent.f, agent.symbols, network.n, label)
            q.syms = agent.symbols  # type: ignore[attr-defined]
            if all(e == 0 for e in q.entries):
                if upper < 0:
                    report.fail(agent.name, label, "a norm bound is negative.")
                continue
            needed = [
                radii_inf[k] if (label != "M" and n == 0) else radii_R[bk]
                for n, bk in enumerate(blocks)
            ]
            radii = [_q(x, "domain_radii") for x in b["cover"]["domain_radii"]]
            if len(radii) != len(needed) or any(
                r < nd for r, nd in zip(radii, needed, strict=True)
            ):
                report.fail(agent.name, label, "the cover's domain does not contain the sets.")
                continue
            _verify_cover(
                report, agent.name, f"{label} upper", q, upper, centers, radii, b["cover"]["tree"]
            )
            _check_witness(
                report, agent.name, label, q, lower, b.get("witness", []), centers, needed
            )


def _check_witness(
    report: CheckReport,
    agent: str,
    label: str,
    q: _Quantity,
    lower: Fraction,
    witness: list[float],
    centers: list[list[Fraction]],
    radii: list[Fraction],
) -> None:
    """The lower end is attained: the witness lies in the set and phi there >= lower^2."""
    n = q.n
    if lower <= 0:
        return
    if len(witness) != n * len(centers):
        report.fail(agent, label, "the lower bound has no witness point.")
        return
    point = [Fraction(float(w)) for w in witness]
    for b, (c, r) in enumerate(zip(centers, radii, strict=True)):
        if sum((point[b * n + k] - c[k]) ** 2 for k in range(n)) > r * r:
            report.fail(agent, label, "the witness of the lower bound lies outside the set.")
            return
    env = {s: _a(p) for s, p in zip(q.syms, point, strict=True)}  # type: ignore[attr-defined]
    try:
        values = [_eval(e, env, {}) for e in q.entries]
    except _UnboundedError:
        report.fail(agent, label, "the quantity is undefined at the witness.")
        return
    if q.is_m:
        phi = values[0]
    else:
        G = np.zeros((n, n))
        k = 0
        for a in range(n):
            for b in range(a, n):
                G[a, b] = G[b, a] = float(values[k].mid())
                k += 1
        u = np.linalg.eigh(G)[1][:, -1]
        num = flint.arb(0)
        k = 0
        for a in range(n):
            for b in range(a, n):
                term = values[k] * _a(Fraction(float(u[a]))) * _a(Fraction(float(u[b])))
                num = num + (term if a == b else 2 * term)
                k += 1
        phi = num / sum((_a(Fraction(float(x))) ** 2 for x in u), flint.arb(0))
    if phi < _a(lower) ** 2:
        report.fail(
            agent, label, f"the lower bound {float(lower):.17g} is not attained at its witness."
        )
