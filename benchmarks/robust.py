"""What robustness costs: product states and run time under parameter ranges, initial balls
and safety margins.

Run:  python benchmarks/robust.py [--examples coupling drag consensus]

Three networks:

- ``coupling``: the built-in ``kuramoto_grid`` (9 agents), whose coupling gain k is in
  every pairwise term;
- ``drag``: six agents on a directed ring, each with its own drag c_i in an explicit f
  (a per-agent parameter);
- ``consensus``: the built-in ``consensus`` example (6 agents), for initial balls.

For each network a row per setting, one knob at a time from the nominal one: every
parameter as the range value * [1 - w, 1 + w] for w = 5% and 20% (networks with
parameters), every agent's x0_radius 0.05 and 0.2, and the safety margin 0.05 and 0.2.
Each row runs the whole certification (reach sets, bounds, design, certificate) in this
process and then the independent check, and prints log10 of the product system's states,
the ratio to the nominal row, the ratio the certificate itself records against its nominal
design (parameter ranges only), the run time (with the nominal design's share) and the
check time, and the check's verdict.
"""

from __future__ import annotations

import argparse
import copy
import inspect
import time
from collections.abc import Callable
from fractions import Fraction
from typing import Any

from certify.check import check_certificate
from certify.pipeline import certify_network
from dynamics import example_text, network_from_mapping, parse_spec_text

DRAG = """
name: drag
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
parameters: {c1: 0.1, c2: 0.15, c3: 0.2, c4: 0.1, c5: 0.15, c6: 0.2, k: 0.3}
agents:
"""


def _drag_text() -> str:
    rows = []
    for i in range(1, 7):
        j = i % 6 + 1
        angle = [(1, 0), (0.5, 0.866), (-0.5, 0.866), (-1, 0), (-0.5, -0.866), (0.5, -0.866)]
        x, y = angle[i - 1]
        rows.append(
            f"  - {{name: a{i}, x0: [{x}, {y}], v_max: 1, neighbors: [a{j}], "
            f'f: ["-c{i}*x + k*(x_a{j} - x)", "-c{i}*y + k*(y_a{j} - y)"]}}'
        )
    return DRAG + "\n".join(rows) + "\n"


def _mapping(name: str) -> dict[str, Any]:
    text = (
        _drag_text()
        if name == "drag"
        else example_text({"coupling": "kuramoto_grid", "consensus": "consensus"}[name])
    )
    from dynamics.spec import network_to_mapping

    return network_to_mapping(parse_spec_text(text, "yaml", name))


def _with_radius(spec: dict[str, Any], r: Fraction) -> dict[str, Any]:
    out = copy.deepcopy(spec)
    for agent in out["agents"]:
        agent["x0_radius"] = str(r)
    return out


def _source_with_ranges(name: str, w: Fraction) -> str:
    """The source text with every parameter written as a range (before substitution)."""
    text = (
        _drag_text()
        if name == "drag"
        else example_text({"coupling": "kuramoto_grid", "consensus": "consensus"}[name])
    )
    import yaml

    data = yaml.safe_load(text)
    params = data.get("parameters") or {}
    for key, value in params.items():
        v = Fraction(str(value))
        lo, hi = sorted((v * (1 - w), v * (1 + w)))
        params[key] = [str(lo), str(hi)]
    return yaml.safe_dump(data, sort_keys=False)


def _run(spec: Any, margin: Fraction) -> dict[str, Any]:
    network = spec if not isinstance(spec, dict) else network_from_mapping(spec, "benchmark")
    kwargs: dict[str, Any] = {}
    if margin:
        if "margin" not in inspect.signature(certify_network).parameters:
            raise SystemExit("this version of certify_network has no margin")
        kwargs["margin"] = margin
    start = time.perf_counter()
    run = certify_network(network, **kwargs)
    seconds = time.perf_counter() - start
    start = time.perf_counter()
    report = check_certificate(run.certificate)
    return {
        "states": run.certificate["product_log10_states"],
        "nominal_ratio": run.certificate.get("nominal_design", {}).get("log10_ratio"),
        "seconds": seconds,
        "stages": run.seconds,
        "check": time.perf_counter() - start,
        "ok": report.ok and run.certificate["verdict"] == "certified",
    }


def _rows(name: str) -> list[tuple[str, Callable[[], dict[str, Any]]]]:
    base = _mapping(name)
    rows: list[tuple[str, Callable[[], dict[str, Any]]]] = [
        ("nominal", lambda: _run(base, Fraction(0)))
    ]
    if base.get("parameters"):
        for w in (Fraction(5, 100), Fraction(20, 100)):
            text = _source_with_ranges(name, w)
            rows.append(
                (
                    f"parameters +-{int(w * 100)}%",
                    lambda text=text: _run(parse_spec_text(text, "yaml", name), Fraction(0)),
                )
            )
    for r in (Fraction(5, 100), Fraction(20, 100)):
        rows.append(
            (f"x0_radius {float(r):g}", lambda r=r: _run(_with_radius(base, r), Fraction(0)))
        )
    for m in (Fraction(5, 100), Fraction(20, 100)):
        rows.append((f"margin {float(m):g}", lambda m=m: _run(base, m)))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", nargs="+", default=["coupling", "drag", "consensus"])
    args = parser.parse_args()
    print(
        "| network | setting | log10 states | x nominal | vs nominal design | run s | "
        "of which nominal design s | check s | check |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.examples:
        nominal_states: float | None = None
        for label, run in _rows(name):
            out = run()
            if nominal_states is None:
                nominal_states = out["states"]
            ratio = out["states"] - nominal_states
            vs = f"10^{out['nominal_ratio']:.2f}" if out["nominal_ratio"] is not None else "-"
            print(
                f"| {name} | {label} | {out['states']:.2f} | 10^{ratio:.2f} | {vs} | "
                f"{out['seconds']:.1f} | {out['stages'].get('nominal', 0.0):.1f} | "
                f"{out['check']:.1f} | "
                f"{'VALID' if out['ok'] else 'FAILED'} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
