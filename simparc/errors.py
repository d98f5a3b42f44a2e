"""Errors that are the user's to fix, located in their file."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ConfigError", "Issue", "PeerError", "PlantError", "RunError", "SimparcError", "TaskCodeError", "seconds_text"]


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
        text = f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"
        return one_line(text)


def one_line(text: str) -> str:
    """``text`` with its control characters (a newline in a name) written as escapes, so that
    a message stays one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


class ConfigError(SimparcError):
    """Invalid input: one or more located issues, each printed on its own line."""

    def __init__(self, issues: list[Issue]):
        self.issues = sorted(issues, key=lambda i: (i.line is None, i.line or 0, i.path))
        super().__init__("\n".join(str(i) for i in self.issues))


class UserInterrupt(KeyboardInterrupt):
    """The user stopped the program: Ctrl-C (SIGINT) or SIGTERM, as raised by the CLI's signal
    handlers. A plain ``KeyboardInterrupt`` raised by task code is a fault of that code instead."""

    def __init__(self, signum: int = 2):
        super().__init__(signum)
        self.signum = signum

    @property
    def exit_status(self) -> int:
        """The shell's status for a process ended by this signal (130 for SIGINT, 143 for SIGTERM)."""
        return 128 + self.signum


class PeerError(SimparcError):
    """A co-simulation peer is missing, stopped answering or answered nonsense (exit status 3)."""


def seconds_text(t_ns: int) -> str:
    """Virtual time ``t_ns`` as exact decimal seconds without trailing zeros (``0.034``)."""
    sign = "-" if t_ns < 0 else ""
    whole, frac = divmod(abs(t_ns), 1_000_000_000)
    text = f"{whole}.{frac:09d}".rstrip("0").rstrip(".")
    return sign + text


class RunError(SimparcError):
    """A fault at virtual time ``t_ns`` that stops a run (exit status 2): what was simulated up
    to that instant is kept and marked incomplete. ``kind`` names the culprit in the summary."""

    kind = "run"

    def __init__(self, t_ns: int, message: str):
        self.t_ns = t_ns
        self.message = message
        super().__init__(self.describe())

    def __reduce__(self) -> tuple:  # picklable (a study's worker sends it to its parent)
        return (type(self), (self.t_ns, self.message))

    def describe(self) -> str:
        """The one-line report: where, when, what."""
        return f"at t = {seconds_text(self.t_ns)} s: {self.message}"


class TaskCodeError(RunError):
    """The user's task code broke its contract (``simparc.contracts``) or raised, in job ``job``
    of task ``task`` at virtual time ``t_ns``."""

    kind = "task"

    def __init__(self, task: str, job: int, t_ns: int, message: str):
        self.task = task
        self.job = job
        super().__init__(t_ns, message)

    def __reduce__(self) -> tuple:
        return (type(self), (self.task, self.job, self.t_ns, self.message))

    def describe(self) -> str:
        return f"task {self.task!r} job {self.job} at t = {seconds_text(self.t_ns)} s: {self.message}"


class PlantError(RunError):
    """The plant failed at virtual time ``t_ns``: a non-finite state or command, or its model raised."""

    kind = "plant"

    def describe(self) -> str:
        return f"plant at t = {seconds_text(self.t_ns)} s: {self.message}"
