"""Planning benchmark: every built-in task (and the hand-written ones), solved and timed.

Run:  python benchmarks/plan.py [--only NAME ...] [--steps S]

Per task it runs :func:`certify.planning.plan` (each horizon certified, checked, planned and
executed) and prints: the verdict, the horizons it took, the wall time per horizon split into
certify / check / plan / execute, the plan's share of it, and the smallest distance to an
obstacle and between two agents (every pair, or the neighbours where the task says so) over
the whole run (observed on the executed trajectories).
Target: every task solved with no violation; planning at most 10% of a horizon for 100 agents.
Exit code 1 when a task is not solved.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import dynamics
from certify.bounds.compute import BoundSettings
from certify.planning import load_task, plan, task_names

HERE = Path(__file__).parent / "tasks"


def _cases() -> list[tuple[str, str, str]]:
    """(name, spec, task) for the built-in tasks and the hand-written ones in tasks/."""
    out = [(n, f"example:{n}", f"example:{n}") for n in task_names()]
    for spec in sorted(HERE.glob("*.spec.yaml")):
        name = spec.name[: -len(".spec.yaml")]
        out.append((name, str(spec), str(HERE / f"{name}.task.yaml")))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="only these tasks")
    parser.add_argument(
        "--steps", type=int, default=None, help="reach steps per horizon (default: chosen)"
    )
    args = parser.parse_args()
    failed = []
    print(
        f"{'task':<12} {'N':>4} {'verdict':<11} {'hor':>4} {'s/hor':>7} {'certify':>8} "
        f"{'check':>6} {'plan':>6} {'exec':>6} {'plan %':>7} {'min obst':>9} {'min pair':>8}"
    )
    for name, spec, task_file in _cases():
        if args.only and name not in args.only:
            continue
        network = dynamics.load_network(spec)
        task = load_task(task_file, network)
        start = time.perf_counter()
        result = plan(network, task, settings=BoundSettings(steps=args.steps))
        wall = time.perf_counter() - start
        hs = result.horizons
        total = {
            k: sum(h.seconds.get(k, 0.0) for h in hs)
            for k in ("certify", "check", "plan", "execute")
        }
        per = wall / max(1, len(hs))
        share = 100 * total["plan"] / max(1e-9, sum(total.values()))
        obst = min((h.min_obstacle_distance for h in hs), default=float("inf"))
        nbr = min((h.min_separation for h in hs), default=float("inf"))
        print(
            f"{name:<12} {len(network):>4} {result.verdict:<11} {len(hs):>4} {per:>7.1f} "
            f"{total['certify'] / len(hs):>8.2f} {total['check'] / len(hs):>6.2f} "
            f"{total['plan'] / len(hs):>6.2f} {total['execute'] / len(hs):>6.2f} {share:>6.1f}% "
            f"{obst:>9.3f} {nbr:>8.3f}",
            flush=True,
        )
        for line in result.stuck:
            print(f"  stuck: {line}")
        if result.stopped:
            print(f"  stopped: {result.stopped}")
        for v in result.violations:
            print(f"  violation: {v.text()}")
        if not result.ok:
            failed.append(name)
    if failed:
        print(f"not solved: {', '.join(failed)}")
        return 1
    print("every task solved with no violation")
    return 0


if __name__ == "__main__":
    sys.exit(main())
