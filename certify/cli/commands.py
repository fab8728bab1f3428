"""The ``certify`` command line: one handler per verb, and :func:`main`.

Exit codes, for every command: 0 success, 1 the network is not certifiable or a check
failed, 2 bad input or usage. Errors are one line on stderr starting with ``error:``;
``--debug`` shows the traceback as well.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from rich.table import Table

import dynamics
from certify.cli.display import (
    bounds_notes,
    gap_text,
    print_check,
    print_run,
    progress_bar,
    terminal,
)
from certify.cli.horizons import cmd_online, cmd_plan
from certify.cli.parser import DEMO_EXAMPLE, build_parser
from certify.cli.shared import (
    check_objective,
    executor_for,
    load_spec,
    output_folder,
    prover_on,
    run_prover,
)
from certify.cluster import Executor
from certify.errors import ClusterLostError, ExitCode, NotCertifiableError, PlanError, UsageError
from certify.files import write_text_atomic
from dynamics import ModelError, Network, SpecError, example_names, load_network
from dynamics.numbers import format_exact
from reports import network_summary

if TYPE_CHECKING:  # the producer is imported only by the commands that run it
    from certify.bounds.compute import BoundSettings

__all__ = ["HANDLERS", "main", "main_exit"]


def _recorded_command(argv: Sequence[str]) -> str:
    """The command line as the certificate records it: without --workers and --scheduler.

    Where the work ran does not change what was certified, and a certificate is the same
    (apart from ``created``) whichever cluster computed it.
    """
    kept: list[str] = []
    skip = False
    for word in argv:
        if skip:
            skip = False
            continue
        if word in ("--workers", "--scheduler"):
            skip = True
            continue
        if word.startswith(("--workers=", "--scheduler=")):
            continue
        kept.append(word)
    return "certify " + " ".join(kept) if kept else ""


def _cmd_show(args: argparse.Namespace) -> int:
    network = load_spec(args.spec)
    terminal().print(network_summary(network, max_agents=0 if args.all else 20))
    return ExitCode.OK


def _cmd_examples(args: argparse.Namespace) -> int:
    from certify.planning import task_names
    from certify.planning.task import task_text

    if args.write:
        name, file = args.write
        return _write_example(name, file)
    if args.write_task:
        name, file = args.write_task
        return _write_example(name, file, task=True)

    table = Table(header_style="bold")
    for col in ("spec", "agents", "n", "edges", "description"):
        table.add_column(col)
    for name in example_names():
        net = load_network(dynamics.EXAMPLE_PREFIX + name)
        text = dynamics.example_text(name)
        table.add_row(f"example:{name}", str(len(net)), str(net.n), str(len(net.edges)),
                      _first_sentence(text))  # fmt: skip
    console = terminal()
    console.print(table)
    tasks = Table(header_style="bold")
    for col in ("task (certify plan SPEC TASK)", "for the spec", "description"):
        tasks.add_column(col)
    for name in task_names():
        tasks.add_row(f"example:{name}", f"example:{name}", _first_sentence(task_text(name)))
    console.print(tasks)
    return ExitCode.OK


def _write_example(name: str, file: str, task: bool = False) -> int:
    """``certify examples --write NAME FILE`` (the example's spec, comments and all), or
    ``--write-task NAME FILE`` (its task)."""
    from certify.planning import task_names
    from certify.planning.task import task_text

    flag = "--write-task" if task else "--write"
    name = name.removeprefix(dynamics.EXAMPLE_PREFIX)
    names = task_names() if task else example_names()
    if name not in names:
        what = "task" if task else "example"
        raise UsageError(
            f"{flag} {name}: there is no {what} {name!r}; available: {', '.join(names)}."
        )
    path = Path(file)
    if path.exists():
        raise UsageError(f"{flag} {name} {file}: {file} exists; it is left as it is.")
    if path.parent and not path.parent.exists():
        raise UsageError(f"{flag} {name} {file}: the folder {path.parent} does not exist.")
    write_text_atomic(path, task_text(name) if task else dynamics.example_text(name))
    then = (
        f"'certify plan example:{name} {file}' plans it"
        if task
        else (f"'certify run {file}' certifies it")
    )
    terminal().print(f"wrote {file} (example:{name}); edit it, then {then}")
    return ExitCode.OK


def _first_sentence(text: str) -> str:
    """The first sentence of a file's leading comment."""
    comment = " ".join(ln[1:].strip() for ln in text.splitlines()[:6] if ln.startswith("#"))
    return comment.split(". ")[0].rstrip(".") + "." if comment else ""


def _cmd_demo(args: argparse.Namespace) -> int:
    from certify.bounds.compute import BoundSettings

    console = terminal()
    spec = dynamics.EXAMPLE_PREFIX + DEMO_EXAMPLE
    console.print(f"[bold]certify demo[/bold]: the built-in network {spec}\n")
    network = load_spec(spec)
    console.print(network_summary(network))
    console.print("\n[bold]1. bounds, design and certificate[/bold] (certify run)")
    args.objective, args.rho, args.design = "product", None, None
    args.no_check = True  # step 2 is the check
    out = Path(args.output)
    code = _certify_and_report(network, BoundSettings(), args, out, f"certify run {spec}")
    console.print("\n[bold]2. independent check[/bold] (certify check)")
    args.certificate = str(out / "certificate.json")
    checked = _cmd_check(args)
    console.print("\n[bold]3. closed-loop validation[/bold] (certify simulate)")
    args.transitions, args.seed = 1000, 0
    simulated = _cmd_simulate(args)
    console.print(
        f"\nRead {out / 'report.pdf'} (or report.md). Next: 'certify examples' lists the other "
        "networks; 'certify run SPEC -o DIR' certifies your own."
    )
    return next((c for c in (code, checked, simulated) if c != ExitCode.OK), ExitCode.OK)


def _cmd_bounds(args: argparse.Namespace) -> int:
    import json

    from certify.bounds.compute import BoundSettings, bounds_to_json, compute_bounds

    network = load_spec(args.spec)
    if args.json is not None:
        target = Path(args.json)
        if target.parent and not target.parent.exists():
            raise UsageError(f"--json {target}: the folder {target.parent} does not exist.")
    settings = BoundSettings(
        tol=args.tol, max_boxes=args.max_boxes, steps=args.steps,
        deadline=getattr(args, "deadline", None),
    )  # fmt: skip
    console = terminal()
    with executor_for(args) as executor, progress_bar() as progress:
        result = compute_bounds(network, settings, progress, executor)
    table = Table(header_style="bold", title=f"{network.name}: bounds at tol {args.tol:g}")
    table.add_column("agent", no_wrap=True)
    table.add_column("reach radius", justify="right", no_wrap=True)
    for q in ("M", "L_1", "L_2"):
        table.add_column(f"{q}  lower .. upper (gap)", justify="right", no_wrap=True)
    rows = result.agents if args.all or len(result.agents) <= 40 else result.agents[:40]
    for a in rows:
        cells = [a.name, f"{float(a.reach.radius):.4g}"]
        for b in (a.M, a.L1, a.L2):
            cells.append(f"{b.lower:.4g} .. {b.upper:.4g} ({gap_text(b.gap)})")
        table.add_row(*cells)
    console.print(table)
    if len(rows) < len(result.agents):
        console.print(f"... {len(result.agents) - len(rows)} more agents (--all lists them)")
    for line in bounds_notes(result):
        console.print(line, markup=False)
    console.print(f"{int(result.stats['boxes'])} boxes; {result.seconds:.2f} s")
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(bounds_to_json(result), indent=1) + "\n")
        console.print(f"wrote {args.json}")
    return ExitCode.OK


def _cmd_run(args: argparse.Namespace) -> int:
    from certify.bounds.compute import BoundSettings

    args.formats = _formats(args.format, ("json", "md", "pdf"))
    check_objective(args.objective)
    network = load_spec(args.spec)
    out = output_folder(args.output)
    settings = BoundSettings(
        tol=args.tol, max_boxes=args.max_boxes, steps=args.steps,
        deadline=getattr(args, "deadline", None),
    )  # fmt: skip
    command = _recorded_command(getattr(args, "argv", sys.argv[1:]))
    return _certify_and_report(network, settings, args, out, command)


def _formats(text: str, allowed: tuple[str, ...]) -> list[str]:
    formats = [f.strip().lower() for f in text.split(",") if f.strip()]
    if not formats:
        raise UsageError(f"--format: give at least one of {', '.join(allowed)}.")
    for f in formats:
        if f not in allowed:
            raise UsageError(f"--format: unknown format {f!r}; available: {', '.join(allowed)}.")
    return formats


def _write_reports(
    cert: dict[str, Any], out: Path, formats: list[str], agents: list[str], source: str
) -> list[Path]:
    wanted = [f for f in formats if f in ("md", "pdf")]
    if not wanted:
        return []  # nothing to render: the report's libraries are not even loaded
    from reports import CertificateFieldError, ReportError, write_reports

    try:
        return write_reports(cert, out, wanted, agents, source)
    except (CertificateFieldError, ReportError) as exc:
        raise UsageError(str(exc)) from None


def _cmd_report(args: argparse.Namespace) -> int:

    formats = _formats(args.format, ("md", "pdf"))
    path = Path(args.certificate)
    cert = _read_json(path)
    out = output_folder(args.output)
    written = _write_reports(cert, out, formats, args.agent or [], str(path))
    console = terminal()
    for item in written:
        console.print(f"wrote {item}")
    return ExitCode.OK


def _certify_and_report(
    network: Network, settings: BoundSettings, args: argparse.Namespace, out: object, command: str
) -> int:
    with executor_for(args) as executor:
        return _certify_on(network, settings, args, out, command, executor)


def _certify_on(
    network: Network,
    settings: BoundSettings,
    args: argparse.Namespace,
    out: object,
    command: str,
    executor: Executor,
) -> int:
    import json

    from certify.format import certificate_json
    from certify.pipeline import certify_network

    console = terminal()
    with progress_bar() as progress:
        run = certify_network(
            network,
            settings,
            args.objective,
            args.rho,
            args.design,
            command,
            progress,
            executor,
            getattr(args, "margin", 0),
        )
    target = Path(str(out))
    target.mkdir(parents=True, exist_ok=True)
    formats: list[str] = getattr(args, "formats", ["json", "md", "pdf"])
    path = target / "certificate.json"
    clock = time.perf_counter()
    text = certificate_json(run.certificate)
    if "json" in formats:
        write_text_atomic(path, text)
    run.seconds["certificate"] = run.seconds.get("certificate", 0.0) + time.perf_counter() - clock
    checked = None
    if run.check.ok and not getattr(args, "no_check", False):
        from certify.check import CertificateError, check_certificate

        # The written text, read back: the check sees exactly what was filed.
        try:
            checked = check_certificate(json.loads(text), run_prover(run, executor), network)
        except CertificateError as exc:  # a defect of this tool, never of the user's input
            raise NotCertifiableError(
                f"the certificate this run wrote is not well-formed, so nothing is certified: {exc}"
            ) from None
    print_run(console, run, path if "json" in formats else None, checked)
    written = _write_reports(run.certificate, target, formats, [], str(path))
    for item in written:
        if item.name in ("report.md", "report.pdf"):
            console.print(f"wrote {item}")
    if checked is not None and not checked.ok:
        return ExitCode.NOT_CERTIFIED
    return ExitCode.OK if run.check.ok else ExitCode.NOT_CERTIFIED


def _cmd_check(args: argparse.Namespace) -> int:
    from certify.check import CertificateError, check_certificate, load_certificate

    spec_file = getattr(args, "spec", None)
    own = load_spec(spec_file) if spec_file else None
    try:
        cert = load_certificate(args.certificate)
        with executor_for(args) as executor:
            report = check_certificate(
                cert, prover_on(executor), own, spec_file or "", str(args.certificate)
            )
    except CertificateError as exc:
        raise UsageError(str(exc)) from None
    print_check(terminal(), report, str(args.certificate))
    return ExitCode.OK if report.ok else ExitCode.NOT_CERTIFIED


def _read_json(path: Path, what: str = "certificate") -> Any:
    import json

    try:
        return json.loads(path.read_text("utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read the {what} ({exc}).") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"{path}: malformed JSON at line {exc.lineno}: {exc.msg}.") from None


def _parameters(args: argparse.Namespace) -> dict[str, Fraction] | None:
    """The values of ``--parameters`` (all occurrences), or None when not given."""
    given = getattr(args, "parameters", None)
    if not given:
        return None
    values: dict[str, Fraction] = {}
    for part in given:
        values.update(part)
    return values


def _abstraction(path: Path, args: argparse.Namespace | None = None) -> Any:
    """The certificate's abstraction, realised at ``--parameters``, driving ``--plant``."""
    from certify.abstraction.transition_system import Abstraction, AbstractionError, midpoints

    cert = _read_json(path)
    values = _parameters(args) if args is not None else None
    plant_spec = getattr(args, "plant", None)
    try:
        ab = Abstraction.from_certificate(cert, None if plant_spec else values)
        if plant_spec:
            plant = load_spec(plant_spec)
            ab = ab.with_plant(plant)
            if values is not None or plant.ranges:
                ab = ab.realised(values if values is not None else midpoints(plant))
    except (AbstractionError, SpecError) as exc:
        raise UsageError(f"{path}: {exc}") from None
    except ModelError as exc:
        raise UsageError(f"--parameters: {exc.field}: {exc.message}") from None
    return ab


def _note_parameters(console: Any, ab: Any, values: dict[str, Fraction] | None) -> None:
    """Say which plant is simulated when it is not the certified one."""
    family = ab.certified_network
    if values is not None:
        outside = [
            k
            for k, v in values.items()
            if k in family.ranges and not family.ranges[k][0] <= v <= family.ranges[k][1]
        ]
        if outside:
            console.print(
                f"[yellow]note[/yellow]: {', '.join(outside)} outside the certified range: this "
                "plant is not covered by the certificate, violations are possible."
            )


def _cmd_simulate(args: argparse.Namespace) -> int:
    from certify.abstraction.simulate import simulate

    path = Path(args.certificate)
    ab = _abstraction(path, args)
    console = terminal()
    values = _parameters(args)
    _note_parameters(console, ab, values)
    plant = getattr(args, "plant", None)
    if plant:
        console.print(
            f"[yellow]note[/yellow]: simulating the plant {plant} under this certificate's "
            "discretization; the certificate says nothing about a plant it was not made for."
        )
    verdict = ab.verdict
    if verdict != "certified":
        console.print(
            f"[yellow]note[/yellow]: the certificate's verdict is {verdict!r}; simulating its "
            "numbers anyway."
        )
    with executor_for(args) as executor:
        result = simulate(ab, args.transitions, args.seed, executor=executor, parameters=values)
    net = ab.network
    console.print(
        f"simulated {result.transitions} closed-loop transitions of {net.name} "
        f"({len(net)} agents, dt = {float(ab.dt):.6g}; {result.adversarial} adversarial: "
        f"corner starts, targets at the edge of the reach ball), seed {result.seed}, "
        f"{result.seconds:.1f} s"
    )
    t, who = result.worst_at
    console.print(
        f"worst |v_i| / v_max(i) = {result.worst_ratio:.6f} (agent {who}, transition {t}); "
        f"largest |x_i(dt) - target| = {result.max_target_error:.2e} "
        f"(integration error estimate {result.integration_error:.1e}); "
        f"smallest distance to the reach-ball boundary {result.min_reach_margin:.4g}"
    )
    if ab.certified_network.ranges:
        shown = "; ".join(
            ", ".join(f"{k} = {v:.6g}" for k, v in p.items()) for p in result.points[:8]
        )
        more = f" and {len(result.points) - 8} more" if len(result.points) > 8 else ""
        console.print(
            f"plant parameters ({len(result.points)} point(s), the controller uses the same): "
            f"{shown}{more}"
        )
    if result.ok:
        console.print("[bold green]NO VIOLATION[/bold green]: every agent reached its target "
                      "cell with |v_i| < v_max(i), inside its reach set.")  # fmt: skip
        return ExitCode.OK
    kinds: dict[str, int] = {}
    for v in result.violations:
        kinds[v.kind] = kinds.get(v.kind, 0) + 1
    summary = ", ".join(f"{k}: {c}" for k, c in kinds.items())
    console.print(f"[bold red]{len(result.violations)} VIOLATION(S)[/bold red] ({summary})")
    for v in result.violations[:10]:
        at = f" at {v.parameters}" if v.parameters else ""
        console.print(
            f"  transition {v.transition}, agent {v.agent}{at}: {v.kind} "
            f"({v.detail}: {v.value:.6g})"
        )
    extra = "".join(
        f" --{flag} {value}"
        for flag, value in (
            ("plant", getattr(args, "plant", None)),
            (
                "parameters",
                ",".join(f"{k}={format_exact(v)}" for k, v in (values or {}).items()) or None,
            ),
        )
        if value
    )
    console.print(
        f"reproduce: certify simulate {path} --transitions {result.transitions} "
        f"--seed {result.seed}{extra}"
    )
    return ExitCode.NOT_CERTIFIED


def _cmd_abstraction(args: argparse.Namespace) -> int:
    import json

    ab = _abstraction(Path(args.certificate), args)
    out = Path(args.output)
    if out.parent and not out.parent.exists():
        raise UsageError(f"-o {out}: the folder {out.parent} does not exist.")
    with executor_for(args) as executor:
        data = ab.to_json(explicit=args.explicit, limit=args.limit, executor=executor)
    write_text_atomic(out, json.dumps(data, indent=None if args.explicit else 1) + "\n")
    console = terminal()
    agents = data["agents"]
    for a in agents[:20]:
        if "cells" in a:
            ts = a.get("transitions")
            detail = (
                f"{len(ts)} configurations enumerated"
                if ts is not None
                else f"TS_i not enumerated (more than --limit {args.limit} configurations)"
            )
            console.print(f"{a['name']}: {len(a['cells'])} cells, {detail}")
        else:
            console.print(
                f"{a['name']}: about {a['cell_count_estimate']:,.0f} grid cubes (those cut by "
                "the two spheres split into more cells)"
            )
    if len(agents) > 20:
        console.print(f"... {len(agents) - 20} more agents")
    console.print(f"wrote {out}")
    return ExitCode.OK


def _fail(message: str, code: int, debug: bool) -> int:
    if debug:
        traceback.print_exc()
    line = " ".join(message.split())
    print(f"error: {line}", file=sys.stderr)
    return code


#: The handler of each verb (the parser is built in :mod:`certify.cli.parser`).
HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "show": _cmd_show,
    "examples": _cmd_examples,
    "bounds": _cmd_bounds,
    "run": _cmd_run,
    "check": _cmd_check,
    "report": _cmd_report,
    "simulate": _cmd_simulate,
    "online": cmd_online,
    "plan": cmd_plan,
    "abstraction": _cmd_abstraction,
    "demo": _cmd_demo,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``certify`` command with ``argv`` and return its exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args_list
    parser = build_parser(HANDLERS)
    try:
        args = parser.parse_args(args_list)
        args.argv = args_list  # recorded as the certificate's command
        run: Callable[[argparse.Namespace], int] | None = getattr(args, "run", None)
        if run is None:
            parser.print_help()
            return ExitCode.BAD_INPUT
        with warnings.catch_warnings():
            if not debug:
                # Floating-point warnings of the numerical search (an overflow on a huge
                # box, which the search then treats as unbounded) are not for the user: the
                # outcome is decided rigorously and stated in one line. --debug shows them.
                warnings.simplefilter("ignore", RuntimeWarning)
            return int(run(args))
    except (UsageError, SpecError) as exc:
        return _fail(str(exc), ExitCode.BAD_INPUT, debug)
    except (NotCertifiableError, ClusterLostError, PlanError) as exc:
        return _fail(str(exc), ExitCode.NOT_CERTIFIED, debug)
    except KeyboardInterrupt:
        return _fail("interrupted.", 130, debug)
    except BrokenPipeError:
        return ExitCode.OK


def main_exit() -> NoReturn:
    """Console-script entry point: run :func:`main` and exit with its code."""
    sys.exit(main())
