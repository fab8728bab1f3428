"""Latency of a horizon: CPU seconds per stage, cold and warm, and whether pipelined plans arrive.

Run:  python benchmarks/latency.py [--only NAME ...] [--horizons K] [--no-realtime]
                                   [--json FILE] [--against FILE]

For each network it runs K horizons the way a deployment does (``certify plan`` for the
networks with a task, ``certify online`` for the rings, whose certificates are then checked
independently) and prints, for the first horizon (cold: nothing compiled or learned yet)
and the mean of the later ones (warm: the previous horizon's step count and searches kept),
the thread CPU seconds of every stage: the reach-step choice, the reach sets, the bounds
L_1 and L_2 (each split into search and confirmation, the checker's replay of a cover
before it is stated), the design, the certificate, the check, the abstraction and the plan.
Stages are measured by wrapping the library's functions from outside
(``benchmarks/_stages.py``), so the script runs unchanged on an older commit:
``PYTHONPATH=<checkout> python benchmarks/latency.py --json old.json``, then
``--against old.json`` prints both side by side.

Then:

- ``plan --pipeline --realtime`` on swap4, maze, lattice100 and gap3d (each horizon lasting
  its duration in wall time): how many later horizons were ready before they began;
- the default reach-step choice against the same run with the chosen count given as
  ``--steps`` (cold, CPU), on every network and on the 5-generator swing line.

Networks: the plan examples swap4, maze, lattice100; the 3-D gap task and the 6-robot
formation with gain 0.3 (``benchmarks/tasks``); the heterogeneous 100-agent ring and the
1000-agent ring (example:ring1000). Targets (PASS or MISS, exit code 1 on a miss): later
horizon certify + check <= 0.1 s for swap4, maze and gap3d, <= 0.3 s for lattice100, <= 2 s
for the formation; the cold horizon <= 3x the warm figure; every pipelined later horizon
ready before it begins; the default choice <= 1.5x the run with ``--steps``; hetring100 and
ring1000 at least 3x less CPU (certify + independent check) than the ``--against`` figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))
import itertools

from _stages import MAJOR, Stages, install
from networks import heterogeneous_ring, swing5

import dynamics
from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.online import run_online
from certify.pipeline import certify_network
from certify.planning import load_task, plan

TASKS = Path(__file__).parent / "tasks"

#: name -> (spec, task or None for an online run).
NETWORKS: dict[str, tuple[str, str | None]] = {
    "swap4": ("example:swap4", "example:swap4"),
    "maze": ("example:maze", "example:maze"),
    "lattice100": ("example:lattice100", "example:lattice100"),
    "gap3d": (str(TASKS / "gap3d.spec.yaml"), str(TASKS / "gap3d.task.yaml")),
    "formation6": (str(TASKS / "formation6.spec.yaml"), str(TASKS / "formation6.task.yaml")),
    "hetring100": ("hetring100", None),
    "ring1000": ("example:ring1000", None),
}

#: Later-horizon certify + check targets (CPU seconds).
WARM_TARGET = {"swap4": 0.1, "maze": 0.1, "gap3d": 0.1, "lattice100": 0.3, "formation6": 2.0}
#: Networks whose throughput must be this many times better than the ``--against`` figures.
THROUGHPUT = {"hetring100": 3.0, "ring1000": 3.0}
COLD_OVER_WARM = 3.0
CHOICE_OVER_GIVEN = 1.5
PIPELINED = ("swap4", "maze", "lattice100", "gap3d")

#: Columns: (label, major stage, minor part or None for the whole stage).
COLUMNS = (
    ("choice", "choice", None),
    ("reach", "reach", None),
    ("r.conf", "reach", "confirm"),
    ("bnd.srch", "bounds", "search"),
    ("bnd.conf", "bounds", "confirm"),
    ("design", "design", None),
    ("cert", "certificate", None),
    ("check", "check", None),
    ("abstr", "abstraction", None),
    ("plan", "plan", None),
)

#: The stages of certify + check (what a horizon costs before it can be used).
CERTIFY = ("choice", "reach", "bounds", "design", "certificate", "check")


def _network(spec: str) -> dynamics.Network:
    if spec.startswith("hetring"):
        return dynamics.network_from_mapping(heterogeneous_ring(int(spec[7:])), spec)
    if spec == "swing5":
        return dynamics.network_from_mapping(swing5(), spec)
    return dynamics.load_network(spec)


def _per_stage(split: dict[tuple[str, str], float]) -> dict[str, float]:
    out: dict[str, float] = {}
    for label, major, minor in COLUMNS:
        out[label] = sum(
            s for (m, part), s in split.items() if m == major and (minor is None or part == minor)
        )
    out["certify+check"] = sum(s for (m, _), s in split.items() if m in CERTIFY)
    out["total"] = sum(s for (m, _), s in split.items() if m in MAJOR)
    return out


def _mean(rows: list[dict[str, float]]) -> dict[str, float]:
    if not rows:
        return {}
    return {k: sum(r[k] for r in rows) / len(rows) for k in rows[0]}


def run_network(name: str, stages: Stages, horizons: int) -> dict[str, Any]:
    """Cold and warm per-stage CPU seconds of ``name`` over ``horizons`` horizons."""
    spec, task_file = NETWORKS[name]
    network = _network(spec)
    marks = [stages.snapshot()]
    states: list[float] = []
    steps: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        if task_file is not None:
            task = load_task(task_file, network)
            task = dataclasses.replace(task, horizons=horizons)

            def after_plan(horizon: Any, result: Any) -> None:
                marks.append(stages.snapshot())
                states.append(horizon.log10_states)

            plan(network, task, Path(tmp), report=after_plan)
        else:

            def after_online(horizon: Any) -> None:
                certificate = json.loads(Path(horizon.certificate).read_text())
                report = check_certificate(certificate)
                if not report.ok:
                    raise SystemExit(f"{name}: horizon {horizon.index} does not check")
                marks.append(stages.snapshot())
                states.append(horizon.product_log10_states)
                steps.append(int(certificate["reach_construction"]["steps"]))

            run_online(network, horizons, Path(tmp), report=after_online)
    rows = [_per_stage(Stages.split(Stages.difference(b, a))) for a, b in itertools.pairwise(marks)]
    return {
        "agents": len(network),
        "cold": rows[0] if rows else {},
        "warm": _mean(rows[1:]),
        "horizons": len(rows),
        "states": states,
    }


def pipelined(name: str, horizons: int, realtime: bool) -> dict[str, Any]:
    """How many later horizons of a pipelined plan were ready before they began."""
    spec, task_file = NETWORKS[name]
    assert task_file is not None
    network = _network(spec)
    task = dataclasses.replace(load_task(task_file, network), horizons=horizons)
    with tempfile.TemporaryDirectory() as tmp:
        result = plan(network, task, Path(tmp), pipeline=True, realtime=realtime)
    ready = [h.ready_early for h in result.horizons if h.ready_early is not None]
    return {
        "ready": sum(1 for x in ready if x >= 0),
        "later": len(ready),
        "latest": min(ready) if ready else None,
        "verdict": result.verdict,
    }


def choice_cost(name: str) -> dict[str, Any]:
    """CPU seconds of a cold run with the default choice, and with its count given."""
    spec = NETWORKS[name][0] if name in NETWORKS else name
    network = _network(spec)
    t0 = time.process_time()
    chosen = certify_network(network, BoundSettings())
    t1 = time.process_time()
    steps = chosen.bounds.reach.steps
    given = certify_network(network, BoundSettings(steps=steps))
    t2 = time.process_time()
    return {
        "steps": steps,
        "default": t1 - t0,
        "given": t2 - t1,
        "states_default": chosen.certificate["product_log10_states"],
        "states_given": given.certificate["product_log10_states"],
    }


def _row(label: str, figures: dict[str, float]) -> str:
    cells = " ".join(f"{figures.get(k, 0.0):8.3f}" for k, _, _ in COLUMNS)
    return f"  {label:<10} {cells} {figures.get('certify+check', 0.0):9.3f}"


def _print_network(name: str, out: dict[str, Any], old: dict[str, Any] | None) -> None:
    header = " ".join(f"{k:>8}" for k, _, _ in COLUMNS)
    print(f"{name} ({out['agents']} agents, {out['horizons']} horizons)")
    print(f"  {'':<10} {header} {'cert+chk':>9}")
    for mode in ("cold", "warm"):
        if out[mode]:
            print(_row(mode, out[mode]))
        if old is not None and old.get(mode):
            print(_row(f"{mode} (old)", old[mode]))
    if out["states"]:
        print("  log10 states per horizon: " + " ".join(f"{s:.2f}" for s in out["states"]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="only these networks")
    parser.add_argument("--horizons", type=int, default=3, help="horizons per network")
    parser.add_argument("--no-realtime", action="store_true", help="pipelined plans unpaced")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    parser.add_argument("--against", type=Path, default=None, help="figures of another commit")
    parser.add_argument("--skip-pipeline", action="store_true", help="no pipelined plans")
    parser.add_argument("--skip-choice", action="store_true", help="no choice comparison")
    args = parser.parse_args()
    stages = Stages()
    install(stages)
    old = json.loads(args.against.read_text()) if args.against else {}
    names = args.only or list(NETWORKS)
    figures: dict[str, Any] = {"networks": {}, "pipelined": {}, "choice": {}}
    misses: list[str] = []

    def verdict(ok: bool, text: str) -> None:
        print(f"{'PASS' if ok else 'MISS'}: {text}")
        if not ok:
            misses.append(text)

    for name in names:
        if name not in NETWORKS:
            continue
        out = run_network(name, stages, args.horizons)
        figures["networks"][name] = out
        before = old.get("networks", {}).get(name)
        _print_network(name, out, before)
        warm = out["warm"].get("certify+check", out["cold"].get("certify+check", 0.0))
        cold = out["cold"].get("certify+check", 0.0)
        if name in WARM_TARGET:
            verdict(warm <= WARM_TARGET[name], f"{name} later horizon {warm:.3f} s "
                    f"(target {WARM_TARGET[name]:g} s)")  # fmt: skip
            verdict(cold <= COLD_OVER_WARM * warm, f"{name} cold {cold:.3f} s "
                    f"<= {COLD_OVER_WARM:g} x warm")  # fmt: skip
        if name in THROUGHPUT and before is not None:
            then = before["warm"].get("certify+check") or before["cold"]["certify+check"]
            gain = then / max(warm, 1e-9)
            verdict(gain >= THROUGHPUT[name], f"{name} {warm:.2f} s against {then:.2f} s "
                    f"({gain:.2f}x, target {THROUGHPUT[name]:g}x)")  # fmt: skip
        print(flush=True)
    if not args.skip_pipeline:
        for name in PIPELINED:
            if name not in names:
                continue
            got = pipelined(name, max(args.horizons, 4), not args.no_realtime)
            figures["pipelined"][name] = got
            latest = "-" if got["latest"] is None else f"{got['latest']:+.2f} s"
            ready = f"{got['ready']}/{got['later']}"
            verdict(got["ready"] == got["later"], f"{name} pipelined: ready before their "
                    f"horizon {ready}, latest {latest} ({got['verdict']})")  # fmt: skip
    if not args.skip_choice:
        for name in [*[n for n in names if n in NETWORKS], "swing5"]:
            if args.only and name not in args.only:
                continue
            got = choice_cost(name)
            figures["choice"][name] = got
            ratio = got["default"] / max(got["given"], 1e-9)
            verdict(ratio <= CHOICE_OVER_GIVEN, f"{name} default choice {got['default']:.2f} s, "
                    f"--steps {got['steps']} {got['given']:.2f} s ({ratio:.2f}x; states "
                    f"{got['states_default']:.2f} / {got['states_given']:.2f})")  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=1) + "\n")
    return 1 if misses else 0


if __name__ == "__main__":
    sys.exit(main())
