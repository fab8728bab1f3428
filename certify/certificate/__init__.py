"""Stage 3: the certificate, format ``certify-certificate/1``.

- :mod:`certify.format`: the format's names, canonical JSON and the spec's hash;
- :mod:`~certify.certificate.writer`: the certificate of a design, built from the run's
  typed results and serialised once (import it from there: it needs the whole producer);
- :mod:`~certify.certificate.record`: the one typed reader every consumer but the checker
  uses;
- ``certificate.schema.json``: the JSON Schema (draft 2020-12) of the format, for outside
  tools (:func:`~certify.certificate.schema.certificate_schema`).

Importing this package loads neither the solvers nor the bounds: the reports and the
command line read certificates through it.
"""

from certify.certificate.record import (
    AgentRecord,
    BoundRecord,
    CertificateRecord,
    ConditionRecord,
    FailureRecord,
    read_certificate,
)
from certify.format import FORMAT, canonical_json, certificate_json, spec_sha256

__all__ = [
    "FORMAT",
    "AgentRecord",
    "BoundRecord",
    "CertificateRecord",
    "ConditionRecord",
    "FailureRecord",
    "canonical_json",
    "certificate_json",
    "read_certificate",
    "spec_sha256",
]
