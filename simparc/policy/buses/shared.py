"""``shared``: one medium, frames served by (message priority, queuing order) or FIFO."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..base import BusKind
from ._analysis import fifo_analysis, priority_analysis

__all__ = ["Shared"]


class Shared(BusKind):
    """One non-preemptive server; ``arbitration`` priority (the default) or fifo; messages split
    into frames of ``frame_payload`` bits."""

    name = "shared"
    summary = "one medium, by message priority or FIFO (arbitration)"
    keys = ("arbitration", "frame_payload")

    @classmethod
    def ports(cls, bus: Any, cpus: Sequence[str], layout: Any) -> list[tuple[str, bool]]:
        """One port, FIFO if ``arbitration: fifo``."""
        return [(bus.name, bus.arbitration == "fifo")]

    @classmethod
    def method(cls, bus: Any) -> str:
        """FIFO, or the non-preemptive priority analysis."""
        return "FIFO" if bus.arbitration == "fifo" else "CAN/NP (Davis 2007)"

    @classmethod
    def analyse(cls, h: Any, bus: Any, on: list[Any]) -> dict[tuple[str, str], Any]:
        """By priority or FIFO, as ``arbitration`` says (``priority_analysis``, ``fifo_analysis``)."""
        return fifo_analysis(h, bus, on) if bus.arbitration == "fifo" else priority_analysis(h, bus, on)
