"""Stage 3: the certificate, format ``certify-certificate/1``.

- :mod:`~certify.certificate.writer`: the certificate of a design, built from the run's
  typed results and serialised once.
"""

from certify.certificate.writer import (
    FORMAT,
    build_certificate,
    canonical_json,
    certificate_json,
    product_log10_states,
    spec_sha256,
)

__all__ = [
    "FORMAT",
    "build_certificate",
    "canonical_json",
    "certificate_json",
    "product_log10_states",
    "spec_sha256",
]
