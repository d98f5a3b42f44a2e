"""Helpers shared by the schedulers' analyses (``Scheduler.analyse``)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from fractions import Fraction
from typing import Any

__all__ = ["above_one", "overload", "overload_text", "shown", "task_setup", "utilisation"]

#: a float sum of utilisations this close to 1, or to a rounding boundary of the 3 decimals a
#: message shows, is computed exactly (a float sum's error is below 1e-12 here)
_NEAR = 1e-9

Load = Callable[[], list[tuple[int, int]]]


def utilisation(load: Iterable[tuple[int, int]]) -> Fraction:
    """Σ cost / period of (cost, period) pairs, exactly."""
    return sum((Fraction(c, t) for c, t in load), Fraction(0))


def above_one(u: float, load: Load) -> bool:
    """Whether the utilisation of ``load()`` ((cost, period) pairs), of which ``u`` is a float
    sum, exceeds 1: by ``u`` unless it is within ``_NEAR`` of 1, else exactly (fractions: a sum
    of thousands of them with unrelated periods is slow, its denominators grow)."""
    if abs(u - 1.0) > _NEAR:
        return u > 1.0
    return utilisation(load()) > 1


def shown(u: float, load: Load) -> float:
    """The utilisation a message shows with 3 decimals: ``u`` (a float sum), or the float
    nearest the exact sum when ``u`` is near a rounding boundary of the third decimal."""
    if abs((u * 1000) % 1 - 0.5) < _NEAR * 1000 * max(1.0, u):
        return float(utilisation(load()))
    return u


def overload_text(u: float, above: bool, horizon: int) -> str:
    """Why a busy window did not close, for a level of utilisation ``u``."""
    if above:
        return f"overload: utilisation {u:.3f} > 1 at this priority level"
    return f"busy window does not close within {horizon} ns (utilisation {u:.3f} at this level, jitter included)"


def overload(horizon: int, load: list[tuple[int, int]]) -> str:
    """Why a busy window did not close: the utilisation of ``load`` ((cost, period) pairs) above
    1, or a window longer than ``horizon``."""
    u = math.fsum(c / t for c, t in load)
    return overload_text(shown(u, lambda: load), above_one(u, lambda: load), horizon)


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
