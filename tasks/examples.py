"""Small task codes for timing examples and tests.

A task's code is a class instantiated with the task's ``params`` whose ``step(t, inputs)`` is
called once per job with the virtual time in seconds and the job's inputs (by message, device or
triggering task name); it returns the job's outputs. It runs in zero virtual time: its cost is
the task's execution-time model.
"""

from __future__ import annotations

from typing import Any


class Counter:
    """Outputs how many jobs ran so far and the inputs it saw (for data-flow checks)."""

    def __init__(self, start: int = 0):
        self.n = start

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        self.n += 1
        return {"count": self.n, "t": t, "seen": dict(inputs)}


class Proportional:
    """u = -gain * y for the input named ``signal``; writes the command under ``output``."""

    def __init__(self, gain: float = 1.0, signal: str = "y", output: str = "u"):
        self.gain = gain
        self.signal = signal
        self.output = output

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, Any]:
        y = inputs.get(self.signal)
        return {self.output: None if y is None else -self.gain * float(y)}


class SelfTimed:
    """Returns its own execution time: ``base`` seconds plus ``per_item`` per input."""

    def __init__(self, base: float = 1e-3, per_item: float = 0.0):
        self.base = base
        self.per_item = per_item

    def step(self, t: float, inputs: dict[str, Any]) -> tuple[dict[str, Any], float]:
        return {"t": t}, self.base + self.per_item * len(inputs)
