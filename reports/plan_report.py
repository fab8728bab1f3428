"""The report of an executed plan: workspace figure, per-horizon table, what is proven.

``write_plan_report(result, folder)`` writes ``plan.md``, ``plan.pdf`` and
``figures/plan.png`` (and ``plan.gif`` with ``animate``): the task, the verdict, the
workspace (obstacles, goals, every agent's trajectory in its own colour and the cells it
passed through), a table per horizon and the statement of what the plan proves.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Rectangle

from reports.document import Document, Figure, Table
from reports.errors import ReportError
from reports.markdown import render_markdown
from reports.typst_pdf import compile_pdf, render_typst

if TYPE_CHECKING:
    from certify.planning import PlanResult
    from certify.planning.task import Region

__all__ = ["plan_document", "plan_figure", "write_plan_report"]


def _axes_pairs(n: int) -> list[tuple[int, int]]:
    if n == 1:
        return [(0, 0)]
    if n == 2:
        return [(0, 1)]
    return [(0, 1), (0, 2), (1, 2)]


def _draw_region(ax: Axes, region: Region, axes: tuple[int, int], **style: object) -> None:
    a, b = axes
    if region.kind == "ball":
        c = [float(region.a[a]), float(region.a[b])]
        ax.add_patch(Circle(c, float(region.radius), **style))  # type: ignore[arg-type]
    else:
        lo = [float(region.a[a]), float(region.a[b])]
        w = float(region.b[a] - region.a[a])
        h = float(region.b[b] - region.a[b])
        ax.add_patch(Rectangle(lo, w, h, **style))  # type: ignore[arg-type]


def _workspace(ax: Axes, result: PlanResult, axes: tuple[int, int], upto: int | None) -> None:
    net = result.network
    names = list(net.names)
    state = net.state
    for o in result.task.obstacles:
        _draw_region(ax, o, axes, facecolor="0.55", edgecolor="0.3", lw=0.8)
    a, b = axes
    many = len(names) > 20
    for i, name in enumerate(names):
        colour = line_colour(result, i)
        goal = result.task.goals.get(name)
        if goal is not None:
            _draw_region(ax, goal, axes, facecolor="none", edgecolor=colour, lw=1.0, ls="--")
        if not many:
            for lo, hi in result.cells[i][: upto or None]:
                ax.add_patch(
                    Rectangle(
                        (lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b],
                        facecolor=colour, alpha=0.45, edgecolor=colour, lw=0.3,
                    )
                )  # fmt: skip
        path = result.trajectories[i]
        if upto is not None:
            path = path[: 1 + upto * 10]
        ax.plot(path[:, a], path[:, b], color=colour, lw=1.2 if not many else 0.7)
        ax.plot(path[0, a], path[0, b], "o", color=colour, ms=4 if not many else 2)
        ax.plot(path[-1, a], path[-1, b], "s", color=colour, ms=4 if not many else 2)
        if not many:
            ax.annotate(name, (path[0, a], path[0, b]), xytext=(4, 4),
                        textcoords="offset points", fontsize=8, color=colour)  # fmt: skip
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel(state[a])
    ax.set_ylabel(state[b] if len(state) > 1 else "")


def plan_figure(result: PlanResult, path: Path) -> Path:
    """The workspace with every agent's executed trajectory and the cells it passed."""
    pairs = _axes_pairs(result.network.n)
    fig, axs = plt.subplots(1, len(pairs), figsize=(6.2 * len(pairs) ** 0.7, 5.2), squeeze=False)
    for ax, axes in zip(axs[0], pairs, strict=True):
        _workspace(ax, result, axes, None)
    fig.suptitle(
        f"{result.network.name}: {result.verdict} in {len(result.horizons)} horizon(s) "
        "(o start, \u25a1 end, dashed goals, grey obstacles)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return path


def plan_animation(result: PlanResult, path: Path) -> Path:
    """plan.gif: the workspace step by step (matplotlib's Pillow writer).

    The obstacles, goals and axes are drawn once; each frame only moves every agent's line
    and marker and adds the cells of the steps since the last frame.
    """
    a, b = _axes_pairs(result.network.n)[0]
    names = list(result.network.names)
    total = max((len(c) for c in result.cells), default=0)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    _workspace(ax, result, (a, b), None)  # sets the limits; the moving parts are redrawn
    for artist in [*ax.lines, *ax.texts]:
        artist.remove()
    for patch in list(ax.patches)[len(result.task.obstacles) + len(result.task.goals) :]:
        patch.remove()
    colours = [line_colour(result, i) for i in range(len(names))]
    lines = [ax.plot([], [], color=colours[i], lw=1.2)[0] for i in range(len(names))]
    dots = [ax.plot([], [], "o", color=colours[i], ms=4)[0] for i in range(len(names))]
    title = ax.set_title("", fontsize=9)
    frames = list(range(1, total + 1, max(1, total // 60)))
    shown = [0]

    def draw(k: int) -> list[object]:
        for i in range(len(names)):
            p = result.trajectories[i][: 1 + k * 10]
            lines[i].set_data(p[:, a], p[:, b])
            dots[i].set_data([p[-1, a]], [p[-1, b]])
            if len(names) <= 20:
                for lo, hi in result.cells[i][shown[0] : k]:
                    ax.add_patch(
                        Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b],
                                  facecolor=colours[i], alpha=0.45, lw=0)
                    )  # fmt: skip
        shown[0] = k
        title.set_text(f"{result.network.name}: step {k} of {total}")
        return [*lines, *dots, title]

    anim = FuncAnimation(fig, draw, frames=frames or [0])  # type: ignore[arg-type]
    anim.save(str(path), writer=PillowWriter(fps=6), dpi=80)
    plt.close(fig)
    return path


def line_colour(result: PlanResult, i: int) -> object:
    """Agent i's colour in every figure of the plan."""
    count = len(result.network)
    if count <= 10:
        return plt.get_cmap("tab10")(i % 10)
    return plt.get_cmap("turbo")(i / max(1, count - 1))


def plan_document(result: PlanResult, figure: str | None) -> Document:
    """The plan's report as a document."""
    net, task = result.network, result.task
    doc = Document(f"Plan for {net.name}: {result.verdict.upper()}")
    goals = len(task.goals)
    verdict = {
        "reached": f"Every one of the {goals} agents with a goal reached it",
        "not reached": "Not every goal was reached",
        "violation": "The execution broke a promise of the plan (a bug)",
    }[result.verdict]
    doc.paragraph(
        f"{verdict}, in {len(result.horizons)} horizon(s) of T = {float(net.T):g}, "
        f"{sum(len(h.steps) for h in result.horizons)} steps in all, "
        f"{result.seconds:.1f} s. Every horizon's certificate passed its check before it was used."
    )
    if result.stopped:
        doc.bullets([f"stopped: {result.stopped}"])
    if result.warnings:
        doc.bullets([f"warning: {w}" for w in result.warnings])
    if result.stuck:
        doc.bullets([f"stuck: {s}" for s in result.stuck])
    if result.violations:
        doc.bullets([v.text() for v in result.violations])
    doc.heading(1, "Task")
    rows = [[name, g.describe()] for name, g in task.goals.items()]
    doc.add(Table.of(["agent", "goal"], rows, "ll"))
    obstacles = "; ".join(o.describe() for o in task.obstacles) or "none"
    doc.paragraph(
        f"Obstacles: {obstacles}. Neighbours keep at least {float(task.separation):g} apart. "
        f"At most {task.horizons} horizons."
    )
    if figure:
        projected = (
            " In three dimensions each panel is a projection onto two axes: an obstacle "
            "with a hole looks solid along the hole's axis, and agents above one another "
            "share a point."
            if net.n == 3
            else ""
        )
        doc.add(Figure(figure, "The workspace: each agent's executed trajectory (o start, "
                       "square end) and the cells of its plan; dashed circles and boxes are "
                       "the goals, grey regions the obstacles." + projected))  # fmt: skip
    doc.heading(1, "Horizons")
    rows = []
    for h in result.horizons:
        sec = h.seconds
        rows.append([
            str(h.index), f"{h.start:g}", f"T/{h.ell}", str(len(h.steps)),
            f"{h.log10_states:.1f}", f"{len(h.arrived)}/{goals}",
            _short(h.min_obstacle_distance), _short(h.min_separation), f"{h.worst_v_ratio:.3f}",
            f"{sec.get('certify', 0):.1f} / {sec.get('check', 0):.1f} / "
            f"{sec.get('plan', 0):.1f} / {sec.get('execute', 0):.1f}",
        ])  # fmt: skip
    doc.add(
        Table.of(
            [
                "horizon",
                "t0",
                "dt",
                "steps",
                "log10 states",
                "arrived",
                "min dist obstacle",
                "min dist neighbours",
                "max |v|/v_max",
                "s: certify / check / plan / execute",
            ],
            rows,
            "rrrrrrrrrr",
            caption="Distances and |v| are observed on the executed trajectories (100 nodes per "
            "step); the safety itself is proven per transition, below.",
        )
    )
    doc.heading(1, "What is proven")
    doc.bullets([
        "Every transition is one of the certified transition systems': the target cell meets "
        "the guaranteed ball around the agent's reference trajectory, shown in exact "
        "arithmetic, so the hybrid feedback law realises it with |v_i| < v_max(i).",
        "Every transition is safe: the agent moves at speed below M(i) + v_max(i), so during a "
        "step it stays within rho_i = (M(i) + v_max(i)) dt / 2 of its start or its end cell; "
        "both cells are farther than rho_i from every obstacle, and neighbours' cells farther "
        "than the separation plus rho_i + rho_j apart (exact rational arithmetic).",
        "Each horizon's certificate was checked before its abstraction was used; the next "
        "horizon starts from the state reached exactly.",
    ])  # fmt: skip
    doc.paragraph(
        "It does not claim completeness: the planner is greedy over a distance-to-goal field "
        "and may stall; the continuous-time figures above are observations of one execution."
    )
    return doc


def _short(x: float) -> str:
    return "-" if not np.isfinite(x) else f"{x:.3g}"


def write_plan_report(result: PlanResult, folder: Path, animate: bool = False) -> list[Path]:
    """Write plan.md, plan.pdf, figures/plan.png (and plan.gif) into ``folder``, atomically.

    Raises
    ------
    ReportError
        When the folder cannot be written or the PDF does not compile.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".plan-", dir=folder))
    except OSError as exc:
        raise ReportError(f"Cannot write the plan report into {folder}: {exc}.") from None
    try:
        (staging / "figures").mkdir()
        plan_figure(result, staging / "figures" / "plan.png")
        doc = plan_document(result, "figures/plan.png")
        (staging / "plan.md").write_text(render_markdown(doc), "utf-8")
        compile_pdf(render_typst(doc, result.verdict.upper()), staging, staging / "plan.pdf")
        if animate:
            plan_animation(result, staging / "plan.gif")
        written = []
        for item in sorted(staging.iterdir()):
            dest = folder / item.name
            if item.is_dir() and dest.exists():
                for sub in item.iterdir():
                    sub.replace(dest / sub.name)
                continue
            item.replace(dest)
            written.append(dest)
        return written
    except OSError as exc:
        raise ReportError(f"Cannot write the plan report into {folder}: {exc}.") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
