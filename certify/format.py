"""The certificate format ``certify-certificate/1``: its names, once, for every stage.

The names here are a public contract (users' scripts and outside checkers read them): the
format's versioned name, the per-agent condition names, the fields that are informative
only, and the canonical JSON text that the spec's hash is taken of. The JSON Schema of the
whole document is ``certify/certificate/certificate.schema.json``. (The checker spells the
names it needs itself: it shares no code with the producer.)
"""

from __future__ import annotations

import hashlib
import json

__all__ = [
    "CONDITIONS",
    "DT_INTERVAL",
    "D_MAX_B1",
    "D_MAX_B2",
    "FORMAT",
    "INFORMATIVE_FIELDS",
    "canonical_json",
    "certificate_json",
    "spec_sha256",
]

#: The certificate format's versioned name.
FORMAT = "certify-certificate/1"

#: The per-agent conditions, in the order of the theorem: (deltat:interval) and the two
#: bounds of (dmax:interval).
DT_INTERVAL = "dt_interval"
D_MAX_B1 = "d_max_B1"
D_MAX_B2 = "d_max_B2"
CONDITIONS = (DT_INTERVAL, D_MAX_B1, D_MAX_B2)

#: Fields that describe the run but state nothing about the network; the checker does not
#: verify them (every other field is a claim it recomputes). Listed in the certificate.
#: ``objective`` names what the design optimised (any admissible design is a valid claim);
#: ``boxes`` is each bound's count of boxes the producer's search evaluated.
INFORMATIVE_FIELDS = (
    "created",
    "tool",
    "command",
    "objective",
    "boxes",
    "bounds_settings",
    "cycle_certificate",
    "design_search",
    "default_design",
)


def canonical_json(data: object) -> str:
    """Canonical JSON text (sorted keys, no spaces) used for hashing."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def spec_sha256(spec: object) -> str:
    """SHA-256 of the canonical JSON of the normalised spec."""
    return hashlib.sha256(canonical_json(spec).encode("ascii")).hexdigest()


def certificate_json(cert: dict[str, object]) -> str:
    """The certificate as JSON text (stable key order, one trailing newline)."""
    return json.dumps(cert, indent=1) + "\n"
