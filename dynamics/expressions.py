"""Expressions are data, never code: a whitelisted parser from text to SymPy, and back.

The parser walks Python's :mod:`ast` and accepts only numbers, known names, ``+ - * / **``,
unary plus and minus, parentheses and calls of the functions in :data:`FUNCTIONS`. It builds
SymPy objects directly; nothing in the input is ever evaluated as code (no ``eval``,
``sympify`` or ``parse_expr``).

While it reads, the parser records the domain of every operation that is not defined
everywhere (:mod:`dynamics.domain`), on the expression as written: SymPy's automatic
simplification (``x/x`` to ``1``) cannot drop a condition.
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Callable, Mapping
from fractions import Fraction

import flint
import sympy
from sympy.printing.str import StrPrinter

from dynamics.constants import PRECISIONS, decide_constant
from dynamics.domain import DomainCondition, merge_conditions
from dynamics.errors import ExpressionError

__all__ = [
    "FUNCTIONS",
    "MAX_DEPTH",
    "MAX_EXPONENT",
    "MAX_LENGTH",
    "expression_text",
    "parse_condition",
    "parse_expression",
]

#: The functions an expression may call, by the name used in spec files.
FUNCTIONS: Mapping[str, Callable[[sympy.Expr], sympy.Expr]] = {
    "sin": sympy.sin,
    "cos": sympy.cos,
    "tan": sympy.tan,
    "exp": sympy.exp,
    "log": sympy.log,
    "sqrt": sympy.sqrt,
    "tanh": sympy.tanh,
    "atan": sympy.atan,
    "sinh": sympy.sinh,
    "cosh": sympy.cosh,
    "abs": sympy.Abs,
}

#: Longest expression text accepted.
MAX_LENGTH = 10_000
#: Deepest nesting of operations accepted.
MAX_DEPTH = 64
#: Largest magnitude of a (constant) exponent.
MAX_EXPONENT = 64
#: Largest bit length of a numerator or denominator appearing in a constant.
MAX_BITS = 4096

#: Longest number literal: as many digits as a number of MAX_BITS bits has (so that the
#: printed normal form of any accepted number, 1e-100 as 1/1000...0, loads back).
MAX_NUMBER_DIGITS = 1300

#: Functions defined only where a condition on (a function of) the argument holds.
_RESTRICTED: Mapping[str, tuple[str, Callable[[sympy.Expr], sympy.Expr]]] = {
    "log": (">", lambda g: g),
    "sqrt": (">=", lambda g: g),
    "tan": ("!=", sympy.cos),
}

_BAD_VALUES = (sympy.zoo, sympy.nan, sympy.oo, -sympy.oo, sympy.I)


class _Parser:
    def __init__(
        self,
        text: str,
        names: Mapping[str, sympy.Expr],
        field: str,
        explain_unknown: Callable[[str], str | None] | None,
    ) -> None:
        self.text = text
        self.names = names
        self.field = field
        self.explain_unknown = explain_unknown
        #: The domain conditions of the operations read so far.
        self.conditions: list[DomainCondition] = []

    def require(self, expr: sympy.Expr, relation: str, node: ast.AST, what: str = "") -> None:
        """Record that ``expr <relation> 0`` must hold for the operation at ``node``.

        A constant ``expr`` is decided now, in ball arithmetic (:mod:`dynamics.constants`),
        and refused unless its enclosure proves the condition: SymPy may not recognise an
        exact zero, and would then simplify the undefined operation away.
        """
        if not expr.is_number:
            self.conditions.append(DomainCondition(expr, relation, self.token(node)))
            return
        holds, refuted, ball = decide_constant(expr, relation)
        if holds:
            return
        shown = what or expression_text(expr)
        needs = f"the constant {shown} {relation} 0"
        if what and expression_text(expr) != what:
            needs += f" (SymPy evaluates {what} to {expression_text(expr)})"
        if ball is None or refuted:
            shown = "" if ball is None else f" (it lies in {_interval_text(ball)})"
            verdict = f"which is false{shown}"
        elif ball.is_finite():
            verdict = (
                f"which cannot be proven: it lies in {_interval_text(ball)} even at "
                f"{PRECISIONS[-1]} bits, and may be exactly 0"
            )
        else:
            verdict = "which cannot be proven: the constant cannot be enclosed"
        raise self.fail(f"'{self.token(node)}' needs {needs}, {verdict}.")

    def fail(self, message: str) -> ExpressionError:
        return ExpressionError(self.field, message)

    def token(self, node: ast.AST) -> str:
        segment = ast.get_source_segment(self.text, node)
        if segment is None:
            return type(node).__name__
        return segment if len(segment) <= 60 else segment[:57] + "..."

    def build(self, node: ast.AST, depth: int) -> sympy.Expr:
        if depth > MAX_DEPTH:
            raise self.fail(f"the expression is nested deeper than {MAX_DEPTH} levels.")
        result = self._build(node, depth)
        self._check_value(result, node)
        return result

    def _check_value(self, value: sympy.Expr, node: ast.AST) -> None:
        if any(value.has(bad) for bad in _BAD_VALUES):
            raise self.fail(
                f"'{self.token(node)}' is undefined or not real (it evaluates to {value})."
            )
        if value.is_number:
            if value.is_extended_real is False:
                raise self.fail(f"'{self.token(node)}' is not a real number.")
            for atom in value.atoms(sympy.Rational):
                if max(atom.p.bit_length(), atom.q.bit_length()) > MAX_BITS:
                    raise self.fail(f"'{self.token(node)}' is a number too large to be useful.")

    def _build(self, node: ast.AST, depth: int) -> sympy.Expr:
        if isinstance(node, ast.Expression):
            return self.build(node.body, depth + 1)
        if isinstance(node, ast.Constant):
            return self._number(node)
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.UnaryOp):
            operand = self.build(node.operand, depth + 1)
            if isinstance(node.op, ast.USub):
                return -operand
            if isinstance(node.op, ast.UAdd):
                return operand
            raise self.fail(f"operator in '{self.token(node)}' is not allowed; use + - * / **.")
        if isinstance(node, ast.BinOp):
            return self._binop(node, depth)
        if isinstance(node, ast.Call):
            return self._call(node, depth)
        raise self.fail(
            f"'{self.token(node)}' is not allowed: expressions may only contain numbers, state "
            "components, parameters, + - * / ** and calls of " + ", ".join(FUNCTIONS) + "."
        )

    def _number(self, node: ast.Constant) -> sympy.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(f"'{self.token(node)}' is not a number.")
        text = ast.get_source_segment(self.text, node) or repr(value)
        if len(text) > MAX_NUMBER_DIGITS:
            raise self.fail(
                f"the number '{self.token(node)}' is longer than {MAX_NUMBER_DIGITS} characters."
            )
        if isinstance(value, int):
            return sympy.Integer(value)
        try:
            exact = Fraction(text.replace("_", ""))
        except ValueError:
            raise self.fail(f"'{self.token(node)}' is not a decimal number.") from None
        return sympy.Rational(exact.numerator, exact.denominator)

    def _name(self, node: ast.Name) -> sympy.Expr:
        name = node.id
        if name.startswith("__"):
            raise self.fail(f"the name '{name}' is not allowed.")
        if name in self.names:
            return self.names[name]
        if name in FUNCTIONS:
            raise self.fail(f"'{name}' is a function; call it as {name}(...).")
        explanation = self.explain_unknown(name) if self.explain_unknown else None
        if explanation:
            raise self.fail(explanation)
        raise self.fail(f"unknown symbol '{name}'.")

    def _binop(self, node: ast.BinOp, depth: int) -> sympy.Expr:
        op = node.op
        if not isinstance(op, ast.Add | ast.Sub | ast.Mult | ast.Div | ast.Pow):
            raise self.fail(f"operator in '{self.token(node)}' is not allowed; use + - * / **.")
        left = self.build(node.left, depth + 1)
        right = self.build(node.right, depth + 1)
        if isinstance(op, ast.Add):
            return left + right
        if isinstance(op, ast.Sub):
            return left - right
        if isinstance(op, ast.Mult):
            return left * right
        if isinstance(op, ast.Div):
            if right == 0:
                raise self.fail(f"division by zero in '{self.token(node)}'.")
            self.require(right, "!=", node)
            return left / right
        # Power: the exponent must be a constant of moderate size.
        if not right.is_number:
            raise self.fail(
                f"the exponent in '{self.token(node)}' must be a constant; write "
                "exp(b*log(a)) for a variable exponent."
            )
        if abs(float(right)) > MAX_EXPONENT:
            raise self.fail(
                f"the exponent in '{self.token(node)}' exceeds {MAX_EXPONENT} in magnitude."
            )
        if left == 0 and bool(right <= 0):
            raise self.fail(f"'{self.token(node)}' divides by zero.")
        if right.is_Integer:
            if right < 0:
                self.require(left, "!=", node)
        elif right.is_Rational:  # a root: real for a non-negative base only
            self.require(left, ">=" if bool(right > 0) else ">", node)
        else:  # an irrational power, exp(a log(g)): for a positive base
            self.require(left, ">", node)
        result = sympy.Pow(left, right)
        # SymPy folds (x**a)**b into x**(a*b); the folded exponent obeys the same limit, so
        # that every accepted expression prints back as accepted text.
        for power in result.atoms(sympy.Pow):
            if power.exp.is_number and abs(float(power.exp)) > MAX_EXPONENT:
                raise self.fail(
                    f"'{self.token(node)}' has the exponent {power.exp}, more than "
                    f"{MAX_EXPONENT} in magnitude."
                )
        return result

    def _call(self, node: ast.Call, depth: int) -> sympy.Expr:
        func = node.func
        if not isinstance(func, ast.Name):
            raise self.fail(f"'{self.token(func)}' is not a callable function name.")
        if func.id not in FUNCTIONS:
            raise self.fail(
                f"unknown function '{func.id}'; allowed are " + ", ".join(FUNCTIONS) + "."
            )
        if node.keywords or len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
            raise self.fail(f"{func.id}() takes exactly one argument in '{self.token(node)}'.")
        argument = self.build(node.args[0], depth + 1)
        if func.id in _RESTRICTED:
            relation, guarded = _RESTRICTED[func.id]
            what = f"cos({expression_text(argument)})" if func.id == "tan" else ""
            self.require(guarded(argument), relation, node, what)
        return FUNCTIONS[func.id](argument)


def _interval_text(ball: flint.arb) -> str:
    """``[lo, hi]`` of an arb ball, each end to 3 digits (any exponent)."""
    return f"[{ball.lower().str(3, radius=False)}, {ball.upper().str(3, radius=False)}]"


def _nesting_depth(text: str) -> int:
    depth = best = 0
    for ch in text:
        if ch in "([{":
            depth += 1
            best = max(best, depth)
        elif ch in ")]}":
            depth -= 1
    return best


def parse_expression(
    text: object,
    names: Mapping[str, sympy.Expr],
    *,
    field: str = "",
    explain_unknown: Callable[[str], str | None] | None = None,
    domain: list[DomainCondition] | None = None,
) -> sympy.Expr:
    """Parse one expression string into a SymPy expression without executing it.

    Parameters
    ----------
    text
        The expression, for example ``"k*sin(x_a2 - x)"``. A plain number is accepted too.
    names
        What each allowed name stands for: state symbols and parameter values.
    field
        Location reported in errors (``agents[2].f[1]``).
    explain_unknown
        Optional hook returning a message for a name not in ``names`` (for instance, that
        it refers to an agent that is not a neighbour).

    Returns
    -------
    sympy.Expr
        The expression, with parameters replaced by their values.

    Raises
    ------
    ExpressionError
        Naming the offending token, for anything outside the whitelisted grammar.

    Examples
    --------
    >>> import sympy
    >>> x = sympy.Symbol("x", real=True)
    >>> parse_expression("2*sin(x)/3", {"x": x})
    2*sin(x)/3
    """
    key = (text, tuple(names.items())) if isinstance(text, str) else None
    found = _PARSED.get(key) if key is not None else None
    if found is None:
        tree, stripped = _syntax_tree(text, field)
        parser = _Parser(stripped, names, field, explain_unknown)
        try:
            expr = _stable(parser.build(tree, 0), field, parser.conditions)
        except RecursionError:
            raise ExpressionError(field, "the expression is too deeply nested to parse.") from None
        found = (expr, tuple(parser.conditions))
        if key is not None:
            if len(_PARSED) >= _PARSED_MOST:
                _PARSED.clear()
            _PARSED[key] = found
    if domain is not None:
        domain.extend(found[1])
    return found[0]


#: Successful parses by (text, names): the same spec read again (the next online horizon's,
#: or the checker's reading of the spec a certificate embeds) is not parsed again. A parse
#: depends on nothing else (the field and the explainer only shape error messages, and a
#: failed parse is never kept).
_PARSED: dict[
    tuple[str, tuple[tuple[str, sympy.Expr], ...]], tuple[sympy.Expr, tuple[DomainCondition, ...]]
] = {}
_PARSED_MOST = 1 << 15


def _syntax_tree(text: object, field: str) -> tuple[ast.Expression, str]:
    """Python's syntax tree of ``text`` (not evaluated), after the size limits."""
    if isinstance(text, bool):
        raise ExpressionError(field, f"expected an expression string, got {text!r}.")
    if isinstance(text, int | float | Fraction):
        text = str(text)
    if not isinstance(text, str):
        raise ExpressionError(field, f"expected an expression string, got {type(text).__name__}.")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(field, f"the expression is longer than {MAX_LENGTH} characters.")
    if not text.strip():
        raise ExpressionError(field, "the expression is empty.")
    if _nesting_depth(text) > MAX_DEPTH:
        raise ExpressionError(field, f"the expression is nested deeper than {MAX_DEPTH} levels.")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        where = f" at column {exc.offset}" if exc.offset else ""
        raise ExpressionError(field, f"cannot parse {text!r}{where}: {exc.msg}.") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError(field, "the expression is too deeply nested to parse.") from None
    return tree, text.strip()


_COMPARISONS: Mapping[type, str] = {ast.Gt: ">", ast.GtE: ">=", ast.NotEq: "!="}


def parse_condition(
    text: object, names: Mapping[str, sympy.Expr], *, field: str = ""
) -> list[DomainCondition]:
    """Parse a domain condition ``"g > 0"``, ``"g >= 0"`` or ``"g != 0"`` (never executed).

    Returns the condition itself with the conditions of the operations inside ``g``.

    Raises
    ------
    ExpressionError
        For text that is not one such comparison with 0, or a constant ``g`` for which
        the condition fails.

    Examples
    --------
    >>> import sympy
    >>> x = sympy.Symbol("x", real=True)
    >>> sorted(c.text() for c in parse_condition("log(x) > 0", {"x": x}))
    ['log(x) > 0', 'x > 0']
    """
    tree, stripped = _syntax_tree(text, field)
    body = tree.body
    if not (
        isinstance(body, ast.Compare)
        and len(body.ops) == 1
        and type(body.ops[0]) in _COMPARISONS
        and isinstance(body.comparators[0], ast.Constant)
        and not isinstance(body.comparators[0].value, bool)
        and body.comparators[0].value == 0
    ):
        raise ExpressionError(
            field, f"{stripped!r} is not a domain condition; write 'g > 0', 'g >= 0' or 'g != 0'."
        )
    parser = _Parser(stripped, names, field, None)
    try:
        expr = _stable(parser.build(body.left, 1), field, parser.conditions)
    except RecursionError:
        raise ExpressionError(field, "the expression is too deeply nested to parse.") from None
    condition = DomainCondition(expr, _COMPARISONS[type(body.ops[0])], stripped)
    if expr.is_number and not condition.holds_at(expr):
        raise ExpressionError(field, f"the condition {stripped!r} does not hold.")
    return list(merge_conditions(parser.conditions, [condition]))


def _stable(expr: sympy.Expr, field: str, conditions: list[DomainCondition]) -> sympy.Expr:
    """The form of ``expr`` that printing and parsing again leave unchanged.

    SymPy's automatic simplification is not idempotent through text (``-(a)*b`` may come back
    with the sign distributed), so a model keeps the fixed point of print-then-parse; then a
    spec written from a model loads back to an equal model. The domain conditions of every
    form read are added to ``conditions``.
    """
    for _ in range(4):
        text = expression_text(expr)
        names = {str(s): s for s in expr.free_symbols}
        parser = _Parser(text, names, field, None)
        again = parser.build(ast.parse(text, mode="eval"), 0)
        conditions.extend(parser.conditions)
        if again == expr:
            return expr
        expr = again
    return expr


class _SpecPrinter(StrPrinter):  # type: ignore[misc]
    """Prints SymPy expressions in the spec-file grammar, so the text parses back."""

    def _print_Abs(self, expr: sympy.Abs) -> str:
        return f"abs({self._print(expr.args[0])})"

    def _print_Exp1(self, expr: sympy.Expr) -> str:
        return "exp(1)"

    def _print_Pi(self, expr: sympy.Expr) -> str:
        return "(4*atan(1))"


@functools.lru_cache(maxsize=1 << 14)
def expression_text(expr: sympy.Expr) -> str:
    """Spell ``expr`` in the spec-file grammar; :func:`parse_expression` reads it back."""
    return str(_SpecPrinter({"order": "lex"}).doprint(expr))
