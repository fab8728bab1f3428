"""Reading a certificate file and its numbers, exactly."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path
from typing import Any, TypeGuard

import flint

from certify.check.errors import CertificateError
from certify.check.structure import parse_certificate_text

__all__ = ["FORMAT", "ball", "close", "exact", "fq", "load_certificate", "real", "show"]

#: The format this checker reads (the checker's own copy: it shares no code with the writer).
FORMAT = "certify-certificate/1"


def load_certificate(path: str | Path) -> dict[str, Any]:
    """Read a certificate file, raising :class:`CertificateError` if it is unreadable, not
    strict JSON (:func:`~certify.check.structure.parse_certificate_text`) or of another
    format. Its structure is validated by :func:`certify.check.check_certificate`, once."""
    try:
        text = Path(path).read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CertificateError(f"{path}: cannot read the certificate ({exc}).") from None
    if _spec_like(text):
        raise CertificateError(
            f"{path}: this is a network spec, not a certificate; 'certify run {path}' "
            "certifies it and writes its certificate."
        )
    data = parse_certificate_text(text, str(path))
    if isinstance(data, dict) and data.get("format") != FORMAT:
        raise CertificateError(f"{path}: not a certificate of format {FORMAT!r}.")
    if not isinstance(data, dict):
        raise CertificateError(f"{path}: not a certificate (the document is not an object).")
    cert: dict[str, Any] = data
    return cert


def _spec_like(text: str) -> bool:
    """Whether a file that should be a certificate reads as a spec: top-level keys (YAML or
    TOML lines, or a JSON object's) that include a spec's ``state`` and ``agents`` and no
    ``format``."""
    import json
    import re

    try:
        data = json.loads(text)
    except ValueError:
        keys = set(re.findall(r"^([A-Za-z_]+)\s*[:=]", text, re.MULTILINE))
        keys |= set(re.findall(r"^\[\[?([A-Za-z_]+)", text, re.MULTILINE))  # TOML tables
    else:
        keys = set(data) if isinstance(data, dict) else set()
    return {"state", "agents"} <= keys and "format" not in keys


def exact(value: object, where: str) -> Fraction:
    """A stored number, exactly: JSON numbers are binary64, strings are Fractions."""
    if isinstance(value, bool) or value is None:
        raise CertificateError(f"{where}: expected a number, got {value!r}.")
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise CertificateError(f"{where}: expected a finite number, got {value!r}.")
        return Fraction(value)
    if isinstance(value, str):
        try:
            return Fraction(value)
        except (ValueError, ZeroDivisionError):
            raise CertificateError(f"{where}: {value!r} is not a number.") from None
    raise CertificateError(f"{where}: expected a number, got {type(value).__name__}.")


def ball(q: Fraction | flint.fmpq) -> flint.arb:
    """The arb ball of an exact rational (exact when q is dyadic, else 1 ulp at 96 bits)."""
    return flint.arb(q.numerator) / q.denominator


def fq(q: Fraction) -> flint.fmpq:
    """An exact rational as python-flint's (the conditions' arithmetic, several times faster
    than :class:`~fractions.Fraction`'s on the long binary64 denominators they meet)."""
    return flint.fmpq(q.numerator, q.denominator)


def real(value: object) -> TypeGuard[int | float]:
    """A finite JSON number (not a boolean)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def show(x: flint.arb) -> str:
    """A ball's midpoint, to 17 digits (messages)."""
    return f"{float(x.mid()):.17g}"


def close(stated: object, true: flint.arb) -> bool:
    """An informative binary64 value within 8 ulps of the true one."""
    if not real(stated):
        return False
    value = ball(Fraction(stated))
    tolerance = ball(Fraction(8 * math.ulp(max(float(true.mid()), 1e-300))))
    return bool(abs(value - true) <= tolerance)
