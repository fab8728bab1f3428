"""Bounds and reach sets: closed forms, soundness against samples, trajectories inside."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
import sympy

from certify.bounds.compute import BoundSettings, BoundsResult, bounds_to_json, compute_bounds
from dynamics import Network, load_network


@pytest.fixture(scope="module")
def consensus() -> tuple[Network, BoundsResult]:
    net = load_network("example:consensus")
    return net, compute_bounds(net, BoundSettings(tol=0.05, max_boxes=4000))


def _weights(net: Network, name: str) -> list[float]:
    agent = net.agent(name)
    x = agent.own_symbols[0]
    return [float(sympy.diff(agent.f[0], s[0])) for s in agent.neighbor_symbols] + [
        float(sympy.diff(agent.f[0], x))
    ]


def test_consensus_closed_forms(consensus: tuple[Network, BoundsResult]) -> None:
    net, result = consensus
    for agent, bounds in zip(net.agents, result.agents, strict=True):
        *a, own = _weights(net, agent.name)
        l1 = math.sqrt(sum(w * w for w in a))
        l2 = sum(a)
        assert own == pytest.approx(-l2)
        assert bounds.L1.lower <= l1 * (1 + 1e-12)
        assert l1 <= bounds.L1.upper <= l1 * (1 + 1e-9)
        assert bounds.L2.lower <= l2 * (1 + 1e-12)
        assert l2 <= bounds.L2.upper <= l2 * (1 + 1e-9)


def _exact_m(net: Network, result: BoundsResult, name: str) -> float:
    """sup |f_i| for linear consensus: |sum_j a_j (x_j0 - x_i0)| + sum_j a_j (r_j + r_i)."""
    i = net.index(name)
    agent = net.agents[i]
    *a, _ = _weights(net, name)
    r_i = float(result.agents[i].reach.radius)
    d = np.zeros(net.n)
    spread = 0.0
    for w, j in zip(a, agent.neighbors, strict=True):
        k = net.index(j)
        d += w * (
            np.array([float(v) for v in net.agents[k].x0]) - np.array([float(v) for v in agent.x0])
        )
        spread += w * (float(result.agents[k].reach.radius) + r_i)
    return float(np.linalg.norm(d)) + spread


def test_consensus_m_brackets_exact_value(consensus: tuple[Network, BoundsResult]) -> None:
    net, result = consensus
    for bounds in result.agents:
        exact = _exact_m(net, result, bounds.name)
        assert bounds.M.lower <= exact * (1 + 1e-12)
        assert exact <= bounds.M.upper * (1 + 1e-12)


def test_m_never_below_sampled_values(consensus: tuple[Network, BoundsResult]) -> None:
    net, result = consensus
    rng = np.random.default_rng(1)
    for i, agent in enumerate(net.agents):
        f = sympy.lambdify(agent.symbols, list(agent.f), "numpy")
        blocks = [i, *(net.index(j) for j in agent.neighbors)]
        pts = []
        for k in blocks:
            ball = result.agents[k].reach
            c = np.array([float(v) for v in ball.center])
            u = rng.normal(size=(20_000, net.n))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            rad = float(ball.radius) * rng.uniform(0, 1, size=(20_000, 1)) ** (1 / net.n)
            pts.append(c + u * rad)
        values = np.linalg.norm(np.array(f(*np.hstack(pts).T)), axis=0)
        assert values.max() <= result.agents[i].M.upper


def test_reach_sets_contain_trajectories(consensus: tuple[Network, BoundsResult]) -> None:
    """Simulate with random piecewise-constant inputs of full magnitude; stay inside R_i(t)."""
    _simulate_inside(*consensus)


def test_subdivided_reach_sets_contain_trajectories() -> None:
    from dynamics import parse_spec_text

    text = load_network_text("consensus").replace(
        "horizon: {T: 0.5, tau: 0.25}", "horizon: {T: 1, tau: 0.25}"
    )
    net = parse_spec_text(text)
    result = compute_bounds(net, BoundSettings(tol=0.05, max_boxes=1000, steps=3))
    assert result.reach.steps == 3
    for i in range(len(net)):
        radii = result.reach.radii[i]
        assert all(a < b for a, b in itertools.pairwise(radii))
        # Each step's rate was proven over balls containing the step's sets.
        for k, proof in enumerate(result.reach.proof_radii[i]):
            assert proof >= radii[k + 1]
        assert result.agents[i].M.upper >= float(max(result.reach.rates[i]))
    _simulate_inside(net, result)


def load_network_text(name: str) -> str:
    from dynamics import example_text

    return example_text(name)


def _simulate_inside(net: Network, result: BoundsResult) -> None:
    rng = np.random.default_rng(7)
    fs = [sympy.lambdify([agent.symbols], list(agent.f), "numpy") for agent in net.agents]
    blocks = [[i, *(net.index(j) for j in a.neighbors)] for i, a in enumerate(net.agents)]
    T = float(net.T)
    steps = 400
    dt = T / steps
    for _ in range(20):
        x = np.array([[float(v) for v in a.x0] for a in net.agents])
        x0 = x.copy()
        switch = 40
        for k in range(steps):
            if k % switch == 0:
                d = rng.normal(size=x.shape)
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                v = d * np.array([[float(a.v_max)] for a in net.agents])

            def rhs(state: np.ndarray, v: np.ndarray = v) -> np.ndarray:
                return (
                    np.array(
                        [np.asarray(fs[i](state[b].ravel()), float) for i, b in enumerate(blocks)]
                    )
                    + v
                )

            k1 = rhs(x)
            k2 = rhs(x + dt / 2 * k1)
            k3 = rhs(x + dt / 2 * k2)
            k4 = rhs(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t = Fraction((k + 1) * dt)
            for i in range(len(net)):
                r = float(result.reach.radius_at(i, min(t, net.T)))
                assert np.linalg.norm(x[i] - x0[i]) < r


def test_json_is_complete(consensus: tuple[Network, BoundsResult]) -> None:
    net, result = consensus
    data = bounds_to_json(result)
    assert [a["name"] for a in data["agents"]] == list(net.names)  # type: ignore[index]
    first = data["agents"][0]  # type: ignore[index]
    for key in ("M", "L1", "L2"):
        assert {"lower", "upper", "gap", "tree"} <= set(first[key])
    assert {"center", "radius"} == set(first["reach"])


def test_singular_dynamics_not_certifiable() -> None:
    from certify.errors import NotCertifiableError
    from dynamics import parse_spec_text

    spec = """
name: singular
state: [x]
horizon: {T: 1, tau: 0.5}
agents:
  - {name: a, x0: [0], v_max: 1, neighbors: [b], f: ["1/(x_b - x)"]}
  - {name: b, x0: [0.01], v_max: 1, neighbors: [], f: ["0"]}
"""
    with pytest.raises(NotCertifiableError, match="'a'"):
        compute_bounds(parse_spec_text(spec), BoundSettings(tol=0.05, max_boxes=500, steps=2))


@pytest.mark.parametrize(
    ("f", "x0", "token"),
    [
        ("log(x)", "0", "log(x)"),
        ("sqrt(x) + 1", "0", "sqrt(x)"),
        ("-tan(x)", "1.5707963", "tan"),
        ("1/x_b", "1", "x_b"),
    ],
)
def test_singular_inside_the_first_reach_ball_is_a_clear_refusal(
    f: str, x0: str, token: str, tmp_path: object, capsys: pytest.CaptureFixture[str]
) -> None:
    from pathlib import Path

    from certify.cli.commands import main

    spec = Path(str(tmp_path)) / "sing.yaml"
    spec.write_text(
        "name: sing\nstate: [x]\nhorizon: {T: 0.5, tau: 0.2}\nagents:\n"
        f'  - {{name: a, x0: [{x0}], v_max: 1, neighbors: [b], f: ["{f}"]}}\n'
        '  - {name: b, x0: [0], v_max: 1, neighbors: [], f: ["-x"]}\n'
    )
    assert main(["run", str(spec), "-o", str(Path(str(tmp_path)) / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: Agent 'a'")
    assert token in err
    assert "Traceback" not in err


def test_a_reach_refusal_at_a_small_budget_suggests_a_larger_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import certify.bounds.compute
    from certify.errors import NotCertifiableError
    from dynamics import load_network

    def refuse(*args: object, **kwargs: object) -> None:
        raise NotCertifiableError("Agent 'a1': no reach-set enclosure exists on a step.")

    monkeypatch.setattr(certify.bounds.compute, "construct_reach_sets", refuse)
    network = load_network("example:kuramoto_grid")  # searched (not affine)
    with pytest.raises(NotCertifiableError, match=r"at most 12 boxes.*larger --max-boxes"):
        compute_bounds(network, BoundSettings(max_boxes=12))
    with pytest.raises(NotCertifiableError) as info:
        compute_bounds(network, BoundSettings(max_boxes=20_000))
    assert "--max-boxes" not in str(info.value)
