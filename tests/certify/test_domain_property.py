"""No certificate exists for a network whose f is undefined or infinite on its reach sets.

Expressions from the whole whitelist, with the domain-restricted operations placed near and
across their singularities (shifted logarithms, square roots of expressions that change sign,
poles just inside and just outside the reach sets), go through run and check. Each run either
certifies, and then f as written, evaluated with mpmath at 50 digits, is real and finite at
points sampled from every agent's sets; or it stops with a refusal naming the agent.
"""

from __future__ import annotations

import ast
import json
import warnings
from collections import Counter
from fractions import Fraction
from typing import Any

import mpmath
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.errors import NotCertifiableError
from certify.format import certificate_json
from certify.pipeline import certify_network
from dynamics import network_from_mapping

#: Restricted operations in the shifted variable u = (<variable> - <shift>).
TERMS = [
    "log({u})",
    "sqrt({u})",
    "1/({u})",
    "tan({u})",
    "({u})**(3/2)",
    "({u})**(-1/2)",
    "({u})**(1/3)",
    "abs(log({u}))",
    "sqrt(({u})**2 + 1/100)",
    "({u})/({u})",
    "sqrt({u})**2",
    "log({u}) - log({u})",
    "exp(-({u})**2)*cos({u})",
    "atan({u})*tanh({u})",
    "sinh({u})/cosh({u})",
    "({u})**sqrt(2)",
]

SHIFTS = st.sampled_from(["-0.5", "-0.2", "-0.05", "-0.01", "0", "0.01", "0.05", "0.2", "0.5"])


@st.composite
def domain_spec(draw: st.DrawFn) -> dict[str, Any]:
    """Two or three agents of one component, each with one restricted term near its set."""
    count = draw(st.integers(2, 3))
    names = [f"a{k}" for k in range(count)]
    agents = []
    for k, name in enumerate(names):
        x0 = draw(st.sampled_from(["-1", "0", "1/2", "1", "3/2"]))
        neighbors = [names[(k + 1) % count]] if draw(st.booleans()) else []
        variable = draw(st.sampled_from(["x", *(f"x_{j}" for j in neighbors)]))
        centre = x0 if variable == "x" else "x0_of_neighbour"
        shift = draw(SHIFTS)
        term = draw(st.sampled_from(TERMS))
        agents.append(
            {
                "name": name,
                "x0": [x0],
                "v_max": draw(st.sampled_from(["1/10", "1/2", "1"])),
                "neighbors": neighbors,
                "_term": (term, variable, centre, shift),
            }
        )
    x0_of = {a["name"]: a["x0"][0] for a in agents}
    for a in agents:
        term, variable, centre, shift = a.pop("_term")
        if centre == "x0_of_neighbour":
            centre = x0_of[variable.split("_", 1)[1]]
        c = Fraction(centre) + Fraction(shift)
        u = f"{variable} - ({c})"
        weight = draw(st.sampled_from(["1/10", "1/2"]))
        a["f"] = [f"-x + {weight}*{term.format(u=u)}"]
    return {
        "name": "domain",
        "state": ["x"],
        "horizon": {"T": draw(st.sampled_from(["1/10", "1/2"])), "tau": "1/20"},
        "agents": agents,
    }


_FUNCTIONS = {
    "sin": mpmath.sin,
    "cos": mpmath.cos,
    "tan": mpmath.tan,
    "exp": mpmath.exp,
    "log": mpmath.log,
    "sqrt": mpmath.sqrt,
    "tanh": mpmath.tanh,
    "atan": mpmath.atan,
    "sinh": mpmath.sinh,
    "cosh": mpmath.cosh,
    "abs": abs,
}


def _evaluate(node: ast.AST, env: dict[str, Any]) -> Any:
    """The user's text evaluated as written (no simplification), in mpmath."""
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, env)
    if isinstance(node, ast.Constant):
        return (
            mpmath.mpf(Fraction(str(node.value)).numerator) / Fraction(str(node.value)).denominator
        )
    if isinstance(node, ast.Name):
        return env[node.id]
    if isinstance(node, ast.UnaryOp):
        value = _evaluate(node.operand, env)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.BinOp):
        a, b = _evaluate(node.left, env), _evaluate(node.right, env)
        if isinstance(node.op, ast.Add):
            return a + b
        if isinstance(node.op, ast.Sub):
            return a - b
        if isinstance(node.op, ast.Mult):
            return a * b
        if isinstance(node.op, ast.Div):
            return a / b
        return mpmath.power(a, b)
    if isinstance(node, ast.Call):
        assert isinstance(node.func, ast.Name)
        return _FUNCTIONS[node.func.id](_evaluate(node.args[0], env))
    raise AssertionError(f"unexpected node {ast.dump(node)}")


def _defined(text: str, env: dict[str, Any]) -> bool:
    """Whether f as written is real and finite at the point ``env`` (50 digits)."""
    with mpmath.workdps(50):
        try:
            value = _evaluate(ast.parse(text, mode="eval"), env)
        except ZeroDivisionError:
            return False
        return isinstance(value, mpmath.mpf) and bool(mpmath.isfinite(value))


def _points(center: Fraction, radius: Fraction, count: int = 24) -> list[Any]:
    """Points of [center - radius, center + radius]: both ends, the centre, a grid between."""
    with mpmath.workdps(50):
        c = mpmath.mpf(center.numerator) / center.denominator
        r = mpmath.mpf(radius.numerator) / radius.denominator
        return [c + r * (2 * mpmath.mpf(k) / (count - 1) - 1) for k in range(count)]


def _ball(ball: dict[str, Any]) -> tuple[Fraction, Fraction]:
    return Fraction(ball["center"][0]), Fraction(ball["radius"])


def _check_defined(spec: dict[str, Any], cert: dict[str, Any]) -> None:
    """f as written is defined on each agent's sets, its neighbours' at both ends and centre."""
    sets = {a["name"]: a["reach"] for a in cert["agents"]}
    for a in spec["agents"]:
        text = a["f"][0]
        for key in ("R", "inflated"):
            for p in _points(*_ball(sets[a["name"]][key])):
                env = {"x": p}
                choices = [_points(*_ball(sets[j]["R"]), 3) for j in a["neighbors"]]
                for pick in range(3):
                    env.update(
                        {f"x_{j}": c[pick] for j, c in zip(a["neighbors"], choices, strict=True)}
                    )
                    assert _defined(text, env), (text, env)


def _outcome(spec: dict[str, Any]) -> str:
    network = network_from_mapping(spec, "domain")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            run = certify_network(network, BoundSettings(tol=0.02, max_boxes=400))
        except NotCertifiableError as exc:
            text = str(exc)
            assert text.startswith("Agent '"), text
            return "refused: " + ("not defined" if "not defined" in text else text.split(":")[1])
        if not run.check.ok:
            return "design infeasible"
        cert = json.loads(certificate_json(run.certificate))
    report = check_certificate(cert)
    assert report.ok, (json.dumps(spec), [str(f) for f in report.failures])
    _check_defined(spec, cert)
    return "certified and checked"


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
    derandomize=True,
)
@given(domain_spec())
def test_no_certificate_where_f_is_undefined(spec: dict[str, Any]) -> None:
    _outcome(spec)


OUTCOMES: Counter[str] = Counter()


@pytest.mark.slow
@settings(
    max_examples=300,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
)
@given(domain_spec())
def test_no_certificate_where_f_is_undefined_slow(spec: dict[str, Any]) -> None:
    # Tallied, not stopped at the first failure: one run gives every figure (and every
    # failing network, printed), and test_domain_profile_figures fails if there was one.
    try:
        OUTCOMES[_outcome(spec)] += 1
    except Exception as exc:  # every failure is tallied and printed
        print("FAILED", json.dumps(spec), str(exc)[:300])
        OUTCOMES[f"FAILED: {type(exc).__name__}"] += 1


@pytest.mark.slow
def test_domain_profile_figures() -> None:
    """Prints the slow run's figures (run after the slow property test)."""
    print(dict(OUTCOMES))
    assert sum(OUTCOMES.values()) >= 300, f"the slow profile did not run: {dict(OUTCOMES)}"
    assert not [k for k in OUTCOMES if k.startswith("FAILED")], dict(OUTCOMES)
