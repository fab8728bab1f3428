"""--deadline: the searches stop when the time is up, the bounds stay rigorous and check."""

from __future__ import annotations

from pathlib import Path

import dynamics
from certify.bounds.compute import BoundSettings
from certify.check import check_certificate
from certify.cli import main
from certify.pipeline import certify_network


def test_a_deadline_run_states_looser_bounds_that_check() -> None:
    network = dynamics.load_network("example:kuramoto_grid")  # searched (not affine)
    free = certify_network(network, BoundSettings(steps=2))
    rushed = certify_network(network, BoundSettings(steps=2, deadline=1e-3))
    settings = rushed.certificate["bounds_settings"]
    assert settings["deadline_s"] == 1e-3
    assert settings["deadline_hit"] is True
    stops = {b["stopped"] for a in rushed.certificate["agents"] for b in (a["M"], a["L1"], a["L2"])}
    assert "deadline" in stops
    assert check_certificate(rushed.certificate).ok
    # looser, never tighter: every upper end at least the unhurried one's lower end
    for a, b in zip(rushed.certificate["agents"], free.certificate["agents"], strict=True):
        for q in ("L1", "L2"):
            assert float(a[q]["upper"]) >= float(b[q]["lower"])
    assert "deadline_s" not in free.certificate["bounds_settings"]


def test_run_takes_a_deadline_on_the_command_line(tmp_path: Path) -> None:
    code = main(
        ["run", "example:consensus", "-o", str(tmp_path), "--deadline", "0.001", "--steps", "2"]
    )
    assert code == 0
    assert main(["check", str(tmp_path / "certificate.json")]) == 0


def test_an_affine_network_is_not_cut_short_by_a_deadline() -> None:
    # Its bounds are in closed form (no search to stop), exact however short the deadline.
    network = dynamics.load_network("example:consensus")
    rushed = certify_network(network, BoundSettings(steps=2, deadline=1e-3))
    assert rushed.certificate["bounds_settings"]["deadline_hit"] is False
    stops = {b["stopped"] for a in rushed.certificate["agents"] for b in (a["M"], a["L1"], a["L2"])}
    assert stops == {"tol"}
    assert check_certificate(rushed.certificate).ok
