"""What the kernel's parts see of one another: the simulator's services to its CPUs, buses and
devices, the items they serve, and what ``Result`` reads of a finished run.

``Simulator`` and its ``Job``, ``Isr``, ``Transmission`` and ``IrqRT`` (``kernel/sim.py``)
satisfy these Protocols; ``cpu.py``, ``bus.py``, ``device.py`` and ``result.py`` are typed against
them, so none of them imports ``sim.py`` (which imports them). A leaf module: it imports only
``record``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

from .record import Table

__all__ = ["FinishedRun", "InFlight", "IrqLine", "IsrItem", "JobItem", "Kernel", "MessageLink"]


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


class InFlight(Protocol):
    """One message instance on a bus."""

    msg: MessageLink
    seq: int
    first_start: int
    frames_left: int
    hop: int


class IrqLine(Protocol):
    """An interrupt line a device raises."""

    def fire(self, now: int) -> None:
        """The line is raised at ``now``."""


class Kernel(Protocol):
    """The simulator's services to its CPUs, bus ports and devices."""

    env: Any
    end: int
    #: components that changed at this instant and must decide (``flush``)
    dirty: list[Any]
    jobs: Table
    segments: Table
    rec_bus: Callable[..., None]
    rec_samples: Callable[..., None]
    rec_actuations: Callable[..., None]

    def flush(self) -> None:
        """Let the changed components decide."""

    def isr_done(self, isr: Any, now: int) -> None:
        """An ISR completed at ``now``."""

    def arrive(self, tx: Any, propagation: int) -> None:
        """A transmission left its last port; it is delivered after ``propagation``."""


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
    cpus: Sequence[Any]
    tasks: Sequence[Any]
    irqs: Sequence[Any]
    msgs: Sequence[Any]
    buses: Sequence[Any]
