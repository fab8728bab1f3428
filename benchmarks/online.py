"""Online horizons: sequential against pipelined certification, and the hand-over's cost.

Run:  python benchmarks/online.py [--only NAME ...] [--no-realtime]

For each plan example it runs :func:`certify.planning.plan` three times: cold (each horizon
certified from scratch once the previous one has ended), warm (the same, each later horizon's
choice of reach steps starting from the previous horizon's count) and pipelined (warm, and
horizon k+1 certified from the cells horizon k's plan ends in while horizon k runs), each
horizon lasting its duration in wall-clock seconds (``realtime``) unless ``--no-realtime``.
Per run it prints
the horizons, the certification time per horizon, how many certificates were ready before
their horizon began, the latest readiness (seconds early; negative: late) and the mean
log10 state count against the cold run's. Then, for ``example:consensus``, the time of
one ``certify_network`` against a horizon of :func:`certify.online.run_online` (the
hand-over adds a rounding ball, nothing else). Target: with pipeline and realtime, every
horizon of example:swap4 ready before it begins. Exit code 1 when that target is missed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import dynamics
from certify.bounds.compute import BoundSettings
from certify.online import run_online
from certify.pipeline import certify_network
from certify.planning import PlanResult, load_task, plan

CASES = ("swap4", "maze", "lattice100")


def _row(name: str, mode: str, result: PlanResult, base: float | None) -> tuple[str, float]:
    later = [h.ready_early for h in result.horizons if h.ready_early is not None]
    on_time = sum(1 for x in later if x >= 0)
    cert = sum(h.seconds["certify"] + h.seconds["check"] for h in result.horizons)
    states = sum(h.log10_states for h in result.horizons) / len(result.horizons)
    vs = "" if base is None else f"{states - base:+.2f}"
    latest = f"{min(later):+8.2f}" if later else "       -"
    line = (
        f"{name:<12} {mode:<10} {result.verdict:<12} {len(result.horizons):>3} "
        f"{cert / len(result.horizons):>8.2f} {on_time:>4}/{len(later):<4} {latest} "
        f"{states:>9.2f} {vs:>7}"
    )
    return line, states


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="only these examples")
    parser.add_argument("--no-realtime", action="store_true", help="horizons as fast as run")
    args = parser.parse_args()
    realtime = not args.no_realtime
    settings = BoundSettings()
    print(
        f"{'task':<12} {'mode':<10} {'verdict':<12} {'hor':>3} {'cert s/h':>8} "
        f"{'ready':>9} {'latest s':>8} {'log10 st':>9} {'vs cold':>7}"
    )
    missed = False
    for name in args.only or CASES:
        network = dynamics.load_network(f"example:{name}")
        task = load_task(f"example:{name}", network)
        base = None
        for mode in ("cold", "warm", "pipelined"):
            with tempfile.TemporaryDirectory() as tmp:
                result = plan(
                    network, task, Path(tmp), settings, realtime=realtime,
                    pipeline=mode == "pipelined", warm=mode != "cold",
                )  # fmt: skip
            line, states = _row(name, mode, result, base)
            base = states if base is None else base
            print(line, flush=True)
            if name == "swap4" and mode == "pipelined" and realtime:
                later = [h.ready_early for h in result.horizons if h.ready_early is not None]
                missed = missed or any(x < 0 for x in later) or not result.ok
    network = dynamics.load_network("example:consensus")
    t0 = time.perf_counter()
    certify_network(network, settings)
    run_s = time.perf_counter() - t0
    for warm in (False, True):
        with tempfile.TemporaryDirectory() as tmp:
            done = run_online(network, 3, Path(tmp), settings=settings, warm=warm)
        print(
            f"consensus: certify_network {run_s:.2f} s; online horizons "
            f"({'warm' if warm else 'cold'}) " + ", ".join(f"{h.seconds:.2f} s" for h in done)
        )
    if missed:
        print("TARGET MISSED: a pipelined horizon of example:swap4 was late")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
