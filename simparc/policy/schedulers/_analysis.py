"""Helpers shared by the schedulers' analyses (``Scheduler.analyse``)."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

__all__ = ["overload", "task_setup"]


def overload(horizon: int, load: list[tuple[int, int]]) -> str:
    """Why a busy window did not close: the utilisation of ``load`` ((cost, period) pairs) above
    1, or a window longer than ``horizon``."""
    u = sum((Fraction(c, t) for c, t in load), Fraction(0))
    if u > 1:
        return f"overload: utilisation {float(u):.3f} > 1 at this priority level"
    return f"busy window does not close within {horizon} ns (utilisation {float(u):.3f} at this level, jitter included)"


def task_setup(h: Any, on: list[Any], isr_int: list[Any] | str) -> tuple[dict[tuple[str, str], Any], list[Any]]:
    """Outcomes of tasks that cannot be analysed whatever the scheduler; the rest."""
    out: dict[tuple[str, str], Any] = {}
    rest = []
    for t in on:
        a = h.act[("task", t.name)]
        if isinstance(a, str):
            out[("task", t.name)] = a
        elif isinstance(isr_int, str):
            out[("task", t.name)] = isr_int
        else:
            rest.append(t)
    return out, rest
