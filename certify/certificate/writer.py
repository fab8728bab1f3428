"""The certificate: a JSON document that an independent checker re-verifies.

Numbers are spelled so that they are exact: a JSON number is the binary64 value it spells
(the bounds' upper ends, d_max), a string is read with :class:`fractions.Fraction` (dt,
lambda, mu, radii, margin). The document is deterministic: the same spec gives
byte-identical JSON apart from the ``created`` timestamp.

A safety margin m > 0 is recorded as ``margin`` after ``objective``; a certificate without
it states margin 0 (the theorem's strict inequalities), so certificates of runs without a
margin are the same as before the field existed.
"""

from __future__ import annotations

import functools
import math
import platform
import sys
from collections.abc import Sequence
from datetime import UTC, datetime
from fractions import Fraction
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from certify.bounds.compute import AgentBounds, Bound, BoundsResult
from certify.bounds.reach import ReachSets
from certify.design.conditions import (
    AgentData,
    ConditionCheck,
    DesignCheck,
    DesignPoint,
    m_bold_float,
)
from certify.design.program import DesignResult
from certify.format import CONDITIONS, FORMAT, INFORMATIVE_FIELDS, spec_sha256
from certify.numbers import binary64_below
from dynamics import Agent, Network, format_exact, network_to_mapping

__all__ = ["build_certificate", "product_log10_states"]

#: The packages whose versions a certificate records, with the module each is imported as.
_PACKAGES = {
    "certify": "",
    "sympy": "sympy",
    "numpy": "numpy",
    "clarabel": "clarabel",
    "scipy": "scipy",
    "casadi": "casadi",
    "python-flint": "flint",
    "crival": "",
    "networkx": "networkx",
}


@functools.cache
def _versions() -> dict[str, str]:
    """The versions, each from its loaded module where it states one (a package's metadata
    is a search of the installation: about ten milliseconds a package), else from the
    metadata."""
    out = {"python": platform.python_version()}
    for name, module_name in _PACKAGES.items():
        loaded = sys.modules.get(module_name) if module_name else None
        stated = getattr(loaded, "__version__", None)
        if isinstance(stated, str):
            out[name] = stated
            continue
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return out


def _exact(q: Fraction) -> int | str:
    return format_exact(q)


def _number(q: Fraction) -> float | str:
    """``q`` as a JSON number when binary64 spells it exactly, else as an exact string."""
    x = float(q)
    return x if Fraction(x) == q else format_exact(q)


def _float(x: float) -> float | None:
    return x if math.isfinite(x) else None


_Box = dict[str, list[int | str]]


def _cover(b: Bound, box: _Box) -> dict[str, Any]:
    """A cover's record: its balls' radii, the parameter box it covers (if any), the tree."""
    out: dict[str, Any] = {"domain_radii": [_exact(r) for r in b.radii]}
    if box:
        out["domain_parameters"] = box
    out["tree"] = b.tree
    return out


def _bound(b: Bound, box: _Box, neighbors: Sequence[str] = ()) -> dict[str, Any]:
    """A bound's record: its ends, witness and stop, and what proves its upper end (its
    cover, or for L_1 by block rows and L_2 by term sums each neighbour's part with its own
    cover)."""
    out: dict[str, Any] = {
        "lower": b.lower,
        "upper": b.upper,
        "gap": _float(b.gap),
        "witness": list(b.witness),
        "boxes": b.boxes,
        "stopped": b.stopped,
    }
    if b.form == "joint":
        return out | {"cover": _cover(b, box)}
    blocks = [
        {
            "neighbor": j,
            "variables": "difference" if "~" in row.form else "states",
            "upper": row.upper,
            "boxes": row.boxes,
            "cover": _cover(row, box),
        }
        for j, row in zip(neighbors, b.blocks, strict=True)
    ]
    return out | {"form": b.form, "blocks": blocks}


def parameter_box(network: Network, agent: Agent) -> _Box:
    """The ranges of the uncertain parameters of ``agent``, as the certificate writes them."""
    return {
        p: [_exact(network.ranges[p][0]), _exact(network.ranges[p][1])]
        for p in agent.parameter_names
    }


def product_log10_states(network: Network, radii: list[Fraction], d: list[Fraction]) -> float:
    """log10 of the product of per-agent cell counts: vol(R_i) / (d_i / sqrt(n))^n each."""
    n = network.n
    ball = math.pi ** (n / 2) / math.gamma(n / 2 + 1)
    total = 0.0
    for r, di in zip(radii, d, strict=True):
        cells = max(1.0, ball * float(r) ** n / (float(di) / math.sqrt(n)) ** n)
        total += math.log10(cells)
    return total


def _conditions(check: DesignCheck, agent: str) -> dict[str, Any]:
    out = {}
    by_name = check.of_agent(agent)
    for name in CONDITIONS:
        c = by_name[name]
        slack = c.slack
        out[c.name] = {
            "bound": binary64_below(c.bound) if c.bound.is_finite() else None,
            "slack": binary64_below(slack) if slack.is_finite() else None,
            "holds": c.holds,
        }
    return out


def _failure(c: ConditionCheck) -> dict[str, Any]:
    """A failed condition and a rigorous upper bound of its slack at the safety margin.

    The slack is (1 - m) bound - value (bound - value without a margin), negative here.
    """
    slack = c.margin_slack
    return {
        "agent": c.agent,
        "condition": c.name,
        "slack": -binary64_below(-slack) if slack.is_finite() else None,
    }


def _agent_record(
    i: int,
    agent: Agent,
    ab: AgentBounds,
    data: list[AgentData],
    point: DesignPoint,
    check: DesignCheck,
    reach: ReachSets,
    box: _Box,
) -> dict[str, Any]:
    """Agent i's part of the certificate (``box``: its parameter ranges, if any)."""
    a = data[i]
    mb = m_bold_float(data, i)
    mub = math.sqrt(sum(float(point.mu[(j, i)]) ** 2 for j in a.neighbors))
    steps = [
        {
            "radius_start": _exact(reach.radii[i][k]),
            "rate": _exact(reach.rates[i][k]),
            "proof_radius": _exact(reach.proof_radii[i][k]),
            "cover": _cover(reach.proofs[i][k], box) if reach.proofs[i][k] is not None else None,
        }
        for k in range(reach.steps)
    ]
    out: dict[str, Any] = {"name": agent.name, "x0": [_exact(v) for v in agent.x0]}
    if agent.x0_radius != 0:  # absent when 0, so certificates of point starts are unchanged
        out["x0_radius"] = _exact(agent.x0_radius)
    return out | {
        "v_max": _exact(agent.v_max),
        "lambda": _exact(point.lam[i]),
        "neighbors": list(agent.neighbors),
        # Exactly as designed: a user's design may give d_max that no binary64 spells, and
        # the checker compares d_max(j) <= mu(j, i) d_max(i) exactly.
        "d_max": _number(point.d_max[i]),
        "r": _exact(point.lam[i] * agent.v_max * point.dt),
        "reach": {"R": ab.reach.to_json(), "inflated": ab.inflated.to_json()},
        "reach_steps": steps,
        "M": _bound(ab.M, box),
        "L1": _bound(ab.L1, box, agent.neighbors),
        "L2": _bound(ab.L2, box, agent.neighbors),
        "M_bold": mb,
        "mu_bold": mub,
        "conditions": _conditions(check, agent.name),
    }


def build_certificate(
    network: Network,
    bounds: BoundsResult,
    data: list[AgentData],
    point: DesignPoint,
    check: DesignCheck,
    objective: str,
    design: DesignResult | None = None,
    command: str = "",
) -> dict[str, Any]:
    """The certificate for ``point``; ``verdict`` is "certified" exactly when ``check.ok``."""
    spec = network_to_mapping(network)
    reach = bounds.reach
    T, tau = network.T, network.tau
    agents = [
        _agent_record(i, agent, ab, data, point, check, reach, parameter_box(network, agent))
        for i, (agent, ab) in enumerate(zip(network.agents, bounds.agents, strict=True))
    ]
    mu = [
        {"from": network.agents[j].name, "to": network.agents[i].name, "value": _exact(value)}
        for (j, i), value in sorted(point.mu.items(), key=lambda kv: (kv[0][1], kv[0][0]))
    ]
    radii = [ab.reach.radius for ab in bounds.agents]
    states = product_log10_states(network, radii, list(point.d_max))
    cert: dict[str, Any] = {
        "format": FORMAT,
        "informative": list(INFORMATIVE_FIELDS),
        "created": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "verdict": "certified" if check.ok else "rejected",
        "tool": dict(_versions()),
        "command": command,
        "spec_sha256": spec_sha256(spec),
        "T": _exact(T),
        "tau": _exact(tau),
        "dt": _exact(point.dt),
        "ell": point.ell,
        "objective": objective,
        **({"margin": _exact(check.margin)} if check.margin else {}),
    }
    if network.ranges:
        # The claim holds for every parameter point of this box (and the spec says so too).
        cert["parameter_ranges"] = {
            k: {"lo": _exact(lo), "hi": _exact(hi)} for k, (lo, hi) in network.ranges.items()
        }
    cert |= {
        "reach_construction": {
            "kind": "growth-balls",
            "epsilon": _exact(reach.epsilon),
            "steps": reach.steps,
        },
        "bounds_settings": {
            "tol": bounds.settings.tol,
            "max_boxes": bounds.settings.max_boxes,
            "steps_choice": reach.choice,
            **(
                {"deadline_s": bounds.settings.deadline, "deadline_hit": bounds.deadline_hit}
                if bounds.settings.deadline is not None
                else {}
            ),
        },
        "cycle_certificate": "potentials p_i = d_max(i): p_j <= mu(j,i) p_i on every edge",
        "product_log10_states": states,
        "agents": agents,
        "mu": mu,
        "failed": [_failure(c) for c in check.failed()]
        + ([] if check.edges_ok else [{"agent": "", "condition": "edges", "slack": None}])
        + ([] if check.dt_ok else [{"agent": "", "condition": "dt < tau", "slack": None}]),
    }
    if design is not None:
        cert |= _design_search(network, design, radii, states)
    cert["spec"] = spec
    return cert


def _design_search(
    network: Network, design: DesignResult, radii: list[Any], states: float
) -> dict[str, Any]:
    """The informative fields of the design search: the objective per ell, the solves, and
    the paper's default design for comparison."""
    out: dict[str, Any] = {
        "design_search": {
            "by_ell": {str(k): v for k, v in design.by_ell.items()},
            "solves": design.solves,
        }
    }
    if design.default is not None:
        d0 = design.default.d_max[0]
        default_states = product_log10_states(network, radii, list(design.default.d_max))
        out["default_design"] = {
            "ell": design.default.ell,
            "d_max": float(d0),
            "product_log10_states": default_states,
            "log10_ratio": default_states - states,
        }
    return out
