"""A terminal summary of a network: agents, neighbours, f_i and horizon."""

from __future__ import annotations

from fractions import Fraction

from rich.console import Group
from rich.table import Table
from rich.text import Text

from dynamics import Agent, DomainCondition, Network, expression_text
from dynamics.network import DEFAULT_LAMBDA

__all__ = ["format_number", "network_summary"]


def format_number(value: Fraction) -> str:
    """A short human spelling of an exact number: ``0.25``, ``1/3 (0.3333)``."""
    as_float = float(value)
    if value.denominator == 1:
        return str(value.numerator)
    if Fraction(repr(as_float)) == value:
        return repr(as_float)
    return f"{value.numerator}/{value.denominator} (~{as_float:.6g})"


def network_summary(network: Network, max_agents: int = 20) -> Group:
    """Renderable summary of ``network``; at most ``max_agents`` agents are listed in full.

    Parameters
    ----------
    network
        The network to describe.
    max_agents
        Agents listed in the table; the rest are counted. Use 0 for all.
    """
    table, shown = _agents_table(network, max_agents)
    parts: list[Table | Text] = [_head(network), table]
    if len(shown) < len(network):
        parts.append(
            Text(
                f"... and {len(network) - len(shown)} more agents (use --all to list every agent)",
                style="dim",
            )
        )
    return Group(*parts)


def _head(network: Network) -> Table:
    """The network's name, size, horizon, parameters, lambda and coupling template."""
    g = network.graph
    degrees = [len(a.neighbors) for a in network.agents]
    head = Table.grid(padding=(0, 2))
    head.add_column(style="bold")
    head.add_column()
    head.add_row("network", network.name)
    head.add_row(
        "agents", f"{len(network)} (state dimension n = {network.n}: {', '.join(network.state)})"
    )
    head.add_row(
        "edges",
        f"{g.number_of_edges()} directed (j, i) = i reads j; "
        f"in-degree {min(degrees)}..{max(degrees)}",
    )
    head.add_row("horizon", f"T = {format_number(network.T)}, tau = {format_number(network.tau)}")
    if network.parameters:
        head.add_row(
            "parameters",
            ", ".join(f"{k} = {format_number(v)}" for k, v in network.parameters.items()),
        )
    if network.ranges:
        head.add_row(
            "uncertain",
            Text(
                ", ".join(
                    f"{k} in [{format_number(lo)}, {format_number(hi)}]"
                    for k, (lo, hi) in network.ranges.items()
                )
                + " (certified for every value)"
            ),
        )
    head.add_row(
        "lambda",
        f"{format_number(DEFAULT_LAMBDA)} (the default) unless an agent sets its own"
        if network.lam is None
        else f"{format_number(network.lam)} unless an agent sets its own",
    )
    if network.coupling is not None:
        c = network.coupling
        head.add_row("coupling", "f_i = s(x_i) + sum_{j in N_i} p(x_i, x_j)")
        # Text, not markup: an expression in brackets would be read as a rich style tag.
        head.add_row("  p", Text("[" + ", ".join(expression_text(e) for e in c.pair) + "]"))
        head.add_row("  s", Text("[" + ", ".join(expression_text(e) for e in c.self_term) + "]"))
        if _where(c.domain):
            head.add_row("  where", Text(_where(c.domain).strip().removeprefix("where ")))
    return head


def _agents_table(network: Network, max_agents: int) -> tuple[Table, tuple[Agent, ...]]:
    """The first ``max_agents`` agents (all for 0) and their dynamics."""
    table = Table(show_lines=False, header_style="bold")
    # The radius of the initial states gets a column only when some agent has one.
    radius = any(a.x0_radius != 0 for a in network.agents)
    columns = ("agent", "x0", *(("x0_radius",) if radius else ()), "v_max", "lambda")
    for col in (*columns, "neighbors", "f_i"):
        table.add_column(col, overflow="fold")
    shown = network.agents if max_agents <= 0 else network.agents[:max_agents]
    for agent in shown:
        lam = network.lambda_used(agent)
        f = (
            "template p, s"
            if agent.uses_template and agent.dynamics == network.coupling
            else "\n".join(expression_text(e) for e in agent.f) + _where(agent.domain)
        )
        table.add_row(
            agent.name,
            "(" + ", ".join(format_number(v) for v in agent.x0) + ")",
            *((format_number(agent.x0_radius),) if radius else ()),
            format_number(agent.v_max),
            format_number(lam),
            ", ".join(agent.neighbors) or "(none)",
            Text(f),
        )
    return table, shown


def _evident(condition: DomainCondition) -> bool:
    """Whether SymPy sees the condition hold for all real values (x**2 + 1 != 0).

    Only the display leaves such conditions out; the bounds and the checker verify them all.
    """
    e = condition.expr
    if condition.relation == ">":
        return bool(e.is_positive)
    if condition.relation == ">=":
        return bool(e.is_nonnegative)
    return bool(e.is_positive or e.is_negative)


def _where(conditions: tuple[DomainCondition, ...]) -> str:
    shown = [c.text() for c in conditions if not _evident(c)]
    return "\nwhere " + ", ".join(shown) if shown else ""
