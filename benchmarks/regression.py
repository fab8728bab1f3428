"""Regression benchmark: no network slower or with more states than the stored baseline.

Run:  python benchmarks/regression.py [--quick] [--only NAME ...] [--baseline FILE]
      python benchmarks/regression.py --write-baseline FILE   (store this code's figures)

The fixed set: the five built-in examples, the heterogeneous ring (agents that all differ)
at N = 100 and 1000, the swing-like 5-generator line and a 3-D lattice of degree 6 (see
``benchmarks/networks.py``; it runs with a budget of 2,000 boxes per bound). Per network it
runs ``certify run`` in process (bounds, design, certificate) and then the check, and prints:
wall and CPU seconds of each stage, boxes, log10 of the product state count, the reach steps,
and the worst and median gap of each bound; then the same figures of the baseline (which
names the commit that made it).
A network more than 10% slower (run or check, wall) or with more states than its baseline
fails the benchmark (exit code 1). ``--quick`` leaves out the 1000-agent ring.

The baseline can be written by an older commit's code: run this script with
``PYTHONPATH=<that checkout>`` and ``--write-baseline``; it only uses
:func:`certify.pipeline.certify_network` and :func:`certify.check.check_certificate`.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from networks import heterogeneous_ring, lattice3d, swing5

import dynamics
from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.format import certificate_json
from certify.pipeline import certify_network

BASELINE = Path(__file__).with_name("baseline.json")

#: Slower than the baseline by more than this fraction fails.
SLOWER = 0.10

#: Networks run with a smaller box budget than the default: each bound of the 3-D lattice is
#: a search in 21 dimensions, which at 20,000 boxes per bound takes tens of minutes.
BUDGETS = {"lattice3d": 2000}


#: The built-in examples of the fixed set (the planning examples have their own benchmark,
#: benchmarks/plan.py).
EXAMPLES = ("consensus", "formation", "kuramoto_grid", "platoon3d", "ring1000")


def _networks(quick: bool) -> dict[str, dynamics.Network]:
    out = {name: dynamics.load_network(f"example:{name}") for name in EXAMPLES}
    specs = [heterogeneous_ring(100), swing5(), lattice3d()]
    if not quick:
        specs.insert(1, heterogeneous_ring(1000))
    for spec in specs:
        out[spec["name"]] = dynamics.network_from_mapping(spec, spec["name"])
    return out


def _gaps(values: list[float]) -> dict[str, float | None]:
    finite = [v for v in values if v != float("inf")]
    return {
        "worst": max(values) if values and len(finite) == len(values) else None,
        "median": statistics.median(finite) if finite else None,
    }


def measure(network: dynamics.Network) -> dict[str, Any]:
    """One network's figures: times per stage, boxes, states, steps and gaps."""
    settings = BoundSettings(max_boxes=BUDGETS.get(network.name, 20_000))
    wall, cpu = time.perf_counter(), time.process_time()
    run = certify_network(network, settings)
    run_wall, run_cpu = time.perf_counter() - wall, time.process_time() - cpu
    text = certificate_json(run.certificate)
    wall, cpu = time.perf_counter(), time.process_time()
    report = check_certificate(json.loads(text))
    check_wall, check_cpu = time.perf_counter() - wall, time.process_time() - cpu
    # The check ``certify run`` does on its own certificate (covers its confirmation proved
    # are not proved twice); absent in code that predates it.
    run_check: float | None = None
    try:
        from certify.bounds.confirmation import ProvenCovers
    except ImportError:
        ProvenCovers = None
    if ProvenCovers is not None and getattr(run.bounds, "confirmation", None) is not None:
        wall = time.perf_counter()
        own = check_certificate(json.loads(text), ProvenCovers([run.bounds.confirmation]))
        run_check = round(time.perf_counter() - wall, 2)
        assert own.ok, [str(f) for f in own.failures]
    agents = run.bounds.agents
    stages = {k: round(v, 2) for k, v in run.seconds.items()}
    cpu_stages = getattr(run, "cpu_seconds", {}) or {}
    return {
        "agents": len(network),
        "run_wall": round(run_wall, 2),
        "run_cpu": round(run_cpu, 2),
        "check_wall": round(check_wall, 2),
        "check_cpu": round(check_cpu, 2),
        "run_check_wall": run_check,
        "stages_wall": stages,
        "stages_cpu": {k: round(v, 2) for k, v in cpu_stages.items()},
        "valid": bool(report.ok),
        "run_boxes": int(run.bounds.stats.get("boxes", 0)),
        "check_boxes": int(report.boxes),
        "log10_states": round(float(run.certificate["product_log10_states"]), 3),
        "steps": run.bounds.reach.steps,
        "gaps": {
            label: _gaps([getattr(a, attr).gap for a in agents])
            for label, attr in (("M", "M"), ("L_1", "L1"), ("L_2", "L2"))
        },
    }


def _commit() -> str:
    import certify

    root = Path(certify.__file__).resolve().parent.parent
    try:
        head = subprocess.run(  # noqa: S603 - a fixed git command
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],  # noqa: S607
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(  # noqa: S603 - a fixed git command
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],  # noqa: S607
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+changes" if dirty else "")


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.2f}%"


def _line(label: str, f: dict[str, Any]) -> str:
    gaps = "  ".join(f"{k} {_pct(g['worst'])}/{_pct(g['median'])}" for k, g in f["gaps"].items())
    stages = ", ".join(f"{k} {v:g}" for k, v in f["stages_wall"].items())
    cpu = ", ".join(f"{k} {v:g}" for k, v in f.get("stages_cpu", {}).items())
    return (
        f"  {label:<9} run {f['run_wall']:7.1f} s wall {f['run_cpu']:7.1f} s cpu ({stages})"
        + (f" cpu ({cpu})" if cpu else "")
        + f"\n  {'':<9} check {f['check_wall']:6.1f} s wall {f['check_cpu']:6.1f} s cpu"
        + (
            f" (in certify run: {f['run_check_wall']:.1f} s)"
            if f.get("run_check_wall") is not None
            else ""
        )
        + f"  {'VALID' if f['valid'] else 'INVALID'}  boxes run {f['run_boxes']} check "
        f"{f['check_boxes']}  states 10^{f['log10_states']:.2f}  steps {f['steps']}\n"
        f"  {'':<9} gaps worst/median: {gaps}"
    )


def compare(name: str, now: dict[str, Any], base: dict[str, Any] | None) -> list[str]:
    """The reasons ``now`` regresses against ``base`` (empty when it does not)."""
    if base is None:
        return []
    bad = []
    for key in ("run_wall", "check_wall"):
        if now[key] > (1 + SLOWER) * base[key] + 0.5:
            bad.append(f"{name}: {key} {now[key]:.1f} s against {base[key]:.1f} s")
    if now["log10_states"] > base["log10_states"] + 1e-3:
        bad.append(
            f"{name}: 10^{now['log10_states']:.2f} states against 10^{base['log10_states']:.2f}"
        )
    if not now["valid"]:
        bad.append(f"{name}: the certificate does not check")
    return bad


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="leave out the 1000-agent ring")
    parser.add_argument("--only", nargs="*", default=None, help="only these networks")
    parser.add_argument("--baseline", type=Path, default=BASELINE, help="baseline file")
    parser.add_argument("--write-baseline", type=Path, default=None, metavar="FILE")
    args = parser.parse_args()
    nets = _networks(args.quick)
    if args.only:
        nets = {k: v for k, v in nets.items() if k in args.only}
    stored: dict[str, Any] = {}
    if args.write_baseline is None and args.baseline.exists():
        stored = json.loads(args.baseline.read_text(encoding="utf-8"))
        print(f"baseline: {args.baseline} (made by commit {stored.get('commit', '?')})")
    figures: dict[str, Any] = {}
    failures: list[str] = []
    for name, network in nets.items():
        now = measure(network)
        figures[name] = now
        base = stored.get("networks", {}).get(name)
        print(f"{name} (N = {now['agents']})", flush=True)
        print(_line("now", now), flush=True)
        if base is not None:
            print(_line("baseline", base), flush=True)
            states = now["log10_states"] - base["log10_states"]
            print(
                f"  {'':<9} run x{now['run_wall'] / max(base['run_wall'], 1e-9):.2f}, check "
                f"x{now['check_wall'] / max(base['check_wall'], 1e-9):.2f}, states "
                f"{states:+.2f} orders",
                flush=True,
            )
        failures += compare(name, now, base)
    if args.write_baseline is not None:
        out = {"commit": _commit(), "python": sys.version.split()[0], "networks": figures}
        args.write_baseline.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.write_baseline}")
        return 0
    for line in failures:
        print(f"REGRESSION {line}")
    if not failures:
        print("no network slower (beyond 10%) or with more states than the baseline")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
