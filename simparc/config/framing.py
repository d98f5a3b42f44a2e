"""How a message becomes frames on a bus: the payload of each frame and its transmission time.
Pure functions of a ``Bus`` model, shared by validation, the kernel's buses and the analysis."""

from __future__ import annotations

from ..policy import BUS_KINDS
from ..units import MAX_DURATION_NS
from .schema import Bus

__all__ = ["MAX_FRAMES", "frame_bits", "frame_time", "frames_problem"]

#: the most frames one message may be split into
MAX_FRAMES = 1_000_000


def frame_bits(bus: Bus, size_bits: int) -> list[int]:
    """Payload bits of each frame of a message of ``size_bits`` (the bus kind's framing)."""
    return BUS_KINDS[bus.kind].frame_bits(bus, size_bits)


def frame_time(bus: Bus, payload_bits: int) -> int:
    """Transmission time (ns) of one frame carrying ``payload_bits``: ``overhead`` plus the bus
    kind's bits on the wire at the bandwidth."""
    return BUS_KINDS[bus.kind].frame_time(bus, payload_bits)


def frames_problem(bus: Bus, size_bits: int) -> tuple[str, str] | None:
    """Why a message of ``size_bits`` cannot be sent on ``bus`` within the clock's range, if so:
    ``("size", why)`` (too many frames: the message's size is at fault) or ``("bandwidth", why)``
    (too slow: the bus's rate is at fault)."""
    per = BUS_KINDS[bus.kind].frame_payload(bus, size_bits)
    frames = -(-size_bits // per)
    if frames > MAX_FRAMES:
        return "size", f"needs {frames} frames on bus {bus.name!r} (size / frame payload); at most {MAX_FRAMES:,}"
    total = frames * frame_time(bus, min(per, size_bits))
    if total > MAX_DURATION_NS:
        return (
            "bandwidth",
            f"{float(bus.bandwidth):g} bit/s: a message of {size_bits} bits takes {total / 1e9 / 86400 / 365.25:.3g} years to send, beyond the clock's range (about 146 years)",
        )
    return None
