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
    from certify.planning.task import Region, Task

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


#: Line styles that tell lanes apart where trajectories run on top of each other.
_STYLES = ("-", "--", ":", "-.")
_MARKS = ("o", "^", "s", "D", "v", "P", "X", "*")


def _static(ax: Axes, result: PlanResult, axes: tuple[int, int]) -> None:
    """Obstacles and every agent's goal (dashed, in its colour)."""
    for o in result.task.obstacles:
        _draw_region(ax, o, axes, facecolor="0.55", edgecolor="0.3", lw=0.8)
    for i, name in enumerate(result.network.names):
        goal = result.task.goals.get(name)
        if goal is not None:
            _draw_region(
                ax, goal, axes, facecolor="none", edgecolor=line_colour(result, i), lw=1.0,
                ls="--",
            )  # fmt: skip


def _cells(ax: Axes, result: PlanResult, i: int, axes: tuple[int, int], upto: int | None) -> None:
    a, b = axes
    colour = line_colour(result, i)
    for lo, hi in result.cells[i][: upto or None]:
        ax.add_patch(
            Rectangle(
                (lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b],
                facecolor=colour, alpha=0.45, edgecolor=colour, lw=0.3,
            )
        )  # fmt: skip


def _labels(ax: Axes, result: PlanResult, points: np.ndarray, axes: tuple[int, int]) -> None:
    """One label per place: agents whose points coincide (to 2% of the view) share it."""
    a, b = axes
    span = float(np.ptp(points[:, [a, b]])) or 1.0
    groups: dict[tuple[int, int], list[int]] = {}
    for i, p in enumerate(points):
        groups.setdefault((round(p[a] / (0.02 * span)), round(p[b] / (0.02 * span))), []).append(i)
    names = list(result.network.names)
    for members in groups.values():
        p = points[members[0]]
        text = ", ".join(names[i] for i in members[:4]) + (" ..." if len(members) > 4 else "")
        ax.annotate(text, (p[a], p[b]), xytext=(4, 4), textcoords="offset points", fontsize=7,
                    color=line_colour(result, members[0]))  # fmt: skip


def _workspace(ax: Axes, result: PlanResult, axes: tuple[int, int], upto: int | None) -> None:
    net = result.network
    state = net.state
    _static(ax, result, axes)
    a, b = axes
    many = len(net) > 20
    for i in range(len(net)):
        colour = line_colour(result, i)
        if not many:
            _cells(ax, result, i, axes, upto)
        path = result.trajectories[i]
        if upto is not None:
            path = path[: 1 + upto * 10]
        style = _STYLES[i % len(_STYLES)] if not many else "-"
        ax.plot(path[:, a], path[:, b], color=colour, lw=1.2 if not many else 0.7, ls=style,
                marker=None if many else _MARKS[i % len(_MARKS)], ms=3,
                markevery=max(1, len(path) // 8))  # fmt: skip
        ax.plot(path[0, a], path[0, b], "o", color=colour, ms=4 if not many else 2)
        ax.plot(path[-1, a], path[-1, b], "s", color=colour, ms=4 if not many else 2)
    if not many:
        _labels(ax, result, np.array([t[0] for t in result.trajectories]), axes)
    _closest_approach(ax, result, axes)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel(state[a])
    ax.set_ylabel(state[b] if len(state) > 1 else "")


def closest_approach(result: PlanResult) -> tuple[int, int, int, float] | None:
    """The two agents that came closest, the sample at which, and their distance."""
    paths = result.trajectories
    if len(paths) < 2:
        return None
    length = min(len(p) for p in paths)
    stack = np.stack([p[:length] for p in paths], axis=1)  # (samples, N, n)
    best = None
    for k in range(length):
        d = np.linalg.norm(stack[k][:, None, :] - stack[k][None, :, :], axis=-1)
        np.fill_diagonal(d, np.inf)
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        if best is None or d[i, j] < best[3]:
            best = (int(i), int(j), k, float(d[i, j]))
    return best


def _closest_approach(ax: Axes, result: PlanResult, axes: tuple[int, int]) -> None:
    """The closest approach of two agents: their places, the distance, the separation
    (a circle of half of it around each: touching circles are the separation), and an
    inset of the cells there."""
    found = closest_approach(result)
    if found is None:
        return
    i, j, k, dist = found
    a, b = axes
    p, q = result.trajectories[i][k], result.trajectories[j][k]
    sep = float(result.task.separation)
    ax.plot([p[a], q[a]], [p[b], q[b]], color="k", lw=0.8)
    for x in (p, q):
        if sep > 0:
            ax.add_patch(Circle((x[a], x[b]), sep / 2, facecolor="none", edgecolor="k", lw=0.6,
                                ls=":"))  # fmt: skip
    names = result.network.names
    ax.annotate(
        f"closest: {names[i]}-{names[j]} {dist:.3g} (separation {sep:g})",
        ((p[a] + q[a]) / 2, (p[b] + q[b]) / 2), xytext=(6, -12), textcoords="offset points",
        fontsize=7,
    )  # fmt: skip
    if len(names) <= 20 and result.cells[i]:
        lo, hi = (np.array(v) for v in result.cells[i][min(k // 10, len(result.cells[i]) - 1)])
        side = float(np.max(hi - lo))
        _inset(ax, result, p, 8 * side, axes, names[i])


def _inset(
    ax: Axes, result: PlanResult, at: np.ndarray, size: float, axes: tuple[int, int], name: str
) -> None:
    """A zoomed inset, beside the axes, of the real cells around ``at`` (``size`` across)."""
    a, b = axes
    box = ax.inset_axes((1.04, 0.5, 0.45, 0.45))
    half = size / 2
    for i in range(len(result.network)):
        _cells(box, result, i, axes, None)
        path = result.trajectories[i]
        box.plot(path[:, a], path[:, b], color=line_colour(result, i), lw=0.8)
    for o in result.task.obstacles:
        _draw_region(box, o, axes, facecolor="0.55", edgecolor="0.3", lw=0.5)
    box.set_xlim(at[a] - half, at[a] + half)
    box.set_ylim(at[b] - half, at[b] + half)
    box.set_aspect("equal")
    box.tick_params(labelsize=5)
    box.set_title(f"cells around {name} at the closest approach", fontsize=6)


def plan_figure(result: PlanResult, path: Path) -> Path:
    """The workspace with every agent's executed trajectory and the cells it passed."""
    pairs = _axes_pairs(result.network.n)
    fig, axs = plt.subplots(1, len(pairs), figsize=(8.4 * len(pairs) ** 0.7, 5.2), squeeze=False)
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


def _step_times(result: PlanResult) -> list[float]:
    """The time (s) at the end of every executed step."""
    out, t = [], 0.0
    for h in result.horizons:
        for _ in h.steps:
            t += float(h.dt)
            out.append(t)
    return out


def plan_animation(result: PlanResult, path: Path) -> Path:
    """plan.gif: the workspace step by step (matplotlib's Pillow writer).

    The obstacles and every goal are drawn once; each frame moves every agent's line,
    marker and label, adds the cells of the steps since the last frame, and shows the
    time in seconds.
    """
    a, b = _axes_pairs(result.network.n)[0]
    names = list(result.network.names)
    total = max((len(c) for c in result.cells), default=0)
    times = _step_times(result)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    _workspace(ax, result, (a, b), None)  # sets the limits; then only the static parts stay
    limits = ax.get_xlim(), ax.get_ylim()
    ax.clear()
    _static(ax, result, (a, b))
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect("equal")
    colours = [line_colour(result, i) for i in range(len(names))]
    lines = [ax.plot([], [], color=colours[i], lw=1.2)[0] for i in range(len(names))]
    dots = [ax.plot([], [], "o", color=colours[i], ms=4)[0] for i in range(len(names))]
    labels = [
        ax.text(0, 0, " " + name, fontsize=8, color=colours[i]) if len(names) <= 20 else None
        for i, name in enumerate(names)
    ]
    title = ax.set_title("", fontsize=9)
    frames = list(range(1, total + 1, max(1, total // 60)))
    shown = [0]

    def draw(k: int) -> list[object]:
        for i in range(len(names)):
            p = result.trajectories[i][: 1 + k * 10]
            lines[i].set_data(p[:, a], p[:, b])
            dots[i].set_data([p[-1, a]], [p[-1, b]])
            label = labels[i]
            if label is not None:
                label.set_position((p[-1, a], p[-1, b]))
                for lo, hi in result.cells[i][shown[0] : k]:
                    ax.add_patch(
                        Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b],
                                  facecolor=colours[i], alpha=0.45, lw=0)
                    )  # fmt: skip
        shown[0] = k
        t = times[k - 1] if 0 < k <= len(times) else 0.0
        title.set_text(f"{result.network.name}: t = {t:.2f} s (step {k} of {total})")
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
        f"Obstacles: {obstacles}. "
        + ("Neighbours" if task.separation_scope == "neighbours" else "Every two agents")
        + f" keep at least {float(task.separation):g} apart. At most {task.horizons} horizons."
    )
    if figure:
        projected = (
            " In three dimensions each panel is a projection onto two axes: an obstacle "
            "with a hole looks solid along the hole's axis, and agents above one another "
            "share a point."
            if net.n == 3
            else ""
        )
        caption = (
            "The workspace: each agent's executed trajectory (o start, square end; line "
            "styles and markers tell lanes apart) and the cells of its plan; dashed circles "
            "and boxes are the goals, grey regions the obstacles. The black line marks the "
            "closest approach of two agents, dotted circles of half the separation around "
            "each (touching circles: the separation); beside it, the real cells there."
        )
        doc.add(Figure(figure, caption + projected))
    _horizons_table(doc, result)
    _proven(doc, task)
    return doc


def _horizons_table(doc: Document, result: PlanResult) -> None:
    """The section "Horizons": one row per horizon."""
    doc.heading(1, "Horizons")
    rows = []
    for h in result.horizons:
        sec = h.seconds
        rows.append([
            str(h.index), f"{h.start:g}", f"T/{h.ell}", str(len(h.steps)),
            f"{h.log10_states:.1f}", f"{len(h.arrived)}/{len(result.task.goals)}",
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
                "min dist agents",
                "max |v|/v_max",
                "s: certify / check / plan / execute",
            ],
            rows,
            "rrrrrrrrrr",
            caption="Distances and |v| are observed on the executed trajectories (100 nodes per "
            "step); the safety itself is proven per transition, below.",
        )
    )


def _proven(doc: Document, task: Task) -> None:
    """The section "What is proven"."""
    pairs = "neighbours'" if task.separation_scope == "neighbours" else "every two agents'"
    doc.heading(1, "What is proven")
    doc.bullets([
        "Every transition is one of the certified transition systems': the target cell meets "
        "the guaranteed ball around the agent's reference trajectory, shown in exact "
        "arithmetic, so the hybrid feedback law realises it with |v_i| < v_max(i).",
        "Every transition is safe: the agent moves at speed below M(i) + v_max(i), so during a "
        "step it stays within rho_i = (M(i) + v_max(i)) dt / 2 of its start or its end cell; "
        f"both cells are farther than rho_i from every obstacle, and {pairs} cells farther "
        "than the separation plus rho_i + rho_j apart (exact rational arithmetic, or binary64 "
        "where its outward-rounded enclosure decides).",
        "The first step holds from every start in the initial balls (x0_radius), not only "
        "from their centres.",
        "Each horizon's certificate was checked before its abstraction was used; the next "
        "horizon starts from the state reached exactly.",
    ])  # fmt: skip
    doc.paragraph(
        "It does not claim completeness: the planner may stall; the continuous-time figures "
        "above are observations of one execution."
    )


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
