"""Spec files: YAML, JSON and TOML descriptions of a network, all with one schema.

The schema (names are a public contract)::

    name: ring4
    state: [x, y]
    horizon: {T: 1.0, tau: 0.25}
    parameters: {k: 0.8, c: [0.9, 1.1]}  # optional; a range [lo, hi] (or {lo: .., hi: ..})
                                          # makes the certificate hold for every value in it
    design: {lambda: 0.5}                 # optional
    coupling:                             # optional: f_i = self + sum_j pair
      pair: ["k*sin(x_j - x)", "k*sin(y_j - y)"]
      self: ["-0.1*x", "-0.1*y"]          # optional
      domain: ["x_j - x + 2 > 0"]         # optional: where s and p are defined
    agents:
      - name: a1
        x0: [0.0, 0.0]
        x0_radius: 0.05                   # optional: start anywhere within 0.05 of x0
        v_max: 1.0
        neighbors: [a2, a4]               # optional, ordered
        f: ["k*(x_a2 - x)", "k*(y_a2 - y)"]   # optional when coupling is given
        domain: ["x > 0"]                 # optional, with f: where f is defined
        lambda: 0.4                       # optional

Numeric literals are read exactly as written (``0.1`` is 1/10); strings such as ``"1/3"``
are exact too. Expressions are parsed by :mod:`dynamics.expressions`, never evaluated.

``domain`` lists conditions ``g > 0``, ``g >= 0`` or ``g != 0`` under which f is defined
(:mod:`dynamics.domain`). The conditions of the operations in f as written (``log``,
``sqrt``, division, roots, ``tan``) are always added; a written spec states those that its
normalised f no longer shows (``x/x`` is written ``1`` with ``domain: ["x != 0"]``).
"""

from __future__ import annotations

import difflib
import json
import re
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any

import sympy
import yaml

from dynamics.agent import Agent, check_identifier, check_name
from dynamics.coupling import ExplicitDynamics, PairwiseCoupling
from dynamics.domain import DomainCondition
from dynamics.errors import ModelError, SpecError
from dynamics.expressions import expression_text, parse_condition, parse_expression
from dynamics.network import Network, check_state
from dynamics.numbers import as_written, format_exact, to_exact
from dynamics.spec_text import FORMATS, read_file, read_mapping, read_text
from dynamics.symbols import TEMPLATE_NEIGHBOR, neighbor_symbols, own_symbols, symbol, symbol_name

__all__ = [
    "EXAMPLE_PREFIX",
    "FORMATS",
    "did_you_mean",
    "dump_spec",
    "example_names",
    "example_text",
    "load_network",
    "network_from_mapping",
    "network_to_mapping",
    "parse_spec_text",
    "read_mapping",
]

#: Prefix naming a built-in example instead of a file: ``example:ring4``.
EXAMPLE_PREFIX = "example:"

_TOP_KEYS = ("name", "state", "horizon", "parameters", "design", "coupling", "agents")
_AGENT_KEYS = ("name", "x0", "x0_radius", "v_max", "neighbors", "f", "domain", "lambda")
_COUPLING_KEYS = ("pair", "self", "domain")


def parse_spec_text(text: str, fmt: str = "yaml", source: str = "<string>") -> Network:
    """Build a network from spec text in format ``fmt`` (``yaml``, ``json`` or ``toml``)."""
    return network_from_mapping(read_text(text, fmt, source), source)


def example_names() -> list[str]:
    """Names of the built-in example networks."""
    folder = resources.files("dynamics") / "examples"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def example_text(name: str) -> str:
    """The spec text of built-in example ``name``."""
    if name not in example_names():
        raise SpecError(
            f"{EXAMPLE_PREFIX}{name}",
            "",
            f"there is no built-in example {name!r}; available: {', '.join(example_names())}.",
        )
    return (resources.files("dynamics") / "examples" / f"{name}.yaml").read_text("utf-8")


def load_network(spec: str | Path) -> Network:
    """Load a network from a spec file path or ``example:NAME``.

    Raises
    ------
    SpecError
        For an unreadable file or an invalid spec, naming the file and the field.
    """
    text_spec = str(spec)
    if text_spec.startswith(EXAMPLE_PREFIX):
        name = text_spec[len(EXAMPLE_PREFIX) :]
        return parse_spec_text(example_text(name), "yaml", text_spec)
    path = Path(spec)
    text, fmt = read_file(path)
    return parse_spec_text(text, fmt, str(path))


# -- from a mapping to a Network ------------------------------------------------------


def _mapping(
    value: object, where: str, keys: tuple[str, ...], required: tuple[str, ...]
) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ModelError(
            where, f"expected a mapping with keys {', '.join(keys)}, got {_kind(value)}."
        )
    for key in value:
        if key not in keys:
            hint = did_you_mean(str(key), keys)
            raise ModelError(
                where, f"unknown key {key!r}{hint}; expected one of {', '.join(keys)}."
            )
    for key in required:
        if key not in value:
            raise ModelError(where, f"the required key {key!r} is missing.")
    return value


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """`` (did you mean 'a2'?`` when one of ``choices`` is close to ``word``, else ``''``."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _kind(value: object) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}" if len(value) < 40 else "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, Mapping):
        return "a mapping"
    return as_written(value)


def _list(value: object, where: str, what: str) -> list[Any]:
    if not isinstance(value, list):
        raise ModelError(where, f"expected a list of {what}, got {_kind(value)}.")
    return value


def _rational(value: Fraction) -> sympy.Rational:
    return sympy.Rational(value.numerator, value.denominator)


def network_from_mapping(data: object, source: str = "<mapping>") -> Network:
    """Validate a parsed spec (nested dicts and lists) and build the :class:`Network`.

    Raises
    ------
    SpecError
        Naming ``source`` and the offending field, for example
        ``ring.yaml: agents[0].neighbors[1]: 'a9' is not an agent.``
    """
    try:
        return _build(data)
    except ModelError as exc:
        raise SpecError(source, exc.field, exc.message) from None


def _build(data: object) -> Network:
    if data is None:
        raise ModelError("", "the spec is empty.")
    if isinstance(data, Mapping) and str(data.get("format", "")).startswith("certify-"):
        kind = str(data["format"]).split("/")[0].removeprefix("certify-")
        raise ModelError(
            "",
            f"this is a {kind} file ({data['format']}), not a network spec; 'certify check' "
            "verifies a certificate and 'certify report' renders it.",
        )
    top = _mapping(data, "", _TOP_KEYS, ("name", "state", "horizon", "agents"))
    state = check_state(top["state"])
    horizon = _mapping(top["horizon"], "horizon", ("T", "tau"), ("T", "tau"))
    params, ranges = _parameters(top.get("parameters") or {})
    design = _mapping(top.get("design") or {}, "design", ("lambda",), ())
    names_raw = _list(top["agents"], "agents", "agents")
    agent_names = [a.get("name") if isinstance(a, Mapping) else None for a in names_raw]
    _check_agent_names(agent_names)  # names first: neighbour checks rely on them
    param_names: dict[str, sympy.Expr] = {k: _rational(v) for k, v in params.items()}
    param_names.update({k: symbol(k) for k in ranges})
    coupling = None
    if top.get("coupling") is not None:
        raw = _mapping(top["coupling"], "coupling", _COUPLING_KEYS, ("pair",))
        try:
            coupling = PairwiseCoupling.from_text(
                state,
                raw["pair"],
                raw.get("self"),
                parameters=params,
                domain=raw.get("domain") or [],
                uncertain=tuple(ranges),
            )
        except ModelError as exc:
            raise exc.within("coupling") from None
    known = frozenset(a for a in agent_names if isinstance(a, str))
    agents = []
    for k, raw_agent in enumerate(names_raw):
        where = f"agents[{k}]"
        try:
            agents.append(
                _build_agent(raw_agent, state, param_names, coupling, known, design, tuple(ranges))
            )
        except ModelError as exc:
            err = exc.within(where)
            name = raw_agent.get("name") if isinstance(raw_agent, Mapping) else None
            if isinstance(name, str) and name.isprintable():
                err = type(err)(err.field, f"{err.message.rstrip('.')} (agent {name!r}).")
            raise err from None
    return Network(
        name=_str(top["name"], "name"),
        state=state,
        agents=tuple(agents),
        T=to_exact(horizon["T"], "horizon.T"),
        tau=to_exact(horizon["tau"], "horizon.tau"),
        parameters=params,
        lam=None if design.get("lambda") is None else to_exact(design["lambda"], "design.lambda"),
        coupling=coupling,
        ranges=ranges,
    )


def _parameters(
    params_raw: object,
) -> tuple[dict[str, Fraction], dict[str, tuple[Fraction, Fraction]]]:
    """The spec's parameters: the numbers, and the ranges (a range of one point is that
    number)."""
    if not isinstance(params_raw, Mapping):
        raise ModelError(
            "parameters", f"expected a mapping from names to numbers, got {_kind(params_raw)}."
        )
    params: dict[str, Fraction] = {}
    ranges: dict[str, tuple[Fraction, Fraction]] = {}
    for key, value in params_raw.items():
        where = f"parameters.{key}"
        check_identifier(key, where, "parameter name")
        if isinstance(value, list | Mapping):
            lo, hi = _range(value, where)
            if lo < hi:
                ranges[str(key)] = (lo, hi)
            else:  # a range of one point is that number
                params[str(key)] = lo
        else:
            params[str(key)] = to_exact(value, where)
    return params, ranges


def _check_agent_names(agent_names: Sequence[object]) -> None:
    """Every given agent name valid and used once."""
    first_use: dict[str, int] = {}
    for k, agent_name in enumerate(agent_names):
        if agent_name is None:
            continue
        check_name(agent_name, f"agents[{k}].name", "agent name")
        if agent_name in first_use:
            raise ModelError(
                f"agents[{k}].name",
                f"agent name {agent_name!r} is already used by agents[{first_use[agent_name]}].",
            )
        first_use[str(agent_name)] = k


def _range(value: object, where: str) -> tuple[Fraction, Fraction]:
    """An uncertain parameter's range, written ``[lo, hi]`` or ``{lo: .., hi: ..}``."""
    if isinstance(value, Mapping):
        spec = _mapping(value, where, ("lo", "hi"), ("lo", "hi"))
        lo_raw, hi_raw = spec["lo"], spec["hi"]
        names = (f"{where}.lo", f"{where}.hi")
    else:
        items = _list(value, where, "two numbers [lo, hi]")
        if len(items) != 2:
            raise ModelError(where, f"a range is [lo, hi], got a list of {len(items)} items.")
        lo_raw, hi_raw = items
        names = (f"{where}[0]", f"{where}[1]")
    lo, hi = to_exact(lo_raw, names[0]), to_exact(hi_raw, names[1])
    if lo > hi:
        raise ModelError(
            where, f"the range has lo = {float(lo):g} > hi = {float(hi):g}; write it as [lo, hi]."
        )
    return lo, hi


def _str(value: object, where: str) -> str:
    if not isinstance(value, str):
        raise ModelError(where, f"expected a name, got {_kind(value)}.")
    return value


def _build_agent(
    raw: object,
    state: tuple[str, ...],
    params: Mapping[str, sympy.Expr],
    coupling: PairwiseCoupling | None,
    known: frozenset[str],
    design: Mapping[str, Any],
    uncertain: tuple[str, ...] = (),
) -> Agent:
    spec = _mapping(raw, "", _AGENT_KEYS, ("name", "x0", "v_max"))
    name = _str(spec["name"], "name")
    neighbors = spec.get("neighbors")
    neighbors = [] if neighbors is None else _list(neighbors, "neighbors", "agent names")
    for m, j in enumerate(neighbors):
        if not isinstance(j, str):
            raise ModelError(f"neighbors[{m}]", f"expected an agent name, got {_kind(j)}.")
        if j not in known:  # reported before f, whose symbols would otherwise fail first
            raise ModelError(
                f"neighbors[{m}]", f"{j!r} is not an agent{did_you_mean(j, sorted(known))}."
            )
    x0 = _list(spec["x0"], "x0", "numbers")
    if "f" in spec and spec["f"] is not None:
        texts = _list(spec["f"], "f", "expression strings")
        if len(texts) != len(state):
            raise ModelError(
                "f",
                f"has {len(texts)} components but the state has {len(state)} ({', '.join(state)}).",
            )
        names: dict[str, sympy.Expr] = dict(params)
        names.update(zip(state, own_symbols(state), strict=True))
        valid_neighbors = [j for j in neighbors if isinstance(j, str) and j.isprintable()]
        for j in valid_neighbors:
            names.update({str(s): s for s in neighbor_symbols(state, j)})
        explain = _explainer(name, state, neighbors, known, sorted(names))
        conditions: list[DomainCondition] = []
        exprs = [
            parse_expression(t, names, field=f"f[{c}]", explain_unknown=explain, domain=conditions)
            for c, t in enumerate(texts)
        ]
        stated = spec.get("domain")
        for c, t in enumerate([] if stated is None else _list(stated, "domain", "conditions")):
            conditions.extend(parse_condition(t, names, field=f"domain[{c}]"))
        dynamics: ExplicitDynamics | PairwiseCoupling = ExplicitDynamics(exprs, conditions)
    elif spec.get("domain") is not None:
        raise ModelError(
            "domain", "applies to an explicit f; state a template's domain as coupling.domain."
        )
    elif coupling is not None:
        dynamics = coupling
    else:
        raise ModelError(
            "f", "the agent has no f and the spec has no coupling template; give one of them."
        )
    lam = spec.get("lambda")
    x0_radius = spec.get("x0_radius")
    return Agent(
        name=name,
        state=state,
        x0=tuple(x0),
        v_max=spec["v_max"],
        neighbors=tuple(neighbors),
        dynamics=dynamics,
        lam=None if lam is None else to_exact(lam, "lambda"),
        parameters=uncertain if not isinstance(dynamics, PairwiseCoupling) else (),
        x0_radius=Fraction(0) if x0_radius is None else to_exact(x0_radius, "x0_radius"),
    )


def _explainer(
    name: str,
    state: tuple[str, ...],
    neighbors: list[str],
    known: frozenset[str],
    candidates: Sequence[str] = (),
) -> Callable[[str], str | None]:
    pattern = re.compile(rf"^({'|'.join(map(re.escape, state))})_(\w+)$")
    spelled = {symbol_name(k): k for k in known}

    def explain(symbol_text: str) -> str | None:
        match = pattern.match(symbol_text)
        if not match:
            return f"unknown symbol '{symbol_text}'{did_you_mean(symbol_text, candidates)}."
        other = match.group(2)
        if other == TEMPLATE_NEIGHBOR and other not in spelled:
            first = symbol_name(neighbors[0]) if neighbors else "a2"
            return (
                f"'{symbol_text}' is a template symbol; in an explicit f name the neighbour, "
                f"as in {match.group(1)}_{first}."
            )
        if other == symbol_name(name):
            return f"'{symbol_text}' names the agent's own component; write '{match.group(1)}'."
        if other in spelled:
            listed = ", ".join(neighbors) if neighbors else "none"
            return (
                f"'{symbol_text}' is a component of agent {spelled[other]!r}, which is not a "
                f"neighbour (neighbors: {listed})."
            )
        hint = did_you_mean(symbol_text, candidates)
        return f"unknown symbol '{symbol_text}': {other!r} is not an agent{hint}."

    return explain


# -- from a Network back to a mapping -------------------------------------------------


def network_to_mapping(network: Network) -> dict[str, Any]:
    """The normalised spec of ``network``: plain dicts, lists, ints and strings.

    Exact numbers are spelled as ``int`` or as strings (``"0.25"``, ``"1/3"``) so that
    every format reads them back exactly; parameters are already substituted in every
    expression and kept for reference.
    """
    out: dict[str, Any] = {"name": network.name, "state": list(network.state)}
    out["horizon"] = {"T": format_exact(network.T), "tau": format_exact(network.tau)}
    if network.parameters or network.ranges:
        values: dict[str, Any] = {k: format_exact(v) for k, v in network.parameters.items()}
        values.update(
            {k: [format_exact(lo), format_exact(hi)] for k, (lo, hi) in network.ranges.items()}
        )
        out["parameters"] = values
    if network.lam is not None:
        out["design"] = {"lambda": format_exact(network.lam)}
    if network.coupling is not None:
        template = network.coupling
        coupling: dict[str, Any] = {"pair": [expression_text(e) for e in template.pair]}
        if any(e != 0 for e in template.self_term):
            coupling["self"] = [expression_text(e) for e in template.self_term]
        hidden = _hidden_conditions([*template.pair, *template.self_term], template.domain)
        if hidden:
            coupling["domain"] = hidden
        out["coupling"] = coupling
    agents = []
    for agent in network.agents:
        entry: dict[str, Any] = {
            "name": agent.name,
            "x0": [format_exact(v) for v in agent.x0],
        }
        if agent.x0_radius != 0:  # absent when 0: specs without it normalise as before
            entry["x0_radius"] = format_exact(agent.x0_radius)
        entry["v_max"] = format_exact(agent.v_max)
        entry["neighbors"] = list(agent.neighbors)
        if not (agent.uses_template and agent.dynamics == network.coupling):
            entry["f"] = [expression_text(e) for e in agent.f]
            if isinstance(agent.dynamics, ExplicitDynamics):
                hidden = _hidden_conditions(list(agent.f), agent.dynamics.domain)
            else:  # a template other than the network's, written out explicitly
                hidden = _hidden_conditions(list(agent.f), agent.domain)
            if hidden:
                entry["domain"] = hidden
        if agent.lam is not None:
            entry["lambda"] = format_exact(agent.lam)
        agents.append(entry)
    out["agents"] = agents
    return out


def _hidden_conditions(
    exprs: list[sympy.Expr], conditions: tuple[DomainCondition, ...]
) -> list[str]:
    """The conditions that the printed expressions no longer show, as text."""
    shown: list[DomainCondition] = []
    for e in exprs:
        names = {str(s): s for s in e.free_symbols}
        parse_expression(expression_text(e), names, domain=shown)
    seen = {(c.expr, c.relation) for c in shown}
    return [c.text() for c in conditions if (c.expr, c.relation) not in seen]


def _plain_decimals(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain_decimals(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain_decimals(v) for v in value]
    if isinstance(value, str) and re.fullmatch(r"-?\d+\.\d+", value):
        as_float = float(value)
        if Fraction(repr(as_float)) == Fraction(value):
            return as_float
    return value


def dump_spec(network: Network, fmt: str = "yaml") -> str:
    """Spec text of ``network`` in ``fmt`` (``yaml`` or ``json``) that loads back equal."""
    data = network_to_mapping(network)
    if fmt == "yaml":
        # The exact YAML reader takes a float literal as the decimal it spells, so a finite
        # decimal whose shortest float spelling is the same decimal can be written unquoted.
        plain = _plain_decimals(data)
        return str(yaml.safe_dump(plain, sort_keys=False, default_flow_style=None, width=100))
    if fmt == "json":
        return json.dumps(data, indent=2) + "\n"
    raise ValueError(f"cannot write spec format {fmt!r}; use yaml or json.")
