"""The receding-horizon verbs: ``certify online`` and ``certify plan``, and what they print
about each horizon's readiness."""

from __future__ import annotations

import argparse
import re
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from certify.cli.display import terminal
from certify.cli.shared import (
    check_objective,
    console_err,
    executor_for,
    load_spec,
    output_folder,
    run_prover,
)
from certify.errors import ExitCode, UsageError
from certify.files import write_text_atomic
from dynamics.numbers import format_exact

if TYPE_CHECKING:
    from certify.readiness import Readiness

__all__ = ["cmd_online", "cmd_plan", "online_summary", "readiness_text"]


def cmd_online(args: argparse.Namespace) -> int:
    from certify.bounds.compute import BoundSettings
    from certify.online import Horizon, run_online
    from certify.readiness import readiness

    check_objective(args.objective)
    network = load_spec(args.spec, args.states)
    out = output_folder(args.output)
    console = terminal()
    settings = BoundSettings(
        tol=args.tol, max_boxes=args.max_boxes, steps=args.steps,
        deadline=getattr(args, "deadline", None),
    )  # fmt: skip

    def show(h: Horizon) -> None:
        console.print(
            f"horizon {h.index}: {h.verdict}, dt = T/{h.ell}, product states ~ "
            f"10^{h.product_log10_states:.1f}, plan stayed within {100 * h.reach_ratio:.0f}% "
            f"of the reach radii, {h.seconds:.2f} s{readiness_text(h, args.realtime)}  "
            f"({h.certificate})"
        )

    with executor_for(args) as executor:
        done = run_online(
            network,
            args.horizons,
            out,
            args.seed,
            settings,
            args.objective,
            show,
            executor,
            args.margin,
            not args.cold,
            args.pipeline,
            args.realtime,
        )
    console.print(
        f"{online_summary(network.name, len(network), [h.seconds for h in done])}; "
        f"summary in {out / 'summary.json'}"
    )
    ok = len(done) == args.horizons and all(h.verdict == "certified" for h in done)
    late = _print_readiness(console, readiness(done, args.realtime), args.allow_late)
    return ExitCode.OK if ok and not late else ExitCode.NOT_CERTIFIED


def cmd_plan(args: argparse.Namespace) -> int:
    import json

    from certify.bounds.compute import BoundSettings
    from certify.planning import HorizonRecord, PlanResult, load_task, plan
    from certify.readiness import readiness
    from reports.plan_report import write_plan_report

    check_objective(args.objective)
    network = load_spec(args.spec, args.states)
    task = load_task(args.task, network)
    out = output_folder(args.output)
    certificate = _read_plan_certificate(args.certificate) if args.certificate else None
    _plan_folder(out, args.force)
    console = terminal()
    settings = BoundSettings(
        tol=args.tol, max_boxes=args.max_boxes, steps=args.steps,
        deadline=getattr(args, "deadline", None),
    )  # fmt: skip
    console.print(
        f"[bold]certify plan[/bold] {network.name} ({len(network)} agents, "
        f"{len(task.goals)} with a goal, {len(task.obstacles)} obstacles, separation "
        f"{format_exact(task.separation)}), at most {task.horizons} horizons"
    )
    from rich.progress import Progress

    with (
        Progress(console=console_err(), transient=True, disable=not sys.stderr.isatty()) as bar,
        executor_for(args) as executor,
    ):
        job = bar.add_task("horizon 1: certifying", total=task.horizons)

        def show(h: HorizonRecord, r: PlanResult) -> None:
            s = h.seconds
            console.print(
                f"horizon {h.index}: t = {h.start:g}, T/{h.ell}, {len(h.steps)} steps, "
                f"10^{h.log10_states:.1f} states, {len(h.arrived)}/{len(task.goals)} arrived | "
                f"certify {s['certify']:.1f} s, check {s['check']:.1f} s, "
                f"plan {s['plan']:.1f} s, execute {s['execute']:.1f} s"
                f"{readiness_text(h, args.realtime)}"
            )
            bar.update(job, completed=h.index, description=f"horizon {h.index + 1}: certifying")

        result = plan(
            network, task, out, settings, args.objective, executor, args.margin, args.seed,
            certificate, show, lambda run: run_prover(run, executor), args.pipeline,
            args.realtime, not args.cold,
        )  # fmt: skip
    write_text_atomic(out / "plan.json", json.dumps(result.to_json(), indent=1) + "\n")
    written = write_plan_report(result, out, animate=args.animate)
    if result.violations:
        for v in result.violations:
            console.print(f"[red]violation[/red]: {v.text()}")
    for line in result.warnings:
        console.print(f"[yellow]warning[/yellow]: {line}")
    for line in result.stuck:
        console.print(f"stuck: {line}")
    if result.stopped:
        console.print(f"[red]stopped[/red]: {result.stopped}")
    late = _print_readiness(console, readiness(result.horizons, args.realtime), args.allow_late)
    shown = ", ".join(str(p) for p in [out / "plan.json", *written] if p.suffix)
    console.print(
        f"[bold]{result.verdict}[/bold]: {len(result.horizons)} horizon(s), "
        f"{result.seconds:.1f} s; wrote {shown}"
    )
    return ExitCode.OK if result.ok and not late else ExitCode.NOT_CERTIFIED


#: What a plan writes into its folder (and a later plan clears first).
_PLAN_FILES = ("plan.json", "plan.md", "plan.pdf", "plan.gif")


_HORIZON_FOLDER = re.compile(r"horizon-\d{3,}")


def _plan_folder(out: Path, force: bool) -> None:
    """Clear an earlier plan's files from ``out``, so none of its outcome stays beside the
    new one; a folder that holds other files is refused unless ``force``."""
    if not out.exists():
        return
    ours, others = [], []
    for item in out.iterdir():
        if item.name in _PLAN_FILES or (item.is_dir() and _HORIZON_FOLDER.fullmatch(item.name)):
            ours.append(item)
        elif item.name == "figures" and item.is_dir():
            ours.extend(p for p in item.iterdir() if p.name == "plan.png")
        else:
            others.append(item.name)
    if others and not force:
        shown = ", ".join(sorted(others)[:3]) + (", ..." if len(others) > 3 else "")
        raise UsageError(
            f"-o {out}: the folder holds files that are not an earlier plan's ({shown}); "
            "choose another folder, or pass --force to write beside them."
        )
    for item in ours:
        if item.is_dir():
            shutil.rmtree(item)
        else:
            item.unlink()


def _read_plan_certificate(path: str) -> dict[str, Any]:
    """``plan --certificate``: a well-formed certificate (checked in full when used)."""
    from certify.check import CertificateError, load_certificate, validate_structure

    try:
        cert = load_certificate(path)
        validate_structure(cert, f"--certificate {path}")
    except CertificateError as exc:
        raise UsageError(str(exc)) from None
    return cert


def _print_readiness(console: Any, ready: Readiness, allow_late: bool) -> bool:
    """Print whether every certificate was ready before its horizon; whether the run fails
    for it (a late certificate under wall-clock horizons, unless ``allow_late``)."""
    line = ready.line()
    if line:
        console.print(line)
    if not ready.failed:
        return False
    count = len(ready.late)
    what = "certificate was" if count == 1 else "certificates were"
    if allow_late:
        whose = "its" if count == 1 else "their"
        console.print(f"late: {count} {what} ready only after {whose} horizon began (--allow-late)")
        return False
    console.print(
        f"[red]late[/red]: {count} of {ready.later} {what} ready only after the horizon began; "
        "the agents would have moved without one. Pass --pipeline to certify each horizon while "
        "the one before runs, or --allow-late to accept late certificates."
    )
    return True


def online_summary(name: str, agents: int, times: Sequence[float]) -> str:
    """``3 horizon(s) of ring (10 agents): 9.1 s in total, first 4.0 s, later 2.6 s on
    average`` (no first/later split for a single horizon)."""
    split = (
        f", first {times[0]:.2f} s, later {sum(times[1:]) / (len(times) - 1):.2f} s on average"
        if len(times) > 1
        else ""
    )
    return (
        f"{len(times)} horizon(s) of {name} ({agents} agents): {sum(times):.2f} s in total{split}"
    )


def readiness_text(h: Any, realtime: bool) -> str:
    """', ready 1.2 s early (pipelined)' for a horizon's certificate; '' for the first.

    Without ``realtime`` a horizon lasts only as long as its simulation, so how early a
    certificate was says nothing about keeping up with the network: only the pipelining is
    shown (``summary.json`` keeps the seconds).
    """
    if h.ready_early is None:
        return ""
    how = " (pipelined)" if h.pipelined else ""
    if not realtime:
        return ", certified while the horizon before ran (pipelined)" if h.pipelined else ""
    if h.ready_early >= 0:
        return f", ready {h.ready_early:.2f} s early{how}"
    return f", ready {-h.ready_early:.2f} s late{how}"
