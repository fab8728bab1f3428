"""The producer states only what the checker reproduces: raised claims, repaired covers."""

from __future__ import annotations

import math
from fractions import Fraction

from certify.bounds.confirmation import CheckerConfirmation, CoverClaim
from certify.check import CoverTask, prove_covers
from dynamics import parse_spec_text

SPEC = """
name: pair
state: [x]
horizon: {T: 0.5, tau: 0.2}
agents:
  - {name: a, x0: [1], v_max: 1, neighbors: [b], f: ["x**2 + 0.1*x_b**2"]}
  - {name: b, x0: [0.5], v_max: 1, neighbors: [a], f: ["x*x_a"]}
  - {name: c, x0: [0.5], v_max: 1, neighbors: [], f: ["x - x**2"]}
"""
RADII = (Fraction(1, 4), Fraction(1, 4))
# sup |f_a| over [0.75, 1.25] x [0.25, 0.75] is 1.25^2 + 0.1 * 0.75^2 = 1.61875.
TRUE_SUP = 1.61875


def _confirmation() -> CheckerConfirmation:
    return CheckerConfirmation(parse_spec_text(SPEC))


def test_a_claim_below_the_supremum_is_raised_to_one_the_checker_proves() -> None:
    confirm = _confirmation()
    claim = CoverClaim(0, "M", RADII, "0.1.LL1.LL", TRUE_SUP * (1 - 1e-3))
    (out,) = confirm.covers([claim])
    assert out.upper >= TRUE_SUP
    (outcome,) = prove_covers(
        confirm.network, [CoverTask(0, "M", RADII, out.tree, Fraction(out.upper))]
    )
    assert outcome.ok


def test_loose_leaves_are_split_before_the_claim_is_raised() -> None:
    confirm = _confirmation()
    # x - x^2 on [0, 1]: sup 1/4, but one leaf over the whole interval encloses it loosely,
    # so the leaf is split before the claim is raised.
    (out,) = confirm.covers([CoverClaim(2, "M", (Fraction(1, 2),), "L", 0.25 * 1.001)])
    assert out.repaired > 0
    assert out.tree != "L"
    assert 0.25 <= out.upper <= 0.25 * 1.5


def test_a_pruned_box_that_meets_the_set_becomes_a_leaf() -> None:
    confirm = _confirmation()
    (out,) = confirm.covers([CoverClaim(0, "M", RADII, "0.PL", 2.0)])
    assert "P" not in out.tree
    assert math.isfinite(out.upper)


def test_lower_bound_is_lowered_to_what_the_checker_attains() -> None:
    confirm = _confirmation()
    point = (1.25, 0.75)
    assert confirm.lower(0, "M", point, 10.0) <= TRUE_SUP
    assert confirm.lower(0, "M", point, 1.0) == 1.0
