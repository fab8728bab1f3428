"""Exact numbers from spec files and Python input.

Every quantity of the model (x0, v_max, lambda, T, tau, parameters) is an exact
:class:`fractions.Fraction`. The reading rule, the same for spec files and Python values:

- an ``int`` is itself;
- a ``float`` is the binary64 value it holds, exactly;
- a string is read by :class:`fractions.Fraction` (``"1/3"``, ``"0.1"``, ``"2e-3"``) and
  is exactly the rational it spells;
- spec files keep the text of their numeric literals, so ``0.1`` written in YAML, JSON or
  TOML means exactly 1/10, as the engineer wrote it (see :mod:`dynamics.spec`).

NaN, infinities and booleans are rejected.
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

from dynamics.errors import ModelError

__all__ = ["ExactNumber", "format_exact", "is_list_like", "to_exact"]

ExactNumber = int | float | str | Fraction | Decimal

#: Longest numeric text accepted; longer literals are almost certainly an attack or a mistake.
MAX_NUMBER_TEXT = 200


def is_list_like(value: object) -> bool:
    """Whether ``value`` is a list or tuple of items (a string is not)."""
    return isinstance(value, list | tuple)


def to_exact(value: object, field: str = "") -> Fraction:
    """Read ``value`` as an exact rational.

    Parameters
    ----------
    value
        An ``int``, ``float``, ``Fraction``, ``Decimal`` or a string such as ``"1/3"``.
    field
        Location reported in the error.

    Returns
    -------
    Fraction
        The exact value.

    Raises
    ------
    ModelError
        For booleans, NaN, infinities, malformed strings and other types.

    Examples
    --------
    >>> to_exact("1/3")
    Fraction(1, 3)
    >>> to_exact(0.5)
    Fraction(1, 2)
    """
    return _in_range(_read(value, field), value, field)


#: Largest magnitude accepted: the bounds and the design compute in binary64 (whose largest
#: finite number is about 1.8e308), and every number of a spec is an input to them.
MAX_MAGNITUDE = Fraction(10**300)


def _in_range(q: Fraction, value: object, field: str) -> Fraction:
    """``q``, if its magnitude is at most :data:`MAX_MAGNITUDE` and its normal form (the text
    a certificate's embedded spec spells it with) reads back."""
    if abs(q) > MAX_MAGNITUDE:
        raise ModelError(
            field, f"{_shown(value)} is too large: numbers must lie within +-1e300 (binary64)."
        )
    spelled = format_exact(q)
    if isinstance(spelled, str) and len(spelled) > MAX_NUMBER_TEXT:
        raise ModelError(
            field,
            f"{_shown(value)} has no exact spelling of at most {MAX_NUMBER_TEXT} characters "
            "(as 0.25 or p/q); round it to fewer digits.",
        )
    return q


def _shown(value: object) -> str:
    text = str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _read(value: object, field: str) -> Fraction:
    if isinstance(value, bool):
        raise ModelError(field, f"expected a number, got the boolean {value!r}.")
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ModelError(field, f"expected a finite number, got {value!r}.")
        return Fraction(value)
    if isinstance(value, Decimal):
        if not value.is_finite():
            raise ModelError(field, f"expected a finite number, got {value}.")
        return Fraction(value)
    if isinstance(value, str):
        text = value.strip().replace("_", "")
        if len(text) > MAX_NUMBER_TEXT:
            raise ModelError(field, f"the number text is longer than {MAX_NUMBER_TEXT} characters.")
        try:
            result = Fraction(text)
        except (ValueError, ZeroDivisionError):
            raise ModelError(
                field, f'expected a number such as 0.5 or "1/3", got {value!r}.'
            ) from None
        return result
    kind = "a list" if isinstance(value, list) else "a mapping" if isinstance(value, dict) else ""
    shown = as_written(value)
    raise ModelError(field, f"expected a number, got {kind + ' ' if kind else ''}{shown}.")


def as_written(value: object) -> str:
    """A value read from a spec file, spelled as the file spells it: decimals as written
    (``0.1``, not ``Decimal('0.1')``), lists in brackets, mappings in braces, text quoted."""
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "null"
    if isinstance(value, Decimal | Fraction | int | float):
        return str(value)
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(as_written(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {as_written(v)}" for k, v in value.items()) + "}"
    return str(value)


def format_exact(value: Fraction) -> int | str:
    """Spell an exact rational for a spec file: an ``int`` when integral, else a string.

    A finite decimal is written in decimal (``"0.25"``), anything else as ``"p/q"``; both
    read back exactly with :func:`to_exact`.
    """
    if value.denominator == 1:
        return value.numerator
    den = value.denominator
    twos = fives = 0
    while den % 2 == 0:
        den //= 2
        twos += 1
    while den % 5 == 0:
        den //= 5
        fives += 1
    if den == 1 and max(twos, fives) <= 30:
        digits = max(twos, fives)
        scaled = value * 10**digits
        sign = "-" if scaled < 0 else ""
        mag = str(abs(scaled.numerator))
        mag = mag.rjust(digits + 1, "0")
        return f"{sign}{mag[:-digits]}.{mag[-digits:]}"
    return f"{value.numerator}/{value.denominator}"
