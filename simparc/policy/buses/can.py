"""``can``: CAN 2.0 framing and identifier priority (Davis, Burns, Bril & Lukkien 2007)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..base import BusKind, Violation
from ._analysis import priority_analysis

__all__ = ["Can"]


class Can(BusKind):
    """``shared`` with CAN framing: 8-byte frames of 55 + 10 s bits for a standard identifier,
    80 + 10 s extended (s data bytes, worst-case bit stuffing), by message priority."""

    name = "can"
    summary = "CAN: 8-byte frames, worst-case stuffing, identifier priority (id_format)"
    keys = ("id_format",)

    @classmethod
    def frame_payload(cls, bus: Any, size_bits: int) -> int:
        """8 data bytes per frame."""
        return 64

    @classmethod
    def wire_bits(cls, bus: Any, payload_bits: int) -> int:
        """The worst-case stuffed frame length."""
        s = math.ceil(payload_bits / 8)
        return (55 if bus.id_format == "standard" else 80) + 10 * s

    @classmethod
    def check_messages(cls, bus: Any, messages: Sequence[tuple[int, Any, str | None]]) -> list[Violation]:
        """Identifiers (message priorities, default: declaration order) are unique on a bus."""
        out: list[Violation] = []
        seen: dict[int, str] = {}
        for i, msg, _cpu in messages:
            prio = msg.priority if msg.priority is not None else i
            if prio in seen:
                out.append((("messages", i, "priority"), f"CAN identifier {prio} is also used by message {seen[prio]!r}"))
            seen[prio] = msg.name
        return out

    @classmethod
    def method(cls, bus: Any) -> str:
        """Non-preemptive fixed priority per frame."""
        return "CAN/NP (Davis 2007)"

    @classmethod
    def analyse(cls, h: Any, bus: Any, on: list[Any]) -> dict[tuple[str, str], Any]:
        """Non-preemptive fixed priority per frame (``priority_analysis``)."""
        return priority_analysis(h, bus, on)
