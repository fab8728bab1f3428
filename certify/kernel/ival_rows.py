"""ival's operations on the rows of one workspace array, one C call each.

An interval program evaluates a hundred operations on a few hundred to a few thousand boxes
at a time, thousands of times per search. Through ival's Python classes each operation
costs about 40 microseconds of checks, broadcasting and allocation before the C loop runs,
more than the loop itself on such batches. The program's values instead live in the rows of
one float64 array (row 2s holds the lower ends of slot s, row 2s + 1 the upper ends), and
each operation is one call of ival's C function on row addresses (the same library and the
same functions as ``ival.Interval``: every end rounded outward, the elementary functions
CORE-MATH's correctly rounded ones). No call's output overlaps its inputs.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable

import ival
import numpy as np

__all__ = ["BINARY", "UNARY", "Rows", "pown"]

_lib = ctypes.CDLL(ival.library_path)
_P = ctypes.c_void_p
_N = ctypes.c_size_t


def _function(name: str, pointers: int) -> Callable[..., None]:
    f = getattr(_lib, "ival_" + name)
    f.argtypes = [_P] * pointers + [_N]
    f.restype = None
    return f  # type: ignore[no-any-return]


#: (lo_x, hi_x, lo_y, hi_y, lo_z, hi_z, n): Z = X op Y elementwise.
BINARY = {name: _function(name, 6) for name in ("add", "sub", "mul", "div", "pow")}

#: (lo_x, hi_x, lo_z, hi_z, n): Z = f(X) elementwise.
UNARY = {
    name: _function(name, 4)
    for name in (
        "sin",
        "cos",
        "tan",
        "exp",
        "log",
        "sqrt",
        "tanh",
        "atan",
        "sinh",
        "cosh",
        "abs",
        "neg",
    )
}

#: (lo_x, hi_x, p (C int per element), lo_z, hi_z, n): Z = X^p elementwise (1788's pown).
pown = _function("pown", 5)


class Rows:
    """A workspace of ``2 * slots`` rows of ``batch`` float64 values each."""

    def __init__(self, slots: int, batch: int) -> None:
        self.values = np.empty((2 * slots, batch))
        self.batch = batch
        self._base = int(self.values.ctypes.data)
        self._stride = 8 * batch
        self._powers: dict[int, tuple[np.ndarray, int]] = {}

    def lo(self, slot: int) -> int:
        """Address of the lower ends of ``slot``."""
        return self._base + 2 * slot * self._stride

    def hi(self, slot: int) -> int:
        """Address of the upper ends of ``slot``."""
        return self._base + (2 * slot + 1) * self._stride

    def binary(self, f: Callable[..., None], x: int, y: int, z: int) -> None:
        """Slot z = f(slot x, slot y)."""
        f(self.lo(x), self.hi(x), self.lo(y), self.hi(y), self.lo(z), self.hi(z), self.batch)

    def unary(self, f: Callable[..., None], x: int, z: int) -> None:
        """Slot z = f(slot x)."""
        f(self.lo(x), self.hi(x), self.lo(z), self.hi(z), self.batch)

    def pown(self, x: int, p: int, z: int) -> None:
        """Slot z = (slot x)^p."""
        if p not in self._powers:
            exponents = np.full(self.batch, p, dtype=np.intc)
            self._powers[p] = (exponents, int(exponents.ctypes.data))
        pown(self.lo(x), self.hi(x), self._powers[p][1], self.lo(z), self.hi(z), self.batch)
