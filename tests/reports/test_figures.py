"""The reach-set and graph figures: every agent visible, labels apart, 3-D in projections."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure

import reports.reach_figure as rf
from certify.bounds.compute import BoundSettings
from certify.certificate.record import read_certificate
from certify.pipeline import certify_network
from dynamics import parse_spec_text
from reports.figures import _spread, reach_figure, spotlight_agents

STACKED = """
name: stacked
state: [x, y, z]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: d1, x0: [0, 0, 1], v_max: 1, neighbors: [d2], f: ["0.2*(x_d2 - x)", "0", "0"]}
  - {name: d2, x0: [0, 0, -1], v_max: 1, neighbors: [d1], f: ["0.2*(x_d1 - x)", "0", "0"]}
  - {name: d3, x0: [2, 0, 0], v_max: 1, neighbors: [d1], f: ["0.2*(x_d1 - x)", "0", "0"]}
"""

SPREAD = """
name: spread
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: a, x0: [0, 0], v_max: 0.2, neighbors: [b], f: ["0.1*(x_b - x)", "-0.1*y"]}
  - {name: b, x0: [1, 0], v_max: 20, neighbors: [a], f: ["0.1*(x_a - x)", "-0.1*y"]}
"""


def _record(text: str) -> Any:
    run = certify_network(parse_spec_text(text), BoundSettings(steps=1, max_boxes=500))
    return read_certificate(run.certificate)


def _drawn(view: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Figure:
    figures: list[Figure] = []
    monkeypatch.setattr(rf.plt, "close", figures.append)
    assert reach_figure(view, tmp_path / "reach.png") is not None
    assert (tmp_path / "reach.png").stat().st_size > 0
    return figures[0]


def test_3d_states_are_shown_in_three_projections_with_shared_labels(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fig = _drawn(_record(STACKED), tmp_path, monkeypatch)
    panels = [ax for ax in fig.axes if ax.get_xlabel() and ax.get_ylabel()]
    pairs = {(ax.get_xlabel(), ax.get_ylabel()) for ax in panels}
    assert {("x", "y"), ("x", "z"), ("y", "z")} <= pairs
    xy = next(ax for ax in panels if (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y"))
    texts = [t.get_text() for t in xy.texts]
    assert "d1, d2" in texts  # one spot in the x-y projection, one label
    xz = next(ax for ax in panels if (ax.get_xlabel(), ax.get_ylabel()) == ("x", "z"))
    assert {"d1", "d2"} <= {t.get_text() for t in xz.texts}  # apart in x-z


def test_radii_far_apart_get_a_panel_each_and_real_cells_are_shown(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    view = _record(SPREAD)
    radii = [float(a.reach_radius) for a in view.agents]
    assert max(radii) / min(radii) > rf.SPREAD
    fig = _drawn(view, tmp_path, monkeypatch)
    titles = [ax.get_title() for ax in fig.axes]
    assert any(t.startswith("a: radius") for t in titles)
    assert any(t.startswith("b: radius") for t in titles)
    spot = spotlight_agents(view)[0]
    zoom = next(ax for ax in fig.axes if "real cells" in ax.get_title())
    assert spot.name in zoom.get_title()
    # the zoom window spans a dozen cells of the agent's real size
    side = spot.d_max / np.sqrt(view.n)
    width = zoom.get_xlim()[1] - zoom.get_xlim()[0]
    assert width == pytest.approx(rf.INSET_CELLS * side, rel=1e-6)


def test_labels_do_not_overlap(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    points = [(0.0, 0.0), (0.01, 0.0), (0.02, 0.01), (0.0, 0.02), (5.0, 5.0), (5.0, 5.0)]
    ax.set_xlim(-1, 6)
    ax.set_ylim(-1, 6)
    rf.place_labels(ax, points, ["alpha", "beta", "gamma", "delta", "e1", "e2"])
    fig.canvas.draw()
    boxes = [t.get_window_extent() for t in ax.texts]
    assert "e1, e2" in [t.get_text() for t in ax.texts]
    for k, b in enumerate(boxes):
        for c in boxes[k + 1 :]:
            assert not b.overlaps(c)
    plt.close(fig)


def test_the_graph_is_laid_out_when_the_states_sit_on_a_line() -> None:
    on_a_line = {f"g{k}": (0.1 * k, 0.0) for k in range(5)}
    spread = {"a": (0.0, 0.0), "b": (1.0, 0.0), "c": (0.0, 1.0), "d": (1.0, 1.2)}
    assert not _spread(on_a_line)
    assert _spread(spread)
