"""Stage 1: reach sets and the rigorous bounds M(i), L_1(i), L_2(i).

- :mod:`~certify.bounds.reach`: growth-ball reach sets with verified step rates;
- :mod:`~certify.bounds.search`: the vectorised branch and bound and its cover trees;
- :mod:`~certify.bounds.polish`: CasADi local maximisation of the lower ends;
- :mod:`~certify.bounds.confirmation`: the checker's verification of each cover before a
  bound is stated;
- :mod:`~certify.bounds.domain_failure`: the refusal when f is not defined on a set;
- :mod:`~certify.bounds.sharing`: one search for congruent neighbourhoods, kept from one
  run (online horizon) to the next;
- :mod:`~certify.bounds.compute`: every agent's bounds, the stage's entry point.
"""

from certify.bounds.compute import (
    AgentBounds,
    Bound,
    BoundSettings,
    BoundsResult,
    bounds_to_json,
    compute_bounds,
)
from certify.bounds.reach import ReachSets, construct_reach_sets
from certify.bounds.sharing import SearchMemory

__all__ = [
    "AgentBounds",
    "Bound",
    "BoundSettings",
    "BoundsResult",
    "ReachSets",
    "SearchMemory",
    "bounds_to_json",
    "compute_bounds",
    "construct_reach_sets",
]
