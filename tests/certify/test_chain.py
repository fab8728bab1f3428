"""The invariant of the whole chain: every certificate that run certifies passes check.

Random networks (``tests/strategies.chain_spec``) go through bounds, design, certificate
and the independent checker. Each must either be certified and check, or be refused with
a reason that names an agent; no warning of any library may escape. The quick profile runs
in the default suite; ``python -m pytest -m slow`` runs the long one.
"""

from __future__ import annotations

import json
import os
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.errors import NotCertifiableError
from certify.format import certificate_json
from certify.pipeline import certify_network
from dynamics import load_network, network_from_mapping
from tests.strategies import chain_spec, robust_chain_spec

REGRESSIONS = Path(__file__).parent / "regressions"

#: Budgets drawn per example: the tiny ones exercise covers cut short by the budget.
BUDGETS = st.sampled_from([4, 12, 40, 400, 2000])

OUTCOMES: Counter[str] = Counter()
#: What the quick properties' networks came to (a property all of whose networks are refused
#: would prove nothing about the checker: test_the_quick_profiles_certify_networks).
QUICK: Counter[str] = Counter()


def _dump(spec: dict[str, Any], budget: int, what: str) -> None:
    """Writes a failing network to $CHAIN_FAILURES (if set), to be replayed by hand."""
    if os.environ.get("CHAIN_FAILURES"):
        folder = Path(os.environ["CHAIN_FAILURES"])
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"fail-{len(list(folder.iterdir()))}.json").write_text(
            json.dumps({"spec": spec, "budget": budget, "failure": what})
        )


#: Seconds the searches of one network may take in the quick profile (then every bound
#: keeps the rigorous end it has; the certificate must check all the same).
QUICK_DEADLINE = 8.0


def _chain(spec: dict[str, Any], budget: int, deadline: float | None = None) -> str:
    """Run then check; returns the outcome, raising on any broken promise."""
    network = network_from_mapping(spec, "chain")
    settings = BoundSettings(tol=0.01, max_boxes=budget, deadline=deadline)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            run = certify_network(network, settings)
        except NotCertifiableError as exc:
            text = str(exc)
            assert text.startswith("Agent '"), text
            assert "DiracDelta" not in text, text
            assert "Derivative" not in text, text
            return "refused: " + ("no reach-set enclosure" if "enclosure exists" in text else text)
        if not run.check.ok:
            return "design infeasible"
        report = check_certificate(json.loads(certificate_json(run.certificate)))
    if not report.ok:
        _dump(spec, budget, "check failed")
    assert report.ok, (json.dumps(spec), [str(f) for f in report.failures])
    return "certified and checked"


#: No shrinking: a failing network is printed as drawn (shrinking a chain run takes minutes).
PHASES = [Phase.explicit, Phase.reuse, Phase.generate]


@settings(
    max_examples=14,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    phases=PHASES,
    derandomize=True,  # the same 14 networks on every run; the slow profile draws anew
)
@given(chain_spec(), BUDGETS)
def test_every_certificate_checks(spec: dict[str, Any], budget: int) -> None:
    QUICK[_chain(spec, budget, QUICK_DEADLINE)] += 1


def _tally(spec: dict[str, Any], budget: int) -> None:
    """The slow profiles record a broken promise and go on, so one run gives the whole
    tally; test_slow_profile_figures then fails if any was recorded."""
    try:
        OUTCOMES[_chain(spec, budget)] += 1
    except Exception as exc:  # every failure is tallied and dumped
        what = f"FAILED: {type(exc).__name__}: {str(exc)[:200]}"
        _dump(spec, budget, what)
        OUTCOMES[what] += 1


@settings(
    max_examples=4,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    phases=PHASES,
    derandomize=True,
)
@given(robust_chain_spec(), BUDGETS)
def test_every_robust_certificate_checks(spec: dict[str, Any], budget: int) -> None:
    """Random networks with a parameter range and random balls of initial states."""
    QUICK["robust " + _chain(spec, budget, QUICK_DEADLINE)] += 1


def test_the_quick_profiles_certify_networks() -> None:
    """Most drawn networks reach the checker (it runs after the two quick properties)."""
    assert QUICK["certified and checked"] >= 7, dict(QUICK)
    assert QUICK["robust certified and checked"] >= 2, dict(QUICK)


@pytest.mark.slow
@settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck), phases=PHASES)
@given(robust_chain_spec(), BUDGETS)
def test_every_robust_certificate_checks_slow(spec: dict[str, Any], budget: int) -> None:
    _tally(spec, budget)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck), phases=PHASES)
@given(chain_spec(), BUDGETS)
def test_every_certificate_checks_slow(spec: dict[str, Any], budget: int) -> None:
    _tally(spec, budget)


@pytest.mark.slow
def test_slow_profile_figures() -> None:
    """Prints the slow run's figures (run after the slow property tests, which tally)."""
    print(dict(OUTCOMES))
    assert sum(OUTCOMES.values()) >= 400, f"the slow profiles did not run: {dict(OUTCOMES)}"
    assert not [k for k in OUTCOMES if k.startswith("FAILED")], dict(OUTCOMES)


@pytest.mark.parametrize("path", sorted(REGRESSIONS.glob("*.yaml")), ids=lambda p: p.stem)
def test_regression_networks(path: Path) -> None:
    """Networks whose certificates once failed their check."""
    budget = int(path.stem.rsplit("budget", 1)[1]) if "budget" in path.stem else 20_000
    network = load_network(str(path))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no library warning may escape, as in the chain test
        run = certify_network(network, BoundSettings(tol=0.01, max_boxes=budget))
    assert run.check.ok
    report = check_certificate(json.loads(certificate_json(run.certificate)))
    assert report.ok, [str(f) for f in report.failures]
