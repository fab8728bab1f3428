"""Reach-avoid planning: task files, the safety geometry, certified transitions, refusals."""

from __future__ import annotations

import copy
import itertools
import json
from fractions import Fraction
from importlib import resources
from pathlib import Path

import jsonschema
import pytest

import dynamics
from certify.abstraction.cells import Cell
from certify.abstraction.transition_system import Abstraction
from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.cli import main
from certify.errors import TaskError
from certify.pipeline import certify_network
from certify.planning import load_task, plan, task_from_mapping, task_names
from certify.planning.geometry import Box, boxes_apart, clear_of
from certify.planning.run import ENCLOSURE_STEPS
from certify.planning.task import Region

F = Fraction
SETTINGS = BoundSettings(steps=1, max_boxes=2000)


@pytest.fixture(scope="module")
def swap4() -> dynamics.Network:
    return dynamics.load_network("example:swap4")


def _task(**changes: object) -> dict[str, object]:
    base: dict[str, object] = {
        "network": "swap4",
        "goals": {"a1": {"center": [-2.3, -3], "radius": 0.4}},
        "obstacles": [{"center": [0, 0], "radius": 1}],
        "separation": 0.3,
        "horizons": 3,
    }
    base.update(changes)
    return base


# -- task files -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "field", "words"),
    [
        ({"goals": {"zz": {"center": [0, 3], "radius": 1}}}, "goals.zz", "not an agent"),
        ({"goals": {"a1": {"center": [0, 3, 1], "radius": 1}}}, "goals.a1.center", "2 numbers"),
        ({"goals": {"a1": {"center": [0, 3], "radius": -1}}}, "goals.a1.radius", "> 0"),
        ({"goals": {"a1": {"lo": [0, 3], "hi": [0, 4]}}}, "goals.a1.hi[0]", "above"),
        ({"goals": {"a1": {"center": [0, 0], "radius": 0.2}}}, "goals.a1", "inside obstacles[0]"),
        ({"obstacles": [{"center": [-3, -3], "radius": 0.5}]}, "obstacles[0]", "starts inside"),
        ({"separation": 7}, "separation", "closer than the separation"),
        ({"separation": -1}, "separation", ">= 0"),
        ({"horizons": 0}, "horizons", ">= 1"),
        ({"network": "other"}, "network", "'other'"),
        ({"speed": 3}, "speed", "unknown key"),
        ({"obstacles": [{"center": [5, 5]}]}, "obstacles[0]", "center and radius"),
    ],
)
def test_bad_tasks_name_the_field(
    swap4: dynamics.Network, changes: dict[str, object], field: str, words: str
) -> None:
    with pytest.raises(TaskError) as err:
        task_from_mapping(_task(**changes), swap4, "t.yaml")
    assert err.value.location == field
    assert words in str(err.value)
    assert str(err.value).startswith("t.yaml: ")


def test_task_numbers_are_exact_and_files_read(swap4: dynamics.Network, tmp_path: Path) -> None:
    path = tmp_path / "t.json"
    path.write_text(json.dumps(_task()).replace("-2.3", "-2.30000000000000001"), "utf-8")
    task = load_task(path, swap4)
    assert task.goals["a1"].a == (F("-2.30000000000000001"), F(-3))
    assert task.separation == F(3, 10)
    assert set(task_names()) >= {"swap4", "maze", "lattice100"}
    for name in task_names():
        load_task(f"example:{name}", dynamics.load_network(f"example:{name}"))


def test_bad_task_on_the_command_line_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "t.yaml"
    path.write_text("network: swap4\ngoals:\n  a9: {center: [0, 3], radius: 1}\n", "utf-8")
    out = tmp_path / "out"
    assert main(["plan", "example:swap4", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "goals.a9" in err[0]
    assert str(path) in err[0]
    assert not out.exists() or not any(out.iterdir())


# -- the safety geometry, on hand-computed cases ---------------------------------------------


def test_clearance_of_a_box_from_a_ball_and_a_box() -> None:
    ball = Region.ball((F(0), F(0)), F(1))
    # The box [2, 3] x [0, 1] is at distance exactly 1 from the ball (its corner (2, 0)).
    cell = Box.of((F(2), F(0)), (F(3), F(1)))
    assert clear_of(cell, ball, F(1) - F(1, 10**12))
    assert not clear_of(cell, ball, F(1))  # closed obstacle: touching is not clear
    # From its corner (4, 4) to the box corner (3, 1): distance sqrt(1 + 9) = sqrt(10).
    box = Region.box((F(4), F(4)), (F(5), F(6)))
    assert clear_of(cell, box, F(3))
    assert not clear_of(cell, box, F(316228, 100000))  # sqrt(10) < 3.16228
    assert clear_of(cell, box, F(316227, 100000))


def test_separation_of_two_boxes_is_decided_exactly() -> None:
    a = Box.of((F(0), F(0)), (F(1), F(1)))
    b = Box.of((F(4), F(5)), (F(6), F(6)))  # gap (3, 4): distance 5
    assert boxes_apart(a, b, F(5))
    assert not boxes_apart(a, b, F(5) + F(1, 10**30))
    third = F(1, 3)
    c = Box.of((third, F(2)), (F(1), F(3)))  # overlapping in x, gap 1 in y
    assert boxes_apart(a, c, F(1))
    assert not boxes_apart(a, c, F(1) + F(1, 10**20))


# -- plans ------------------------------------------------------------------------------------


def _cell(key: str) -> Cell:
    layer, rest = key.split(":")
    cube, _, sub = rest.partition("/")
    return Cell(
        int(layer),
        tuple(int(v) for v in cube.split(",")),
        tuple(int(v) for v in sub.split(",")) if sub else None,
    )


def test_a_plan_uses_only_certified_transitions_and_is_safe(
    swap4: dynamics.Network, tmp_path: Path
) -> None:
    task = task_from_mapping(_task(), swap4)
    result = plan(swap4, task, tmp_path, SETTINGS)
    assert result.ok, result.stuck
    document = result.to_json()
    with resources.as_file(resources.files("certify.planning") / "plan.schema.json") as schema_path:
        jsonschema.validate(document, json.loads(schema_path.read_text("utf-8")))
    network = swap4
    for h in result.horizons:
        assert h.certificate is not None
        assert h.checked
        ab = Abstraction.from_certificate(json.loads(h.certificate.read_text("utf-8")))
        ab.enclosure_steps = ENCLOSURE_STEPS
        cells = [ab.cells[i].locate(a.x0) for i, a in enumerate(ab.network.agents)]
        for step in h.steps:
            nxt = [_cell(k) for k in step.cells]
            for i in range(len(cells)):
                config = tuple(cells[j] for j in ab.configuration_agents(i))
                assert nxt[i] in ab.post(i, config)
            cells = nxt
        assert h.min_obstacle_distance > 0
        assert h.min_separation >= 0.3
        assert h.worst_v_ratio < 1
        network = ab.network
    assert network.name == "swap4"
    assert task.goals["a1"].contains(tuple(F(float(x)) for x in result.trajectories[0][-1]))


def test_an_unreachable_goal_is_refused_naming_the_agent(
    swap4: dynamics.Network, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    walls = [
        {"lo": [1, 1], "hi": [5, 1.5]},
        {"lo": [1, 4.5], "hi": [5, 5]},
        {"lo": [1, 1], "hi": [1.5, 5]},
        {"lo": [4.5, 1], "hi": [5, 5]},
    ]
    data = _task(goals={"a2": {"center": [3.2, 3.2], "radius": 0.3}}, obstacles=walls)
    stopped = plan(swap4, task_from_mapping(data, swap4), None, SETTINGS)
    assert stopped.verdict == "not reached"
    assert stopped.stopped is not None
    assert stopped.stopped.startswith("Agent a2 cannot reach its goal")
    path = tmp_path / "walled.yaml"
    path.write_text(json.dumps(data), "utf-8")
    code = main(["plan", "example:swap4", str(path), "-o", str(tmp_path / "o"), "--steps", "1"])
    assert code == 1
    assert "stopped: Agent a2 cannot reach its goal" in capsys.readouterr().out
    # Something to look at: the plan's files, with the reason.
    written = json.loads((tmp_path / "o" / "plan.json").read_text("utf-8"))
    assert written["stopped"].startswith("Agent a2")
    assert (tmp_path / "o" / "plan.pdf").exists()


def test_a_tampered_certificate_is_refused(swap4: dynamics.Network) -> None:
    run = certify_network(swap4, SETTINGS)
    forged = copy.deepcopy(run.certificate)
    # A smaller M would shrink rho and let the plan pass closer to obstacles.
    forged["agents"][0]["M"]["upper"] = forged["agents"][0]["M"]["upper"] / 2
    task = task_from_mapping(_task(), swap4)
    result = plan(swap4, task, None, SETTINGS, certificate=forged)
    assert not result.ok
    assert result.stopped is not None
    assert "does not pass its check" in result.stopped
    assert not any(h.steps for h in result.horizons)  # nothing moved on it


def test_a_stalled_plan_names_the_agent_and_what_holds_it(tmp_path: Path) -> None:
    # b2 has no goal, chooses first (it comes first in the spec) and so keeps its place;
    # b1's goal is a small ball around b2, which b1 can never enter while keeping the
    # separation: the plan stalls and says who holds b1.
    spec = tmp_path / "pair.yaml"
    spec.write_text(
        "name: pair\nstate: [x, y]\nhorizon: {T: 1.0, tau: 0.2}\n"
        "coupling:\n  pair: ['0.001*(x_j - x)', '0.001*(y_j - y)']\n"
        "agents:\n"
        "  - {name: b2, x0: [0, 0], v_max: 1.0, neighbors: [b1]}\n"
        "  - {name: b1, x0: [-2, 0], v_max: 1.0, neighbors: [b2]}\n",
        "utf-8",
    )
    network = dynamics.load_network(spec)
    data = {
        "network": "pair",
        "goals": {"b1": {"center": [0, 0], "radius": 0.2}},
        "separation": 0.5,
        "horizons": 8,
    }
    result = plan(network, task_from_mapping(data, network), None, SETTINGS)
    assert not result.ok
    assert not result.violations
    assert len(result.horizons) < 8  # stopped for want of progress, not by the horizon count
    assert len(result.stuck) == 1
    assert result.stuck[0].startswith("b1 is ")
    assert "agent b2" in result.stuck[0]


def test_a_pipelined_certificate_covers_the_plan_end_states(
    swap4: dynamics.Network, tmp_path: Path
) -> None:
    # Horizon k + 1 is certified from the cells horizon k's plan ends in, before it runs:
    # every end state lies in the next certificate's initial ball, and the certificate checks.
    task = task_from_mapping(
        _task(horizons=3, goals={"a1": {"center": [3, 3], "radius": 0.4}}), swap4
    )
    result = plan(swap4, task, tmp_path, SETTINGS, pipeline=True)
    assert not result.violations
    assert len(result.horizons) >= 2
    assert all(h.pipelined for h in result.horizons[1:])
    assert all(h.ready_early is not None for h in result.horizons[1:])
    for before, after in itertools.pairwise(result.horizons):
        assert after.certificate is not None
        assert after.checked
        cert = json.loads(after.certificate.read_text("utf-8"))
        assert check_certificate(cert).ok
        ends = [before.steps[-1].cells[i] for i in range(len(swap4))]
        assert before.certificate is not None
        ab = Abstraction.from_certificate(json.loads(before.certificate.read_text("utf-8")))
        for i, agent in enumerate(cert["agents"]):
            x0 = [F(v) for v in agent["x0"]]
            r = F(agent["x0_radius"])
            lo, hi = ab.cells[i].box(_cell(ends[i]))
            # every corner of the end cell (so all of it) lies in B(x0; x0_radius)
            for corner in itertools.product(*zip(lo, hi, strict=True)):
                assert sum((c - x) ** 2 for c, x in zip(corner, x0, strict=True)) <= r * r
    document = result.to_json()
    # One name for readiness in plan.json and online's summary.json; the old one kept.
    later = document["horizons"][1]
    assert later["ready_early_seconds"] == later["ready_early_s"] is not None
    assert document["readiness"]["later_horizons"] == len(result.horizons) - 1
    with resources.as_file(resources.files("certify.planning") / "plan.schema.json") as schema_path:
        jsonschema.validate(document, json.loads(schema_path.read_text("utf-8")))


def test_a_warm_horizon_keeps_the_previous_step_count_and_checks(
    swap4: dynamics.Network, tmp_path: Path
) -> None:
    task = task_from_mapping(
        _task(horizons=2, goals={"a1": {"center": [3, 3], "radius": 0.4}}), swap4
    )
    result = plan(swap4, task, tmp_path, BoundSettings(max_boxes=2000))
    assert len(result.horizons) == 2
    first, second = (
        json.loads(h.certificate.read_text("utf-8")) for h in result.horizons if h.certificate
    )
    assert "kept" in second["bounds_settings"]["steps_choice"]
    assert second["reach_construction"]["steps"] == first["reach_construction"]["steps"]
    assert check_certificate(second).ok


def test_cli_plan_pipeline_without_realtime_claims_no_readiness(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plan"
    args = ["plan", "example:swap4", "example:swap4", "--pipeline", "-o", str(out)]
    assert main([*args, "--tol", "0.05"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # the console wraps its lines
    assert "certified while the horizon before ran (pipelined)" in text
    assert "ready before their horizon:" not in text
    assert "--realtime lets each last its duration of wall-clock time" in text
