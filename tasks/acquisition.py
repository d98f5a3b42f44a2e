"""Acquisition of the altimeters into the Relevant Information (the paper's section 2.2).

Each job reads the latest answer of every altimeter device it lists, checks validity (an answer
exists, within range) and keeps the last valid value when a sensor drops out, optionally through
a short median filter; it publishes the ranges and their validity.
"""

from __future__ import annotations

from collections import deque
from typing import Any

__all__ = ["Altimeters"]


class Altimeters:
    """``params: {sensors: [alt_rear, alt_front, ...], median: 1, max_range: 500}``."""

    def __init__(self, sensors: list[str], median: int = 1, max_range: float = 1e9):
        if not sensors:
            raise ValueError("Altimeters needs the list of its sensor devices")
        self.sensors = list(sensors)
        self.max_range = float(max_range)
        self.history = {s: deque(maxlen=max(1, int(median))) for s in self.sensors}
        self.last: dict[str, float | None] = dict.fromkeys(self.sensors)

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        ranges: list[float | None] = []
        valid: list[bool] = []
        for s in self.sensors:
            v = inputs.get(s)
            ok = isinstance(v, (int, float)) and 0.0 <= v <= self.max_range
            if ok:
                h = self.history[s]
                h.append(float(v))
                self.last[s] = sorted(h)[len(h) // 2]
            ranges.append(self.last[s])
            valid.append(ok)
        return {"ranges": ranges, "valid": valid}
