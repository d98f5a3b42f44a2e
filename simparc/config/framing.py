"""How a message becomes frames on a bus: the payload of each frame and its transmission time.
Pure functions of a ``Bus`` model, shared by validation, the kernel's buses and the analysis."""

from __future__ import annotations

import math
from fractions import Fraction

from ..units import MAX_DURATION_NS
from .schema import Bus

__all__ = ["MAX_FRAMES", "frame_bits", "frame_time", "frames_problem"]

#: the most frames one message may be split into
MAX_FRAMES = 1_000_000


def frame_bits(bus: Bus, size_bits: int) -> list[int]:
    """Payload bits of each frame of a message of ``size_bits``."""
    if bus.kind == "can":
        per = 64
    else:
        per = bus.frame_payload or size_bits or 1
    full, rest = divmod(size_bits, per)
    return [per] * full + ([rest] if rest else [])


def frame_time(bus: Bus, payload_bits: int) -> int:
    """Transmission time (ns) of one frame carrying ``payload_bits``."""
    if bus.kind == "can":
        s = math.ceil(payload_bits / 8)
        bits = (55 if bus.id_format == "standard" else 80) + 10 * s
    else:
        bits = payload_bits
    return bus.overhead + math.ceil(Fraction(bits * 10**9) / bus.bandwidth)


def frames_problem(bus: Bus, size_bits: int) -> str | None:
    """Why a message of ``size_bits`` cannot be sent on ``bus`` within the clock's range, if so."""
    per = 64 if bus.kind == "can" else (bus.frame_payload or size_bits or 1)
    frames = -(-size_bits // per)
    if frames > MAX_FRAMES:
        return f"needs {frames} frames on bus {bus.name!r} (size / frame payload); at most {MAX_FRAMES:,}"
    total = frames * frame_time(bus, min(per, size_bits))
    if total > MAX_DURATION_NS:
        return (
            f"takes {total / 1e9 / 86400 / 365.25:.3g} years to send on bus {bus.name!r} at {float(bus.bandwidth):g} bit/s: "
            "beyond the clock's range (about 146 years)"
        )
    return None
