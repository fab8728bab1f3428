"""Online horizons: cold, warm and warm + congruent certification; pipelined plans.

Run:  python benchmarks/online.py [--only CASE ...] [--horizons K] [--no-realtime]

Modes (every horizon certified and, for the formation and the plans, checked):

- ``cold``: every horizon from scratch, each agent searched on its own
  (``BoundSettings(congruent=False)``, no warm start);
- ``warm``: a later horizon builds its reach sets with the previous horizon's count of
  steps (the choice's attempts beyond it are not made);
- ``warm+congruent``: warm, and agents whose neighbourhoods are congruent share one search,
  within a horizon and with the previous horizon's (``certify.bounds.sharing``);
- ``pipelined`` (plans only): warm + congruent, horizon k + 1 certified while horizon k runs,
  each horizon lasting its duration in wall-clock seconds unless ``--no-realtime``.

Cases:

- ``hetring``: the heterogeneous 100-agent ring (``benchmarks/networks.py``) under
  ``certify.online.run_online``: random admissible inputs move the agents between horizons;
- ``formation``: a 5 x 5 grid formation (``networks.formation``) that moves rigidly, horizon
  k starting from the formation moved by k (0.3, 0.1);
- the plan examples ``swap4``, ``maze`` and ``lattice100`` under ``certify.planning.plan``.

Per case and mode it prints the certification seconds of every horizon (stages split for
the later horizons: reach / bounds / design+certificate / check), the mean over the later
horizons, its speed-up against cold, the mean log10 state count against cold and the reach
steps of every horizon (a warm start keeps the previous horizon's count, where the choice
run cold may take fewer steps, more states and less time); for plans, how many
certificates were ready before their horizon began. Targets (printed with PASS or MISS,
exit code 1 on a miss): warm + congruent at least 5x faster than cold on the formation and
2x on the ring, with no more states than cold (to 0.001 orders); every pipelined horizon of
example:swap4 ready before it begins (with realtime).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import dynamics
from certify.bounds.compute import BoundSettings
from certify.bounds.confirmation import ProvenCovers
from certify.bounds.sharing import SearchMemory
from certify.check import check_certificate
from certify.online import run_online
from certify.pipeline import certify_network
from certify.planning import load_task, plan

sys.path.insert(0, str(Path(__file__).parent))
from networks import formation, heterogeneous_ring

MODES = ("cold", "warm", "warm+congruent")

#: State counts (log10) are compared to this many orders, as in ``regression.py``: the
#: searches of a network and of its translate enclose the same suprema from different
#: binary64 coordinates, so their bounds (and designs) agree only within the search's
#: tolerance. The rigid formation's second horizon, searched cold, has 10^48.47988 states
#: against its first horizon's 10^48.48029, which warm + congruent reuses exactly.
STATES_RESOLVED = 1e-3
PLANS = ("swap4", "maze", "lattice100")


@dataclass
class Row:
    """One mode's horizons: seconds per horizon, stages per horizon, states per horizon."""

    seconds: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    stages: list[dict[str, float]] = field(default_factory=list)
    states: list[float] = field(default_factory=list)
    #: Reach steps of each horizon (the choice's, or the count a warm start kept).
    steps: list[int] = field(default_factory=list)
    extra: str = ""
    #: Plans: seconds each later certificate was ready before its horizon (negative: late).
    ready: list[float] = field(default_factory=list)
    ok: bool = True

    @property
    def later(self) -> float:
        """Mean seconds of the horizons after the first (the first when there is one)."""
        rest = self.seconds[1:] or self.seconds
        return sum(rest) / len(rest)

    @property
    def later_cpu(self) -> float:
        """Mean CPU seconds of the horizons after the first (the first when there is one)."""
        rest = self.cpu[1:] or self.cpu or [0.0]
        return sum(rest) / len(rest)

    @property
    def mean_states(self) -> float:
        return sum(self.states) / len(self.states)


def _settings(mode: str) -> BoundSettings:
    return BoundSettings(congruent=mode == "warm+congruent")


def _stages(seconds: dict[str, float]) -> dict[str, float]:
    return {
        "reach": seconds.get("reach", 0.0),
        "bounds": seconds.get("bounds", 0.0),
        "design": seconds.get("design", 0.0) + seconds.get("certificate", 0.0),
        "check": seconds.get("check", 0.0),
    }


def hetring(mode: str, horizons: int) -> Row:
    network = dynamics.network_from_mapping(heterogeneous_ring(100), "hetring100")
    row = Row()
    with tempfile.TemporaryDirectory() as tmp:
        done = run_online(
            network, horizons, Path(tmp), settings=_settings(mode), warm=mode != "cold"
        )
        for h in done:
            certificate = json.loads(Path(h.certificate).read_text())
            row.steps.append(int(certificate["reach_construction"]["steps"]))
    for h in done:
        row.seconds.append(h.seconds)
        row.cpu.append(h.cpu_seconds)
        row.stages.append(_stages(h.stages))
        row.states.append(h.product_log10_states)
    return row


def rigid_formation(mode: str, horizons: int) -> Row:
    memory = SearchMemory() if mode != "cold" else None
    settings = _settings(mode)
    row = Row()
    for k in range(horizons):
        offset = (str(k * 3 / 10), str(k / 10))
        net = dynamics.network_from_mapping(formation(5, 5, offset), "formation5x5")
        t0, c0 = time.perf_counter(), time.process_time()
        run = certify_network(net, settings, memory=memory)
        t1 = time.perf_counter()
        confirmation = run.bounds.confirmation
        prover = None if confirmation is None else ProvenCovers([confirmation])
        report = check_certificate(run.certificate, prover)
        assert report.ok, report.failures[:3]
        stages = _stages(run.seconds)
        stages["check"] = time.perf_counter() - t1
        row.seconds.append(time.perf_counter() - t0)
        row.cpu.append(time.process_time() - c0)
        row.stages.append(stages)
        row.states.append(run.certificate["product_log10_states"])
        row.steps.append(run.bounds.reach.steps)
        if settings.steps is None and mode != "cold":
            reach = run.bounds.reach
            settings = BoundSettings(congruent=settings.congruent, steps_hint=reach.steps)
    return row


def plan_case(name: str, mode: str, realtime: bool) -> Row:
    network = dynamics.load_network(f"example:{name}")
    task = load_task(f"example:{name}", network)
    with tempfile.TemporaryDirectory() as tmp:
        result = plan(
            network, task, Path(tmp), _settings("warm+congruent" if mode == "pipelined" else mode),
            realtime=realtime and mode == "pipelined", pipeline=mode == "pipelined",
            warm=mode != "cold",
        )  # fmt: skip
    row = Row()
    for h in result.horizons:
        row.seconds.append(h.seconds["certify"] + h.seconds["check"])
        row.stages.append({"certify": h.seconds["certify"], "check": h.seconds["check"]})
        row.states.append(h.log10_states)
    row.ready = [h.ready_early for h in result.horizons if h.ready_early is not None]
    row.ok = result.ok
    on_time = sum(1 for x in row.ready if x >= 0)
    worst = f"{min(row.ready):+.2f} s" if row.ready else "-"
    row.extra = f"{result.verdict}, ready {on_time}/{len(row.ready)}, latest {worst}"
    return row


def _print(case: str, mode: str, row: Row, cold: Row | None) -> None:
    per = " ".join(f"{s:6.2f}" for s in row.seconds)
    split = ""
    if len(row.stages) > 1:
        keys = row.stages[1].keys()
        mean = {k: sum(st[k] for st in row.stages[1:]) / (len(row.stages) - 1) for k in keys}
        split = " [" + " / ".join(f"{k} {v:.2f}" for k, v in mean.items()) + "]"
    speed = ""
    if cold is not None:
        speed = f" x{cold.later / row.later:.2f}"
        if row.cpu and cold.cpu:
            speed += f" (cpu {row.later_cpu:.2f} s, x{cold.later_cpu / row.later_cpu:.2f})"
    states = f"{row.mean_states:9.2f}" + (
        "" if cold is None else f" ({row.mean_states - cold.mean_states:+.2f})"
    )
    extra = f"  {row.extra}" if row.extra else ""
    if row.steps:
        extra += "  steps " + " ".join(str(k) for k in row.steps)
    print(
        f"{case:<11} {mode:<15} {per}  later {row.later:6.2f}{speed}{split}  states {states}"
        f"{extra}",
        flush=True,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="only these cases")
    parser.add_argument("--horizons", type=int, default=3, help="horizons per run (default 3)")
    parser.add_argument("--no-realtime", action="store_true", help="plans as fast as they run")
    args = parser.parse_args()
    cases = args.only or ["formation", "hetring", *PLANS]
    print("case        mode            seconds per horizon     later mean, x cold, stages")
    misses = []
    for case in cases:
        rows: dict[str, Row] = {}
        modes = (*MODES, "pipelined") if case in PLANS else MODES
        for mode in modes:
            if case == "hetring":
                row = hetring(mode, args.horizons)
            elif case == "formation":
                row = rigid_formation(mode, args.horizons)
            else:
                row = plan_case(case, mode, not args.no_realtime)
            rows[mode] = row
            _print(case, mode, row, rows.get("cold") if mode != "cold" else None)
        target = {"formation": 5.0, "hetring": 2.0}.get(case)
        if target is not None:
            cold, best = rows["cold"], rows["warm+congruent"]
            # CPU time: what the certification costs, apart from what the machine lends
            # to other work while it runs (wall-clock figures are printed above).
            speed = cold.later_cpu / best.later_cpu
            fewer = best.mean_states <= cold.mean_states + STATES_RESOLVED
            ok = speed >= target and fewer
            print(
                f"{'PASS' if ok else 'MISS'}: {case} warm+congruent x{speed:.2f} in CPU time "
                f"against cold (target x{target:g}), "
                f"states {best.mean_states - cold.mean_states:+.4f} orders"
            )
            if not ok:
                misses.append(case)
        if case == "swap4" and not args.no_realtime:
            piped = rows["pipelined"]
            late = not piped.ok or any(x < 0 for x in piped.ready)
            print(f"{'MISS' if late else 'PASS'}: swap4 pipelined: {rows['pipelined'].extra}")
            if late:
                misses.append(case)
    network = dynamics.load_network("example:consensus")
    t0 = time.perf_counter()
    certify_network(network, BoundSettings())
    run_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        done = run_online(network, 3, Path(tmp))
    print(
        f"consensus: certify_network {run_s:.2f} s; online horizons "
        + ", ".join(f"{h.seconds:.2f} s" for h in done)
    )
    return 1 if misses else 0


if __name__ == "__main__":
    sys.exit(main())
