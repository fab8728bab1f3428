"""What a certificate must look like before any of its claims is checked.

A certificate is refused as malformed (:class:`CertificateError`, exit code 2) when its text
is not JSON in the strict sense (a key given twice, ``NaN``, ``Infinity``, a number too
large for binary64), when the published JSON Schema of the format rejects it, or when it
states one edge's ratio mu twice. The schema is read as a file, with ``jsonschema``, an
independent library: the checker does not import the producer's typed record or its
schema helper. Everything the sections read afterwards is then present and of its kind, so
a malformed certificate ends in one error line naming the field, never in a traceback.
"""

from __future__ import annotations

import json
import math
from functools import cache
from importlib import resources
from typing import Any

import jsonschema

from certify.check.errors import CertificateError

__all__ = ["parse_certificate_text", "validate_structure"]

#: Where the published schema lies inside the package ``certify``.
_SCHEMA = ("certificate", "certificate.schema.json")


class _RefusedError(ValueError):
    """A JSON text that is not a strict JSON document (raised inside the decoder hooks)."""


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _RefusedError(f"the key {key!r} appears twice in one object")
        out[key] = value
    return out


def _constant(name: str) -> float:
    raise _RefusedError(f"{name} is not a JSON number")


def _number(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _RefusedError(f"the number {text[:40]} is too large for binary64")
    return value


def parse_certificate_text(text: str, source: str) -> Any:
    """The JSON document of ``text``; duplicate keys, NaN, infinities refused.

    Raises
    ------
    CertificateError
        Naming ``source`` and what is wrong.
    """
    try:
        return json.loads(
            text, object_pairs_hook=_pairs, parse_constant=_constant, parse_float=_number
        )
    except _RefusedError as exc:
        raise CertificateError(f"{source}: not a certificate: {exc}.") from None
    except json.JSONDecodeError as exc:
        raise CertificateError(
            f"{source}: malformed JSON at line {exc.lineno}: {exc.msg}."
        ) from None
    except (ValueError, RecursionError) as exc:  # an integer of too many digits, deep nesting
        raise CertificateError(f"{source}: not a certificate: {exc}.") from None


@cache
def _validator() -> jsonschema.protocols.Validator:
    path = resources.files("certify").joinpath(*_SCHEMA)
    schema = json.loads(path.read_text("utf-8"))
    return jsonschema.Draft202012Validator(_inlined(schema, schema.get("$defs", {})))


def _inlined(node: Any, defs: dict[str, Any], depth: int = 0) -> Any:
    """The schema with every reference to its own ``$defs`` replaced by the definition.

    The same schema, validated the same way (a ``$ref`` alone in its object means its
    target), without the reference resolution that cost jsonschema twice the rest of the
    work on a certificate of a few thousand numbers. A reference nested deeper than the
    definitions can go (a recursive one) is left as it is.
    """
    if isinstance(node, list):
        return [_inlined(v, defs, depth) for v in node]
    if not isinstance(node, dict):
        return node
    ref = node.get("$ref")
    if isinstance(ref, str) and ref.startswith("#/$defs/") and len(node) == 1 and depth < 16:
        target = defs.get(ref[len("#/$defs/") :])
        if target is not None:
            return _inlined(target, defs, depth + 1)
    return {k: _inlined(v, defs, depth) for k, v in node.items()}


def _where(path: Any) -> str:
    text = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)
    return text.lstrip(".") or "(top level)"


def _message(error: jsonschema.ValidationError) -> str:
    """``field: what is wrong``, the field named by its JSON path."""
    where = _where(error.absolute_path)
    # jsonschema types these attributes loosely (they may be unset); read them as plain data.
    instance: Any = error.instance
    required: Any = error.validator_value
    schema: Any = error.schema
    if error.validator == "required" and isinstance(instance, dict):
        missing = [k for k in required if k not in instance]
        if missing:
            field = missing[0] if where == "(top level)" else f"{where}.{missing[0]}"
            return f"{field}: missing"
    if error.validator == "additionalProperties" and isinstance(instance, dict):
        allowed = schema.get("properties", {}) if isinstance(schema, dict) else {}
        extra = sorted(k for k in instance if k not in allowed)
        if extra:
            field = extra[0] if where == "(top level)" else f"{where}.{extra[0]}"
            return f"{field}: not a field of the format"
    shown = repr(error.instance)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{where}: {shown} is not valid here ({error.message[:160]})"


def validate_structure(cert: Any, source: str = "certificate") -> None:
    """Refuse a document that is not a well-formed certificate, naming the first bad field.

    Raises
    ------
    CertificateError
        ``source: not a well-formed certificate: agents[0].M: missing.`` and the like.
    """
    if not isinstance(cert, dict):
        raise CertificateError(f"{source}: not a certificate (the document is not an object).")
    error = jsonschema.exceptions.best_match(_validator().iter_errors(cert))
    if error is not None:
        raise CertificateError(f"{source}: not a well-formed certificate: {_message(error)}.")
    seen: set[tuple[str, str]] = set()
    for k, entry in enumerate(cert["mu"]):
        edge = (entry["from"], entry["to"])
        if edge in seen:
            raise CertificateError(
                f"{source}: not a well-formed certificate: mu[{k}]: a second ratio for the "
                f"edge ({edge[0]}, {edge[1]})."
            )
        seen.add(edge)
