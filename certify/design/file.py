"""Design files: a discretization the user already has, to be verified (check mode).

Schema (YAML, JSON or TOML; numbers read exactly as in spec files)::

    dt: 0.05            # or  ell: 5  (dt = T / ell)
    d_max: {a1: 0.01, a2: 0.012}          # every agent
    lambda: {a1: 0.4}                     # optional; default: the spec's lambda (or 0.5)
    mu: [{from: a2, to: a1, value: 1.2}]  # optional; default d_max(j) / d_max(i)
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from pathlib import Path

from certify.design.conditions import AgentData, DesignPoint
from dynamics import ModelError, Network, SpecError, read_mapping, to_exact

__all__ = ["load_design"]

_KEYS = ("dt", "ell", "d_max", "lambda", "mu")


def load_design(path: str | Path, network: Network, data: list[AgentData]) -> DesignPoint:
    """Read and validate a design file against ``network``.

    Raises
    ------
    SpecError
        Naming the file and field, for anything missing, malformed or inconsistent.
    """
    source = str(path)
    raw = read_mapping(path)
    try:
        return _build(raw, network, data)
    except ModelError as exc:
        raise SpecError(source, exc.field, exc.message) from None


def _build(raw: object, network: Network, data: list[AgentData]) -> DesignPoint:
    if not isinstance(raw, Mapping):
        raise ModelError("", "expected a mapping with keys dt (or ell), d_max, lambda, mu.")
    for key in raw:
        if key not in _KEYS:
            raise ModelError("", f"unknown key {key!r}; expected one of {', '.join(_KEYS)}.")
    if ("dt" in raw) == ("ell" in raw):
        raise ModelError("", "give exactly one of dt and ell.")
    if "ell" in raw:
        ell = raw["ell"]
        if isinstance(ell, bool) or not isinstance(ell, int) or ell < 1:
            raise ModelError("ell", f"must be a positive integer, got {ell!r}.")
        dt = network.T / ell
    else:
        dt = to_exact(raw["dt"], "dt")
        if dt <= 0:
            raise ModelError("dt", f"must be positive, got {float(dt):g}.")
        ratio = network.T / dt
        if ratio.denominator != 1:
            raise ModelError(
                "dt", f"must divide T = {float(network.T):g} exactly; T / dt = {float(ratio):g}."
            )
        ell = int(ratio)
    d_raw = raw.get("d_max")
    if not isinstance(d_raw, Mapping):
        raise ModelError("d_max", "expected a mapping from agent names to diameters.")
    d: list[Fraction] = []
    for name in network.names:
        if name not in d_raw:
            raise ModelError("d_max", f"agent {name!r} has no d_max.")
        value = to_exact(d_raw[name], f"d_max.{name}")
        if value <= 0:
            raise ModelError(f"d_max.{name}", f"must be positive, got {float(value):g}.")
        d.append(value)
    for name in d_raw:
        if name not in network.names:
            raise ModelError(f"d_max.{name}", f"{name!r} is not an agent.")
    lam_raw = raw.get("lambda") or {}
    if not isinstance(lam_raw, Mapping):
        raise ModelError("lambda", "expected a mapping from agent names to values in (0, 1).")
    lam = []
    for k, name in enumerate(network.names):
        value = to_exact(lam_raw[name], f"lambda.{name}") if name in lam_raw else data[k].lam
        if not 0 < value < 1:
            raise ModelError(
                f"lambda.{name}", f"must satisfy 0 < lambda < 1, got {float(value):g}."
            )
        lam.append(value)
    point = DesignPoint.from_diameters(ell, network.T, d, lam, data)
    mu = dict(point.mu)
    mu_raw = raw.get("mu") or []
    if not isinstance(mu_raw, list):
        raise ModelError("mu", "expected a list of {from, to, value}.")
    for k, entry in enumerate(mu_raw):
        where = f"mu[{k}]"
        if not isinstance(entry, Mapping) or set(entry) != {"from", "to", "value"}:
            raise ModelError(where, "expected {from: NAME, to: NAME, value: NUMBER}.")
        if entry["from"] not in network.names or entry["to"] not in network.names:
            raise ModelError(
                where, f"names an unknown agent: {entry['from']!r} -> {entry['to']!r}."
            )
        j, i = network.index(entry["from"]), network.index(entry["to"])
        if (j, i) not in mu:
            raise ModelError(
                where,
                f"({entry['from']}, {entry['to']}) is not an edge: "
                f"{entry['to']} does not read {entry['from']}.",
            )
        value = to_exact(entry["value"], f"{where}.value")
        if value <= 0:
            raise ModelError(f"{where}.value", f"must be positive, got {float(value):g}.")
        mu[(j, i)] = value
    return DesignPoint(ell, dt, tuple(lam), tuple(d), mu)
