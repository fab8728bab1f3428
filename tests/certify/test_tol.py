"""``--tol`` is a promise: every stated gap is at most tol unless the box budget ran out.

On linear networks f_i = sum_j a_ij (x_j - x_i) the constants are known in closed form
(L_1(i) = sqrt(sum_j a_ij^2) ... for planar agents the Jacobian blocks are a_ij I, so
L_1(i) = ||[a_i1 I ... a_ik I]|| = sqrt(sum_j a_ij^2) and L_2(i) = sum_j a_ij), and a
linear f on a product of balls is the easiest case there is: no bound may stop short.
"""

from __future__ import annotations

import math
from fractions import Fraction

import pytest

import dynamics
from certify.bounds.compute import BoundSettings, compute_bounds
from dynamics.symbols import neighbor_symbols


def _weighted_consensus() -> dynamics.Network:
    weights = {"a1": {"a5": "0.3", "a2": "0.2"}, "a2": {"a1": "0.5"}, "a3": {"a2": "0.25"}}
    weights |= {"a4": {"a3": "0.4", "a1": "0.1"}, "a5": {"a4": "0.35"}}
    agents = []
    for k, (name, row) in enumerate(weights.items()):
        terms_x = " + ".join(f"{w}*(x_{j} - x)" for j, w in row.items())
        terms_y = " + ".join(f"{w}*(y_{j} - y)" for j, w in row.items())
        angle = 2 * math.pi * k / 5
        agents.append(
            {
                "name": name,
                "x0": [round(math.cos(angle), 3), round(math.sin(angle), 3)],
                "v_max": [1, 0.8, 1.2, 1, 0.9][k],
                "neighbors": list(row),
                "f": [terms_x, terms_y],
            }
        )
    spec = {
        "name": "weighted5",
        "state": ["x", "y"],
        "horizon": {"T": 0.5, "tau": 0.25},
        "agents": agents,
    }
    return dynamics.network_from_mapping(spec, "weighted5")


def _closed_forms(network: dynamics.Network) -> list[tuple[float, float]]:
    """(L_1, L_2) of each agent of a linear consensus network, from its weights."""
    out = []
    for agent in network.agents:
        coefficients = []
        for j in agent.neighbors:
            coefficients.append(float(agent.f[0].coeff(neighbor_symbols(["x", "y"], j)[0])))
        out.append((math.sqrt(sum(c * c for c in coefficients)), sum(coefficients)))
    return out


@pytest.mark.parametrize(("which", "tol"), [("consensus", 0.01), ("weighted5", 0.05)])
def test_every_gap_is_within_tol_on_linear_networks(which: str, tol: float) -> None:
    network = (
        dynamics.load_network("example:consensus")
        if which == "consensus"
        else _weighted_consensus()
    )
    result = compute_bounds(network, BoundSettings(tol=tol))
    for a in result.agents:
        for label, b in (("M", a.M), ("L1", a.L1), ("L2", a.L2)):
            assert b.stopped == "tol", (a.name, label, b.stopped, b.gap)
            assert Fraction(b.upper) <= Fraction(b.lower) * (1 + Fraction(tol)), (a.name, label)
            assert b.gap <= tol


def test_closed_forms_lie_inside_the_bounds() -> None:
    network = _weighted_consensus()
    result = compute_bounds(network, BoundSettings(tol=0.01))
    for a, (l1, l2) in zip(result.agents, _closed_forms(network), strict=True):
        assert a.L1.lower <= l1 * (1 + 1e-12)
        assert l1 <= a.L1.upper * (1 + 1e-12)
        assert a.L2.lower <= l2 * (1 + 1e-12)
        assert l2 <= a.L2.upper * (1 + 1e-12)


def test_a_bound_that_runs_out_of_boxes_says_so() -> None:
    network = dynamics.load_network("example:kuramoto_grid")
    result = compute_bounds(network, BoundSettings(tol=1e-6, max_boxes=40))
    stopped = {b.stopped for a in result.agents for b in (a.M, a.L1, a.L2)}
    assert "budget" in stopped
    for a in result.agents:
        for b in (a.M, a.L1, a.L2):
            if b.stopped == "tol":
                assert b.gap <= 1e-6


def test_a_forged_stop_at_tol_is_caught() -> None:
    import json

    from certify.check import check_certificate
    from certify.format import certificate_json
    from certify.pipeline import certify_network

    run = certify_network(_weighted_consensus(), BoundSettings(tol=0.05))
    cert = json.loads(certificate_json(run.certificate))
    assert check_certificate(json.loads(json.dumps(cert))).ok
    bound = cert["agents"][0]["M"]
    assert bound["stopped"] == "tol"
    # Consistent arithmetic (gap = upper / lower - 1), a claim that still holds (a larger
    # upper end), but not the stop it states.
    bound["lower"] = bound["upper"] / 1.2
    bound["gap"] = bound["upper"] / bound["lower"] - 1
    report = check_certificate(cert)
    assert any("stopped at tol" in str(f) for f in report.failures), report.failures
