"""What the kernel's parts see of one another: the run's shared services to its components
(``Kernel``, implemented by ``context.KernelContext``), the items CPUs and buses serve, and what
``Result`` reads of a finished run.

The components (``cpu.py``, ``multicore.py``, ``task.py``, ``interrupt.py``, ``message.py``,
``bus.py``, ``device.py``) and ``result.py`` are typed against these Protocols, so none of them
imports ``sim.py`` (which imports them). A leaf module: it imports only ``record``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

from .record import Table

__all__ = ["Activated", "FinishedRun", "InFlight", "IrqLine", "IsrItem", "JobItem", "Kernel", "MessageLink"]


class JobItem(Protocol):
    """One released job of a task, as a CPU schedules it."""

    task: Any
    index: int
    release: int
    deadline: int
    remaining: int
    start: int
    key: tuple | None
    aborted: bool
    done: bool
    split: bool


class IsrItem(Protocol):
    """One execution of an interrupt service routine."""

    irq: int
    seq: int
    priority: int
    remaining: int
    raised: int
    start: int
    split: bool


class MessageLink(Protocol):
    """A message stream as a bus carries it."""

    index: int
    size: int
    priority: int
    src_cpu: str
    dst_cpu: str

    def arrive(self, tx: Any, propagation: int) -> None:
        """``tx`` left its last port; it is delivered after ``propagation``."""


class InFlight(Protocol):
    """One message instance on a bus."""

    msg: MessageLink
    seq: int
    first_start: int
    frames_left: int
    hop: int


class IrqLine(Protocol):
    """An interrupt line, as devices raise it and its CPU completes its ISRs."""

    def fire(self, now: int) -> None:
        """The line is raised at ``now``."""

    def done(self, isr: Any, now: int) -> None:
        """An ISR of the line completed at ``now``."""


class Activated(Protocol):
    """A task as what releases it sees it (an ISR, a message delivery)."""

    name: str
    cpu: Any

    def release(self, now: int, origins: dict | None = None, trigger_data: Any = None) -> None:
        """Release a job now."""


class Kernel(Protocol):
    """The run's shared services to its components (``context.KernelContext``)."""

    env: Any
    end: int
    seed: int
    chains: bool
    #: components that changed at this instant and must decide (``flush``)
    dirty: list[Any]
    jobs: Table
    segments: Table
    isrs: Table
    messages: Table
    chain_log: Table
    rec_bus: Callable[..., None]
    rec_samples: Callable[..., None]
    rec_actuations: Callable[..., None]
    #: what the run keeps: "all", "jobs" (no execution slices) or "none" (no slices, no job rows)
    record: str
    #: the CPUs' wake-ups (``clock.WakeCalendar``)
    wakes: Any

    def table(self, *columns: str, kind: str = "rows") -> Table:
        """A new recording table (``kind``: "slices", "jobs", "per_job" or "rows")."""

    def flush(self) -> None:
        """Let the changed components decide."""


class FinishedRun(Protocol):
    """What ``Result.from_simulator`` reads of a simulator once its run is over."""

    model: Any
    seed: int
    end: int
    incomplete: tuple[str, int, str] | None
    plant: Any
    jobs: Table
    segments: Table
    isrs: Table
    messages: Table
    bus_frames: Table
    samples: Table
    actuations: Table
    chain_log: Table
    #: what the run kept ("all", "jobs", "none") and the totals of what it did not
    record: str
    slice_tally: Any
    job_tally: Any
    cpus: Sequence[Any]
    tasks: Sequence[Any]
    irqs: Sequence[Any]
    msgs: Sequence[Any]
    buses: Sequence[Any]
