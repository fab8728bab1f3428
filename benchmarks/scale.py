"""Scaling benchmark: the benchmark ring at N = 1000 and 10^4, end to end, on 1 and 2 workers.

Run:  python benchmarks/scale.py [--sizes 1000 10000] [--workers 1 2] [--transitions 100]

Each run is ``certify run SPEC --format json --workers K`` in a fresh process (bounds, design,
certificate and the default independent check; no Markdown or PDF report), timed from the
outside; the stage times are the ones the command prints. The peak memory is the largest
sum of the resident sets of the command and all its child processes (the Dask scheduler,
nannies and workers), sampled every 0.2 s. The certificates of the different worker counts
are compared byte for byte apart from ``created``. Then ``certify simulate`` of
``example:ring1000`` is timed on each worker count.

Targets (issue: run, check and simulate on a Dask cluster): N = 10^4 on 2 workers certified
and checked in at most 300 s and 6 GiB; speed-up of 2 workers over 1 at N = 10^4 at least
1.7; growth from N = 1000 to 10^4 on 2 workers at most 11x; simulation of example:ring1000
at least 10 transitions per second on 2 workers.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path

import psutil
from _rings import ring

import dynamics


@dataclass
class Measured:
    """One command's wall time, peak memory, exit code, output and stage times."""

    seconds: float
    peak_bytes: int
    code: int
    output: str
    stages: dict[str, float] = field(default_factory=dict)


def _tree_rss(process: psutil.Process) -> int:
    total = 0
    try:
        family = [process, *process.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0
    for p in family:
        with suppress(psutil.NoSuchProcess, psutil.AccessDenied):
            total += p.memory_info().rss
    return total


def measure(argv: list[str], cwd: Path | None = None) -> Measured:
    """Run ``certify ARGV`` in a fresh process; wall time and peak memory of its tree."""
    start = time.perf_counter()
    child = subprocess.Popen(  # noqa: S603 - our own command line
        [sys.executable, "-m", "certify", *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    watched = psutil.Process(child.pid)
    peak = [0]
    running = [True]

    def sample() -> None:
        while running[0]:
            peak[0] = max(peak[0], _tree_rss(watched))
            time.sleep(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    output, _ = child.communicate()
    running[0] = False
    sampler.join()
    seconds = time.perf_counter() - start
    stages = {}
    match = re.search(r"^times: (.*) \(total", output, re.MULTILINE)
    if match:
        for part in match.group(1).split(", "):
            name, value, _ = part.split(" ")
            stages[name] = float(value)
    return Measured(seconds, peak[0], child.returncode, output, stages)


def _without_created(path: Path) -> str:
    cert = json.loads(path.read_text("utf-8"))
    cert.pop("created", None)
    return json.dumps(cert, sort_keys=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[1000, 10000])
    parser.add_argument("--workers", type=int, nargs="*", default=[1, 2])
    parser.add_argument("--transitions", type=int, default=100)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="certify-scale-"))
    results: dict[tuple[int, int], Measured] = {}
    print(
        f"{'N':>6} {'workers':>7} {'wall s':>8} {'peak GiB':>8}  "
        "reach / bounds / design / certificate / check (s)   verdict",
        flush=True,
    )
    for size in args.sizes:
        spec = work / f"ring{size}.yaml"
        spec.write_text(dynamics.dump_spec(ring(size)), "utf-8")
        for k in args.workers:
            # The same relative output folder from a folder per worker count: the recorded
            # command is then the same too.
            folder = work / f"w{k}"
            folder.mkdir(exist_ok=True)
            argv = ["run", str(spec), "-o", f"ring{size}", "--format", "json", "--workers", str(k)]
            m = measure(argv, cwd=folder)
            results[(size, k)] = m
            stages = " / ".join(
                f"{m.stages.get(s, float('nan')):.1f}"
                for s in ("reach", "bounds", "design", "certificate", "check")
            )
            verdict = "VALID" if m.code == 0 and "VALID:" in m.output else f"exit {m.code}"
            print(
                f"{size:>6} {k:>7} {m.seconds:>8.1f} {m.peak_bytes / 2**30:>8.2f}  {stages}   "
                f"{verdict}",
                flush=True,
            )
            if m.code != 0:
                print(m.output[-3000:])
        files = [work / f"w{k}" / f"ring{size}" / "certificate.json" for k in args.workers]
        if len(files) > 1 and all(f.exists() for f in files):
            same = len({_without_created(f) for f in files}) == 1
            print(
                f"       N = {size}: certificates on {args.workers} workers "
                f"{'byte-identical apart from created' if same else 'DIFFER'}",
                flush=True,
            )
    print()
    big, small = max(args.sizes), min(args.sizes)
    if (big, 2) in results:
        m = results[(big, 2)]
        print(
            f"N = {big} on 2 workers: {m.seconds:.1f} s (target <= 300 s), peak "
            f"{m.peak_bytes / 2**30:.2f} GiB (target <= 6 GiB)"
        )
    if (big, 1) in results and (big, 2) in results:
        speed = results[(big, 1)].seconds / results[(big, 2)].seconds
        print(f"speed-up of 2 workers over 1 at N = {big}: {speed:.2f}x (target >= 1.7x)")
    if big != small and (big, 2) in results and (small, 2) in results:
        growth = results[(big, 2)].seconds / results[(small, 2)].seconds
        print(f"growth N = {small} -> {big} on 2 workers: {growth:.2f}x (target <= 11x)")
    if args.transitions > 0:
        cert_dir = work / "example-ring1000"
        made = measure(
            ["run", "example:ring1000", "-o", str(cert_dir), "--format", "json", "--workers", "2"]
        )
        if made.code != 0:
            print(made.output[-3000:])
            return
        for k in args.workers:
            sim = measure(
                ["simulate", str(cert_dir / "certificate.json"), "--transitions",
                 str(args.transitions), "--workers", str(k)]
            )  # fmt: skip
            match = re.search(r"seed \d+, ([0-9.]+) s", sim.output)
            inside = float(match.group(1)) if match else float("nan")
            print(
                f"simulate example:ring1000, {args.transitions} transitions on {k} worker(s): "
                f"{args.transitions / inside:.1f} transitions/s ({inside:.1f} s simulating, "
                f"{sim.seconds:.1f} s with start-up; target >= 10/s on 2 workers)"
                + ("" if sim.code == 0 else f"  exit {sim.code}")
            )


if __name__ == "__main__":
    main()
