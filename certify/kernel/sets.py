"""Set descriptions a certificate stores and an outside tool can read."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from dynamics import format_exact

__all__ = ["Ball"]


@dataclass(frozen=True)
class Ball:
    """The closed ball B(center; radius), closure of the open set int B(center; radius).

    Centre and radius are exact rationals; the certificate spells them as numbers or strings
    that :class:`fractions.Fraction` reads back exactly.
    """

    center: tuple[Fraction, ...]
    radius: Fraction

    def to_json(self) -> dict[str, Any]:
        """``{"center": [...], "radius": ...}`` with exact spellings."""
        return {
            "center": [format_exact(c) for c in self.center],
            "radius": format_exact(self.radius),
        }

    def contains(self, point: tuple[Fraction, ...]) -> bool:
        """Exact test that ``point`` lies in the closed ball."""
        return sum((p - c) ** 2 for p, c in zip(point, self.center, strict=True)) <= self.radius**2
