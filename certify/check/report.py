"""The outcome of a check: every failed condition with its agent, values and slack."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["CheckReport", "Failure"]


@dataclass(frozen=True)
class Failure:
    """One failed check."""

    agent: str
    condition: str
    detail: str

    def __str__(self) -> str:
        who = f"agent {self.agent}: " if self.agent else ""
        return f"FAILED {who}{self.condition}: {self.detail}"


@dataclass
class CheckReport:
    """Outcome of a check; ``ok`` when nothing failed.

    ``boxes`` counts the cover boxes re-verified, ``seconds`` the time the check took;
    ``network``, ``agents`` and ``spec_sha256`` say which network was verified.
    """

    failures: list[Failure] = field(default_factory=list)
    boxes: int = 0
    #: Covers proven by a congruent neighbourhood's replay (:mod:`certify.check.congruence`).
    shared_covers: int = 0
    seconds: float = 0.0
    #: What was verified: the embedded spec's network name, agent count and SHA-256.
    network: str = ""
    agents: int = 0
    spec_sha256: str = ""
    #: The spec file the embedded spec was compared with (``--spec``), if any.
    spec_file: str = ""

    @property
    def ok(self) -> bool:
        """Whether every check passed."""
        return not self.failures

    def fail(self, agent: str, condition: str, detail: str) -> None:
        """Record a failure."""
        self.failures.append(Failure(agent, condition, detail))
