"""Terminal display of the commands: rich tables, progress bars, the run and check summaries."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from certify.bounds.compute import BoundsResult
    from certify.certificate.record import AgentRecord, CertificateRecord
    from certify.check import CheckReport

__all__ = [
    "bounds_notes",
    "gap_text",
    "margin_line",
    "print_check",
    "print_run",
    "progress_bar",
    "terminal",
]


def terminal() -> Console:
    # Piped output (logs, CI) gets a fixed width wide enough for the tables.
    return Console(highlight=False, soft_wrap=False, width=None if sys.stdout.isatty() else 120)


@contextlib.contextmanager
def progress_bar() -> Iterator[Callable[[str, int, int], None]]:
    """A progress bar on stderr (only on a terminal); yields the callback the stages call."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    # The elapsed time moves while one long search runs (a batch reports only when it
    # ends); the remaining time is estimated from the batches done.
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("agents"),
        TimeElapsedColumn(),
        TextColumn("elapsed, about"),
        TimeRemainingColumn(),
        TextColumn("left"),
        console=Console(stderr=True),
        transient=True,
        disable=not sys.stderr.isatty(),
    ) as bar:
        task = bar.add_task("reach sets", total=None)

        def progress(label: str, done: int, total: int) -> None:
            if label.startswith("reach sets"):
                # On a terminal every attempt of the reach sets' step choice after the first
                # keeps its own line, so a long choice says what it is doing; the run's
                # summary states the choice either way.
                if not label.endswith(" 1 step(s)") and sys.stderr.isatty():
                    bar.console.print(label)
                bar.update(task, description=label, completed=0, total=None)
                return
            bar.update(task, description=f"bound {label}", completed=done, total=total)
            if done == 0:
                bar.reset(task, total=total, description=f"bound {label}")  # a new stage's clock

        yield progress


def print_run(
    console: Console, run: object, path: Path | None, checked: CheckReport | None = None
) -> None:
    from certify.certificate.record import read_certificate
    from certify.pipeline import Certification

    assert isinstance(run, Certification)  # noqa: S101 - internal
    record = read_certificate(run.certificate)
    net = run.network
    verdict = record.verdict
    if checked is not None and not checked.ok:
        verdict = "did not check"
    style = "bold green" if verdict == "certified" else "bold red"
    console.print(
        f"[{style}]{verdict.upper()}[/{style}]  {net.name}: {len(net)} agents, "
        f"T = {float(net.T):g}, tau = {float(net.tau):g}"
    )
    console.print(
        f"dt = T/{run.point.ell} = {float(run.point.dt):.6g}   objective: "
        f"{record.objective}   product states ~ 10^{record.product_log10_states:.1f}"
    )
    table, rows = _agent_table(record)
    console.print(table)
    if record.margin:
        console.print(margin_line(record))
    if len(record.agents) > len(rows):
        n_more = len(record.agents) - len(rows)
        console.print(f"... {n_more} more agents in {path or 'the report'}")
    if record.by_ell:
        console.print(ell_line(record.by_ell, record.ell, record.solves))
    _comparisons(console, record)
    for line in bounds_notes(run.bounds):
        console.print(line, markup=False)
    from reports.limits import limits_line

    limit = limits_line(record)
    if limit:
        console.print(limit, markup=False)
    for f in record.failed:
        console.print(f"[red]failed[/red] {f.agent} {f.condition} (slack {f.slack})")
    if path is not None:
        console.print(f"wrote {path}")
    if checked is not None:
        print_check(console, checked, str(path or "the certificate"))
    times = dict(run.seconds)
    if checked is not None:
        times["check"] = checked.seconds
    if times:
        shown = ", ".join(f"{k} {v:.1f} s" for k, v in times.items())
        console.print(f"times: {shown} (total {sum(times.values()):.1f} s)")


def _agent_table(record: CertificateRecord) -> tuple[Table, tuple[AgentRecord, ...]]:
    """The first 20 agents' bounds, design and smallest slack."""
    table = Table(header_style="bold")
    for col in ("agent", "M", "L_1", "L_2", "lambda", "d_max", "r", "min slack"):
        table.add_column(col, justify="right" if col != "agent" else "left", no_wrap=True)
    rows = record.agents[:20]
    for a in rows:
        slacks = [c.slack for c in a.conditions if c.slack is not None]
        table.add_row(
            a.name,
            f"{a.M.upper:.4g}",
            f"{a.L1.upper:.4g}",
            f"{a.L2.upper:.4g}",
            f"{float(a.lam):.3g}",
            f"{a.d_max:.5g}",
            f"{float(a.r):.4g}",
            f"{min(slacks):.3g}" if slacks else "-",
        )
    return table, rows


def _comparisons(console: Console, record: CertificateRecord) -> None:
    """The paper's default, the parameter box and the nominal design, when stated."""
    if record.default_d_max is not None and record.default_log10_states is not None:
        ratio = record.default_log10_ratio or 0.0
        compare = (
            f"10^{ratio:.1f} times more than this design"
            if ratio >= 0
            else f"10^{-ratio:.1f} times fewer than this design (which meets --rho)"
        )
        console.print(
            f"paper's default (mu = 1, common d_max = {record.default_d_max:.5g}): product "
            f"states ~ 10^{record.default_log10_states:.1f}, {compare}"
        )
    if record.robust:
        ranges = ", ".join(
            f"{k} in [{float(lo):g}, {float(hi):g}]"
            for k, (lo, hi) in record.parameter_ranges.items()
        )
        console.print(f"certified for every parameter value with {ranges}")
    if record.nominal_log10_states is not None and record.nominal_log10_ratio is not None:
        at = ", ".join(f"{k} = {float(v):g}" for k, v in record.nominal_parameters.items())
        console.print(
            f"nominal design ({at}; same initial sets and margin): product states ~ "
            f"10^{record.nominal_log10_states:.1f}; "
            f"this robust design has 10^{record.nominal_log10_ratio:.1f} times more states"
        )


def bounds_notes(bounds: BoundsResult, limit: int = 8) -> list[str]:
    """What the bounds' searches settled on: the reach sets' steps and why, the gaps against
    tol, and every bound whose search stopped before reaching tol (agent, bound, why)."""
    settings = bounds.settings
    lines = [f"reach sets: {bounds.reach.choice or f'{bounds.reach.steps} step(s)'}"]
    short: list[str] = []
    worst: dict[str, float] = {}
    for a in bounds.agents:
        for label, b in (("M", a.M), ("L_1", a.L1), ("L_2", a.L2)):
            worst[label] = max(worst.get(label, 0.0), b.gap)
            if b.stopped == "budget":
                short.append(
                    f"{a.name} {label}: budget of {settings.max_boxes:,} boxes reached at gap "
                    f"{gap_text(b.gap)}"
                )
            elif b.stopped == "deadline":
                short.append(
                    f"{a.name} {label}: the --deadline of {settings.deadline:g} s stopped the "
                    f"search at gap {gap_text(b.gap)}"
                )
            elif b.stopped == "widened":
                short.append(
                    f"{a.name} {label}: gap {gap_text(b.gap)}, widened by proving it over "
                    "slightly larger sets or by the checker's confirmation"
                )
    summary = ", ".join(f"{k} {gap_text(v)}" for k, v in worst.items())
    within = "every gap within" if not short else f"{len(short)} bound(s) above"
    lines.append(f"largest gaps: {summary} ({within} tol {gap_text(settings.tol)})")
    rows = sum(a.L1.form == "block_rows" for a in bounds.agents)
    sums = sum(a.L2.form == "term_sums" for a in bounds.agents)
    if rows or sums:
        lines.append(
            f"by parts, one neighbour at a time (tighter than the whole neighbourhood): L_1 of "
            f"{rows} agent(s) by block rows, L_2 of {sums} by term sums"
        )
    lines += short[:limit]
    if len(short) > limit:
        lines.append(f"... {len(short) - limit} more bounds stopped above tol")
    if bounds.deadline_hit:
        lines.append(
            f"the searches ran into the --deadline of {settings.deadline:g} s: the bounds "
            "stated are rigorous but looser"
        )
    if short:
        lines.append(
            "  (a larger --max-boxes, or a later --deadline, lets those searches reach tol)"
        )
    return lines


def ell_line(by_ell: Mapping[int, float | None], chosen: int, solves: int, width: int = 8) -> str:
    """``objective by ell: ..., 16 (chosen): -22.41, ...``: the ell tried around the chosen
    one (at most ``width`` of them), with how many were tried in all."""
    tried = sorted(by_ell.items())
    keys = [k for k, _ in tried]
    at = keys.index(chosen) if chosen in keys else 0
    start = max(0, min(at - width // 2, len(tried) - width))
    window = tried[start : start + width]
    shown = ", ".join(
        f"{k}{' (chosen)' if k == chosen else ''}: "
        f"{'infeasible' if v is None else format(v, '.4g')}"
        for k, v in window
    )
    before = "..., " if start > 0 else ""
    after = ", ..." if start + width < len(tried) else ""
    total = f" ({len(tried)} ell tried, {solves} convex solves)" if len(tried) > width else ""
    return f"objective by ell: {before}{shown}{after}{total}"


def margin_line(record: CertificateRecord) -> str:
    """One terminal line: the required safety margin and the smallest relative slack kept
    (the report says the same at more length: reports.sections.summary.margin_text)."""
    from reports.rounding import down

    dt, dm = record.smallest_margins()
    # Lower bounds, printed rounded down.
    shown = [f"dt {down(dt, 6)}"] if dt is not None else []
    shown += [f"d_max {down(dm, 6)}"] if dm is not None else []
    achieved = f" (smallest: {', '.join(shown)})" if shown else ""
    return (
        f"safety margin m = {float(record.margin):g}: every condition holds with relative slack "
        f"at least m{achieved}"
    )


def print_check(console: Console, report: CheckReport, name: str) -> None:
    for failure in report.failures:
        console.print(str(failure), markup=False)
    if report.ok:
        against = f", the same network as {report.spec_file}" if report.spec_file else ""
        console.print(
            f"[bold green]VALID[/bold green]: {name} re-verified independently in "
            f"{report.seconds:.1f} s: network {report.network!r}, {report.agents} agents, "
            f"spec sha256 {report.spec_sha256}{against} ({report.boxes} boxes"
            + (
                f"; {report.shared_covers} covers proven by congruent neighbourhoods' replays)"
                if report.shared_covers
                else ")"
            ),
            markup=True,
            highlight=False,
        )
    else:
        console.print(
            f"[bold red]INVALID[/bold red]: {name}: {len(report.failures)} failed check(s); "
            "the certificate did not check, so nothing is certified"
        )


def gap_text(gap: float) -> str:
    return "inf" if gap == float("inf") else f"{100 * gap:.1f}%"
