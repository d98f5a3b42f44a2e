"""Interrupts: the lines (``IrqRT``: a timer, or raised by deliveries and devices) and one
execution of their service routine (``Isr``), which the CPU of the line serves before tasks.
When an ISR completes it is recorded and releases the tasks its line ``activates``."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .cpu import CpuRT
    from .services import Activated, Kernel

__all__ = ["IrqRT", "Isr"]


class Isr:
    """One execution of an interrupt service routine."""

    __slots__ = ("irq", "priority", "raised", "remaining", "seq", "split", "start")
    is_isr = True

    def __init__(self, irq: int, seq: int, priority: int, remaining: int, raised: int):
        self.irq = irq
        self.seq = seq
        self.priority = priority
        self.remaining = remaining
        self.raised = raised
        self.start = -1
        self.split = False


class IrqRT:
    """An interrupt line."""

    def __init__(self, kernel: Kernel, index: int, name: str, cpu: CpuRT, handler: int, priority: int, period: int | None, offset: int):
        self.kernel = kernel
        self.index = index
        self.name = name
        self.cpu = cpu
        self.handler = handler
        self.priority = priority
        self.period = period
        self.offset = offset
        #: the tasks its ISR releases (set by the simulator from the wiring)
        self.activates: list[Activated] = []
        self.count = 0
        self._rec = kernel.isrs.add

    def start(self) -> None:
        """Put the line's timer (if any) in its CPU's release calendar: at one instant, timer
        ticks come before task releases (whose order is their index), in declaration order."""
        if self.period is not None and self.offset < self.kernel.end:
            self.cpu.add_periodic(self, self.index - (1 << 62), self.offset)

    def periodic(self, now: int, k: int) -> int:
        """A timer tick now; the next one, or -1."""
        self.fire(now)
        nxt = self.offset + (k + 1) * self.period
        return nxt if nxt < self.kernel.end else -1

    def fire(self, now: int) -> None:
        """The line is raised now."""
        if now >= self.kernel.end:
            return
        self.count += 1
        self.cpu.raise_isr(Isr(self.index, self.count - 1, self.priority, self.handler, now))

    def done(self, isr: Isr, now: int) -> None:
        """An ISR of this line completed at ``now``: recorded, its tasks released."""
        self._rec(isr.irq, isr.seq, isr.raised, isr.start, now, 1 if isr.split else 0)
        for t in self.activates:
            t.release(now)
