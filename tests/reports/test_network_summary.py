"""The terminal summary of a network."""

from __future__ import annotations

from fractions import Fraction

from rich.console import Console

from dynamics import load_network
from reports import format_number, network_summary


def _render(obj: object) -> str:
    console = Console(width=200, record=True)
    console.print(obj)
    return console.export_text()


def test_format_number() -> None:
    assert format_number(Fraction(1, 4)) == "0.25"
    assert format_number(Fraction(3)) == "3"
    assert format_number(Fraction(1, 3)).startswith("1/3")


def test_summary_lists_agents_and_template() -> None:
    text = _render(network_summary(load_network("example:kuramoto_grid")))
    assert "g22" in text
    assert "template" in text
    assert "sin" in text


def test_summary_truncates() -> None:
    text = _render(network_summary(load_network("example:ring1000"), max_agents=5))
    assert "995 more agents" in text
