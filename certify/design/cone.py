"""The design's conic program at one time step, built once per network and solved by Clarabel.

For a fixed dt (and fixed lambda), with mu(j, i) = d_max(j) / d_max(i), the conditions of
Theorem discretizations:for:planning are second-order-cone constraints (docs/theory.md, "The
convex program"). Every condition is divided by dt, and the variables are e = d / dt, so
that every term is of order one whatever dt is (with d itself, tiny cells at large ell
left the solver "inaccurate" on designs that exist). For every agent i:

    (B1)/dt:  e_i (1 + L_2 dt) + L_1 dt t_i  <=  k 2 (1 - lambda) v_max
    (B2)/dt:  e_i + L_1 dt t_i  <=  k (2 (1 - lambda) v_max - 2 (L_1 M_bold + L_2 lambda v_max) dt)
    t_i >= ||e_N(i)||                                           (a second-order cone)

with k = (1 - 1e-6)(1 - m) (a relative margin from every strict bound, on top of the safety
margin m; the exact verification decides). The objective is sum log e_i (exponential
cones), min e_i, or the total cell count sum vol_i e_i^-n (power cones).

The program is written for Clarabel directly: its matrices are the same at every dt but
for the coefficients that are affine in dt, which are filled in per solve (about a
millisecond for a small network, where a modelling layer cost ten). With ``rho`` lambda is
a variable too (it enters linearly), bounded by lambda v_max dt >= rho d_max.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import clarabel
import numpy as np
import scipy.sparse as sparse

from certify.design.conditions import AgentData, m_bold_float

__all__ = ["OBJECTIVES", "SOLVER_RETRIES", "DesignSearch"]

#: Objective names (a public contract of ``certify run --objective``).
OBJECTIVES = ("product", "cells", "minmax")

#: Relative margin kept from every strict bound when solving (the exact check decides).
MARGIN = 1e-6

#: Clarabel's settings tried in turn until one ends at an accurate optimum: its defaults,
#: then a smaller static regularisation, more equilibration, and tighter tolerances with
#: more iterations. Networks of many alike agents (rows that differ in the last digits)
#: leave the defaults "inaccurate" at some dt where the others find the optimum.
SOLVER_RETRIES: tuple[dict[str, float], ...] = (
    {},
    {"static_regularization_constant": 1e-7},
    {"equilibrate_max_iter": 50},
    {"max_iter": 500, "tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7},
)

#: Statuses that settle a dt for good: no other setting makes the program feasible.
_CERTAIN = ("PrimalInfeasible", "DualInfeasible")


@dataclass
class _Rows:
    """Sparse rows whose values and right-hand sides are affine in dt: value = a + dt b."""

    rows: list[int] = field(default_factory=list)
    cols: list[int] = field(default_factory=list)
    a: list[float] = field(default_factory=list)
    b: list[float] = field(default_factory=list)
    rhs_a: list[float] = field(default_factory=list)
    rhs_b: list[float] = field(default_factory=list)

    def row(self, entries: Sequence[tuple[int, float, float]], rhs: tuple[float, float]) -> None:
        """One row: (column, constant coefficient, coefficient of dt) per entry."""
        r = len(self.rhs_a)
        for col, a, b in entries:
            self.rows.append(r)
            self.cols.append(col)
            self.a.append(a)
            self.b.append(b)
        self.rhs_a.append(rhs[0])
        self.rhs_b.append(rhs[1])

    @property
    def count(self) -> int:
        return len(self.rhs_a)


class DesignSearch:
    """The conic program over e = d / dt (and lambda), built once per network.

    Parameters
    ----------
    data
        The agents' exact data.
    objective
        One of :data:`OBJECTIVES`.
    rho
        When given, lambda is optimised so that lambda v_max dt >= rho d_max.
    n
        The state dimension.
    margin
        The safety margin m in [0, 1): every right-hand side is multiplied by 1 - m.
    """

    def __init__(
        self,
        data: list[AgentData],
        objective: str,
        rho: float | None,
        n: int,
        margin: Fraction = Fraction(0),
    ) -> None:
        if objective not in OBJECTIVES:
            raise ValueError(
                f"Unknown objective {objective!r}; use one of {', '.join(OBJECTIVES)}."
            )
        self.data, self.objective, self.rho, self.n = data, objective, rho, n
        count = len(data)
        self.v = np.array([float(a.v_max) for a in data])
        self.l1 = np.array([float(a.L1) for a in data])
        self.l2 = np.array([float(a.L2) for a in data])
        self.mb = np.array([m_bold_float(data, i) for i in range(count)])
        self.lam = np.array([float(a.lam) for a in data])
        # Columns: e (count), t (one per agent with neighbours), then lambda (with rho),
        # then the objective's auxiliaries.
        self._t = {i: count + k for k, i in enumerate(i for i, a in enumerate(data) if a.neighbors)}
        column = count + len(self._t)
        self._lam0 = column if rho is not None else -1
        column += count if rho is not None else 0
        self._aux0 = column
        aux = {"product": count, "minmax": 1, "cells": count}[objective]
        self.columns = column + aux
        self._linear = self._linear_rows(float((1 - MARGIN) * float(1 - margin)), margin)
        self._cone_rows, self._cones = self._cone_part()
        self._q = self._objective()

    def _linear_rows(self, keep: float, margin: Fraction) -> _Rows:
        """The inequalities (B1)/dt, (B2)/dt, and those of lambda and of the objective."""
        out = _Rows()
        v, l1, l2, mb, lam = self.v, self.l1, self.l2, self.mb, self.lam
        for i in range(len(self.data)):
            t = [(self._t[i], 0.0, float(l1[i]))] if i in self._t else []
            if self.rho is None:
                out.row([(i, 1.0, float(l2[i])), *t], (keep * 2 * (1 - lam[i]) * v[i], 0.0))
                rhs_b = -keep * 2 * (l1[i] * mb[i] + l2[i] * lam[i] * v[i])
                out.row([(i, 1.0, 0.0), *t], (keep * 2 * (1 - lam[i]) * v[i], rhs_b))
                continue
            li = self._lam0 + i
            out.row([(i, 1.0, float(l2[i])), *t, (li, keep * 2 * v[i], 0.0)], (keep * 2 * v[i], 0))
            out.row(
                [(i, 1.0, 0.0), *t, (li, keep * 2 * v[i], keep * 2 * l2[i] * v[i])],
                (keep * 2 * v[i], -keep * 2 * l1[i] * mb[i]),
            )
            # The planning capability r_i = lambda v dt >= rho d_i reads lambda v >= rho e.
            out.row([(i, float(self.rho), 0.0), (li, -float(v[i]), 0.0)], (0.0, 0.0))
            out.row([(li, -1.0, 0.0)], (-1e-6, 0.0))
            out.row([(li, 1.0, 0.0)], (1 - 1e-6, 0.0))
            if margin:
                # (deltat:interval) with margin: dt (L1 Mb + L2 lam v) <= (1 - m)(1 - lam) v;
                # without one, (B2) implies it.
                out.row([(li, keep * v[i], l2[i] * v[i])], (keep * v[i], -float(l1[i] * mb[i])))
        if self.objective == "minmax":
            for i in range(len(self.data)):
                out.row([(self._aux0, 1.0, 0.0), (i, -1.0, 0.0)], (0.0, 0.0))
        return out

    def _cone_part(self) -> tuple[sparse.csc_matrix, list[object]]:
        """Rows -x of the cone blocks (their right-hand sides are 0 but for the 1s of the
        exponential and power cones) and the cone list, linear block first."""
        rows: list[int] = []
        cols: list[int] = []
        self._cone_rhs: list[float] = []
        cones: list[object] = [clarabel.NonnegativeConeT(self._linear.count)]

        def entry(col: int | None, rhs: float = 0.0) -> None:
            if col is not None:
                rows.append(len(self._cone_rhs))
                cols.append(col)
            self._cone_rhs.append(rhs)

        for i, t in self._t.items():
            entry(t)
            for j in self.data[i].neighbors:
                entry(j)
            cones.append(clarabel.SecondOrderConeT(1 + len(self.data[i].neighbors)))
        count = len(self.data)
        for i in range(count):
            if self.objective == "product":
                # (s_i, 1, e_i) in the exponential cone: s_i <= log e_i.
                entry(self._aux0 + i)
                entry(None, 1.0)
                entry(i)
                cones.append(clarabel.ExponentialConeT())
            elif self.objective == "cells":
                # (w_i, e_i, 1) in the power cone of 1/(n+1): w_i >= e_i^-n.
                entry(self._aux0 + i)
                entry(i)
                entry(None, 1.0)
                cones.append(clarabel.PowerConeT(1.0 / (self.n + 1)))
        shape = (len(self._cone_rhs), self.columns)
        block = sparse.csc_matrix((-np.ones(len(rows)), (rows, cols)), shape=shape)
        return block, cones

    def _objective(self) -> np.ndarray:
        q = np.zeros(self.columns)
        count = len(self.data)
        if self.objective == "product":
            q[self._aux0 : self._aux0 + count] = -1.0
        elif self.objective == "minmax":
            q[self._aux0] = -1.0
        else:
            vol = np.array([float(a.radius) ** self.n for a in self.data])
            q[self._aux0 : self._aux0 + count] = vol / max(float(vol.max()), 1e-300)
        return q

    def _problem(self, dt: float) -> tuple[sparse.csc_matrix, np.ndarray]:
        lin = self._linear
        values = np.asarray(lin.a) + dt * np.asarray(lin.b)
        shape = (lin.count, self.columns)
        top = sparse.csc_matrix((values, (lin.rows, lin.cols)), shape=shape)
        rhs = np.asarray(lin.rhs_a) + dt * np.asarray(lin.rhs_b)
        A = sparse.vstack([top, self._cone_rows], format="csc")
        return A, np.concatenate([rhs, np.asarray(self._cone_rhs)])

    def _solve_once(
        self, A: sparse.csc_matrix, b: np.ndarray, options: dict[str, float]
    ) -> tuple[str, np.ndarray | None]:
        """One Clarabel solve: its status name and the primal solution."""
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, value in options.items():
            setattr(settings, key, value)
        P = sparse.csc_matrix((self.columns, self.columns))
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            solution = clarabel.DefaultSolver(P, self._q, A, b, self._cones, settings).solve()
        status = str(solution.status).split(".")[-1]
        return status, np.asarray(solution.x, dtype=float)

    def solve(self, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Optimal (d, lambda) at ``dt``, or None when infeasible or the solver is unsure."""
        if (
            self.rho is None
            and (
                2 * (1 - self.lam) * self.v
                <= 2 * dt * (self.l1 * self.mb + self.l2 * self.lam * self.v)
            ).any()
        ):
            return None
        A, b = self._problem(dt)
        for options in SOLVER_RETRIES:
            status, x = self._solve_once(A, b, options)
            if status == "Solved" and x is not None and np.isfinite(x).all():
                break
            if status in _CERTAIN:
                return None
        else:
            return None  # no accurate optimum ("AlmostSolved"): never a certificate
        count = len(self.data)
        e = x[:count]
        lam = self.lam if self.rho is None else x[self._lam0 : self._lam0 + count]
        if not (e > 0).all() or not math.isfinite(float(e.sum())):
            return None
        return e * dt, np.asarray(lam)
