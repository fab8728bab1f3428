"""Pipelined online horizons: the next certificate is made before the state it starts from."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import dynamics
from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.cli import main
from certify.cli.horizons import readiness_text as _readiness
from certify.online import handed_over, run_online, travel_bounds
from certify.pipeline import certify_network
from certify.readiness import readiness

SETTINGS = BoundSettings(tol=0.05, max_boxes=4000)


def test_the_handed_over_ball_holds_every_point_the_agent_can_reach() -> None:
    net = dynamics.load_network("example:swap4")
    run = certify_network(net, SETTINGS)
    travel = travel_bounds(net, run)
    for a, b, t in zip(net.agents, run.bounds.agents, travel, strict=True):
        assert t == (Fraction(b.M.upper) + a.v_max) * net.T
    states = np.array([[float(v) + 1e-7 for v in a.x0] for a in net.agents])
    nxt = handed_over(net, states, travel)
    # Exact unit vectors (Pythagorean triples, every sign and order): the points lie exactly
    # at distance t from the state, on the edge of what the agent can reach.
    triples = [(1, 0, 1), (3, 4, 5), (5, 12, 13), (8, 15, 17), (7, 24, 25), (20, 21, 29)]
    units = {
        (sx * Fraction(p, c), sy * Fraction(q, c))
        for p, q, c in triples
        for p, q in ((p, q), (q, p))
        for sx in (-1, 1)
        for sy in (-1, 1)
    }
    for a, s, t in zip(nxt.agents, states, travel, strict=True):
        state = [Fraction(float(v)) for v in s]
        for u in units:
            assert u[0] ** 2 + u[1] ** 2 == 1
            point = [v + t * d for v, d in zip(state, u, strict=True)]
            assert sum((p - c) ** 2 for p, c in zip(point, a.x0, strict=True)) <= a.x0_radius**2


def test_pipelined_horizons_cover_where_the_previous_one_ends(tmp_path: Path) -> None:
    net = dynamics.load_network("example:swap4")
    done = run_online(net, 3, tmp_path, settings=SETTINGS, pipeline=True)
    assert [h.verdict for h in done] == ["certified"] * 3
    assert [h.pipelined for h in done] == [False, True, True]
    assert done[0].ready_early is None
    assert all(h.handover_ratio is not None and h.handover_ratio <= 1 for h in done[:-1])
    for h in done[1:]:
        cert = json.loads(h.certificate.read_text())
        assert check_certificate(cert).ok
        radii = [Fraction(a.get("x0_radius", 0)) for a in cert["spec"]["agents"]]
        assert min(radii) > 0


def test_cli_online_pipeline(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "online"
    args = ["online", "example:swap4", "--horizons", "2", "--pipeline", "-o", str(out)]
    assert main([*args, "--tol", "0.05"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # the console wraps its lines
    # Without --realtime a horizon lasts only its simulation: no "early" or "late" is claimed.
    assert "certified while the horizon before ran (pipelined)" in text
    assert "s late" not in text
    assert "s early" not in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pipeline"] is True
    assert summary["horizons"][1]["pipelined"] is True
    assert summary["horizons"][0]["max_distance_over_next_x0_radius"] <= 1


def test_readiness_is_told_only_for_wall_clock_horizons() -> None:
    piped = SimpleNamespace(ready_early=-1.25, pipelined=True)
    plain = SimpleNamespace(ready_early=0.5, pipelined=False)
    first = SimpleNamespace(ready_early=None, pipelined=False)
    assert _readiness(piped, True) == ", ready 1.25 s late (pipelined)"
    assert _readiness(plain, True) == ", ready 0.50 s early"
    assert _readiness(piped, False) == ", certified while the horizon before ran (pipelined)"
    assert _readiness(plain, False) == ""
    assert _readiness(first, True) == ""


def test_a_late_certificate_fails_a_wall_clock_run_unless_allowed() -> None:
    horizons = [
        SimpleNamespace(index=1, ready_early=None),
        SimpleNamespace(index=2, ready_early=0.4),
        SimpleNamespace(index=3, ready_early=-0.25),
    ]
    ready = readiness(horizons, True)
    assert (ready.ready, ready.later, ready.late) == (1, 2, ((3, -0.25),))
    assert ready.failed
    assert "ready before their horizon: 1/2" in ready.line()
    assert "late: horizon 3 (0.25 s)" in ready.line()
    assert not readiness(horizons, False).failed  # simulated horizons: nothing is late
    assert readiness(horizons[:2], True).to_json()["late_horizons"] == []


FAST = (
    "name: pair\nstate: [x]\nhorizon: {T: 0.1, tau: 0.04}\n"
    "agents:\n"
    '  - {name: a, x0: [0], v_max: 1, neighbors: [b], f: ["0.1*(x_b - x)"]}\n'
    '  - {name: b, x0: [1], v_max: 1, neighbors: [a], f: ["0.1*(x_a - x)"]}\n'
)


@pytest.mark.parametrize("allow", [False, True])
def test_cli_online_realtime_counts_late_horizons(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], allow: bool
) -> None:
    # Without --pipeline each horizon is certified only once the one before has ended: in
    # wall-clock time every later certificate is late.
    spec = tmp_path / "pair.yaml"
    spec.write_text(FAST)
    out = tmp_path / "online"
    args = ["online", str(spec), "--horizons", "3", "--realtime", "-o", str(out)]
    assert main(args + (["--allow-late"] if allow else [])) == (0 if allow else 1)
    text = " ".join(capsys.readouterr().out.split())
    assert "ready before their horizon: 0/2" in text
    assert ("(--allow-late)" in text) == allow
    summary = json.loads((out / "summary.json").read_text())
    assert summary["readiness"]["late_horizons"] == [2, 3]
    assert summary["horizons"][1]["ready_early_seconds"] < 0
