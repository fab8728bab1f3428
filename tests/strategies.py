"""Shared hypothesis strategies: expression strings from the whitelist, and whole specs."""

from __future__ import annotations

import re
from fractions import Fraction
from typing import Any

from hypothesis import strategies as st

from dynamics.expressions import FUNCTIONS

NUMBERS = st.one_of(
    st.integers(-20, 20).map(str),
    st.fractions(min_value=-10, max_value=10, max_denominator=50).map(
        lambda q: f"({q.numerator}/{q.denominator})"
    ),
    st.decimals(min_value=-10, max_value=10, places=3, allow_nan=False).map(lambda d: f"({d})"),
)
SAFE_FUNCTIONS = [f for f in FUNCTIONS if f not in ("log", "sqrt")]


@st.composite
def expression_text(draw: st.DrawFn, names: list[str], depth: int = 3) -> str:
    """A random expression string over ``names`` from the whitelisted grammar."""
    if depth <= 0 or draw(st.booleans()):
        if names and draw(st.booleans()):
            return draw(st.sampled_from(names))
        return draw(NUMBERS)
    kind = draw(st.sampled_from(["bin", "bin", "call", "neg", "pow"]))
    if kind == "bin":
        op = draw(st.sampled_from(["+", "-", "*"]))
        return (
            f"({draw(expression_text(names, depth - 1))} {op} "
            f"{draw(expression_text(names, depth - 1))})"
        )
    if kind == "call":
        fn = draw(st.sampled_from(SAFE_FUNCTIONS))
        return f"{fn}({draw(expression_text(names, depth - 1))})"
    if kind == "neg":
        return f"-({draw(expression_text(names, depth - 1))})"
    exponent = draw(st.integers(1, 3))
    return f"({draw(expression_text(names, depth - 1))})**{exponent}"


@st.composite
def spec_mapping(draw: st.DrawFn) -> dict[str, Any]:
    """A random valid spec as a mapping (explicit f, template, or both)."""
    n = draw(st.integers(1, 3))
    state = ["x", "y", "z"][:n]
    count = draw(st.integers(1, 5))
    names = [f"ag{k}" for k in range(count)]
    T = draw(st.fractions(min_value="1/10", max_value=5, max_denominator=20))
    tau = T * draw(st.fractions(min_value="1/10", max_value="9/10", max_denominator=10))
    use_template = draw(st.booleans())
    spec: dict[str, Any] = {
        "name": draw(st.sampled_from(["net", "ring", "swarm_2"])),
        "state": state,
        "horizon": {"T": f"{T.numerator}/{T.denominator}", "tau": str(tau)},
        "parameters": {"k": draw(NUMBERS).strip("()")},
    }
    if draw(st.booleans()):
        spec["design"] = {"lambda": "1/2"}
    if use_template:
        own = [*state, "k"]
        nbr = [f"{c}_j" for c in state]
        spec["coupling"] = {"pair": [draw(expression_text(own + nbr, 2)) for _ in state]}
        if draw(st.booleans()):
            spec["coupling"]["self"] = [draw(expression_text(own, 2)) for _ in state]
    agents = []
    for k, name in enumerate(names):
        others = [m for m in names if m != name]
        neighbors = (
            draw(st.lists(st.sampled_from(others), unique=True, max_size=3)) if others else []
        )
        agent: dict[str, Any] = {
            "name": name,
            "x0": [draw(NUMBERS).strip("()") for _ in state],
            "v_max": str(draw(st.fractions(min_value="1/100", max_value=10, max_denominator=100))),
            "neighbors": neighbors,
        }
        if not use_template or draw(st.booleans()):
            symbols = [*state, "k"] + [f"{c}_{j}" for j in neighbors for c in state]
            agent["f"] = [draw(expression_text(symbols, 3)) for _ in state]
        if draw(st.booleans()):
            agent["lambda"] = str(draw(st.fractions(min_value="1/10", max_value="9/10")))
        agents.append(agent)
        del k
    spec["agents"] = agents
    return spec


#: Terms of the chain property test: g(d) for a difference, own or neighbour component d,
#: from the whole whitelist; rational ones have denominators bounded away from zero.
CHAIN_TERMS = [
    "sin({d})",
    "cos({d})",
    "tanh({d})",
    "atan({d})",
    "{d}/(1 + ({d})**2)",
    "cos({d})*({d})",
    "exp(-({d})**2)",
    "sqrt(1 + ({d})**2)",
    "abs({d})",
    "sinh({d})/(2 + cosh({d}))",
    "({d})**3/(3 + ({d})**4)",
    "tanh({d})/(1 + exp(-({d})))",
    "sin({d})*tanh({d})",
    "k*({d})",
]
SELF_TERMS = ["-0.1*{x}", "-0.1*({x})**3", "-0.05*abs({x})", "0.1*cos({x})", "-k*atan({x})"]


def _weight(draw: st.DrawFn, low: str = "1/20", high: str = "1/2") -> str:
    w = draw(st.fractions(min_value=low, max_value=high, max_denominator=40))
    sign = draw(st.sampled_from(["", "-"]))
    return f"{sign}{w.numerator}/{w.denominator}"


@st.composite
def chain_spec(draw: st.DrawFn) -> dict[str, Any]:
    """A random network for the whole chain: run, then check.

    State dimension 1 to 3, 1 to 6 agents, a random directed graph (agents without
    neighbours, cycles, chords), random x0, v_max, T, tau and lambda, explicit f or the
    coupling template, terms from :data:`CHAIN_TERMS` and :data:`SELF_TERMS`.
    """
    n = draw(st.integers(1, 3))
    state = ["x", "y", "z"][:n]
    count = draw(st.integers(1, 6))
    names = [f"a{k}" for k in range(count)]
    T = draw(st.fractions(min_value="1/5", max_value=1, max_denominator=20))
    tau = T * draw(st.fractions(min_value="1/5", max_value="4/5", max_denominator=10))
    spec: dict[str, Any] = {
        "name": "chain",
        "state": state,
        "horizon": {"T": str(T), "tau": str(tau)},
        "parameters": {"k": str(draw(st.fractions(min_value="1/20", max_value="3/10")))},
    }
    if draw(st.booleans()):
        spec["design"] = {"lambda": str(draw(st.sampled_from(["1/4", "1/2", "2/3"])))}
    use_template = draw(st.booleans())
    if use_template:
        term = draw(st.sampled_from(CHAIN_TERMS))
        spec["coupling"] = {
            "pair": [f"{_weight(draw)}*" + term.format(d=f"({c}_j - {c})") for c in state]
        }
        if draw(st.booleans()):
            own = draw(st.sampled_from(SELF_TERMS))
            spec["coupling"]["self"] = [own.format(x=c) for c in state]
    agents = []
    for name in names:
        others = [m for m in names if m != name]
        neighbors = (
            draw(st.lists(st.sampled_from(others), unique=True, max_size=3)) if others else []
        )
        agent: dict[str, Any] = {
            "name": name,
            "x0": [
                str(draw(st.fractions(min_value=-2, max_value=2, max_denominator=8))) for _ in state
            ],
            "v_max": str(draw(st.fractions(min_value="1/10", max_value=2, max_denominator=20))),
            "neighbors": neighbors,
        }
        if not use_template or draw(st.booleans()):
            rows = []
            for c in state:
                parts = (
                    [draw(st.sampled_from(SELF_TERMS)).format(x=c)] if draw(st.booleans()) else []
                )
                for j in neighbors:
                    arg = draw(st.sampled_from([f"({c}_{j} - {c})", f"{c}_{j}", c]))
                    parts.append(
                        f"{_weight(draw)}*" + draw(st.sampled_from(CHAIN_TERMS)).format(d=arg)
                    )
                if not parts:
                    parts.append(
                        f"{_weight(draw)}*" + draw(st.sampled_from(CHAIN_TERMS)).format(d=c)
                    )
                rows.append(" + ".join(parts))
            agent["f"] = rows
        if draw(st.booleans()):
            agent["lambda"] = str(
                draw(st.fractions(min_value="1/10", max_value="9/10", max_denominator=10))
            )
        agents.append(agent)
    spec["agents"] = agents
    return spec


def _uses(spec: dict[str, Any], name: str) -> bool:
    texts = [*spec.get("coupling", {}).get("pair", []), *spec.get("coupling", {}).get("self", [])]
    for agent in spec["agents"]:
        texts.extend(agent.get("f", []))
    return any(re.search(rf"\b{name}\b", t) for t in texts)


@st.composite
def robust_chain_spec(draw: st.DrawFn) -> dict[str, Any]:
    """A :func:`chain_spec` network made uncertain: k a range (when some f uses it) and
    random agents starting anywhere in a ball (x0_radius)."""
    spec = draw(chain_spec())
    k = Fraction(spec["parameters"]["k"])
    if _uses(spec, "k"):
        widen = draw(st.fractions(min_value="1/50", max_value="1/4", max_denominator=50))
        spec["parameters"]["k"] = [str(k * (1 - widen)), str(k * (1 + widen))]
    for agent in spec["agents"]:
        if draw(st.booleans()):
            agent["x0_radius"] = str(
                draw(st.fractions(min_value=0, max_value="1/4", max_denominator=20))
            )
    return spec


#: The whole function whitelist, with the operations defined only on part of the line.
ALL_FUNCTIONS = list(FUNCTIONS)


@st.composite
def full_expression_text(draw: st.DrawFn, names: list[str], depth: int = 3) -> str:
    """A random expression over ``names`` using the whole grammar: ``/``, ``log``, ``sqrt``,
    ``tan``, and integer, negative and fractional powers, as well as what
    :func:`expression_text` draws. Its domain may be a part of the space."""
    if depth <= 0 or draw(st.booleans()):
        if names and draw(st.booleans()):
            return draw(st.sampled_from(names))
        return draw(NUMBERS)
    kind = draw(st.sampled_from(["bin", "bin", "div", "call", "neg", "pow", "root"]))
    if kind in ("bin", "div"):
        op = "/" if kind == "div" else draw(st.sampled_from(["+", "-", "*"]))
        return (
            f"({draw(full_expression_text(names, depth - 1))} {op} "
            f"{draw(full_expression_text(names, depth - 1))})"
        )
    if kind == "call":
        fn = draw(st.sampled_from(ALL_FUNCTIONS))
        return f"{fn}({draw(full_expression_text(names, depth - 1))})"
    if kind == "neg":
        return f"-({draw(full_expression_text(names, depth - 1))})"
    if kind == "root":
        exponent = draw(st.sampled_from(["(1/2)", "(3/2)", "(-1/2)", "(1/3)", "(2/3)", "(-3/2)"]))
    else:
        exponent = str(draw(st.sampled_from([1, 2, 3, -1, -2])))
    return f"({draw(full_expression_text(names, depth - 1))})**{exponent}"
