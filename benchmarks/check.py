"""Benchmark of the independent checker against the run that produced each certificate.

Run:  python benchmarks/check.py [--sizes 100 1000] [--examples consensus ...]

For every built-in example and the benchmark ring at each size: the time of the run
(bounds with the checker's confirmation, design, certificate), the time of
``certify check`` on the written certificate, their ratio (target <= 1), the boxes the
checker re-verified and its speed in boxes per second.
"""

from __future__ import annotations

import argparse
import json
import time

from _rings import ring

import dynamics
from certify.check import check_certificate
from certify.format import certificate_json
from certify.pipeline import certify_network


def measure(label: str, network: dynamics.Network) -> tuple[float, float]:
    start = time.perf_counter()
    run = certify_network(network)
    produced = time.perf_counter() - start
    text = certificate_json(run.certificate)
    report = check_certificate(json.loads(text))
    status = "VALID" if report.ok else f"INVALID ({len(report.failures)} failures)"
    rate = report.boxes / report.seconds if report.seconds > 0 else float("inf")
    print(
        f"{label:<16} N={len(network):>5}  run {produced:7.2f} s  check {report.seconds:7.2f} s  "
        f"ratio {report.seconds / produced:5.2f}  boxes {report.boxes:>8}  "
        f"{rate:9.0f} boxes/s  {status}",
        flush=True,
    )
    return produced, report.seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[100, 1000])
    parser.add_argument("--examples", nargs="*", default=list(dynamics.example_names()))
    args = parser.parse_args()
    worst = 0.0
    for name in args.examples:
        produced, checked = measure(name, dynamics.load_network(f"example:{name}"))
        worst = max(worst, checked / produced)
    for size in args.sizes:
        produced, checked = measure("ring+chords", ring(size))
        worst = max(worst, checked / produced)
    print(f"largest ratio check / run: {worst:.2f} (target <= 1)")


if __name__ == "__main__":
    main()
