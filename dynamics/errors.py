"""Exceptions raised while building or loading a network model.

Every exception carries the location of the offending input as a dotted path in the spec
schema (``agents[2].f[1]``, ``horizon.tau``) so that command-line tools can print one line
naming where the problem is.
"""

from __future__ import annotations

__all__ = ["ExpressionError", "ModelError", "SpecError"]


class ModelError(ValueError):
    """A network or agent violates a condition of the paper's setting.

    Parameters
    ----------
    field
        Location of the offending value as a path in the spec schema, relative to the object
        being validated (for example ``"v_max"`` for an agent, ``"agents[3].neighbors"`` for
        a network). Empty when the whole object is at fault.
    message
        A full sentence describing the problem, carrying the offending value.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def within(self, prefix: str) -> ModelError:
        """Return the same error with ``prefix`` prepended to its location."""
        if not prefix:
            return self
        if not self.field:
            return type(self)(prefix, self.message)
        sep = "" if self.field.startswith("[") else "."
        return type(self)(f"{prefix}{sep}{self.field}", self.message)


class ExpressionError(ModelError):
    """An expression string is not in the whitelisted grammar or names a foreign symbol."""


class SpecError(ValueError):
    """A spec file cannot be read or does not describe a valid network.

    Parameters
    ----------
    source
        The file the spec came from (or ``"<string>"``, ``"example:NAME"``).
    location
        Path of the offending field in the spec schema, empty for file-level problems.
    message
        A full sentence describing the problem.
    """

    def __init__(self, source: str, location: str, message: str) -> None:
        self.source = source
        self.location = location
        self.message = message
        parts = [p for p in (source, location) if p]
        super().__init__(": ".join([*parts, message]))
