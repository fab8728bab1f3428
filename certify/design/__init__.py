"""Stage 2: the discretization: cell diameters d_max(i), time step dt and ratios mu(j, i).

- :mod:`~certify.design.conditions`: the paper's conditions, verified exactly;
- :mod:`~certify.design.cone`: the conic program at one time step (Clarabel);
- :mod:`~certify.design.program`: the search over ell = T/dt, its rounding and verification;
- :mod:`~certify.design.file`: a user's own design read from a file.
"""

from certify.design.conditions import DesignCheck, DesignPoint, verify_design
from certify.design.file import load_design
from certify.design.program import OBJECTIVES, DesignResult, design_network

__all__ = [
    "OBJECTIVES",
    "DesignCheck",
    "DesignPoint",
    "DesignResult",
    "design_network",
    "load_design",
    "verify_design",
]
