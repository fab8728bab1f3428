"""The JSON Schema of ``certify-certificate/1`` (draft 2020-12), shipped with the package.

The schema is the format's published contract: outside tools validate a certificate against
``certificate.schema.json`` with any JSON Schema implementation; here it is validated with
``jsonschema``. A certificate that the schema accepts is one the typed record
(:func:`certify.certificate.record.read_certificate`) reads; whether its claims hold is for
``certify check`` to say.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

import jsonschema

from certify.errors import CertificateFieldError

__all__ = ["SCHEMA_FILE", "certificate_schema", "validate_certificate"]

#: The schema's file name inside the package ``certify.certificate``.
SCHEMA_FILE = "certificate.schema.json"


@cache
def certificate_schema() -> dict[str, Any]:
    """The schema as a mapping."""
    text = resources.files("certify.certificate").joinpath(SCHEMA_FILE).read_text("utf-8")
    schema: dict[str, Any] = json.loads(text)
    return schema


@cache
def _validator() -> jsonschema.protocols.Validator:
    schema = certificate_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def validate_certificate(cert: object, source: str = "certificate") -> None:
    """Raise :class:`CertificateFieldError` naming the first field the schema rejects."""
    error = jsonschema.exceptions.best_match(_validator().iter_errors(cert))  # type: ignore[arg-type]
    if error is not None:
        path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in error.absolute_path)
        raise CertificateFieldError(source, path.lstrip(".") or "(top level)", error.message)
