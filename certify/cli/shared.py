"""What the command line's verbs share: loading a spec, the executor, the checker's provers,
the objective and the output folder."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from certify.cluster import Executor, InProcess
from certify.errors import UsageError
from dynamics import Network, load_network

if TYPE_CHECKING:
    from certify.check import CoverProver

__all__ = [
    "check_objective",
    "console_err",
    "executor_for",
    "load_spec",
    "output_folder",
    "prover_on",
    "run_prover",
]


def load_spec(spec: str, states: str | None = None) -> Network:
    """The spec's network; started from the measured states of ``states`` if given."""
    network = load_network(spec)
    if states is None:
        return network
    from dynamics import load_states

    return load_states(states, network)


@contextmanager
def executor_for(args: argparse.Namespace) -> Iterator[Executor]:
    """Where the command's per-agent work runs (``--workers``, ``--scheduler``)."""
    from certify.cluster import open_executor

    with open_executor(getattr(args, "workers", None), getattr(args, "scheduler", None)) as ex:
        if ex.workers > 1 or not isinstance(ex, InProcess):
            link = getattr(ex, "dashboard", None)
            shown = f"; dashboard {link}" if link else ""
            print(f"{ex.description}{shown}", file=sys.stderr, flush=True)
        yield ex


def prover_on(executor: Executor) -> CoverProver | None:
    """The checker's cover proofs on ``executor`` (None: in this process, as always)."""
    if isinstance(executor, InProcess):
        return None
    from certify.check_tasks import cover_prover

    return cover_prover(executor)


def run_prover(run: Any, executor: Executor) -> CoverProver | None:
    """The check of a run's own certificate: covers its confirmation proved are not proved
    twice (:class:`certify.bounds.confirmation.ProvenCovers`); the rest as :func:`_prover`."""
    from certify.bounds.confirmation import ProvenCovers

    confirmation = run.bounds.confirmation
    if confirmation is None:
        return prover_on(executor)
    return ProvenCovers([confirmation], prover_on(executor))


def check_objective(objective: str) -> None:
    from certify.design.program import OBJECTIVES

    if objective not in OBJECTIVES:
        raise UsageError(f"--objective: use one of {', '.join(OBJECTIVES)}.")


def output_folder(text: str) -> Path:
    """The -o folder, which may not exist yet but must not be a file."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise UsageError(f"-o {out}: exists and is not a folder.")
    return out


def console_err() -> Any:
    """The console of progress bars (stderr)."""
    from rich.console import Console

    return Console(stderr=True)
