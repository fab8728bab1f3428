"""Straight-line programs: SymPy expressions compiled once, evaluated in arb or on intervals.

An :class:`ArbProgram` turns a list of SymPy expressions into a sequence of operations over
numbered slots, every shared subexpression computed once. :meth:`ArbProgram.evaluate` runs
it on NumPy object arrays of python-flint ``arb`` balls (the checker's points: witnesses;
the operations of :mod:`certify.check.arb_functions`); :meth:`ArbProgram.evaluate_intervals`
on interval arrays, one element per box, so one call per operation encloses it on a whole
batch of boxes (:mod:`certify.check.interval_batch`, with the same domain rules). No SymPy
tree is walked per box, and nothing here rounds by hand. A box on which some operation
leaves its domain is recognised at the outputs: they are not finite there
(:func:`~certify.check.arb_functions.finite_mask`).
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
from certify.check.arb_functions import (
    UNARY,
    ArbArray,
    apply,
    arb_real_power,
    delta,
    inverse_power_op,
    multiply,
    power_op,
    rational_power,
)

__all__ = ["ArbArray", "ArbProgram", "arb_constant"]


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
                    return self._emit("unary", (power_op(k), _interval_op(ib.power, k)), (b,))
                pair = (inverse_power_op(-k), _interval_op(ib.inverse_power, -k))
                return self._emit("unary", pair, (b,))
            if e.is_Rational:
                p, q = int(e.p), int(e.q)
                pair = (rational_power(p, q), ib.rational_power(p, q))
                return self._emit("unary", pair, (b,))
            if e.is_number and e.is_extended_real:
                return self._emit("rpow", None, (b, self._compile(e)))
            raise ValueError(f"The checker cannot enclose the power {expr}.")
        func = type(expr)
        if func in UNARY and len(expr.args) == 1:
            pair = (UNARY[func], ib.UNARY[func.__name__])
            return self._emit("unary", pair, (self._compile(expr.args[0]),))
        if func is sympy.DiracDelta and len(expr.args) == 1:
            return self._emit("unary", (delta, ib.delta), (self._compile(expr.args[0]),))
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
                value = apply(data[0], values[args[0]])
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
        for v in self._run(inputs, 0, multiply, arb_real_power):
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


def _interval_op(fn: Callable[[Any, int], Any], k: int) -> Callable[[Any], Any]:
    def op(x: Any) -> Any:
        return fn(x, k)

    return op
