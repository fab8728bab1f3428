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


def test_expressions_are_shown_as_written_not_read_as_markup() -> None:
    from dynamics import parse_spec_text

    network = parse_spec_text(
        "name: cdom\nstate: [x]\nhorizon: {T: 0.5, tau: 0.1}\n"
        'coupling: {pair: ["log(x_j - x + 3)/5"], domain: ["x_j - x + 5 > 0"]}\n'
        "agents:\n"
        "  - {name: a, x0: [0], v_max: 0.5, neighbors: [b]}\n"
        "  - {name: b, x0: [1], v_max: 0.5, neighbors: [a]}\n"
        '  - {name: c, x0: [2], v_max: 0.5, neighbors: [a], f: ["x/x - x + x/(x**2 + 1)"]}\n'
    )
    text = _render(network_summary(network))
    assert "[log(-x + x_j + 3)/5]" in text  # a bracket was read as a rich style tag
    assert "-x + x_j + 5 > 0" in text
    assert "where x != 0" in text
    assert "x**2 + 1 != 0" not in text  # evidently true conditions are not shown
