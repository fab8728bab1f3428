"""The reach-set figure: every agent visible, labels apart, real cells at their true size.

Layout, from the certificate alone:

- 2-D states: one panel; 3-D states: the three projections (x-y, x-z, y-z) side by side, so
  agents that differ only in the third component are told apart.
- When the radii differ by more than :data:`SPREAD` times, one shared scale would hide the
  small balls behind the largest, so the agents get small multiples instead: a panel each
  (at most :data:`MULTIPLES`, the detailed agents first, then the largest), on its own scale.
- Labels are placed greedily around their points so that no two overlap; agents whose
  points coincide in a projection share one label ("d1, d2").
- Cells are drawn where they are visible; where they are not, a panel beside shows the
  detailed agent's real cells, a dozen across at their true size around its x0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PatchCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from certify.certificate.record import AgentRecord, CertificateRecord

__all__ = ["MULTIPLES", "SPREAD", "draw_reach_sets", "place_labels", "reach_caption"]

#: Largest ratio of reach radii drawn on one shared scale.
SPREAD = 10.0

#: Most agents drawn as small multiples.
MULTIPLES = 12

#: Cells across the inset window.
INSET_CELLS = 12

_FILL, _EDGE, _POINT = "#cfe2f3", "#3d6f9e", "#1f3b57"
COLOURS = ("tab:red", "tab:green", "tab:purple", "tab:orange")


def _pairs(n: int) -> list[tuple[int, int]]:
    return [(0, 1)] if n == 2 else [(0, 1), (0, 2), (1, 2)]


def place_labels(
    ax: Axes, points: Sequence[tuple[float, float]], texts: Sequence[str], fontsize: float = 7
) -> list[tuple[float, float]]:
    """Annotate each point with its text at an offset where it overlaps no label placed
    before it (tried in 8 directions, nearest first); returns the offsets in points.

    Points that coincide (within a pixel) share one label, their texts joined by commas.
    """
    fig = ax.figure
    fig.canvas.draw()  # a transform that knows the axes' final limits
    to_px = ax.transData.transform
    groups: dict[tuple[int, int], list[int]] = {}
    for k, p in enumerate(points):
        px = to_px(p)
        groups.setdefault((round(px[0]), round(px[1])), []).append(k)
    scale = fig.dpi / 72.0
    placed: list[tuple[float, float, float, float]] = []  # boxes in pixels
    offsets = []
    directions = [(4, 4), (4, -10), (-4, 4), (-4, -10), (0, 10), (0, -16), (10, 0), (-10, 0)]
    for key, members in sorted(groups.items()):
        text = ", ".join(texts[k] for k in members)
        w = 0.6 * fontsize * len(text) * scale
        h = 1.2 * fontsize * scale
        chosen = directions[0]
        for factor in (1, 2, 3):
            found = False
            for dx, dy in directions:
                ox, oy = dx * factor, dy * factor
                x0 = key[0] + ox * scale - (w if ox < 0 else 0)
                y0 = key[1] + oy * scale
                box = (x0, y0, x0 + w, y0 + h)
                if not any(
                    box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                    for b in placed
                ):
                    chosen, found = (ox, oy), True
                    placed.append(box)
                    break
            if found:
                break
        ox, oy = chosen
        p = points[members[0]]
        ax.annotate(
            text,
            p,
            xytext=(ox, oy),
            textcoords="offset points",
            fontsize=fontsize,
            ha="right" if ox < 0 else "left",
            color="#102030",
        )
        offsets.append((float(ox), float(oy)))
    return offsets


def _cells(
    ax: Axes, a: AgentRecord, n: int, pair: tuple[int, int], colour: str, window: float
) -> None:
    """The grid of cube cells (side d_max / sqrt n) within ``window`` of x0, in the pair's
    projection (a cube projects to a square), clipped to the reach disc."""
    side = a.d_max / math.sqrt(n)
    r = float(a.reach_radius)
    i, j = pair
    cx, cy = float(a.x0[i]), float(a.x0[j])
    reach = min(r, window)
    k = min(math.ceil(reach / side), 200)
    rects = []
    for ix in range(-k, k):
        for iy in range(-k, k):
            x, y = cx + (ix - 0.5) * side, cy + (iy - 0.5) * side
            nx_, ny_ = min(max(cx, x), x + side), min(max(cy, y), y + side)
            if (nx_ - cx) ** 2 + (ny_ - cy) ** 2 < r * r:
                rects.append(Rectangle((x, y), side, side))
    ax.add_collection(
        PatchCollection(rects, facecolor="none", edgecolor=colour, linewidths=0.3, alpha=0.9)
    )


def _panel(
    ax: Axes,
    view: CertificateRecord,
    agents: Sequence[AgentRecord],
    pair: tuple[int, int],
    spot: Sequence[AgentRecord],
    labels: bool,
) -> None:
    """One projection of the given agents' reach discs, with x0, labels and cells."""
    i, j = pair
    discs = [Circle((float(a.x0[i]), float(a.x0[j])), float(a.reach_radius)) for a in agents]
    ax.add_collection(
        PatchCollection(discs, facecolor=_FILL, edgecolor=_EDGE, linewidths=0.5, alpha=0.35)
    )
    for a in agents:
        if a.x0_radius > 0:
            ax.add_patch(
                Circle(
                    (float(a.x0[i]), float(a.x0[j])),
                    float(a.x0_radius),
                    facecolor=_POINT,
                    edgecolor="none",
                    alpha=0.3,
                    zorder=2,
                )
            )
    xy = np.array([[float(a.x0[i]), float(a.x0[j])] for a in agents])
    ax.scatter(xy[:, 0], xy[:, 1], s=6 if len(xy) > 60 else 12, color=_POINT, zorder=3)
    lo = (xy - np.array([[float(a.reach_radius)] * 2 for a in agents])).min(axis=0)
    hi = (xy + np.array([[float(a.reach_radius)] * 2 for a in agents])).max(axis=0)
    span = float(max(hi - lo))
    for a, colour in zip(spot, COLOURS, strict=False):
        if a not in agents:
            continue
        ax.add_patch(
            Circle(
                (float(a.x0[i]), float(a.x0[j])),
                float(a.reach_radius),
                fill=False,
                edgecolor=colour,
                linewidth=1.2,
            )
        )
        side = a.d_max / math.sqrt(view.n)
        if side > span / 150:  # cells visible at this scale: draw them all
            _cells(ax, a, view.n, pair, colour, float(a.reach_radius))
    pad = 0.04 * span
    mid = 0.5 * (lo + hi)
    half = 0.5 * span + pad  # a square window: equal aspect with fixed limits
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(view.state[i], fontsize=8)
    ax.set_ylabel(view.state[j], fontsize=8)
    ax.tick_params(labelsize=7)
    if labels:
        place_labels(ax, [tuple(p) for p in xy.tolist()], [a.name for a in agents])


def _zoom(ax: Axes, view: CertificateRecord, a: AgentRecord, pair: tuple[int, int]) -> None:
    """The real cells of ``a`` at their true size, in a window of INSET_CELLS cells."""
    i, j = pair
    side = a.d_max / math.sqrt(view.n)
    half = INSET_CELLS * side / 2
    cx, cy = float(a.x0[i]), float(a.x0[j])
    _cells(ax, a, view.n, pair, COLOURS[0], 2 * half)
    ax.plot([cx], [cy], "o", color=_POINT, markersize=3)
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy - half, cy + half)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    ax.xaxis.get_offset_text().set_fontsize(6)
    ax.yaxis.get_offset_text().set_fontsize(6)
    ax.set_xlabel(view.state[i], fontsize=7)
    ax.set_ylabel(view.state[j], fontsize=7)
    ax.set_title(
        f"{a.name}: its real cells around x0\n(d_max = {a.d_max:.3g}, true size)", fontsize=7
    )
    for spine in ax.spines.values():
        spine.set_edgecolor(COLOURS[0])


def _legend(ax: Axes, spot: Sequence[AgentRecord]) -> None:
    handles = [
        Line2D([], [], marker="o", linestyle="none", color=_POINT, markersize=4, label="x0"),
        *(
            Line2D([], [], color=c, linewidth=1.2, label=f"{a.name} (detailed)")
            for a, c in zip(spot, COLOURS, strict=False)
        ),
    ]
    # Above the panel, where it hides no ball and no cell.
    ax.legend(
        handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=len(handles),
        fontsize=6, frameon=False, borderaxespad=0.2,
    )  # fmt: skip


def reach_caption(view: CertificateRecord) -> str:
    """The caption of the figure :func:`draw_reach_sets` (or the 1-D rows) draws for
    ``view``: what it shows, as drawn."""
    n = view.n
    radii = [float(a.reach_radius) for a in view.agents]
    spread = max(radii) / max(min(radii), 1e-300)
    if n == 1:
        return (
            "Reach sets R([0,T]) as intervals around each x0, one row per agent; the cell "
            "boundaries of the detailed agents as ticks."
        )
    where = "in their three projections" if n == 3 else "in the plane"
    if spread > SPREAD and len(view.agents) > 1:
        scale = (
            f"radii {spread:.3g}x apart, so each agent is drawn on its own scale"
            f"{' (the first projection)' if n == 3 else ''}, at most {MULTIPLES} of them"
        )
    else:
        scale = f"radii within {spread:.2g}x of each other, all on one scale"
    return (
        f"Reach sets R([0,T]) around each x0, {where} ({scale}). The detailed agent is "
        "circled in red, with its real cells at their true size in an inset."
    )


def draw_reach_sets(view: CertificateRecord, path: Path, spot: Sequence[AgentRecord]) -> Path:
    """The reach-set figure for 2-D or 3-D states (see the module doc); saved as PNG."""
    n = view.n
    pairs = _pairs(n)
    radii = [float(a.reach_radius) for a in view.agents]
    spread = max(radii) / max(min(radii), 1e-300)
    labels = len(view.agents) <= 30
    proj = " (projections)" if n == 3 else ""
    title = f"Reach sets $R_i([0,T])$, T = {float(view.T):g}{proj}"
    if spread > SPREAD and len(view.agents) > 1:
        # Small multiples: each agent on its own scale (first projection only).
        order = list(spot) + sorted(
            (a for a in view.agents if a not in spot), key=lambda a: -float(a.reach_radius)
        )
        shown = order[:MULTIPLES]
        cols = min(4, len(shown) + 1)  # and a panel for the real cells
        rows = math.ceil((len(shown) + 1) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(1.8 * cols + 0.6, 1.8 * rows + 0.8))
        flat = np.atleast_1d(axes).ravel()
        for ax, a in zip(flat, shown, strict=False):
            _panel(ax, view, [a], pairs[0], spot, False)
            ax.set_title(f"{a.name}: radius {float(a.reach_radius):.3g}", fontsize=7)
        spare = list(flat[len(shown) :])
        if spare:  # the first spare panel shows the detailed agent's real cells
            _zoom(spare.pop(0), view, spot[0], pairs[0])
        for ax in spare:
            ax.set_axis_off()
        more = (
            f"; {len(view.agents) - len(shown)} more agents not shown"
            if len(order) > len(shown)
            else ""
        )
        fig.suptitle(
            f"{title}: radii differ up to {spread:.3g}x, each agent on its own scale{more}",
            fontsize=9,
        )
        fig.tight_layout()
    else:
        a = spot[0]
        zoom = a.d_max / math.sqrt(n) <= 2 * max(radii) / 150  # cells invisible at full scale
        if n == 2:
            widths = [3.0] + ([1.6] if zoom else [])
            fig, grid = plt.subplots(
                1, len(widths), figsize=(6.8, 4.6), squeeze=False,
                gridspec_kw={"width_ratios": widths},
            )  # fmt: skip
            panels = list(grid[0])
        else:  # three projections and the real cells, two by two: readable on a page
            fig, grid = plt.subplots(2, 2, figsize=(7.2, 7.0))
            panels = list(grid.ravel())
        for ax, pair in zip(panels, pairs, strict=False):
            _panel(ax, view, view.agents, pair, spot, labels)
        _legend(panels[0], spot)
        if zoom:
            _zoom(panels[len(pairs)], view, a, pairs[0])
        for ax in panels[len(pairs) + (1 if zoom else 0) :]:
            ax.set_axis_off()
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)
    return path
