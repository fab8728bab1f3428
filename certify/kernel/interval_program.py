"""Vectorised interval evaluation of SymPy expressions with outward rounding.

A :class:`IntervalProgram` compiles a list of SymPy expressions into a straight-line
program over the crival library (module ``ival``: IEEE 1788 intervals over NumPy arrays,
correctly rounded elementary functions), shared subexpressions computed once. One call
evaluates a whole batch of boxes.

Domain problems are not errors of the call but properties of a box: a box on which a
denominator contains zero, a logarithm or square root meets a non-positive or negative
range, or any intermediate result is unbounded, is marked invalid and its outputs are
``[-inf, inf]``. The branch and bound splits such boxes; when it cannot get rid of them the
bound is infinite and :attr:`IntervalProgram.labels` names the subexpression at fault.

Derivatives of ``abs`` are ``sign``, enclosed by its generalised gradient: ``[-1, 1]`` on
an interval containing zero. ``DiracDelta`` (a second derivative of ``abs``) makes the
outputs that contain it invalid on a box that meets its kink, and only those: validity is
tracked per output, so forms that do not need the missing derivative are still used there.

The domain conditions of f as written (:mod:`dynamics.domain`; SymPy may have simplified
the operations they come from away) are compiled as guards: a box on which a guard is not
proven makes every output invalid, with the guard's label (``sqrt(x**2 - 1) needs
x**2 - 1 >= 0``) as the fault.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import ival
import numpy as np
import sympy

from certify.kernel.ival_rows import BINARY, UNARY, Rows
from dynamics.domain import DomainCondition

__all__ = ["DOMAIN_FAULT", "IntervalBatch", "IntervalProgram", "guard_label", "interval_constant"]

#: The word that marks a fault label as a domain condition that was not proven.
DOMAIN_FAULT = " needs "


def guard_label(condition: DomainCondition) -> str:
    """The fault label of a domain condition: ``"<operation> needs <condition>"``."""
    return f"{condition.source or condition.expr}{DOMAIN_FAULT}{condition.text()}"


FloatArray = np.ndarray


@dataclass(frozen=True)
class IntervalBatch:
    """Outputs of a program on a batch of boxes.

    Attributes
    ----------
    lo, hi
        Arrays of shape (B, K): output k on box b lies in [lo[b, k], hi[b, k]].
    invalid
        Boolean array of shape (B,): some output is not defined (or not bounded) on the
        whole box.
    fault
        Integer array of shape (B,): index into :attr:`IntervalProgram.labels` of the first
        subexpression that failed on an invalid box, -1 on valid ones.
    output_invalid
        Boolean array of shape (B, K): output k is not defined (or not bounded) on box b;
        its enclosure is [-inf, inf]. The other outputs of the box stay usable (the
        derivative of ``abs`` at its kink does not spoil ``abs`` itself).
    """

    lo: FloatArray
    hi: FloatArray
    invalid: np.ndarray
    fault: np.ndarray
    output_invalid: np.ndarray


def interval_constant(value: sympy.Expr) -> ival.Interval:
    """A rigorous enclosure of a constant SymPy number."""
    if isinstance(value, sympy.Rational):
        return ival.Interval(Fraction(int(value.p), int(value.q)))
    if value == sympy.pi:
        return ival.atan(ival.Interval(1.0)) * 4
    if value == sympy.E:
        return ival.exp(ival.Interval(1.0))
    if isinstance(value, sympy.Float):
        # A Float is only ever produced by the user's Python code; its value is exact binary.
        return ival.Interval(Fraction(str(value)))
    raise TypeError(f"Cannot enclose the constant {value}.")


#: SymPy's functions and ival's names of them.
_UNARY: dict[type, str] = {
    sympy.sin: "sin",
    sympy.cos: "cos",
    sympy.tan: "tan",
    sympy.exp: "exp",
    sympy.tanh: "tanh",
    sympy.atan: "atan",
    sympy.sinh: "sinh",
    sympy.cosh: "cosh",
    sympy.Abs: "abs",
}


class IntervalProgram:
    """Compiled interval evaluation of ``exprs`` in the variables ``symbols``.

    Parameters
    ----------
    exprs
        The expressions (outputs), in SymPy.
    symbols
        The variables; column m of a batch is symbol m.
    guards
        Domain conditions that must hold on a box for any output to be valid there.

    Examples
    --------
    >>> import numpy as np, sympy
    >>> x = sympy.Symbol("x", real=True)
    >>> prog = IntervalProgram([x**2 - x], [x])
    >>> out = prog.evaluate(np.array([[0.0]]), np.array([[1.0]]))
    >>> float(out.lo[0, 0]), float(out.hi[0, 0])
    (-1.0, 1.0)
    """

    def __init__(
        self,
        exprs: Sequence[sympy.Expr],
        symbols: Sequence[sympy.Symbol],
        guards: Sequence[DomainCondition] = (),
    ) -> None:
        self.symbols = tuple(symbols)
        self._slot: dict[sympy.Basic, int] = {}
        self._ops: list[tuple[str, object, tuple[int, ...]]] = []
        #: Text of every subexpression, for messages on invalid boxes.
        self.labels: list[str] = []
        for k, s in enumerate(self.symbols):
            self._slot[s] = self._emit("var", k, (), str(s))
        self.outputs = tuple(self._compile(e) for e in exprs)
        #: (slot of the guarded expression, relation, index of the guard's label).
        self._guards: list[tuple[int, str, int]] = []
        for condition in guards:
            slot = self._compile(condition.expr)
            self.labels.append(guard_label(condition)[:160])
            self._guards.append((slot, condition.relation, len(self.labels) - 1))
        self._unbounded_label = len(self.labels)
        self.labels.append("an unbounded intermediate result (a pole of tan, or overflow)")
        # An operation of k > 2 arguments is a chain of k - 1 binary calls: the k - 2
        # intermediate results get slots of their own after the operations' slots.
        self._temps: list[tuple[int, ...]] = []
        slots = len(self._ops)
        for op, _, args in self._ops:
            extra = len(args) - 2 if op in ("add", "mul") and len(args) > 2 else 0
            self._temps.append(tuple(range(slots, slots + extra)))
            slots += extra
        self._slots = slots

    def _emit(self, op: str, data: object, args: tuple[int, ...], label: str) -> int:
        self._ops.append((op, data, args))
        self.labels.append(label if len(label) <= 80 else label[:77] + "...")
        return len(self._ops) - 1

    def _compile(self, expr: sympy.Basic) -> int:
        if expr in self._slot:
            return self._slot[expr]
        slot = self._compile_new(expr)
        self._slot[expr] = slot
        return slot

    def _compile_new(self, expr: sympy.Basic) -> int:
        label = str(expr)
        if expr.is_Symbol:
            raise ValueError(f"The symbol {expr} is not a variable of this program.")
        if expr.is_Rational or expr.is_Float or expr in (sympy.pi, sympy.E):
            return self._emit("const", interval_constant(expr), (), label)
        return self._compile_composite(expr, label)

    def _compile_composite(self, expr: sympy.Basic, label: str) -> int:
        if isinstance(expr, sympy.Add):
            args = tuple(self._compile(a) for a in expr.args)
            return self._emit("add", None, args, label)
        if isinstance(expr, sympy.Mul):
            num: list[int] = []
            den: list[int] = []
            for a in expr.args:
                if isinstance(a, sympy.Pow) and a.exp.is_Integer and a.exp < 0:
                    den.append(self._compile(sympy.Pow(a.base, -a.exp)))
                else:
                    num.append(self._compile(a))
            if not num:
                num.append(self._compile(sympy.Integer(1)))
            slot = self._emit("mul", None, tuple(num), label) if len(num) > 1 else num[0]
            if den:
                d = self._emit("mul", None, tuple(den), label) if len(den) > 1 else den[0]
                slot = self._emit("div", None, (slot, d), f"the denominator {self.labels[d]}")
            return slot
        if isinstance(expr, sympy.Pow):
            base, e = expr.args
            b = self._compile(base)
            if e.is_Integer:
                k = int(e)
                if k >= 0:
                    return self._emit("pown", k, (b,), label)
                one = self._compile(sympy.Integer(1))
                p = self._emit("pown", -k, (b,), label) if k != -1 else b
                return self._emit("div", None, (one, p), label)
            if e == sympy.Rational(1, 2):
                return self._emit("sqrt", None, (b,), label)
            if e.is_Rational:
                q = self._compile(e)
                return self._emit("powq", Fraction(int(e.p), int(e.q)), (b, q), label)
            if e.is_number and e.is_extended_real:
                # An irrational constant exponent: base**e = exp(e log(base)) for base > 0,
                # with e enclosed as the constant expression it is (sqrt(2), pi).
                log_b = self._emit("log", None, (b,), label)
                product = self._emit("mul", None, (self._compile(e), log_b), label)
                return self._emit("unary", "exp", (product,), label)
            raise ValueError(f"Unsupported power {expr}: exponents must be real constants.")
        func = type(expr)
        if func in _UNARY:
            return self._emit("unary", _UNARY[func], (self._compile(expr.args[0]),), label)
        if func is sympy.log:
            return self._emit("log", None, (self._compile(expr.args[0]),), label)
        if func is sympy.sign:
            return self._emit("sign", None, (self._compile(expr.args[0]),), label)
        if func is sympy.DiracDelta and len(expr.args) == 1:
            return self._emit("delta", None, (self._compile(expr.args[0]),), label)
        raise ValueError(f"Cannot build an interval enclosure of {label!r}.")

    def evaluate(self, lo: FloatArray, hi: FloatArray) -> IntervalBatch:
        """Enclose every output on each box [lo[b], hi[b]] (arrays of shape (B, m))."""
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        with np.errstate(all="ignore"):
            return self._evaluate(lo, hi)

    def _evaluate(self, lo: FloatArray, hi: FloatArray) -> IntervalBatch:
        batch = lo.shape[0]
        # A box with lo > hi (or a NaN end) is empty, as ival.Interval makes it: its
        # outputs come out empty, so unbounded, so invalid.
        empty = ~(lo <= hi)
        if empty.any():
            lo, hi = np.where(empty, np.nan, lo), np.where(empty, np.nan, hi)
        rows = Rows(self._slots, batch)
        faults = self._run(rows, lo, hi)
        return self._outputs(rows.values, faults, batch)

    def _run(self, rows: Rows, lo: FloatArray, hi: FloatArray) -> list[np.ndarray | None]:
        """Every operation on the rows of the boxes; per slot, the index of the first
        subexpression that failed on each box (-1: none), or None for a slot that is valid
        everywhere (constants, variables)."""
        batch = lo.shape[0]
        w = rows.values
        faults: list[np.ndarray | None] = []

        def inherit(args: tuple[int, ...]) -> np.ndarray | None:
            out: np.ndarray | None = None
            for a in args:
                f = faults[a]
                if f is None:
                    continue
                out = f.copy() if out is None else np.where(out >= 0, out, f)
            return out

        def mark(fault: np.ndarray | None, bad: np.ndarray, index: int) -> np.ndarray | None:
            if not bad.any():
                return fault
            if fault is None:
                fault = np.full(batch, -1, dtype=np.int64)
            fault[(fault < 0) & bad] = index
            return fault

        for index, (op, data, args) in enumerate(self._ops):
            fault = inherit(args)
            if op == "var":
                k = int(data)  # type: ignore[call-overload]
                w[2 * index] = lo[:, k]
                w[2 * index + 1] = hi[:, k]
            elif op == "const":
                value: ival.Interval = data
                w[2 * index] = value.lo
                w[2 * index + 1] = value.hi
            elif op in ("add", "mul"):
                call = BINARY[op]
                acc = args[0]
                for a, z in zip(args[1:], (*self._temps[index], index), strict=True):
                    rows.binary(call, acc, a, z)
                    acc = z
            elif op == "div":
                d = args[1]
                fault = mark(fault, (w[2 * d] <= 0) & (w[2 * d + 1] >= 0), index)
                rows.binary(BINARY["div"], args[0], d, index)
            elif op == "pown":
                rows.pown(args[0], int(data), index)  # type: ignore[call-overload]
            elif op == "sqrt":
                fault = mark(fault, w[2 * args[0]] < 0, index)
                rows.unary(UNARY["sqrt"], args[0], index)
            elif op == "powq":
                q = data if isinstance(data, Fraction) else Fraction(str(data))
                arg_lo = w[2 * args[0]]
                fault = mark(fault, arg_lo <= 0 if q < 0 else arg_lo < 0, index)
                rows.binary(BINARY["pow"], args[0], args[1], index)
            elif op == "log":
                fault = mark(fault, w[2 * args[0]] <= 0, index)
                rows.unary(UNARY["log"], args[0], index)
            elif op == "sign":
                a_lo, a_hi = w[2 * args[0]], w[2 * args[0] + 1]
                w[2 * index] = np.where(a_lo < 0, -1.0, np.where(a_lo > 0, 1.0, 0.0))
                w[2 * index + 1] = np.where(a_hi > 0, 1.0, np.where(a_hi < 0, -1.0, 0.0))
            elif op == "delta":
                a_lo, a_hi = w[2 * args[0]], w[2 * args[0] + 1]
                fault = mark(fault, (a_lo <= 0) & (a_hi >= 0), index)
                w[2 * index : 2 * index + 2] = 0.0
            else:  # unary
                rows.unary(UNARY[str(data)], args[0], index)
            faults.append(fault)
        return faults

    def _outputs(self, w: FloatArray, faults: list[np.ndarray | None], batch: int) -> IntervalBatch:
        """The outputs' rows, invalid where a subexpression failed or a guard is not proven."""
        n_out = len(self.outputs)
        out_lo = np.empty((batch, n_out))
        out_hi = np.empty((batch, n_out))
        out_fault = np.full((batch, n_out), -1, dtype=np.int64)
        for k, slot in enumerate(self.outputs):
            out_lo[:, k] = w[2 * slot]
            out_hi[:, k] = w[2 * slot + 1]
            f = faults[slot]
            if f is not None:
                out_fault[:, k] = f
        unbounded = ~(np.isfinite(out_lo) & np.isfinite(out_hi))
        out_fault = np.where((out_fault < 0) & unbounded, self._unbounded_label, out_fault)
        # A guard not proven on a box: f is not known to be defined there, so no output is;
        # the guard is named (rather than a subexpression it makes fail).
        for slot, relation, label in reversed(self._guards):
            g_lo, g_hi = w[2 * slot], w[2 * slot + 1]
            if relation == ">":
                holds = g_lo > 0
            elif relation == ">=":
                holds = g_lo >= 0
            else:
                holds = (g_lo > 0) | (g_hi < 0)
            guard_fault = faults[slot]
            if guard_fault is not None:
                holds = holds & (guard_fault < 0)
            out_fault[~holds, :] = label
        output_invalid = out_fault >= 0
        out_lo[output_invalid] = -np.inf
        out_hi[output_invalid] = np.inf
        invalid = np.asarray(output_invalid.any(axis=1))
        first = np.argmax(output_invalid, axis=1)
        fault = np.where(invalid, out_fault[np.arange(batch), first], -1)
        return IntervalBatch(out_lo, out_hi, invalid, fault, output_invalid)
