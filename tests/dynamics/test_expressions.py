"""The whitelisted expression parser: grammar, security, and printing back."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest
import sympy
from hypothesis import assume, given
from hypothesis import strategies as st

from dynamics import ExpressionError, expression_text, parse_expression
from tests.strategies import expression_text as expression_strategy

X = sympy.Symbol("x", real=True)
XA = sympy.Symbol("x_a2", real=True)
NAMES = {"x": X, "x_a2": XA, "k": sympy.Rational(4, 5)}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("k*sin(x_a2 - x)", sympy.Rational(4, 5) * sympy.sin(XA - X)),
        ("0.1*x", X / 10),
        ("1/3", sympy.Rational(1, 3)),
        ("2e-3*x", X * sympy.Rational(1, 500)),
        ("-x**2", -(X**2)),
        ("abs(x) + sqrt(x**2 + 1)", sympy.Abs(X) + sympy.sqrt(X**2 + 1)),
        (
            "tanh(x)*cosh(x)*sinh(x)*atan(x)*tan(x)*exp(x)*log(x**2+1)*cos(x)",
            sympy.tanh(X)
            * sympy.cosh(X)
            * sympy.sinh(X)
            * sympy.atan(X)
            * sympy.tan(X)
            * sympy.exp(X)
            * sympy.log(X**2 + 1)
            * sympy.cos(X),
        ),
        ("x**(1/2)", sympy.sqrt(X)),
        ("+x", X),
        (3, sympy.Integer(3)),
    ],
)
def test_accepted(text: object, expected: sympy.Expr) -> None:
    assert sympy.simplify(parse_expression(text, NAMES) - expected) == 0


@pytest.mark.parametrize(
    ("text", "token"),
    [
        ("__import__('os').system('touch /tmp/x')", "__import__"),
        ("x.real", "x.real"),
        ("x[0]", "x[0]"),
        ("(lambda: 1)()", "lambda"),
        ("'text'", "'text'"),
        ("z", "'z'"),
        ("__class__", "__class__"),
        ("2**10**10", "2**10**10"),
        ("x**x", "x**x"),
        ("x % 2", "x % 2"),
        ("x // 2", "x // 2"),
        ("x if x else 1", "x if x else 1"),
        ("x < 1", "x < 1"),
        ("x and 1", "x and 1"),
        ("[x]", "[x]"),
        ("{x}", "{x}"),
        ("print(x)", "print"),
        ("sin(x, x)", "sin"),
        ("sin(x=1)", "sin"),
        ("sin", "sin"),
        ("1j", "1j"),
        ("True", "True"),
        ("None", "None"),
        ("sqrt(-1)", "sqrt(-1)"),
        ("log(0)", "log(0)"),
        ("1/0", "1/0"),
        ("0**-1", "0**-1"),
        ("x =1", "cannot parse"),
        ("f'{x}'", "f'{x}'"),
        ("(-8)**(1/3)", "(-8)**(1/3)"),
        ("9" * 1400, "longer than 1300"),
        ("((2**64)**64)**64", "too large"),
        ("", "empty"),
    ],
)
def test_rejected_with_token(text: str, token: str) -> None:
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, NAMES, field="agents[0].f[1]")
    message = str(info.value)
    assert message.startswith("agents[0].f[1]: ")
    assert token in message


def test_deeply_nested_input_is_rejected_cleanly() -> None:
    for text in ["(" * 10_000 + "x" + ")" * 10_000, "-" * 10_000 + "x", "x" + "+x" * 6000]:
        with pytest.raises(ExpressionError, match=r"nested|longer"):
            parse_expression(text, NAMES, field="f[0]")


def test_overlong_input_is_rejected() -> None:
    with pytest.raises(ExpressionError, match="longer than"):
        parse_expression("x+" * 6000 + "x", NAMES)


def test_injection_does_not_execute(tmp_path: Path) -> None:
    target = tmp_path / "pwned"
    attempts = [
        f"__import__('os').system('touch {target}')",
        f"exec(\"open('{target}', 'w')\")",
        f"eval(\"open('{target}', 'w')\")",
        f"open('{target}', 'w')",
        "().__class__.__bases__[0].__subclasses__()",
        f"sin(__import__('pathlib').Path('{target}').touch())",
    ]
    for text in attempts:
        with pytest.raises(ExpressionError):
            parse_expression(text, NAMES)
    assert not target.exists()


def test_unknown_name_hook_explains() -> None:
    def explain(name: str) -> str | None:
        return f"{name!r} is foreign" if name == "x_a9" else None

    with pytest.raises(ExpressionError, match="'x_a9' is foreign"):
        parse_expression("x_a9", NAMES, explain_unknown=explain)


def test_constants_print_back() -> None:
    for text in ["exp(1)*x", "atan(1)*x", "abs(x)/3", "-x**-2", "x**(1/3)"]:
        expr = parse_expression(text, NAMES)
        assert parse_expression(expression_text(expr), NAMES) == expr


@given(expression_strategy(["x", "x_a2", "k"], 4))
def test_print_parse_round_trip(text: str) -> None:
    try:
        expr = parse_expression(text, NAMES)
    except ExpressionError:
        assume(False)  # e.g. folded exponents beyond the limit: rejected, nothing to print
        return
    assert parse_expression(expression_text(expr), NAMES) == expr


@given(st.text(max_size=40))
def test_arbitrary_text_never_crashes(text: str) -> None:
    with contextlib.suppress(ExpressionError):
        parse_expression(text, NAMES)


def test_a_short_literal_with_a_long_normal_form_loads_back() -> None:
    # 1e-100 prints as x/1000...0 (101 digits); the limit is on what the user typed.
    import dynamics

    spec = (
        "name: tiny\nstate: [x]\nhorizon: {T: 0.5, tau: 0.2}\n"
        'agents:\n  - {name: a, x0: [0], v_max: 1, neighbors: [], f: ["1e-100*x - 0.1*x"]}\n'
    )
    net = dynamics.parse_spec_text(spec)
    again = dynamics.network_from_mapping(dynamics.network_to_mapping(net))
    assert again.agents[0].f == net.agents[0].f
