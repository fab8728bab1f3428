"""Whether a certificate is of the user's own network: its embedded spec against a spec file.

A certificate carries the normalised spec it was made for, and its hash. Whoever edits that
spec and recomputes the hash gets a consistent certificate of *another* network, which the
sections alone cannot tell from an honest one. ``certify check CERT --spec SPEC`` therefore
normalises the user's spec file the same way (the model's normal form, the one both sides
share) and requires the two documents to be equal, naming the first place where they differ.
"""

from __future__ import annotations

from typing import Any

from dynamics import Network, network_to_mapping

__all__ = ["first_difference", "spec_differs"]


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def first_difference(stated: Any, expected: Any, where: str = "spec") -> str | None:
    """The path and values of the first difference between two JSON documents, or None."""
    if isinstance(stated, dict) and isinstance(expected, dict):
        for key in expected:
            if key not in stated:
                return f"{where}.{key}: missing in the certificate (the spec file has it)"
            found = first_difference(stated[key], expected[key], f"{where}.{key}")
            if found:
                return found
        for key in stated:
            if key not in expected:
                return f"{where}.{key}: in the certificate, not in the spec file"
        return None
    if isinstance(stated, list) and isinstance(expected, list):
        for k, (s, e) in enumerate(zip(stated, expected, strict=False)):
            found = first_difference(s, e, f"{where}[{k}]")
            if found:
                return found
        if len(stated) != len(expected):
            return (
                f"{where}: {len(stated)} entries in the certificate, {len(expected)} in the "
                "spec file"
            )
        return None
    if type(stated) is not type(expected) or stated != expected:
        return f"{where}: the certificate has {_show(stated)}, the spec file {_show(expected)}"
    return None


def spec_differs(cert: dict[str, Any], network: Network) -> str | None:
    """Where the certificate's embedded spec differs from ``network``'s normal form."""
    return first_difference(cert["spec"], network_to_mapping(network))
