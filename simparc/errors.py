"""Errors that are the user's to fix, located in their file."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ConfigError", "Issue", "PeerError", "SimparcError"]


class SimparcError(Exception):
    """Base of the errors simparc reports to users without a traceback."""


@dataclass(frozen=True)
class Issue:
    """One problem in an input file: where it is and what is wrong."""

    file: str
    line: int | None
    path: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line is not None else self.file
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


class ConfigError(SimparcError):
    """Invalid input: one or more located issues, each printed on its own line."""

    def __init__(self, issues: list[Issue]):
        self.issues = sorted(issues, key=lambda i: (i.line is None, i.line or 0, i.path))
        super().__init__("\n".join(str(i) for i in self.issues))


class PeerError(SimparcError):
    """A co-simulation peer is missing, stopped answering or answered nonsense (exit status 3)."""
