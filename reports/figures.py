"""The report's figures, drawn with matplotlib from the certificate alone and saved as PNG.

Each function takes the :class:`~certify.certificate.record.CertificateRecord` and a target
path, and returns the path or None when the figure does not apply (no design search in
check mode, a state space of dimension above 3 for the reach-set plot).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import networkx as nx
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from certify.certificate.record import AgentRecord, CertificateRecord
from certify.format import CONDITIONS
from certify.theorem import INEQUALITIES
from reports.reach_figure import COLOURS, draw_reach_sets

__all__ = [
    "CONDITION_LABELS",
    "bound_gaps_figure",
    "graph_figure",
    "objective_figure",
    "reach_figure",
    "slack_figure",
    "spotlight_agents",
]

#: Plot labels of the per-agent conditions.
CONDITION_LABELS = {c.key: c.latex for c in INEQUALITIES}

_DPI = 150


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def spotlight_agents(view: CertificateRecord, extra: Sequence[str] = ()) -> list[AgentRecord]:
    """The agents a report details: the tightest (smallest relative slack) and ``extra``."""
    tightest = min(view.agents, key=lambda a: (a.min_relative_slack, a.index))
    out = [tightest]
    for name in extra:
        a = view.agent(name)
        if a not in out:
            out.append(a)
    return out


def _positions(view: CertificateRecord) -> dict[str, tuple[float, float]]:
    pts = {a.name: tuple(float(v) for v in a.x0) for a in view.agents}
    if view.n >= 2 and len({p[:2] for p in pts.values()}) == len(pts) and _spread(pts):
        return {k: (p[0], p[1]) for k, p in pts.items()}
    g = nx.DiGraph(view.edges)
    g.add_nodes_from(pts)
    layout = nx.circular_layout(g) if len(pts) > 30 else nx.kamada_kawai_layout(g)
    return {k: (float(v[0]), float(v[1])) for k, v in layout.items()}


def _spread(pts: dict[str, tuple[float, ...]]) -> bool:
    """Whether the x0 (first two components) spread over the plane well enough to draw the
    graph at them: not close to one line, and no two much closer than the typical spacing
    (angle-like states, say, often sit on one line and their arcs would overlap)."""
    xy = np.array([p[:2] for p in pts.values()])
    if len(xy) < 3:
        return True
    centred = xy - xy.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[0] == 0 or sv[1] < 0.15 * sv[0]:
        return False
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    nearest = d.min(axis=1)
    return bool(nearest.min() > 0.2 * float(np.median(nearest)))


def graph_figure(view: CertificateRecord, path: Path) -> Path:
    """The communication graph: an arrow j -> i for every edge (agent i reads agent j)."""
    pos = _positions(view)
    large = len(view.agents) > 60
    fig, ax = plt.subplots(figsize=(6.5, 4.6 if large else 4.2))
    segments = [(pos[j], pos[i]) for j, i in view.edges]
    if large:
        ax.add_collection(LineCollection(segments, linewidths=0.3, colors="0.55"))
        xy = np.array(list(pos.values()))
        tight = spotlight_agents(view)[0]
        ax.scatter(xy[:, 0], xy[:, 1], s=4, color="tab:blue", zorder=3)
        ax.scatter(
            *pos[tight.name], s=40, color="tab:red", zorder=4, label=f"tightest: {tight.name}"
        )
        ax.legend(loc="upper right", fontsize=8)
    else:
        g = nx.DiGraph(view.edges)
        g.add_nodes_from(pos)
        nx.draw_networkx(
            g,
            pos,
            ax=ax,
            node_size=max(420, 110 * max(len(n) for n in pos)),
            node_color="#cfe2f3",
            edgecolors="#3d6f9e",
            font_size=8,
            arrowsize=12,
            edge_color="0.4",
            connectionstyle="arc3,rad=0.12",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_axis_off()
    placed = " at x0" if _uses_states(view, pos) else ""
    ax.set_title(
        f"{view.name}: {len(view.agents)} agents{placed}, {len(view.edges)} edges "
        "(j → i: i reads j)",
        fontsize=10,
    )
    return _save(fig, path)


def _uses_states(view: CertificateRecord, pos: dict[str, tuple[float, float]]) -> bool:
    a = view.agents[0]
    return view.n >= 2 and pos[a.name] == (float(a.x0[0]), float(a.x0[1]))


def reach_figure(view: CertificateRecord, path: Path, extra: Sequence[str] = ()) -> Path | None:
    """Reach sets R_i([0,T]) with each x0, and the cells of the detailed agents.

    1-D states are drawn as intervals, one row per agent; 2-D and 3-D states by
    :func:`reports.reach_figure.draw_reach_sets` (3-D in its three projections, small
    multiples when the radii differ by more than 10x, real cells in an inset). Higher
    dimensions return None.
    """
    n = view.n
    if n > 3:
        return None
    spot = spotlight_agents(view, extra)[:4]
    if n == 1:
        return _reach_1d(view, path, spot, list(COLOURS))
    return draw_reach_sets(view, path, spot)


def _reach_1d(
    view: CertificateRecord, path: Path, spot: list[AgentRecord], colours: list[str]
) -> Path:
    agents = view.agents if len(view.agents) <= 40 else tuple(spot)
    fig, ax = plt.subplots(figsize=(6.5, 0.35 * len(agents) + 1.2))
    for row, a in enumerate(agents):
        c, r = float(a.x0[0]), float(a.reach_radius)
        ax.plot([c - r, c + r], [row, row], color="#3d6f9e", linewidth=3, alpha=0.5)
        if a.x0_radius > 0:  # the interval of initial states, when uncertain
            r0 = float(a.x0_radius)
            ax.plot([c - r0, c + r0], [row, row], color="#1f3b57", linewidth=5, alpha=0.6)
        ax.plot([c], [row], "o", color="#1f3b57", markersize=3)
        if a in spot:
            colour = colours[spot.index(a)]
            ticks = np.arange(c - r, c + r + a.d_max, a.d_max)
            ax.vlines(ticks, row - 0.25, row + 0.25, color=colour, linewidth=0.4)
    ax.set_yticks(range(len(agents)), [a.name for a in agents], fontsize=7)
    ax.set_xlabel(view.state[0])
    ax.set_title(
        "Reach sets $R_i([0,T])$ with $x_0$; cell boundaries of the detailed agents", fontsize=10
    )
    return _save(fig, path)


def _per_agent_axes(ax: Axes, view: CertificateRecord, ylabel: str, title: str) -> None:
    """Log-scale y, agents along x (named when there are at most 40), grid and title."""
    ax.set_yscale("log")
    ax.set_ylabel(ylabel)
    ax.set_xlabel("agent")
    count = len(view.agents)
    if count <= 40:
        ax.set_xticks(
            np.arange(count),
            [a.name for a in view.agents],
            rotation=90 if count > 12 else 0,
            fontsize=7,
        )
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="major", alpha=0.3)


def slack_figure(view: CertificateRecord, path: Path) -> Path:
    """Relative slack (slack / right-hand side) of every condition, per agent."""
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    idx = np.arange(len(view.agents))
    markers = {"dt_interval": "o", "d_max_B1": "s", "d_max_B2": "^"}
    small = len(view.agents) > 40
    for name in CONDITIONS:
        values = np.array(
            [
                c.relative_slack if (c := a.condition(name)).relative_slack is not None else np.nan
                for a in view.agents
            ],
            dtype=float,
        )
        bad = values <= 0
        shown = np.where(bad, np.nan, values)
        ax.plot(
            idx,
            shown,
            markers[name],
            markersize=2 if small else 5,
            label=CONDITION_LABELS[name],
            linestyle="none",
        )
        if bad.any():
            ax.plot(
                idx[bad],
                np.full(
                    int(bad.sum()),
                    np.nanmin(shown) if np.isfinite(np.nanmin(shown, initial=np.inf)) else 1e-12,
                ),
                "x",
                color="red",
                markersize=7,
                label=f"{name} fails",
            )
    if view.margin:
        ax.axhline(
            float(view.margin),
            color="0.4",
            linestyle="--",
            linewidth=1,
            label=f"safety margin m = {float(view.margin):g}",
        )
    _per_agent_axes(
        ax,
        view,
        "slack / right-hand side",
        "Slack of each strict inequality (rigorous lower bounds)",
    )
    ax.legend(fontsize=7, loc="best")
    return _save(fig, path)


def objective_figure(view: CertificateRecord, path: Path) -> Path | None:
    """The design objective against ell (dt = T / ell) from the design search."""
    if not view.by_ell:
        return None
    ells = np.array(list(view.by_ell))
    vals = np.array([np.nan if v is None else v for v in view.by_ell.values()], dtype=float)
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    ax.plot(ells, vals, "o-", markersize=3, color="tab:blue", label=f"objective ({view.objective})")
    bad = ~np.isfinite(vals)
    if bad.any():
        ax.plot(
            ells[bad],
            np.full(int(bad.sum()), np.nanmin(vals) if (~bad).any() else 0.0),
            "x",
            color="0.5",
            label="infeasible",
        )
    chosen = view.by_ell.get(view.ell)
    if chosen is not None:
        ax.plot(
            [view.ell],
            [chosen],
            "o",
            markersize=9,
            mfc="none",
            color="tab:red",
            label=rf"chosen: $\ell$ = {view.ell}, $\Delta t$ = {float(view.dt):.4g}",
        )
    ax.set_xlabel(r"$\ell$  ($\Delta t = T / \ell$)")
    ylabel = {
        "product": r"$\sum_i \log\, d_{\max}(i)$ (higher is coarser)",
        "cells": "total cells (lower is better)",
        "minmax": r"$\min_i d_{\max}(i)$ (higher is coarser)",
    }
    ax.set_ylabel(ylabel.get(view.objective, "objective"), fontsize=8)
    ax.set_title("Design objective against the time step", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def bound_gaps_figure(view: CertificateRecord, path: Path) -> Path:
    """Relative gap upper/lower - 1 of M, L_1, L_2 per agent, with the target tolerance."""
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    idx = np.arange(len(view.agents))
    small = len(view.agents) > 40
    for label, get, marker in (
        ("$M$", "M", "o"),
        ("$L_1$", "L1", "s"),
        ("$L_2$", "L2", "^"),
    ):
        gaps = np.array([getattr(a, get).gap for a in view.agents], dtype=float)
        ax.plot(
            idx,
            np.maximum(gaps, 1e-12),
            marker,
            markersize=2 if small else 5,
            linestyle="none",
            label=label,
        )
    ax.axhline(
        view.tol, color="red", linewidth=0.8, linestyle="--", label=f"target tol {view.tol:g}"
    )
    _per_agent_axes(
        ax, view, "upper / lower - 1", "Tightness of the rigorous bounds (gap to an attained value)"
    )
    ax.legend(fontsize=7, ncol=4)
    return _save(fig, path)
