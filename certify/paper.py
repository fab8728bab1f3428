"""The paper's numbered equations and theorem as a reader of the paper knows them.

Code and docstrings name the paper's formulas by their LaTeX labels (``deltat:interval``);
what a user reads (reports, checker messages, errors) names them by number and meaning:
``eq. 5.5, the time-step interval``. The numbers are those of the paper (equations numbered
within sections, ``amsart``); :func:`plain_references` rewrites every ``(label)`` in a text.
"""

from __future__ import annotations

import re

__all__ = ["REFERENCES", "THEOREM", "cite", "plain_references"]

#: label -> (number in the paper, what it states).
REFERENCES: dict[str, tuple[str, str]] = {
    "single:integrator": ("3.1", "the agents' dynamics"),
    "beta:bound": ("3.2", "the bound on the cells' size"),
    "input:bound": ("3.3", "the input bound"),
    "dynamics:bound": ("3.5", "the bound on |f_i|"),
    "constant:ci": ("3.6", "the growth constant c_i"),
    "reachset:includedin:sigma:inflated": ("3.7", "the inflated reach set"),
    "reachset:includedin:sigma:interval:inflated": (
        "3.8",
        "the inflated reach set over an interval",
    ),
    "function:g": ("3.10", "the bound M(i) on |g_i|"),
    "dynamics:bound1": ("3.11", "the Lipschitz bound in the neighbours' states"),
    "dynamics:bound2": ("3.12", "the Lipschitz bound in the own state"),
    "post:operator:def": ("3.34", "the post operator"),
    "reference:points": ("4.2", "the cells' reference points"),
    "reference:trajectory": ("4.7", "the reference trajectory chi_i"),
    "distance:r": ("4.8", "the radius r_i of the guaranteed ball"),
    "diameters:restrictions": ("5.1", "the diameter ratios"),
    "diameters:restrictions:consistency": ("5.2", "the cycle condition on the ratios mu"),
    "deltat:interval": ("5.5", "the time-step interval"),
    "dmax:interval": ("5.6", "the cell-diameter interval"),
    "reachball:inclusion": ("5.7", "the guaranteed ball inside the inflated reach set"),
    "planning:condition": ("5.8", "the well-posed transitions"),
    "vector:wi": ("5.13", "the vector w_i of the feedback law"),
}

#: The theorem whose conditions a certificate claims.
THEOREM = "Theorem 5.1"

_LABEL = re.compile(r"\(([a-z]+(?::[a-z0-9]+)+)\)")


def cite(label: str) -> str:
    """``eq. 5.5, the time-step interval`` for ``deltat:interval``.

    Raises
    ------
    KeyError
        For a label that is not in :data:`REFERENCES`.
    """
    if label == "discretizations:for:planning":
        return THEOREM
    number, name = REFERENCES[label]
    return f"eq. {number}, {name}"


def plain_references(text: str) -> str:
    """``text`` with every ``(label)`` of the paper replaced by ``(eq. 5.5, its meaning)``."""

    def sub(m: re.Match[str]) -> str:
        label = m.group(1)
        if label == "discretizations:for:planning":
            return f"({THEOREM})"
        if label not in REFERENCES:
            return m.group(0)
        return f"({cite(label)})"

    return _LABEL.sub(sub, text)
