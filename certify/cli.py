"""The ``certify`` command line.

Exit codes, for every command: 0 success, 1 the network is not certifiable or a check
failed, 2 bad input or usage. Errors are one line on stderr starting with ``error:``;
``--debug`` shows the traceback as well.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Callable, Sequence
from typing import NoReturn

from rich.console import Console
from rich.table import Table

import dynamics
from certify.errors import ExitCode, NotCertifiableError, UsageError
from dynamics import Network, SpecError, example_names, load_network
from reports import network_summary

__all__ = ["DEMO_EXAMPLE", "build_parser", "main", "main_exit"]

#: The example ``certify demo`` runs.
DEMO_EXAMPLE = "consensus"


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one ``error:`` line with exit code 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help').")


def _console() -> Console:
    return Console(highlight=False, soft_wrap=False)


def _load(spec: str) -> Network:
    return load_network(spec)


def _cmd_show(args: argparse.Namespace) -> int:
    network = _load(args.spec)
    _console().print(network_summary(network, max_agents=0 if args.all else 20))
    return ExitCode.OK


def _cmd_examples(args: argparse.Namespace) -> int:
    table = Table(header_style="bold")
    for col in ("spec", "agents", "n", "edges", "description"):
        table.add_column(col)
    for name in example_names():
        net = load_network(dynamics.EXAMPLE_PREFIX + name)
        text = dynamics.example_text(name)
        comment = " ".join(ln[1:].strip() for ln in text.splitlines()[:6] if ln.startswith("#"))
        first = comment.split(". ")[0].rstrip(".") + "." if comment else ""
        table.add_row(f"example:{name}", str(len(net)), str(net.n), str(len(net.edges)), first)
    _console().print(table)
    return ExitCode.OK


def _cmd_demo(args: argparse.Namespace) -> int:
    console = _console()
    spec = dynamics.EXAMPLE_PREFIX + DEMO_EXAMPLE
    console.print(f"[bold]certify demo[/bold]: the built-in network {spec}\n")
    network = _load(spec)
    console.print(network_summary(network))
    console.print(
        f"\nLoaded and validated {len(network)} agents. Try 'certify show {spec}' or "
        "'certify examples'."
    )
    return ExitCode.OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``certify`` command."""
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
    show = sub.add_parser("show", help="summarise a network spec")
    show.add_argument("spec", metavar="SPEC", help="spec file or example:NAME")
    show.add_argument("--all", action="store_true", help="list every agent")
    show.set_defaults(run=_cmd_show)
    examples = sub.add_parser("examples", help="list the built-in example networks")
    examples.set_defaults(run=_cmd_examples)
    demo = sub.add_parser("demo", help=f"run the built-in demo (example:{DEMO_EXAMPLE})")
    demo.set_defaults(run=_cmd_demo)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("certify")
    except PackageNotFoundError:
        return "unknown"


def _fail(message: str, code: int, debug: bool) -> int:
    if debug:
        traceback.print_exc()
    line = " ".join(message.split())
    print(f"error: {line}", file=sys.stderr)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``certify`` command with ``argv`` and return its exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args_list
    parser = build_parser()
    try:
        args = parser.parse_args(args_list)
        run: Callable[[argparse.Namespace], int] | None = getattr(args, "run", None)
        if run is None:
            parser.print_help()
            return ExitCode.BAD_INPUT
        return int(run(args))
    except (UsageError, SpecError) as exc:
        return _fail(str(exc), ExitCode.BAD_INPUT, debug)
    except NotCertifiableError as exc:
        return _fail(str(exc), ExitCode.NOT_CERTIFIED, debug)
    except KeyboardInterrupt:
        return _fail("interrupted.", 130, debug)
    except BrokenPipeError:
        return ExitCode.OK


def main_exit() -> NoReturn:
    """Console-script entry point: run :func:`main` and exit with its code."""
    sys.exit(main())
