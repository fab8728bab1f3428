"""The argument parser of the ``certify`` command, one function per verb.

The verbs, flags and their defaults are a public contract (users' scripts call them).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from fractions import Fraction
from typing import Any, NoReturn

from certify.errors import UsageError

__all__ = ["DEMO_EXAMPLE", "Handler", "build_parser"]

#: The example ``certify demo`` runs.
DEMO_EXAMPLE = "consensus"

#: A verb's handler: the parsed arguments to an exit code.
Handler = Callable[[argparse.Namespace], int]


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one ``error:`` line with exit code 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help').")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _margin(text: str) -> Fraction:
    """A safety margin, exactly as typed (``0.05`` is 1/20), in [0, 1)."""
    try:
        value = Fraction(text.strip())
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(
            f"expected a number such as 0.05 or 1/20, got {text!r}"
        ) from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must satisfy 0 <= m < 1, got {text!r}")
    return value


def _add_margin(parser: argparse.ArgumentParser) -> None:
    """``--margin m``: the relative slack every strict inequality of the theorem must keep."""
    parser.add_argument(
        "--margin",
        type=_margin,
        default=Fraction(0),
        metavar="m",
        help="safety margin 0 <= m < 1: every condition holds with relative slack at least m, "
        "dt <= (1 - m) dt_max and d_max <= (1 - m) min(B1, B2) (default 0)",
    )


def _whole_number(text: str, least: int) -> int:
    """``text`` as a whole number >= ``least`` (an argparse type error otherwise)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be at least {least}, got {text!r}")
    return value


def _seed(text: str) -> int:
    """A random seed: a whole number >= 0 (NumPy's generators take no negative seed)."""
    return _whole_number(text, 0)


def _positive_int(text: str) -> int:
    """A whole number >= 1."""
    return _whole_number(text, 1)


def _parameter_values(text: str) -> dict[str, Fraction]:
    """``k=0.75`` or ``k=0.75,c=1/3``: exact values (decimals and fractions as written)."""
    values: dict[str, Fraction] = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name.isidentifier():
            raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {item!r}")
        try:
            values[name] = Fraction(value.strip())
        except (ValueError, ZeroDivisionError):
            raise argparse.ArgumentTypeError(
                f"the value of {name} must be a finite number, got {value!r}"
            ) from None
    return values


def _add_parameters(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--parameters",
        type=_parameter_values,
        action="append",
        metavar="NAME=VALUE",
        help=f"fix uncertain parameters of the plant ({what}); repeat or separate by commas",
    )


def _add_cluster(parser: argparse.ArgumentParser) -> None:
    """``--workers K`` and ``--scheduler ADDRESS``: where the per-agent work runs."""
    parser.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        metavar="K",
        help="run the per-agent work on K worker processes of a local Dask cluster "
        "(default 1: in this process)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run it on the existing Dask cluster of this scheduler (tcp://host:8786); "
        "default: the environment variable CERTIFY_SCHEDULER, if set",
    )


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("certify")
    except PackageNotFoundError:
        return "unknown"


def build_parser(handlers: Mapping[str, Handler] | None = None) -> argparse.ArgumentParser:
    """The argument parser of the ``certify`` command; ``handlers`` maps verbs to handlers.

    Without ``handlers``, those of :mod:`certify.cli.commands`.
    """
    if handlers is None:
        from certify.cli.commands import HANDLERS

        handlers = HANDLERS
    parser = _Parser(
        prog="certify",
        description="Certify networks of interacting agents: rigorous bounds, the coarsest "
        "admissible space-time discretization, and an independent checker.",
        epilog="SPEC is a .yaml, .yml, .json or .toml spec file, or example:NAME for a built-in "
        "network. Exit codes: 0 success, 1 not certifiable or check failed, 2 bad input.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--version", action="version", version=f"certify {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_show(sub, handlers)
    _add_examples(sub, handlers)
    _add_bounds(sub, handlers)
    _add_run(sub, handlers)
    _add_check(sub, handlers)
    _add_report(sub, handlers)
    _add_simulate(sub, handlers)
    _add_online(sub, handlers)
    _add_plan(sub, handlers)
    _add_abstraction(sub, handlers)
    _add_demo(sub, handlers)
    return parser


def _add_show(sub: Any, handlers: Mapping[str, Handler]) -> None:
    show = sub.add_parser("show", help="summarise a network spec")
    show.add_argument("spec", metavar="SPEC", help="spec file or example:NAME")
    show.add_argument("--all", action="store_true", help="list every agent")
    show.set_defaults(run=handlers["show"])


def _add_examples(sub: Any, handlers: Mapping[str, Handler]) -> None:
    examples = sub.add_parser("examples", help="list the built-in example networks")
    examples.add_argument(
        "--write", nargs=2, metavar=("NAME", "FILE"), default=None,
        help="write the spec of example NAME to FILE, as a starting point for your own",
    )  # fmt: skip
    examples.add_argument(
        "--write-task", nargs=2, metavar=("NAME", "FILE"), default=None,
        help="write the task of example NAME (for certify plan) to FILE",
    )  # fmt: skip
    examples.set_defaults(run=handlers["examples"])


def _add_search(parser: Any, steps_default: str) -> None:
    """The bounds' search settings, as every verb that searches takes them."""
    parser.add_argument(
        "--tol", type=_positive_float, default=0.01,
        help="target relative gap upper/lower - 1 of each bound (default 0.01)",
    )  # fmt: skip
    parser.add_argument(
        "--max-boxes", type=_positive_int, default=20_000,
        help="branch-and-bound budget per agent and bound (default 20000)",
    )  # fmt: skip
    parser.add_argument(
        "--steps", type=_positive_int, default=None,
        help=f"steps of [0, T] for the reach sets (default: {steps_default})",
    )  # fmt: skip


def _add_bounds(sub: Any, handlers: Mapping[str, Handler]) -> None:
    bounds = sub.add_parser("bounds", help="reach sets and rigorous bounds M, L_1, L_2")
    bounds.add_argument("spec", metavar="SPEC", help="spec file or example:NAME")
    bounds.add_argument("--json", metavar="FILE", help="also write the bounds as JSON")
    _add_search(bounds, "doubled while the sets still shrink")
    bounds.add_argument("--all", action="store_true", help="list every agent")
    _add_cluster(bounds)
    bounds.set_defaults(run=handlers["bounds"])


def _add_run(sub: Any, handlers: Mapping[str, Handler]) -> None:
    run = sub.add_parser("run", help="bounds, the coarsest design, the certificate and its reports")
    run.add_argument("spec", metavar="SPEC", help="spec file or example:NAME")
    run.add_argument(
        "-o",
        "--output",
        default="certify-out",
        metavar="DIR",
        help="folder for certificate.json and the reports (default certify-out)",
    )
    run.add_argument(
        "--format",
        default="json,md,pdf",
        help="comma list of outputs: json (certificate.json), md (report.md), pdf "
        "(report.pdf); default json,md,pdf",
    )
    run.add_argument("--objective", default="product", help="product (default), cells or minmax")
    run.add_argument(
        "--rho",
        type=_positive_float,
        default=None,
        help="optimise lambda for a reach ball of at least RHO cells",
    )
    run.add_argument(
        "--design",
        metavar="FILE",
        default=None,
        help="verify this design (dt or ell, d_max, lambda, mu) instead of optimising",
    )
    _add_search(run, "doubled while the sets still shrink")
    _add_deadline(run)
    _add_margin(run)
    run.add_argument(
        "--no-check",
        action="store_true",
        help="do not re-verify the written certificate with the independent checker",
    )
    _add_cluster(run)
    run.set_defaults(run=handlers["run"])


def _add_check(sub: Any, handlers: Mapping[str, Handler]) -> None:
    check = sub.add_parser("check", help="independently re-verify a certificate")
    check.add_argument("certificate", metavar="CERT.json")
    check.add_argument(
        "--spec",
        metavar="SPEC",
        default=None,
        help="also verify that the certificate is of this spec file's network (the embedded "
        "spec must be its normal form)",
    )
    _add_cluster(check)
    check.set_defaults(run=handlers["check"])


def _add_report(sub: Any, handlers: Mapping[str, Handler]) -> None:
    report = sub.add_parser(
        "report", help="render a stored certificate as Markdown and PDF (no recomputation)"
    )
    report.add_argument("certificate", metavar="CERT.json")
    report.add_argument(
        "-o", "--output", default=".", metavar="DIR", help="folder for the report (default .)"
    )
    report.add_argument("--format", default="md,pdf", help="comma list: md, pdf (default both)")
    report.add_argument(
        "--agent",
        action="append",
        metavar="NAME",
        help="also give the proof data of this agent (repeatable)",
    )
    report.set_defaults(run=handlers["report"])


def _add_simulate(sub: Any, handlers: Mapping[str, Handler]) -> None:
    sim = sub.add_parser(
        "simulate", help="closed-loop validation: integrate the feedback law on sampled transitions"
    )
    sim.add_argument("certificate", metavar="CERT.json")
    sim.add_argument(
        "--transitions", type=_positive_int, default=1000, help="transitions (default 1000)"
    )
    sim.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    _add_parameters(sim, "default: corners of the ranges, then uniform draws")
    sim.add_argument(
        "--plant",
        metavar="SPEC",
        help="simulate this plant (same agents and graph) under the certificate's discretization",
    )
    _add_cluster(sim)
    sim.set_defaults(run=handlers["simulate"])


def _add_deadline(parser: Any) -> None:
    """``--deadline SECONDS``: the bounds' searches stop when the time is up."""
    parser.add_argument(
        "--deadline", type=_positive_float, default=None, metavar="SECONDS",
        help="stop the bounds' searches after this many seconds (per horizon) and state the "
        "rigorous, looser bounds they have; the certificate records it",
    )  # fmt: skip


def _add_cold(parser: Any) -> None:
    """``--cold``: every horizon from scratch (no warm start)."""
    parser.add_argument(
        "--cold", action="store_true",
        help="certify every horizon from scratch (default: a later horizon starts its choice "
        "of reach steps from the previous horizon's)",
    )  # fmt: skip


def _add_states(parser: Any) -> None:
    """``--states FILE``: the first horizon starts from measured states."""
    parser.add_argument(
        "--states", default=None, metavar="FILE",
        help="start from measured states with their error radius (YAML, JSON, TOML)",
    )  # fmt: skip


def _add_pipeline(parser: Any, start: str, duration: str) -> None:
    """``--pipeline``, ``--realtime`` of ``plan`` and ``online``: where the next horizon is
    certified from (``start``) and how long a horizon lasts (``duration``)."""
    parser.add_argument(
        "--pipeline", action="store_true",
        help=f"certify the next horizon while the current one runs, from {start}",
    )  # fmt: skip
    parser.add_argument(
        "--realtime", action="store_true",
        help=f"let each horizon last {duration} of wall-clock time; a certificate ready only "
        "after its horizon began fails the run (exit code 1)",
    )  # fmt: skip
    parser.add_argument(
        "--allow-late", action="store_true",
        help="with --realtime, report late certificates without failing the run",
    )  # fmt: skip


def _add_online(sub: Any, handlers: Mapping[str, Handler]) -> None:
    online = sub.add_parser(
        "online", help="re-certify over consecutive horizons along a simulated trajectory"
    )
    online.add_argument("spec", metavar="SPEC", help="spec file or example:NAME")
    online.add_argument(
        "--horizons", type=_positive_int, default=3, help="number of horizons (default 3)"
    )
    online.add_argument(
        "-o", "--output", default="certify-online", metavar="DIR",
        help="folder for horizon-NNN/certificate.json and summary.json",
    )  # fmt: skip
    online.add_argument("--seed", type=_seed, default=0, help="seed of the random plan")
    online.add_argument("--objective", default="product", help="as for run")
    _add_search(online, "chosen per horizon")
    _add_states(online)
    _add_cold(online)
    _add_deadline(online)
    _add_pipeline(
        online,
        "the current horizon's start with each ball enlarged by (M + v_max) T",
        "T seconds",
    )
    _add_margin(online)
    _add_cluster(online)
    online.set_defaults(run=handlers["online"])


def _add_plan(sub: Any, handlers: Mapping[str, Handler]) -> None:
    plan = sub.add_parser(
        "plan",
        help="reach-avoid: plan on the certified abstraction, horizon after horizon, and "
        "execute the plan with the feedback law",
    )
    plan.add_argument("spec", metavar="SPEC", help="spec file or example:NAME")
    plan.add_argument("task", metavar="TASK", help="task file (YAML, JSON, TOML) or example:NAME")
    plan.add_argument(
        "-o", "--output", default="certify-plan", metavar="DIR",
        help="folder for plan.json, plan.md, plan.pdf and horizon-NNN/certificate.json",
    )  # fmt: skip
    plan.add_argument(
        "--certificate", default=None, metavar="CERT.json",
        help="use this certificate of SPEC for the first horizon (it is checked in full first)",
    )  # fmt: skip
    plan.add_argument("--animate", action="store_true", help="also write DIR/plan.gif")
    plan.add_argument(
        "--force", action="store_true",
        help="write into DIR even if it holds files other than an earlier plan's",
    )  # fmt: skip
    plan.add_argument("--seed", type=_seed, default=0, help="draws the plant in parameter ranges")
    plan.add_argument("--objective", default="product", help="as for run")
    _add_search(plan, "chosen per horizon")
    _add_states(plan)
    _add_cold(plan)
    _add_deadline(plan)
    _add_pipeline(plan, "the cells the current horizon's plan ends in", "its duration in seconds")
    _add_margin(plan)
    _add_cluster(plan)
    plan.set_defaults(run=handlers["plan"])


def _add_abstraction(sub: Any, handlers: Mapping[str, Handler]) -> None:
    abst = sub.add_parser("abstraction", help="export the cells and transition systems as JSON")
    abst.add_argument("certificate", metavar="CERT.json")
    abst.add_argument("-o", "--output", default="abstraction.json", metavar="FILE")
    abst.add_argument(
        "--explicit",
        action="store_true",
        help="list every cell and, for small networks, every transition",
    )
    abst.add_argument(
        "--limit",
        type=_positive_int,
        default=100_000,
        help="most configurations per agent enumerated with --explicit (default 100000)",
    )
    _add_parameters(abst, "default: the midpoints of the ranges")
    _add_cluster(abst)
    abst.set_defaults(run=handlers["abstraction"])


def _add_demo(sub: Any, handlers: Mapping[str, Handler]) -> None:
    demo = sub.add_parser(
        "demo", help=f"certify the built-in example:{DEMO_EXAMPLE}, report, check and simulate it"
    )
    demo.add_argument(
        "-o",
        "--output",
        default="certify-demo",
        metavar="DIR",
        help="folder for the demo's certificate.json (default certify-demo)",
    )
    demo.set_defaults(run=handlers["demo"])
