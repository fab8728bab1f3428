"""L_1 by block rows and L_2 by term sums: tighter bounds the checker verifies on its own."""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

import dynamics
from certify.bounds import BoundSettings
from certify.bounds.parts import root_of_squares, sum_above
from certify.check import check_certificate, spec_hash
from certify.format import certificate_json
from certify.kernel.local_problem import Quantity, group_agents
from certify.pipeline import Certification, certify_network

#: A budget at which the joint searches of L_1 and L_2 stop far above tol.
SETTINGS = BoundSettings(tol=0.01, max_boxes=3000)


def _triangle(pair: list[str], name: str = "tri") -> dynamics.Network:
    points = [(0, 0), (1, 0), (0.5, 0.866)]
    agents = [
        {
            "name": f"a{k}",
            "x0": [str(x), str(y)],
            "v_max": 1,
            "neighbors": [f"a{(k + 1) % 3}", f"a{(k + 2) % 3}"],
        }
        for k, (x, y) in enumerate(points)
    ]
    return dynamics.network_from_mapping(
        {
            "name": name,
            "state": ["x", "y"],
            "horizon": {"T": "0.25", "tau": "0.125"},
            "parameters": {"a": "0.5", "b": "1", "l2": "0.5"},
            "coupling": {"pair": pair},
            "agents": agents,
        },
        name,
    )


GAUSS = [f"a*({c}_j - {c}) - b*({c}_j - {c})*exp(-((x_j - x)**2 + (y_j - y)**2)/l2)" for c in "xy"]
#: Not a function of x_j - x alone: the block rows are over (x_i, x_j).
OWN_FACTOR = [f"({g})*cos(x)" for g in GAUSS]


@pytest.fixture(scope="module")
def gauss_run() -> Certification:
    return certify_network(_triangle(GAUSS), SETTINGS)


@pytest.fixture(scope="module")
def gauss_cert(gauss_run: Certification) -> dict[str, Any]:
    cert: dict[str, Any] = json.loads(certificate_json(gauss_run.certificate))
    return cert


def _failures(cert: dict[str, Any]) -> list[str]:
    return [str(f) for f in check_certificate(cert).failures]


def test_the_parts_are_found_symbolically() -> None:
    (group,) = group_agents(_triangle(GAUSS))
    rows, sums = group.block_rows(), group.term_sums()
    assert rows is not None
    assert sums is not None
    assert [p.difference for p in rows] == [True, True]
    assert [p.cover_kind(Quantity.L1) for p in rows] == ["L1~0", "L1~1"]
    assert [p.cover_kind(Quantity.L2) for p in sums] == ["L2~0", "L2~1"]
    (own,) = group_agents(_triangle(OWN_FACTOR, "own"))
    parts = own.block_rows()
    assert parts is not None
    assert [p.difference for p in parts] == [False, False]
    explicit = dynamics.network_from_mapping(
        {
            "name": "product",
            "state": ["x"],
            "horizon": {"T": "0.25", "tau": "0.125"},
            "agents": [
                {"name": "a", "x0": [0], "v_max": 1, "neighbors": ["b", "c"],
                 "f": ["(x_b - x)*(x_c - x)"]},
                {"name": "b", "x0": [1], "v_max": 1, "neighbors": [], "f": ["0"]},
                {"name": "c", "x0": [2], "v_max": 1, "neighbors": [], "f": ["0"]},
            ],
        },
        "product",
    )  # fmt: skip
    (reads_two,) = [g for g in group_agents(explicit) if g.degree == 2]
    assert reads_two.block_rows() is None  # D_{x_b} f reads x_c
    assert reads_two.term_sums() is not None  # D_x f = 2 x - x_b - x_c separates


def test_block_rows_and_term_sums_tighten_the_bounds_and_check(
    gauss_run: Certification, gauss_cert: dict[str, Any]
) -> None:
    for agent in gauss_run.bounds.agents:
        assert agent.L1.form == "block_rows"
        assert agent.L2.form == "term_sums"
        # The joint searches stop far above tol at this budget; the parts, sharing it, near 5%.
        assert agent.L1.gap < 0.1
        assert agent.L2.gap < 0.1
        assert agent.L1.upper >= root_of_squares([b.upper for b in agent.L1.blocks])
        assert agent.L2.upper >= sum_above([b.upper for b in agent.L2.blocks])
    a0 = gauss_cert["agents"][0]
    assert a0["L1"]["form"] == "block_rows"
    assert "cover" not in a0["L1"]
    assert [b["variables"] for b in a0["L1"]["blocks"]] == ["difference", "difference"]
    assert check_certificate(gauss_cert).ok


def _norm(matrix: np.ndarray) -> float:
    return float(np.linalg.norm(matrix, 2))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_the_parts_bound_the_jacobian_blocks_at_sampled_points(
    gauss_run: Certification, u: list[float]
) -> None:
    """||D_{x_N} f_i|| <= L_1 and ||D_{x_i} f_i|| <= L_2 at points of the sets."""
    network = gauss_run.network
    agent, bounds = network.agents[0], gauss_run.bounds.agents[0]
    own = bounds.inflated
    others = [gauss_run.bounds.agents[network.index(j)].reach for j in agent.neighbors]
    balls = [own, *others]
    point = []
    for b, ball in enumerate(balls):
        direction = np.array(u[2 * b : 2 * b + 2])
        scale = float(ball.radius) * min(1.0, float(np.linalg.norm(direction)))
        unit = direction / max(float(np.linalg.norm(direction)), 1e-12)
        point.extend(float(c) + scale * d for c, d in zip(ball.center, unit, strict=True))
    syms = list(agent.symbols)
    fixed = network.parameters
    f = sympy.Matrix(agent.f)
    f = f.subs({s: fixed[s.name] for s in f.free_symbols if s.name in fixed})
    at = dict(zip(syms, point, strict=True))
    d_nbrs = np.array(f.jacobian(syms[2:]).subs(at), dtype=float)
    d_own = np.array(f.jacobian(syms[:2]).subs(at), dtype=float)
    assert _norm(d_nbrs) <= bounds.L1.upper * (1 + 1e-9)
    assert _norm(d_own) <= bounds.L2.upper * (1 + 1e-9)


def _forged(cert: dict[str, Any], change: Any) -> list[str]:
    forged = copy.deepcopy(cert)
    change(forged["agents"][0])
    return _failures(forged)


def test_a_block_left_out_is_caught(gauss_cert: dict[str, Any]) -> None:
    def drop(a: dict[str, Any]) -> None:
        a["L1"]["blocks"] = a["L1"]["blocks"][:1]

    assert any("one per neighbour" in f for f in _forged(gauss_cert, drop))


def test_a_block_over_too_small_a_domain_is_caught(gauss_cert: dict[str, Any]) -> None:
    def shrink(a: dict[str, Any]) -> None:
        cover = a["L1"]["blocks"][1]["cover"]
        cover["domain_radii"] = [str(Fraction(cover["domain_radii"][0]) * Fraction(9, 10))]

    assert any("domain does not contain" in f for f in _forged(gauss_cert, shrink))


def test_a_lowered_block_with_a_consistent_total_is_caught(gauss_cert: dict[str, Any]) -> None:
    """The attacker lowers one block and restates L1 as the root of the squares: the sum
    holds, but the block's cover does not prove the lowered claim."""

    def lower(a: dict[str, Any]) -> None:
        blocks = a["L1"]["blocks"]
        blocks[0]["upper"] *= 0.8
        a["L1"]["upper"] = root_of_squares([b["upper"] for b in blocks])
        a["L1"]["gap"] = a["L1"]["upper"] / a["L1"]["lower"] - 1

    failures = _forged(gauss_cert, lower)
    assert any("L1 part" in f and "not proven" in f for f in failures), failures


def test_a_total_below_its_parts_is_caught(gauss_cert: dict[str, Any]) -> None:
    def below(a: dict[str, Any]) -> None:
        a["L2"]["upper"] = 0.99 * sum(b["upper"] for b in a["L2"]["blocks"])
        a["L2"]["gap"] = a["L2"]["upper"] / a["L2"]["lower"] - 1

    assert any("below its parts' sum" in f for f in _forged(gauss_cert, below))


def test_a_difference_form_where_f_reads_the_own_state_is_caught() -> None:
    run = certify_network(_triangle(OWN_FACTOR, "own"), SETTINGS)
    cert: dict[str, Any] = json.loads(certificate_json(run.certificate))
    a0 = cert["agents"][0]
    if a0["L1"].get("form") != "block_rows":
        pytest.skip("the joint search met tol here")
    assert a0["L1"]["blocks"][0]["variables"] == "states"
    assert check_certificate(cert).ok

    def claim_difference(a: dict[str, Any]) -> None:
        a["L1"]["blocks"][0]["variables"] = "difference"
        cover = a["L1"]["blocks"][0]["cover"]
        cover["domain_radii"] = [str(sum(Fraction(r) for r in cover["domain_radii"]))]

    assert any("through x_j - x_i alone" in f for f in _forged(cert, claim_difference))


def test_block_rows_claimed_for_a_coupling_of_two_neighbours_are_caught(
    gauss_cert: dict[str, Any],
) -> None:
    """The covers of a block-row certificate moved onto a network whose f multiplies the two
    neighbours' states: the checker's own derivative shows the blocks are not separate."""
    forged = copy.deepcopy(gauss_cert)
    spec = copy.deepcopy(forged["spec"])
    agents = spec.pop("agents")
    spec.pop("coupling")
    for a in agents:
        j, k = a["neighbors"]
        a["f"] = [f"0.1*(x_{j} - x)*(x_{k} - x)", f"0.1*(y_{j} - y)"]
    spec["agents"] = agents
    forged["spec"], forged["spec_sha256"] = spec, spec_hash(spec)
    failures = _failures(forged)
    assert any("another neighbour's state" in f for f in failures), failures[:5]


def test_the_report_says_which_bounds_are_proven_by_parts(
    gauss_cert: dict[str, Any], tmp_path: Any
) -> None:
    from reports import write_reports

    write_reports(gauss_cert, tmp_path, formats=("md",))
    text = (tmp_path / "report.md").read_text()
    assert "is proven by block rows" in text
    assert "by term sums" in text


def test_the_terminal_says_which_bounds_are_proven_by_parts(gauss_run: Certification) -> None:
    from certify.cli.display import bounds_notes

    lines = bounds_notes(gauss_run.bounds)
    assert any("L_1 of 3 agent(s) by block rows, L_2 of 3 by term sums" in line for line in lines)
