"""One receding-horizon driver, for ``online`` and ``plan``: certify, check, write, pipeline.

Both commands run the paper's online scheme: certify the network from where the agents
are, move for one horizon on what was certified, certify again from where they got to. The
driver holds what that loop shares, so both keep it the same way:

- the certification of each horizon (:func:`certify.pipeline.certify_network`, with the
  search memory of earlier horizons and the step count the previous horizon chose), and its
  check where the client asks for one;
- ``horizon-NNN/certificate.json``, written atomically;
- pipelining: the client hands over the next horizon's network as soon as it knows it (the
  hand-over rule is the client's: ``online`` from the travel bound, ``plan`` from the cells
  its plan ends in), and the driver certifies it in a second thread while the horizon runs;
- wall-clock horizons (``realtime``): the motion of a horizon lasts its duration, and each
  certificate records how early it was ready before its horizon began (negative: late);
- the plant's parameters, drawn once per run where the network has ranges.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from certify.bounds.compute import BoundSettings
from certify.bounds.sharing import SearchMemory
from certify.cluster import Executor
from certify.files import write_text_atomic
from certify.format import certificate_json
from certify.pipeline import Certification, certify_network
from dynamics import Network

__all__ = ["Certified", "RecedingHorizons", "plant_values"]


def plant_values(network: Network, rng: np.random.Generator) -> dict[str, Fraction] | None:
    """One point of the network's parameter ranges, uniform (None without ranges): every
    horizon is certified for the whole family, and the motion follows this plant of it."""
    if not network.ranges:
        return None
    return {
        k: lo + (hi - lo) * Fraction(float(rng.random())) for k, (lo, hi) in network.ranges.items()
    }


@dataclass
class Certified:
    """One horizon's certificate, as the driver obtained it.

    Attributes
    ----------
    certificate
        The certificate (data).
    run
        The producer's run (None for a certificate the client gave).
    check
        The check's report (None where the client asked for none).
    seconds, check_seconds
        Wall seconds of the certification and of the check.
    ready
        The wall clock (``time.perf_counter``) at which it was ready.
    path
        Where it was written (None without an output folder).
    pipelined
        Whether it was made while the horizon before ran.
    ready_early
        Seconds by which it was ready before its horizon began (negative: late); None for
        the first horizon, certified before anything moves.
    """

    certificate: dict[str, Any]
    run: Certification | None
    check: Any
    seconds: float
    check_seconds: float
    ready: float
    path: Path | None = None
    pipelined: bool = False
    ready_early: float | None = None


#: ``check(certificate, run, network, given)`` -> the check's report.
Checker = Callable[[dict[str, Any], Certification | None, Network, bool], Any]


class RecedingHorizons:
    """The shared loop mechanics; see the module doc.

    Parameters
    ----------
    settings, objective, executor, margin
        As for :func:`certify.pipeline.certify_network`, for every horizon.
    command
        The command recorded in each certificate (``certify plan``).
    out_dir
        Where each horizon's certificate is written (None: nowhere).
    pool
        The thread that certifies the next horizon (None: no pipelining).
    realtime
        Whether each horizon's motion lasts its duration in wall-clock seconds.
    warm
        Share searches between horizons and start from the step count chosen last.
    check
        Checks each certificate (None: no check).
    given
        A certificate to use for the first horizon instead of certifying it.
    """

    def __init__(
        self,
        settings: BoundSettings | None,
        objective: str,
        executor: Executor | None,
        margin: Fraction | float,
        command: str,
        out_dir: Path | None,
        pool: ThreadPoolExecutor | None,
        realtime: bool,
        warm: bool,
        check: Checker | None = None,
        given: dict[str, Any] | None = None,
    ) -> None:
        self.settings, self.objective = settings, objective
        self.executor, self.margin, self.command = executor, margin, command
        self.out_dir, self.pool, self.realtime, self.warm = out_dir, pool, realtime, warm
        self._check, self._given = check, given
        # Entries are keyed by all an outcome depends on, so a dropped certification still
        # running beside the next one can only share outcomes that are right for it.
        self.memory = SearchMemory() if warm else None
        self._hint: int | None = None
        self._pending: Future[Certified] | None = None
        self._began = time.perf_counter()  # wall clock at which the current horizon began
        self._moving = self._began
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)

    def _settings(self) -> BoundSettings | None:
        if self._hint is None or (self.settings is not None and self.settings.steps):
            return self.settings
        return dataclasses.replace(self.settings or BoundSettings(), steps_hint=self._hint)

    def _certify(self, network: Network, k: int, settings: BoundSettings | None) -> Certified:
        t0 = time.perf_counter()
        given = self._given if k == 1 else None
        run = None
        if given is None:
            run = certify_network(
                network, settings, self.objective, command=f"{self.command} (horizon {k})",
                executor=self.executor, margin=self.margin, memory=self.memory,
            )  # fmt: skip
        cert = given if given is not None else run.certificate  # type: ignore[union-attr]
        t1 = time.perf_counter()
        report = None
        if self._check is not None:
            report = self._check(cert, run, network, given is not None)
        now = time.perf_counter()
        return Certified(cert, run, report, t1 - t0, now - t1, now)

    def obtain(self, network: Network, k: int) -> Certified:
        """Horizon k's certificate: the one certified beside horizon k - 1 if there is one,
        else certified now; written to ``horizon-NNN/certificate.json``."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            got = pending.result()
            got.pipelined = True
        else:
            got = self._certify(network, k, self._settings())
        got.ready_early = None if k == 1 else self._began - got.ready
        if self.warm and (self.settings is None or self.settings.steps is None):
            self._hint = int(got.certificate["reach_construction"]["steps"])
        if self.out_dir is not None:
            folder = self.out_dir / f"horizon-{k:03d}"
            folder.mkdir(exist_ok=True)
            text = certificate_json(got.certificate)
            got.path = write_text_atomic(folder / "certificate.json", text)
        return got

    def hand_over(self, network: Network, k: int) -> None:
        """Certify horizon k from ``network`` beside the running horizon (with a pool)."""
        if self.pool is not None:
            self._pending = self.pool.submit(self._certify, network, k, self._settings())

    @property
    def pipelined(self) -> bool:
        """Whether the next horizons are certified beside the running ones."""
        return self.pool is not None

    def motion_begins(self) -> None:
        """The agents start moving on the current horizon's certificate."""
        self._moving = time.perf_counter()

    def motion_ends(self, duration: float) -> None:
        """The horizon's motion is done; under ``realtime`` it lasts ``duration`` seconds of
        wall-clock time. The next horizon begins now."""
        if self.realtime:
            time.sleep(max(0.0, self._moving + duration - time.perf_counter()))
        self._began = time.perf_counter()

    def stop(self) -> None:
        """No next horizon: one certified beside is cancelled if it has not started."""
        if self._pending is not None:
            self._pending.cancel()
            self._pending = None
