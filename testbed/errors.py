"""The one error a user's input can cause, with the field it is about (lowest layer: imports nothing)."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario that cannot be run. ``str()`` is the one-line message for the user."""

    def __init__(self, field_path: str, message: str, source: str | None = None):
        super().__init__(message)
        self.field_path = field_path
        self.message = message
        self.source = source

    def with_source(self, source: str) -> "ScenarioError":
        return ScenarioError(self.field_path, self.message, self.source or source)

    def __str__(self) -> str:
        where = f"{self.source}: " if self.source else ""
        return f"{where}{self.field_path}: {self.message}"


class DisplayUnavailableError(RuntimeError):
    """A PyBullet window was asked for on a machine without a display."""
