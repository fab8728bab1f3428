"""Test settings shared by the whole suite."""

import json
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", deadline=None, suppress_health_check=[HealthCheck.too_slow], max_examples=60
)
settings.load_profile("default")


@pytest.fixture(autouse=True)
def _every_certificate_matches_the_schema(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every certificate a test writes is validated against the published JSON Schema."""
    import certify.pipeline
    from certify.certificate.schema import validate_certificate

    build = certify.pipeline.build_certificate

    def validated(*args: Any, **kwargs: Any) -> dict[str, Any]:
        cert = build(*args, **kwargs)
        validate_certificate(json.loads(json.dumps(cert)), "a certificate the suite wrote")
        return cert

    monkeypatch.setattr(certify.pipeline, "build_certificate", validated)
