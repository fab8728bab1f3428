"""Each finding of the planner's review, as a regression test.

Distances, speeds and goals are recomputed here from the executed trajectories with this
file's own geometry (exact rationals on the binary64 samples), not read from the run's
records.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

import dynamics
from certify.bounds.compute import BoundSettings
from certify.cli import main
from certify.errors import TaskError
from certify.pipeline import certify_network
from certify.planning import PlanResult, load_task, plan, task_from_mapping
from certify.planning.task import Region, Task

F = Fraction
SETTINGS = BoundSettings(steps=1, max_boxes=2000)
SWAP4 = dynamics.example_text("swap4")
TASK = yaml.safe_load(
    (Path(__file__).parents[2] / "certify/planning/tasks/swap4.yaml").read_text("utf-8")
)


def _spec(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, "utf-8")
    return path


def _outside(p: tuple[F, ...], region: Region) -> bool:
    """Whether a point lies outside a closed region, exactly."""
    if region.kind == "ball":
        d2 = sum(((x - c) ** 2 for x, c in zip(p, region.a, strict=True)), F(0))
        return d2 > region.radius**2
    return any(x < a or x > b for x, a, b in zip(p, region.a, region.b, strict=True))


def _independent_check(result: PlanResult, task: Task) -> None:
    """Every sampled state clear of the obstacles, every two agents apart, every goal held
    at the end, recomputed from the trajectories."""
    paths = [np.asarray(t) for t in result.trajectories]
    exact = [[tuple(F(float(x)) for x in p) for p in path] for path in paths]
    for path in exact:
        for p in path:
            for o in task.obstacles:
                assert _outside(p, o)
    sep2 = task.separation**2
    for i in range(len(exact)):
        for j in range(i + 1, len(exact)):
            for p, q in zip(exact[i], exact[j], strict=True):
                assert sum(((a - b) ** 2 for a, b in zip(p, q, strict=True)), F(0)) >= sep2
    if result.reached:
        for name, goal in task.goals.items():
            i = result.network.index(name)
            assert goal.contains(exact[i][-1])


# -- sound at every edge ----------------------------------------------------------------------


def test_an_initial_ball_that_meets_an_obstacle_is_refused(tmp_path: Path) -> None:
    spec = _spec(
        tmp_path, SWAP4.replace("x0: [-3, -3], v_max", "x0: [-3, -3], x0_radius: 0.5, v_max")
    )
    data = dict(TASK, obstacles=[*TASK["obstacles"], {"lo": [-2.8, -3.5], "hi": [-2.0, -2.5]}])
    net = dynamics.load_network(spec)
    with pytest.raises(TaskError, match="initial ball of agent a1"):
        task_from_mapping(data, net)


def test_a_ball_too_close_for_its_first_step_stops_the_plan(tmp_path: Path) -> None:
    # The ball (radius 0.15) clears the obstacle by 0.05, but rho + 0.15 exceeds the gap.
    spec = _spec(
        tmp_path, SWAP4.replace("x0: [-3, -3], v_max", "x0: [-3, -3], x0_radius: 0.15, v_max")
    )
    data = dict(TASK, obstacles=[*TASK["obstacles"], {"lo": [-2.8, -3.5], "hi": [-2.0, -2.5]}])
    net = dynamics.load_network(spec)
    result = plan(net, task_from_mapping(data, net), None, SETTINGS)
    assert not result.ok
    assert result.stopped is not None
    assert "initial ball's radius" in result.stopped


def test_the_first_step_holds_from_the_edge_of_the_initial_ball(tmp_path: Path) -> None:
    spec = _spec(
        tmp_path, SWAP4.replace("x0: [-3, -3], v_max", "x0: [-3, -3], x0_radius: 0.02, v_max")
    )
    data = dict(
        TASK, horizons=2, obstacles=[*TASK["obstacles"], {"lo": [-2.8, -3.5], "hi": [-2.0, -2.5]}]
    )
    net = dynamics.load_network(spec)
    task = task_from_mapping(data, net)
    start = np.array([[float(x) for x in a.x0] for a in net.agents])
    start[0] = [-3 + 0.02 * (1 - 1e-9), -3]  # towards the obstacle, at the ball's edge
    result = plan(net, task, None, SETTINGS, start=start)
    assert not result.violations
    assert result.horizons[0].worst_v_ratio < 1
    _independent_check(result, task)


def test_a_start_outside_the_initial_ball_is_refused() -> None:
    net = dynamics.load_network("example:swap4")
    task = load_task("example:swap4", net)
    start = np.array([[float(x) for x in a.x0] for a in net.agents])
    start[0, 0] += 1e-9
    with pytest.raises(ValueError, match="outside its initial ball"):
        plan(net, task, None, SETTINGS, start=start)


def test_swap4_moved_far_from_the_origin_is_decided_exactly() -> None:
    # At 1e6 the binary64 gap between two coordinates errs by about 1e-10: the old
    # pre-test accepted a start 1.9e-11 inside its clearance.
    text = SWAP4
    for a, b in (
        ("-3, -3", "999997, 999997"),
        ("3, -3", "1000003, 999997"),
        ("3, 3", "1000003, 1000003"),
        ("-3, 3", "999997, 1000003"),
    ):
        text = text.replace(f"x0: [{a}]", f"x0: [{b}]")
    net = dynamics.network_from_mapping(yaml.safe_load(text), "far")
    run = certify_network(net, SETTINGS)
    rho = (F(run.bounds.agents[3].M.upper) + 1) * run.point.dt / 2
    # An obstacle box exactly rho - 1e-11 from a4's start: inside its clearance.
    x0 = (F(999997), F(1000003))
    gap = rho - F(1, 10**11)
    data = {
        "network": "swap4",
        "goals": {"a1": {"center": [999997.5, 999997], "radius": 0.4}},
        "obstacles": [
            {"lo": [str(x0[0] + gap), str(x0[1] - 1)], "hi": [str(x0[0] + 2), str(x0[1] + 1)]}
        ],
        "horizons": 1,
    }
    result = plan(net, task_from_mapping(data, net), None, SETTINGS, certificate=run.certificate)
    assert result.stopped is not None
    assert "a4 starts within rho" in result.stopped


# -- crashes and bad input: one line, exit 2 ----------------------------------------------------


def _one_line_exit_2(args: list[str], capsys: pytest.CaptureFixture[str], words: str) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert words in err[0]
    assert "Traceback" not in err[0]


def test_a_huge_ball_obstacle_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = dict(TASK, obstacles=[{"center": [0, 0], "radius": 1.34e154}])
    path = _spec(tmp_path, json.dumps(data), "task.json")
    _one_line_exit_2(
        ["plan", "example:swap4", str(path), "-o", str(tmp_path / "o")], capsys, "too large"
    )


@pytest.mark.parametrize(
    "forge",
    [
        lambda c: c["agents"][0].pop("M"),
        lambda c: c["agents"][0].__setitem__("M", "big"),
        lambda c: c.__setitem__("agents", [1, 2]),
    ],
)
def test_a_malformed_certificate_is_refused(
    forge: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    net = dynamics.load_network("example:swap4")
    cert = json.loads(json.dumps(certify_network(net, SETTINGS).certificate))
    forge(cert)
    path = _spec(tmp_path, json.dumps(cert), "cert.json")
    args = [
        "plan",
        "example:swap4",
        "example:swap4",
        "--certificate",
        str(path),
        "-o",
        str(tmp_path / "o"),
    ]
    _one_line_exit_2(args, capsys, "not a well-formed certificate")
    assert not (tmp_path / "o").exists()


def test_a_negative_seed_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["plan", "example:swap4", "example:swap4", "--seed", "-1", "-o", str(tmp_path)]) == 2
    )
    assert "must be at least 0" in capsys.readouterr().err


def test_far_coordinates_are_refused_by_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = dict(TASK, goals={"a1": {"center": [1e13, 0], "radius": 0.4}})
    path = _spec(tmp_path, json.dumps(data), "task.json")
    _one_line_exit_2(
        ["plan", "example:swap4", str(path), "-o", str(tmp_path / "o")],
        capsys,
        "goals.a1.center[0]",
    )


# -- outputs --------------------------------------------------------------------------------


def test_an_earlier_plan_is_cleared_and_other_files_need_force(tmp_path: Path) -> None:
    out = tmp_path / "out"
    (out / "horizon-002").mkdir(parents=True)
    (out / "horizon-002" / "certificate.json").write_text("{}", "utf-8")
    (out / "plan.json").write_text('{"verdict": "reached"}', "utf-8")
    args = ["plan", "example:swap4", "example:swap4", "-o", str(out), "--steps", "1"]
    assert main(args) == 0
    written = json.loads((out / "plan.json").read_text("utf-8"))
    assert len(list(out.glob("horizon-*"))) == len(written["horizons"])
    (out / "notes.txt").write_text("mine", "utf-8")
    assert main(args) == 2
    assert main([*args, "--force"]) == 0
    assert (out / "notes.txt").read_text("utf-8") == "mine"


def test_a_stall_inside_a_horizon_still_writes_the_plan(tmp_path: Path) -> None:
    # A goal smaller than a cell cannot be reached: stopped before the first step, with
    # plan.json, plan.md and plan.pdf to read.
    data = dict(TASK, goals={"a1": {"center": [3, 3], "radius": 1e-4}})
    path = _spec(tmp_path, json.dumps(data), "task.json")
    out = tmp_path / "o"
    assert main(["plan", "example:swap4", str(path), "-o", str(out), "--steps", "1"]) == 1
    written = json.loads((out / "plan.json").read_text("utf-8"))
    assert "smaller than its smallest cell" in written["stopped"]
    assert (out / "plan.md").exists()
    assert (out / "plan.pdf").exists()


def test_a_drift_stronger_than_the_input_is_said(tmp_path: Path) -> None:
    text = """
name: pulled
state: [x, y]
horizon: {T: 1.0, tau: 0.25}
coupling:
  pair: ["0.3*(x_j - x)", "0.3*(y_j - y)"]
agents:
  - {name: d1, x0: [0, 0], v_max: 1.0, neighbors: [d2]}
  - {name: d2, x0: [1, 0], v_max: 0.8, neighbors: [d1]}
"""
    net = dynamics.network_from_mapping(yaml.safe_load(text), "pulled")
    task = task_from_mapping(
        {"network": "pulled", "goals": {"d2": {"center": [4, 0], "radius": 0.3}}, "horizons": 2},
        net,
    )
    result = plan(net, task, None, SETTINGS)
    assert any("drift on d2 is |f| = 1.2" in w for w in result.warnings)


# -- task files like spec files ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"horizons": 2.5}, "got 2.5."),
        ({"goals": {"a1": {"centre": [3, 3], "radius": 0.4}}}, "did you mean 'center'"),
        (
            {"obstacles": [{"center": [0, 0], "radius": 1, "moving": [1, 0]}]},
            "moving obstacles are not supported",
        ),
        ({"seperation": 0.3}, "did you mean 'separation'"),
        ({"separation_scope": "neighbors"}, "did you mean 'neighbours'"),
    ],
)
def test_task_files_read_like_spec_files(changes: dict[str, Any], words: str) -> None:
    net = dynamics.load_network("example:swap4")
    with pytest.raises(TaskError, match=words.replace("(", r"\(").replace("|", r"\|")):
        task_from_mapping(dict(TASK, **changes), net)


def test_examples_write_writes_tasks_too(tmp_path: Path) -> None:
    target = tmp_path / "swap4.task.yaml"
    assert main(["examples", "--write-task", "swap4", str(target)]) == 0
    net = dynamics.load_network("example:swap4")
    assert load_task(str(target), net).goals


# -- every pair apart -------------------------------------------------------------------------


def test_agents_that_are_not_neighbours_keep_the_separation() -> None:
    # a1 and a3 are not neighbours (a ring a1 -> a2 -> a3 -> a4 -> a1): their goals make
    # them cross the centre diagonally while a2 and a4 wait.
    net = dynamics.load_network("example:swap4")
    data = dict(
        TASK,
        goals={
            "a1": {"center": [2.2, 2.2], "radius": 0.4},
            "a3": {"center": [-2.2, -2.2], "radius": 0.4},
        },
        obstacles=[],
        separation=0.5,
        horizons=20,
    )
    task = task_from_mapping(data, net)
    result = plan(net, task, None, SETTINGS)
    assert result.ok
    _independent_check(result, task)
    neighbours_only = task_from_mapping(dict(data, separation_scope="neighbours"), net)
    assert neighbours_only.separation_scope == "neighbours"
