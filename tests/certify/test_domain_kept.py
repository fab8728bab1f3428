"""No network whose f is undefined somewhere on its sets is certified.

Template networks with isolated agents, parameter ranges, the coupling's own domain
conditions and constants built from identities (exact zeros that SymPy does not see) are
drawn at random. Each is either refused with one error (a spec error or "not certifiable")
or certified; a certified one must check, and f as the user wrote it, evaluated operation by
operation in mpmath (no SymPy simplification), must be defined at sampled points of every
agent's reach set for sampled parameter values.
"""

from __future__ import annotations

import ast
import json
import random
from typing import Any

import mpmath
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.errors import NotCertifiableError
from certify.pipeline import certify_network
from dynamics import SpecError, network_from_mapping

mpmath.mp.dps = 50

#: Self terms; several are undefined for part of the parameter range.
SELF = [
    "-x/2",
    "-x + 0.1*sqrt(k - 1/2)",
    "-x + 0.1*log(k + 1)",
    "-x + 0.1/(k - 1)",
    "-x + sqrt(k - 1)**2",
    "-x + 0.1*(cosh(1)**2 - sinh(1)**2)",
    "-x + 0.1/(cos(1)**2 + sin(1)**2)",
    "-x + log(cosh(1)**2 - sinh(1)**2)",
    "-x + sqrt(cos(1)**2 + sin(1)**2 - 1)",
    "-x + (cosh(2)**2 - sinh(2)**2 - 1)/(cosh(2)**2 - sinh(2)**2 - 1)",
    "-x + log(k*k + 1) - log(k*k + 1)",
]
PAIR = ["0.2*(x_j - x)", "0.1*sin(x_j - x)", "0.1*k*(x_j - x)", "0.1*(x_j - x)/(k + 2)"]
DOMAIN = [[], ["k - 1/4 > 0"], ["k + 1 != 0"], ["x + 100 > 0"]]
RANGES = [("-1", "0"), ("0", "2"), ("1/2", "1"), ("1", "3/2"), ("-1/2", "1/2")]


@st.composite
def template_network(draw: st.DrawFn) -> dict[str, Any]:
    count = draw(st.integers(2, 4))
    names = [f"a{k}" for k in range(count)]
    agents = []
    for k, name in enumerate(names):
        isolated = draw(st.booleans())
        others = [m for m in names if m != name]
        neighbors = (
            []
            if isolated
            else draw(st.lists(st.sampled_from(others), min_size=1, max_size=2, unique=True))
        )
        agents.append({"name": name, "x0": [str(k - 1)], "v_max": 1, "neighbors": neighbors})
    lo, hi = draw(st.sampled_from(RANGES))
    return {
        "name": "drawn",
        "state": ["x"],
        "horizon": {"T": "0.5", "tau": "0.25"},
        "parameters": {"k": [lo, hi]},
        "coupling": {
            "pair": [draw(st.sampled_from(PAIR))],
            "self": [draw(st.sampled_from(SELF))],
            "domain": draw(st.sampled_from(DOMAIN)),
        },
        "agents": agents,
    }


class UndefinedError(ValueError):
    """An operation of f as written is undefined at the point."""


def evaluate(text: str, env: dict[str, mpmath.mpf]) -> mpmath.mpf:
    """``text`` evaluated operation by operation in real mpmath arithmetic."""

    def ev(node: ast.AST) -> mpmath.mpf:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return mpmath.mpf(str(node.value))
        if isinstance(node, ast.Name):
            return env[node.id]
        if isinstance(node, ast.UnaryOp):
            return -ev(node.operand) if isinstance(node.op, ast.USub) else ev(node.operand)
        if isinstance(node, ast.BinOp):
            a, b = ev(node.left), ev(node.right)
            if isinstance(node.op, ast.Add):
                return a + b
            if isinstance(node.op, ast.Sub):
                return a - b
            if isinstance(node.op, ast.Mult):
                return a * b
            if isinstance(node.op, ast.Div):
                if abs(b) < mpmath.mpf(10) ** -40:
                    raise UndefinedError(text)
                return a / b
            if isinstance(node.op, ast.Pow):
                if b != int(b) and a < 0:
                    raise UndefinedError(text)
                return a**b
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            x = ev(node.args[0])
            name = node.func.id
            if name == "sqrt":
                if x < -(mpmath.mpf(10) ** -40):
                    raise UndefinedError(text)
                return mpmath.sqrt(max(x, 0))
            if name == "log":
                if x < mpmath.mpf(10) ** -40:
                    raise UndefinedError(text)
                return mpmath.log(x)
            return getattr(mpmath, name)(x)
        raise AssertionError(ast.dump(node))

    return ev(ast.parse(text, mode="eval"))


def _conditions(text: str, env: dict[str, mpmath.mpf]) -> bool:
    body = ast.parse(text, mode="eval").body
    assert isinstance(body, ast.Compare)
    left = evaluate(ast.unparse(body.left), env)
    op = body.ops[0]
    return bool(
        left > 0 if isinstance(op, ast.Gt) else left >= 0 if isinstance(op, ast.GtE) else left != 0
    )


@settings(max_examples=12)
@given(spec=template_network(), seed=st.integers(0, 2**16))
def test_a_certified_template_network_is_defined_on_its_sets(
    spec: dict[str, Any], seed: int
) -> None:
    try:
        network = network_from_mapping(spec, "drawn")
        run = certify_network(network, BoundSettings(tol=0.2, max_boxes=400))
    except (SpecError, NotCertifiableError):
        return  # refused, with one error
    if not run.check.ok:
        return  # a rejected design certifies nothing
    cert = json.loads(json.dumps(run.certificate))
    report = check_certificate(cert)
    assert report.ok, [str(f) for f in report.failures]
    rng = random.Random(seed)  # noqa: S311 - sampling, not secrets
    lo, hi = (mpmath.mpf(v.numerator) / v.denominator for v in network.ranges["k"])
    radius = {
        a["name"]: mpmath.mpf(str(float(eval_fraction(a["reach"]["R"]["radius"]))))
        for a in cert["agents"]
    }
    coupling = spec["coupling"]
    for agent in spec["agents"]:
        for _ in range(8):
            k = lo + (hi - lo) * mpmath.mpf(rng.random())
            x = mpmath.mpf(agent["x0"][0]) + radius[agent["name"]] * mpmath.mpf(
                2 * rng.random() - 1
            )
            env = {"x": x, "k": k}
            evaluate(coupling["self"][0], env)  # raises UndefinedError where f is not defined
            for condition in coupling["domain"]:
                if "x_j" not in condition:
                    assert _conditions(condition, env), (condition, env)
            for j in agent["neighbors"]:
                xj = mpmath.mpf(next(a for a in spec["agents"] if a["name"] == j)["x0"][0])
                xj += radius[j] * mpmath.mpf(2 * rng.random() - 1)
                evaluate(coupling["pair"][0], {**env, "x_j": xj})


def eval_fraction(value: object) -> Any:
    from fractions import Fraction

    return Fraction(str(value)) if not isinstance(value, int | float) else Fraction(value)


@pytest.mark.parametrize(
    ("self_term", "said"),
    [
        ("-x + sqrt(k - 1)**2", "k = 0"),
        ("-x + sqrt(cos(1)**2 + sin(1)**2 - 1)", "may be exactly 0"),
        ("-x + (cosh(2)**2 - sinh(2)**2 - 1)/(cosh(2)**2 - sinh(2)**2 - 1)", "may be exactly 0"),
        ("-x + log(cosh(2)**2 - sinh(2)**2 - 1) - log(cosh(2)**2 - sinh(2)**2 - 1)", "> 0"),
        ("-x + tan(2*atan(1)) - tan(2*atan(1))", "cos("),
    ],
)
def test_an_isolated_template_agent_keeps_every_condition(self_term: str, said: str) -> None:
    spec = {
        "name": "iso",
        "state": ["x"],
        "horizon": {"T": "0.5", "tau": "0.25"},
        "parameters": {"k": ["0", "2"]},
        "coupling": {"pair": ["0.1*(x_j - x)"], "self": [self_term]},
        "agents": [{"name": "a", "x0": [1], "v_max": 1, "neighbors": []}],
    }
    with pytest.raises((SpecError, NotCertifiableError)) as caught:
        certify_network(network_from_mapping(spec, "iso"), BoundSettings(tol=0.2))
    assert said in str(caught.value), str(caught.value)
