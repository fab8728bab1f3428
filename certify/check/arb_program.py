"""Straight-line programs: SymPy expressions compiled once, evaluated in arb or on intervals.

An :class:`ArbProgram` turns a list of SymPy expressions into a sequence of operations over
numbered slots, every shared subexpression computed once. :meth:`ArbProgram.evaluate` runs
it on NumPy object arrays of python-flint ``arb`` balls (the checker's points: witnesses);
:meth:`ArbProgram.evaluate_intervals` on interval arrays, one element per box, so one call
per operation encloses it on a whole batch of boxes (:mod:`certify.check.interval_batch`,
with the same domain rules as below). No SymPy tree is walked per box, and nothing here
rounds by hand.

Monotone functions (exp, log, sqrt, tanh, atan, sinh, and cosh on each side of 0) are
evaluated at the ball's end points, which gives their range; the others (sin, cos) by arb.
A square root or logarithm of a ball that reaches below zero, a division by a ball that
contains zero, a pole of ``tan`` inside a ball, give an indeterminate (non-finite) ball,
and every later operation on it stays non-finite, so a box on which some operation leaves
its domain is recognised at the outputs
(:func:`finite_mask`). ``sign`` (the derivative of ``abs``) is enclosed by its generalised
gradient ``[-1, 1]`` on a ball that contains zero; ``DiracDelta`` (a derivative of ``sign``)
is zero off its kink and non-finite on a ball that meets it, so only forms that do not need
it are used there.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import flint
import ival
import numpy as np
import sympy

from certify.check import interval_batch as ib

__all__ = ["ArbArray", "ArbProgram", "arb_constant", "finite_mask", "map_arb", "power"]

#: A NumPy object array whose elements are ``flint.arb`` balls.
ArbArray = np.ndarray


def map_arb(fn: Callable[[Any], Any], values: ArbArray) -> ArbArray:
    """Apply ``fn`` to every ball of ``values`` (an object array of any shape)."""
    flat = values.ravel()
    out = np.empty(flat.shape[0], dtype=object)
    out[:] = [fn(v) for v in flat]
    return out.reshape(values.shape)


def finite_mask(values: ArbArray) -> np.ndarray:
    """Boolean array: which balls are finite (not indeterminate, not infinite)."""
    flat = values.ravel()
    return np.fromiter((v.is_finite() for v in flat), dtype=bool, count=flat.shape[0]).reshape(
        values.shape
    )


def arb_constant(value: sympy.Expr) -> flint.arb:
    """A ball enclosing a constant SymPy number (rational, pi or E)."""
    if value.is_Rational:
        return flint.arb(int(value.p)) / int(value.q)
    if value == sympy.pi:
        return flint.arb.pi()
    if value == sympy.E:
        return flint.arb(1).exp()
    if isinstance(value, sympy.Float):
        # A Float only comes from a user's Python code; it stands for its exact binary value.
        exact = sympy.Rational(value)
        return flint.arb(int(exact.p)) / int(exact.q)
    raise ValueError(f"The checker cannot enclose the constant {value}.")


def _delta(x: flint.arb) -> flint.arb:
    """DiracDelta: zero off the kink, indeterminate on a ball that contains 0."""
    return flint.arb.nan() if x.contains(0) else flint.arb(0)


def _rational_power(p: int, q: int) -> Callable[[flint.arb], flint.arb]:
    """x ** (p/q) for x >= 0 (the real principal branch); indeterminate below zero."""

    def fn(x: flint.arb) -> flint.arb:
        if not x >= 0:
            return flint.arb.nan()
        ends = [x.lower(), x.upper()]
        root = [e.sqrt() if q == 2 else e.root(q) for e in ends]
        r = root[0].union(root[1])
        return power(r, p) if p >= 0 else 1 / power(r, -p)

    return fn


def _monotone(name: str) -> Callable[[flint.arb], flint.arb]:
    """A monotone function by its values at the ball's end points.

    arb evaluates a function on a wide ball from its midpoint and a derivative bound, which
    for exp, tanh or cosh can be far wider than the range (tanh on [-2, 2] comes out as
    [-52.7, 52.7]); the end points give the range itself.
    """
    method = operator.methodcaller(name)

    def fn(x: flint.arb) -> flint.arb:
        if not x.is_finite():
            return flint.arb.nan()
        low: flint.arb = method(x.lower())
        return low.union(method(x.upper()))

    return fn


def _log(x: flint.arb) -> flint.arb:
    if not x > 0:
        return flint.arb.nan()
    return x.lower().log().union(x.upper().log())


def _sqrt(x: flint.arb) -> flint.arb:
    if not x >= 0:
        return flint.arb.nan()
    return x.lower().sqrt().union(x.upper().sqrt())


def _cosh(x: flint.arb) -> flint.arb:
    if not x.is_finite():
        return flint.arb.nan()
    a, b = x.lower(), x.upper()
    ends = a.cosh().union(b.cosh())
    return ends.union(flint.arb(1)) if x.contains(0) else ends


def _tan(x: flint.arb) -> flint.arb:
    # arb's tan of the whole ball is not finite when it contains a pole; otherwise tan is
    # increasing on the ball and its end points give the range.
    if not x.tan().is_finite():
        return flint.arb.nan()
    return x.lower().tan().union(x.upper().tan())


def _abs(x: flint.arb) -> flint.arb:
    return abs(x).nonnegative_part()


_UNARY: dict[type, Callable[[flint.arb], flint.arb]] = {
    sympy.sin: operator.methodcaller("sin"),
    sympy.cos: operator.methodcaller("cos"),
    sympy.tan: _tan,
    sympy.exp: _monotone("exp"),
    sympy.log: _log,
    sympy.tanh: _monotone("tanh"),
    sympy.atan: _monotone("atan"),
    sympy.sinh: _monotone("sinh"),
    sympy.cosh: _cosh,
    sympy.Abs: _abs,
    sympy.sign: operator.methodcaller("sgn"),
}


class ArbProgram:
    """Compiled ball evaluation of ``exprs`` in the variables ``symbols``.

    Parameters
    ----------
    exprs
        The outputs, SymPy expressions in ``symbols`` and constants.
    symbols
        The variables; input column m is symbol m.

    Raises
    ------
    ValueError
        For an operation the checker does not know (the message names it).

    Examples
    --------
    >>> import flint, numpy as np, sympy
    >>> x = sympy.Symbol("x")
    >>> prog = ArbProgram([x**2 - x], [x])
    >>> box = np.array([flint.arb(0.5, 0.5)], dtype=object)
    >>> out = prog.evaluate([box])
    >>> bool(out[0][0].contains(-0.25)) and bool(out[0][0].contains(0))
    True
    """

    def __init__(self, exprs: Sequence[sympy.Expr], symbols: Sequence[sympy.Symbol]) -> None:
        self.symbols = tuple(symbols)
        self._slot: dict[sympy.Basic, int] = {}
        self._ops: list[tuple[str, Any, tuple[int, ...]]] = []
        for k, s in enumerate(self.symbols):
            self._slot[s] = self._emit("var", k, ())
        self.outputs = tuple(self._compile(e) for e in exprs)

    def __len__(self) -> int:
        return len(self._ops)

    def _emit(self, op: str, data: Any, args: tuple[int, ...]) -> int:
        self._ops.append((op, data, args))
        return len(self._ops) - 1

    def _compile(self, expr: sympy.Basic) -> int:
        if expr in self._slot:
            return self._slot[expr]
        slot = self._compile_new(expr)
        self._slot[expr] = slot
        return slot

    def _compile_new(self, expr: sympy.Basic) -> int:
        if expr.is_Symbol:
            raise ValueError(f"The symbol {expr} is not a variable of this program.")
        if expr.is_number and (expr.is_Rational or expr in (sympy.pi, sympy.E)):
            value = arb_constant(expr)
            if expr.is_Rational:
                interval = ival.Interval(Fraction(int(expr.p), int(expr.q)))
            else:
                # At a fixed precision, so that producer and checker get the same interval
                # whatever precision each compiled the program at.
                saved = flint.ctx.prec
                flint.ctx.prec = 128
                try:
                    interval = ib.interval_of_arb(arb_constant(expr))
                finally:
                    flint.ctx.prec = saved
            return self._emit("const", (value, interval), ())
        if isinstance(expr, sympy.Add | sympy.Mul):
            op = "add" if isinstance(expr, sympy.Add) else "mul"
            return self._emit(op, None, tuple(self._compile(a) for a in expr.args))
        if isinstance(expr, sympy.Pow):
            base, e = expr.args
            b = self._compile(base)
            if e.is_Integer:
                k = int(e)
                if k >= 0:
                    return self._emit("unary", (_power_op(k), _interval_op(ib.power, k)), (b,))
                pair = (_inverse_power_op(-k), _interval_op(ib.inverse_power, -k))
                return self._emit("unary", pair, (b,))
            if e.is_Rational:
                p, q = int(e.p), int(e.q)
                pair = (_rational_power(p, q), ib.rational_power(p, q))
                return self._emit("unary", pair, (b,))
            if e.is_number and e.is_extended_real:
                return self._emit("rpow", None, (b, self._compile(e)))
            raise ValueError(f"The checker cannot enclose the power {expr}.")
        func = type(expr)
        if func in _UNARY and len(expr.args) == 1:
            pair = (_UNARY[func], ib.UNARY[func.__name__])
            return self._emit("unary", pair, (self._compile(expr.args[0]),))
        if func is sympy.DiracDelta and len(expr.args) == 1:
            return self._emit("unary", (_delta, ib.delta), (self._compile(expr.args[0]),))
        raise ValueError(f"The checker cannot enclose {str(expr)[:80]!r}.")

    def _run(
        self,
        inputs: Sequence[Any],
        side: int,
        multiply: Callable[[Any, Any], Any],
        real_power: Callable[[Any, Any], Any],
    ) -> list[Any]:
        """The output slots' values, with ``side`` 0 (arb) or 1 (intervals) of each
        constant and unary operation, and the arithmetic's own product and real power."""
        values: list[Any] = []
        for op, data, args in self._ops:
            if op == "var":
                value: Any = inputs[data]
            elif op == "const":
                value = data[side]
            elif op == "add":
                value = values[args[0]]
                for a in args[1:]:
                    value = value + values[a]
            elif op == "mul":
                value = values[args[0]]
                for a in args[1:]:
                    value = multiply(value, values[a])
            elif op == "rpow":
                value = real_power(values[args[0]], values[args[1]])
            elif side == 0:
                value = _apply(data[0], values[args[0]])
            else:
                value = data[1](values[args[0]])
            values.append(value)
        return [values[slot] for slot in self.outputs]

    def evaluate(self, inputs: Sequence[ArbArray]) -> list[ArbArray]:
        """The outputs on a batch: ``inputs[m]`` holds the balls of variable m, shape (B,).

        Returns one object array of shape (B,) per output (a constant output is broadcast).
        """
        batch = inputs[0].shape[0] if inputs else 1
        out = []
        for v in self._run(inputs, 0, _multiply, _arb_real_power):
            if not isinstance(v, np.ndarray):
                full = np.empty(batch, dtype=object)
                full[:] = [v] * batch
                v = full
            out.append(v)
        return out

    def evaluate_intervals(self, inputs: Sequence[ib.Intervals]) -> list[ib.Intervals]:
        """The outputs on a batch of boxes as intervals (:mod:`certify.check.interval_batch`):
        ``inputs[m]`` holds the intervals of variable m, shape (B,).

        Returns one interval array of shape (B,) per output (a constant output is broadcast);
        an output is empty (NaN ends) on a box where some operation leaves its domain.
        """
        batch = inputs[0].shape[0] if inputs else 1
        zeros = np.zeros(batch)
        out = []
        for v in self._run(inputs, 1, operator.mul, ib.real_power):
            if np.ndim(v.lo) == 0:
                v = ival.Interval(zeros + v.lo, zeros + v.hi)
            out.append(v)
        return out


def _arb_real_power(x: Any, e: Any) -> Any:
    return _binary(_real_power, x, e)


def _interval_op(fn: Callable[[Any, int], Any], k: int) -> Callable[[Any], Any]:
    def op(x: Any) -> Any:
        return fn(x, k)

    return op


def _point_power(x: flint.arb, k: int) -> flint.arb:
    out = flint.arb(1)
    for _ in range(k):
        out = out * x
    return out


def power(x: flint.arb, k: int) -> flint.arb:
    """x ** k for an integer k >= 0, from the powers of the ball's end points.

    x^k is monotone on each side of 0, so its range over the ball is spanned by the end
    points' powers (and 0 for an even power of a ball that contains 0). python-flint's own
    ``**`` is not used: it returns an indeterminate ball when the midpoint is exactly 0.
    """
    if k == 0:
        return flint.arb(1)
    if not x.is_finite():
        return flint.arb.nan()
    a, b = x.lower(), x.upper()
    if k % 2 == 1:
        return _point_power(a, k).union(_point_power(b, k))
    small, large = abs(a).min(abs(b)), abs(a).max(abs(b))
    low = flint.arb(0) if x.contains(0) else _point_power(small, k)
    return low.union(_point_power(large, k)).nonnegative_part()


def interval_product(x: flint.arb, y: flint.arb) -> flint.arb:
    """x * y from the products of the end points (the hull of the four corners).

    A ball product is m1 m2 +- (|m1| r2 + |m2| r1 + r1 r2): for wide balls its lower end
    falls far below the true range ([1, 20] * [1, 20] gives about [-180, 400]), which would
    make a positive denominator appear to contain 0.
    """
    a, b, c, d = x.lower(), x.upper(), y.lower(), y.upper()
    return (a * c).union(a * d).union(b * c).union(b * d)


def _power_op(k: int) -> Callable[[flint.arb], flint.arb]:
    def fn(x: flint.arb) -> flint.arb:
        return power(x, k)

    return fn


def _inverse_power_op(k: int) -> Callable[[flint.arb], flint.arb]:
    def fn(x: flint.arb) -> flint.arb:
        p = power(x, k)
        if p.contains(0) or not p.is_finite():
            return flint.arb.nan()
        # 1/p is monotone on a ball that excludes 0: its end points give the range.
        return (1 / p.lower()).union(1 / p.upper())

    return fn


def _multiply(x: Any, y: Any) -> Any:
    """Products of balls: by a constant (a point, to working precision) arb's own product,
    which is then as tight as it gets; of two varying balls the product of end points."""
    if isinstance(x, np.ndarray) and isinstance(y, np.ndarray):
        out = np.empty(x.shape, dtype=object)
        out[:] = [interval_product(a, b) for a, b in zip(x, y, strict=True)]
        return out
    return x * y


def _real_power(x: flint.arb, e: flint.arb) -> flint.arb:
    """x ** e = exp(e log x) for x > 0 (a constant, irrational e); indeterminate otherwise.

    For x > 0 the power is monotone in x and in e separately, so the values at the ball's
    end points (each with the whole ball e) span its range.
    """
    if not x > 0 or not e.is_finite():
        return flint.arb.nan()
    ends = [(e * end.log()).exp() for end in (x.lower(), x.upper())]
    return ends[0].union(ends[1])


def _binary(fn: Callable[[Any, Any], Any], x: Any, y: Any) -> Any:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        xs, ys = np.broadcast_arrays(np.asarray(x, dtype=object), np.asarray(y, dtype=object))
        out = np.empty(xs.shape, dtype=object)
        out[:] = [fn(a, b) for a, b in zip(xs.ravel(), ys.ravel(), strict=True)]
        return out.reshape(xs.shape)
    return fn(x, y)


def _apply(fn: Callable[[Any], Any], value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return map_arb(fn, value)
    return fn(value)
