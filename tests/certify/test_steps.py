"""The reach sets' steps are chosen for the design, and a run's check proves nothing twice."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

import dynamics
from certify.bounds.compute import BoundSettings, compute_bounds
from certify.bounds.confirmation import ProvenCovers
from certify.bounds.reach import POLISH_ROUNDS, SubsetBound
from certify.bounds.reach_step import step as _step
from certify.check import check_certificate
from certify.cli import main
from certify.format import certificate_json
from certify.pipeline import certify_network


def _growing(f: str = "x") -> dynamics.Network:
    """One agent that drives itself away (x' = x): one step of [0, 1] is very coarse."""
    spec = {
        "name": "growing",
        "state": ["x"],
        "horizon": {"T": 0.8, "tau": 0.2},
        "agents": [{"name": "a", "x0": [1], "v_max": 1, "neighbors": [], "f": [f]}],
    }
    return dynamics.network_from_mapping(spec, "growing")


def test_steps_double_while_the_sets_shrink() -> None:
    tried: list[int] = []
    network = _growing("x + sin(x)/64")  # not affine: the steps' rates are searched
    chosen = compute_bounds(
        network, None, lambda label, done, total: label.startswith("reach") and tried.append(1)
    )
    one = compute_bounds(network, BoundSettings(steps=1))
    assert chosen.reach.steps > 1
    assert chosen.agents[0].reach.radius < one.agents[0].reach.radius
    assert "steps" in chosen.reach.choice
    assert "larger" in chosen.reach.choice
    assert len(tried) >= 2  # every attempt is announced
    assert one.reach.choice == "1 step (given)"


def test_affine_steps_double_while_the_states_gain() -> None:
    # x' = x is affine: every rate in closed form, and each doubling that makes the states
    # 10^0.1 times fewer is taken.
    chosen = compute_bounds(_growing())
    one = compute_bounds(_growing(), BoundSettings(steps=1))
    assert chosen.reach.steps > 1
    assert chosen.agents[0].reach.radius < one.agents[0].reach.radius
    assert "closed form" in chosen.reach.choice
    assert "would make the states only" in chosen.reach.choice
    assert all(p.tree == "L" for row in chosen.reach.proofs for p in row)
    assert one.reach.choice.startswith("1 step (given)")


def test_a_given_step_count_that_fails_says_what_to_try() -> None:
    spec = {
        "name": "fast",
        "state": ["x"],
        "horizon": {"T": 3, "tau": 0.5},
        "agents": [{"name": "a", "x0": [1], "v_max": 1, "neighbors": [], "f": ["2*x"]}],
    }
    network = dynamics.network_from_mapping(spec, "fast")
    with pytest.raises(Exception, match="--steps"):
        compute_bounds(network, BoundSettings(steps=1))


def test_online_takes_steps(tmp_path: object) -> None:
    from certify.cli.parser import build_parser

    args = build_parser().parse_args(["online", "example:consensus", "--steps", "2"])
    assert args.steps == 2
    del tmp_path


def test_run_check_answers_confirmed_covers_and_proves_the_rest() -> None:
    run = certify_network(dynamics.load_network("example:consensus"))
    cert = json.loads(certificate_json(run.certificate))
    assert run.bounds.confirmation is not None
    prover = ProvenCovers([run.bounds.confirmation])
    report = check_certificate(json.loads(json.dumps(cert)), prover)
    assert report.ok, [str(f) for f in report.failures]
    assert prover.remembered > 0
    # A claim below what the confirmation proved is not answered from the record: it is
    # proven (and refused) as by certify check.
    forged = json.loads(json.dumps(cert))
    rows = forged["agents"][0]["reach_steps"]
    rows[-1]["rate"] = float(Fraction(rows[-1]["rate"]) / 2)
    report = check_certificate(forged, ProvenCovers([run.bounds.confirmation]))
    assert not report.ok
    # Another network's records answer nothing.
    other = ProvenCovers([])
    assert check_certificate(json.loads(json.dumps(cert)), other).ok
    assert other.remembered == 0


def test_bounds_output_names_the_choice_and_the_gaps(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bounds", "example:consensus", "--steps", "1"]) == 0
    out = capsys.readouterr().out
    assert "reach sets: 1 step (given)" in out
    assert "every gap within tol 1.0%" in out


def test_progress_names_each_stage_and_starts_it_at_zero() -> None:
    from certify.bounds.compute import BoundSettings, compute_bounds
    from dynamics import load_network

    calls: list[tuple[str, int, int]] = []
    compute_bounds(
        load_network("example:kuramoto_grid"),  # searched (not affine)
        BoundSettings(steps=1, max_boxes=500),
        progress=lambda label, done, total: calls.append((label, done, total)),
    )
    labels = [c[0] for c in calls]
    for stage in ("M (reach steps)", "M: confirming covers", "L1", "L2"):
        assert stage in labels
        first = next(c for c in calls if c[0] == stage)
        assert first[1] == 0  # a stage starts at 0, not at the previous one's 100%
    assert calls[-1][1] == calls[-1][2]


@pytest.mark.parametrize("rate", [1, 2])
def test_every_step_rate_is_close_to_the_bound_over_its_own_set(rate: int) -> None:
    """x' = k x from x0 = 1: the step ending with radius r has sup |f| = k (1 + r) over its
    set; the stated rate bounds it and, however loose the step's first guess, stays within a
    few percent of it (the rounds go on while a rate still falls)."""
    spec = {
        "name": "growing",
        "state": ["x"],
        "horizon": {"T": 0.8, "tau": 0.2},
        "agents": [{"name": "a", "x0": [1], "v_max": 1, "neighbors": [], "f": [f"{rate}*x"]}],
    }
    reach = compute_bounds(dynamics.network_from_mapping(spec, "growing")).reach
    radii, rates = reach.radii[0], reach.rates[0]
    for k, m in enumerate(rates):
        exact = rate * (1 + radii[k + 1])
        assert m >= exact
        assert m <= Fraction(103, 100) * exact


class _Proof:
    """A stand-in for a search's result: its bound and whether the search hit its budget."""

    def __init__(self, upper: float, budget: bool = False) -> None:
        self.upper, self.budget = upper, budget


class _SettledAfter:
    """Settled once ``calls`` rounds have been asked about; budget-bound proofs never count."""

    def __init__(self, calls: int) -> None:
        self.asked, self.calls = 0, calls

    def __call__(self, final_radii: list[Fraction], proofs: list[object]) -> bool:
        self.asked += 1
        return self.asked > self.calls

    def reached(self, proof: object) -> bool:
        return not getattr(proof, "budget", False)


def _two_growing() -> dynamics.Network:
    """Two agents driving themselves away (x' = x), from x0 = 1 and x0 = 5."""
    spec = {
        "name": "two",
        "state": ["x"],
        "horizon": {"T": 0.8, "tau": 0.2},
        "agents": [
            {"name": "a", "x0": [1], "v_max": 1, "neighbors": [], "f": ["x"]},
            {"name": "b", "x0": [5], "v_max": 1, "neighbors": [], "f": ["x"]},
        ],
    }
    return dynamics.network_from_mapping(spec, "two")


def _polish_rounds(settled: _SettledAfter | None, noisy: bool) -> int:
    """How many polish rounds the last step of x' = x (with a second agent whose bound
    falls by 1% every round, as a budget-bound search's noise does) runs."""
    network = _two_growing()
    calls = [0]
    noise = [1.0]

    def loose(
        radii: list[Fraction], above: float = 1.03
    ) -> tuple[object, list[str | None], list[object]]:
        # sup |x| over B(x0; r), rounded up as a search to some tolerance would.
        values = [
            (float(a.x0[0]) + float(r)) * above for a, r in zip(network.agents, radii, strict=True)
        ]
        return values, [None, None], [_Proof(v) for v in values]

    def polish(radii: list[Fraction]) -> tuple[object, list[str | None], list[object]]:
        calls[0] += 1
        values, faults, _ = loose(radii, 1.001)
        if noisy:
            noise[0] *= 0.99
            values = [values[0], values[1] * noise[0]]
        return values, faults, [_Proof(values[0]), _Proof(values[1], budget=noisy)]

    v = [Fraction(1), Fraction(1)]
    radii = [Fraction(1, 10), Fraction(1, 10)]
    rates, _, _ = _step(
        radii,
        v,
        Fraction(1, 10),
        loose,
        network,
        refine=loose,
        polish=polish,
        settle=0.001,
        settled=settled,
    )
    assert all(rate > 0 for rate in rates)
    return calls[0]


def test_polish_rounds_stop_once_the_bounds_are_within_tol() -> None:
    assert _polish_rounds(_SettledAfter(0), noisy=False) == 0  # within tol as refined
    assert _polish_rounds(_SettledAfter(1), noisy=False) == 1
    assert _polish_rounds(None, noisy=False) > 1  # without the test: until the rates settle


def test_a_budget_bound_search_does_not_keep_the_polish_rounds_going() -> None:
    # Agent b's bound falls 1% a round (noise of a search cut by its budget): it alone does
    # not make the rounds go on; without knowing which searches reached tol, it does.
    assert _polish_rounds(_SettledAfter(99), noisy=True) <= 3
    assert _polish_rounds(None, noisy=True) == POLISH_ROUNDS


def test_an_agent_the_tight_search_cannot_bound_is_refined_alone_and_does_not_hold_the_rounds() -> (
    None
):
    """Agent b's tight search never gets below its rate (its budget runs out first): the
    steps' own search is run again for b alone, and b takes no part in the stop test."""
    network = _two_growing()
    asked: list[list[int] | None] = []
    polished = [0]

    def loose(
        radii: list[Fraction], agents: list[int] | None = None
    ) -> tuple[object, list[str | None], list[object]]:
        asked.append(agents)
        values = [
            (float(a.x0[0]) + float(r)) * 1.03 if agents is None or i in agents else float("inf")
            for i, (a, r) in enumerate(zip(network.agents, radii, strict=True))
        ]
        return values, [None, None], [_Proof(v) for v in values]

    def polish(radii: list[Fraction]) -> tuple[object, list[str | None], list[object]]:
        polished[0] += 1
        values = [(float(a.x0[0]) + float(r)) for a, r in zip(network.agents, radii, strict=True)]
        values[1] *= 2.0  # far above b's rate: b's tight search does not hold
        return values, [None, None], [_Proof(v) for v in values]

    class BExcluded:
        def __call__(self, final_radii: list[Fraction], proofs: list[object]) -> bool:
            return proofs[1] is None

        def reached(self, proof: object) -> bool:
            return True

    refine = SubsetBound(loose)
    rates, _, _ = _step(
        [Fraction(1, 10), Fraction(1, 10)],
        [Fraction(1), Fraction(1)],
        Fraction(1, 10),
        loose,
        network,
        refine=refine,
        polish=polish,
        settle=0.0,
        settled=BExcluded(),
    )
    assert polished[0] == 1
    assert [1] in asked  # the fallback searched b alone
    assert rates[1] > rates[0]


def test_the_growth_model_predicts_a_doubling_of_a_linear_growth_exactly() -> None:
    from certify.bounds.reach import EPSILON
    from certify.bounds.steps import growth_gain

    # x' = x from 1 with v_max = 1 (the search's "growing" network): the step rates over
    # the ball of radius r are 1 + r exactly, so the model r' = a + b r + v is the growth.
    network = _growing("x + sin(x)/64")
    r0, T = float(EPSILON), 0.8

    def final(s: int) -> float:  # r_{k+1} = r_k + h (1 + r_{k+1} + v), v = 1
        r = r0
        for _ in range(s):
            r = (r + T / s * 2) / (1 - T / s)
        return r

    end = final(2)
    rates = [[Fraction(1 + final(1)), Fraction(1 + end)]]
    predicted = growth_gain(network, [1 + r0], [r0], 2, [Fraction(end)], rates)
    assert abs(predicted - final(2) / final(4)) < 1e-9


def test_a_doubling_predicted_to_gain_little_is_not_attempted() -> None:
    # k sin over balls ten times narrower than its period: the rates barely grow with the
    # radii, and the model says a second step would shrink them by well under 2.5%.
    spec = {
        "name": "calm",
        "state": ["x"],
        "horizon": {"T": 0.5, "tau": 0.2},
        "parameters": {"k": "1/50"},
        "agents": [
            {"name": "a", "x0": [0], "v_max": 1, "neighbors": ["b"], "f": ["k*sin(x_b - x)"]},
            {"name": "b", "x0": [1], "v_max": 1, "neighbors": ["a"], "f": ["k*sin(x_a - x)"]},
        ],
    }
    run = compute_bounds(dynamics.network_from_mapping(spec, "calm"))
    assert run.reach.steps == 1
    assert "predicted by the growth" in run.reach.choice
