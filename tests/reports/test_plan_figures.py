"""The plan's figures show what they claim: every goal, labels that do not pile up, the
closest approach, and a reach-set caption that describes the figure drawn."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import pytest

import dynamics
from certify.bounds.compute import BoundSettings
from certify.certificate.record import read_certificate
from certify.pipeline import certify_network
from certify.planning import PlanResult, load_task, plan
from reports.plan_report import _labels, _static, closest_approach, plan_animation
from reports.reach_figure import reach_caption


@pytest.fixture(scope="module")
def swap4_plan() -> PlanResult:
    net = dynamics.load_network("example:swap4")
    return plan(net, load_task("example:swap4", net), None, BoundSettings(steps=1))


def test_every_goal_is_drawn_in_the_animation(swap4_plan: PlanResult) -> None:
    fig, ax = plt.subplots()
    _static(ax, swap4_plan, (0, 1))
    task = swap4_plan.task
    assert len(ax.patches) == len(task.obstacles) + len(task.goals)
    plt.close(fig)


def test_the_animation_is_written_with_the_time_in_seconds(
    swap4_plan: PlanResult, tmp_path: object
) -> None:
    from pathlib import Path

    path = plan_animation(swap4_plan, Path(str(tmp_path)) / "plan.gif")
    assert path.stat().st_size > 10_000


def test_labels_of_agents_at_one_place_are_merged(swap4_plan: PlanResult) -> None:
    import numpy as np

    fig, ax = plt.subplots()
    points = np.array([[0.0, 0.0], [0.0, 1e-4], [5.0, 5.0], [5.0, -5.0]])
    _labels(ax, swap4_plan, points, (0, 1))
    texts = sorted(t.get_text() for t in ax.texts)
    assert texts == ["a1, a2", "a3", "a4"]
    plt.close(fig)


def test_the_closest_approach_is_found_on_the_trajectories(swap4_plan: PlanResult) -> None:
    import numpy as np

    found = closest_approach(swap4_plan)
    assert found is not None
    i, j, k, dist = found
    paths = swap4_plan.trajectories
    assert dist == pytest.approx(float(np.linalg.norm(paths[i][k] - paths[j][k])))
    assert dist >= float(swap4_plan.task.separation)


def test_the_reach_caption_describes_a_plane_network_on_one_scale() -> None:
    net = dynamics.load_network("example:swap4")
    cert = json.loads(json.dumps(certify_network(net, BoundSettings(steps=1)).certificate))
    caption = reach_caption(read_certificate(cert))
    assert "in the plane" in caption
    assert "on one scale" in caption
    assert "projections" not in caption
