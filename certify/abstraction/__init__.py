"""Stage 5: the finite transition system a certificate guarantees, and its use.

- :mod:`~certify.abstraction.cells`: cell decompositions of the reach sets;
- :mod:`~certify.abstraction.flows`: f_i in floating point and validated flow enclosures;
- :mod:`~certify.abstraction.transition_system`: post operators of the abstraction;
- :mod:`~certify.abstraction.feedback`: the feedback law that realises a transition;
- :mod:`~certify.abstraction.simulate`: closed-loop simulation against the certificate.
"""

from certify.abstraction.cells import Cell, CellDecomposition
from certify.abstraction.feedback import FeedbackLaw, feedback_law
from certify.abstraction.simulate import Simulation, Violation, simulate
from certify.abstraction.transition_system import Abstraction, AbstractionError

__all__ = [
    "Abstraction",
    "AbstractionError",
    "Cell",
    "CellDecomposition",
    "FeedbackLaw",
    "Simulation",
    "Violation",
    "feedback_law",
    "simulate",
]
