"""Whether each horizon's certificate was ready before its horizon began (online and plan).

A certificate that arrives after its horizon has begun is of no use to the agents it was
for: they moved without one. With wall-clock horizons (``--realtime``) a late certificate is
a failure of the run; without them a horizon lasts only as long as its simulation, and how
early a certificate was says nothing about keeping up with the network.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

__all__ = ["Readiness", "readiness"]


class _Timed(Protocol):
    """A horizon record: its index and how early its certificate was (None: the first)."""

    @property
    def index(self) -> int: ...

    @property
    def ready_early(self) -> float | None: ...


@dataclass(frozen=True)
class Readiness:
    """How many later horizons had their certificate before they began, and which did not.

    Attributes
    ----------
    ready
        Horizons after the first whose certificate was ready before they began.
    later
        Horizons after the first.
    late
        The indices (1-based) of the horizons whose certificate was late, with how late
        (seconds).
    realtime
        Whether each horizon lasted its duration of wall-clock time (only then does being
        late fail the run).
    earliest, latest
        The largest and smallest number of seconds a certificate was ready early (negative:
        late), None without later horizons.
    """

    ready: int
    later: int
    late: tuple[tuple[int, float], ...]
    realtime: bool
    earliest: float | None = None
    latest: float | None = None

    @property
    def failed(self) -> bool:
        """Whether a certificate was late while the horizons ran in wall-clock time."""
        return self.realtime and bool(self.late)

    def to_json(self) -> dict[str, Any]:
        """The ``readiness`` entry of ``summary.json`` and ``plan.json``."""
        return {
            "realtime": self.realtime,
            "ready_before_their_horizon": self.ready,
            "later_horizons": self.later,
            "late_horizons": [index for index, _ in self.late],
            "earliest_seconds": None if self.earliest is None else round(self.earliest, 3),
            "latest_seconds": None if self.latest is None else round(self.latest, 3),
        }

    def line(self) -> str:
        """One line for the run's closing summary ('' when there is nothing to say)."""
        if not self.later:
            return ""
        if not self.realtime:
            return (
                "horizons ran as fast as they were simulated; --realtime lets each last its "
                "duration of wall-clock time and tells whether every certificate was ready "
                "before its horizon began"
            )
        assert self.earliest is not None  # noqa: S101 - set with later
        assert self.latest is not None  # noqa: S101
        text = (
            f"ready before their horizon: {self.ready}/{self.later} (earliest "
            f"{self.earliest:+.2f} s, latest {self.latest:+.2f} s, wall-clock horizons)"
        )
        if self.late:
            shown = ", ".join(f"{index} ({-early:.2f} s)" for index, early in self.late[:6])
            more = f" and {len(self.late) - 6} more" if len(self.late) > 6 else ""
            text += f"; late: horizon {shown}{more}"
        return text


def readiness(horizons: Sequence[_Timed], realtime: bool) -> Readiness:
    """The readiness of a run's horizons (the first, certified before anything ran, is not
    counted)."""
    later = [(h.index, h.ready_early) for h in horizons if h.ready_early is not None]
    late = tuple((index, float(early)) for index, early in later if early < 0)
    times = [float(early) for _, early in later]
    return Readiness(
        ready=len(later) - len(late),
        later=len(later),
        late=late,
        realtime=realtime,
        earliest=max(times) if times else None,
        latest=min(times) if times else None,
    )
