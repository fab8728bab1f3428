"""The published JSON Schema and the typed record agree on what a certificate is."""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from typing import Any

import jsonschema
import pytest

from certify.bounds import BoundSettings
from certify.certificate import read_certificate
from certify.certificate.schema import certificate_schema, validate_certificate
from certify.errors import CertificateFieldError
from certify.format import certificate_json
from certify.pipeline import certify_network
from dynamics import load_network, parse_spec_text

LINE = """
name: line3
state: [x]
horizon: {T: 0.5, tau: 0.2}
coupling: {pair: ["(x_j - x)/2"]}
agents:
  - {name: a, x0: [0], v_max: 1, neighbors: [b]}
  - name: b
    x0: [1]
    v_max: 1/2
    neighbors: [a, c]
    f: ["log(x + 2) - (x + 9)/(x + 9) + (x_a - x_c)/4"]
  - {name: c, x0: [2], v_max: 1, neighbors: []}
"""


@pytest.fixture(scope="module")
def certificates() -> list[dict[str, Any]]:
    out = []
    for network in (load_network("example:consensus"), parse_spec_text(LINE)):
        run = certify_network(network, BoundSettings(tol=0.02))
        out.append(json.loads(certificate_json(run.certificate)))
    return out


def test_the_schema_is_a_valid_draft_2020_12_schema() -> None:
    schema = certificate_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)


def test_written_certificates_match_the_schema_and_read_back(
    certificates: list[dict[str, Any]],
) -> None:
    for cert in certificates:
        validate_certificate(cert)
        record = read_certificate(cert)
        assert [a.name for a in record.agents] == [a["name"] for a in cert["agents"]]
        for a, raw in zip(record.agents, cert["agents"], strict=True):
            assert a.M.upper == raw["M"]["upper"]
            assert a.reach_radius == read_exact(raw["reach"]["R"]["radius"])
            assert [c.name for c in a.conditions] == list(raw["conditions"])
        assert record.network().names == tuple(a["name"] for a in cert["spec"]["agents"])


def read_exact(value: object) -> object:
    from fractions import Fraction

    return Fraction(value)  # type: ignore[arg-type]


def _drop(path: str) -> Callable[[dict[str, Any]], None]:
    def change(cert: dict[str, Any]) -> None:
        *head, last = path.split("/")
        node: Any = cert
        for key in head:
            node = node[int(key)] if key.isdigit() else node[key]
        del node[int(last) if last.isdigit() else last]

    return change


def _set(path: str, value: object) -> Callable[[dict[str, Any]], None]:
    def change(cert: dict[str, Any]) -> None:
        *head, last = path.split("/")
        node: Any = cert
        for key in head:
            node = node[int(key)] if key.isdigit() else node[key]
        node[int(last) if last.isdigit() else last] = value

    return change


BROKEN = [
    ("no M upper", _drop("agents/1/M/upper")),
    ("no reach steps", _set("agents/0/reach_steps", [])),
    ("dt not a number", _set("dt", "a sixth")),
    ("a condition missing", _drop("agents/0/conditions/d_max_B2")),
    ("wrong format", _set("format", "certify-certificate/2")),
    ("no agents", _set("agents", [])),
    ("R centre not a list", _set("agents/0/reach/R/center", "0")),
    ("margin not a number", _set("margin", "a tenth")),
]


@pytest.mark.parametrize("change", [b[1] for b in BROKEN], ids=[b[0] for b in BROKEN])
def test_schema_and_record_reject_the_same_broken_certificates(
    certificates: list[dict[str, Any]], change: Callable[[dict[str, Any]], None]
) -> None:
    cert = copy.deepcopy(certificates[1])
    change(cert)
    with pytest.raises(CertificateFieldError):
        validate_certificate(cert)
    with pytest.raises(CertificateFieldError):
        read_certificate(cert)
