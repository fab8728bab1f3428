"""The numerical kernel every stage builds on.

- :mod:`~certify.kernel.interval_program`: SymPy expressions compiled to vectorised interval
  programs with outward rounding and the domain guards of f, evaluated with ival's C
  functions on the rows of one workspace (:mod:`~certify.kernel.ival_rows`);
- :mod:`~certify.kernel.local_problem`: f_i in canonical variables, grouped by agent, and the
  quantities whose suprema are M, L_1, L_2;
- :mod:`~certify.kernel.casadi_expr`: the same expressions as CasADi graphs (derivatives,
  local optimisation);
- :mod:`~certify.kernel.sets`: closed balls with exact centres and radii.
"""

from certify.kernel.interval_program import IntervalBatch, IntervalProgram, interval_constant
from certify.kernel.local_problem import LocalProblem, Quantity, canonical_symbols, group_agents
from certify.kernel.sets import Ball

__all__ = [
    "Ball",
    "IntervalBatch",
    "IntervalProgram",
    "LocalProblem",
    "Quantity",
    "canonical_symbols",
    "group_agents",
    "interval_constant",
]
