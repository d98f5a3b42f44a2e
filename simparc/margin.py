"""Stability-margin search: the largest value of one parameter before a loop fails a criterion.

``find_margin`` brackets the boundary between ``lo`` (the criterion holds) and ``hi`` (it
fails) and bisects until the bracket is narrower than the tolerance. The parameter is any dotted
path ``--set`` accepts (a latency, a period, an execution time, a gain); the criterion is a
summary metric compared to a threshold (``control.growth >= 1``: the loop diverges), checked
over ``seeds`` runs (it fails if it fails for any seed).
"""

from __future__ import annotations

import operator
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from .study import _dig, _dimension_of
from .units import parse_quantity

__all__ = ["Criterion", "Margin", "find_margin", "parse_criterion"]

_OPS: dict[str, Callable[[Any, Any], bool]] = {
    ">=": operator.ge,
    "<=": operator.le,
    ">": operator.gt,
    "<": operator.lt,
    "==": operator.eq,
    "!=": operator.ne,
}


@dataclass(frozen=True)
class Criterion:
    """``metric OP threshold``: the run *fails* when it holds (or when the metric is missing)."""

    metric: str
    op: str
    threshold: Any

    def fails(self, summary: dict[str, Any]) -> bool:
        v = _dig(summary, self.metric)
        if v is None:
            return True
        return bool(_OPS[self.op](v, self.threshold))

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.threshold}"


def parse_criterion(metric: str, until: str) -> Criterion:
    """``until`` is ``OP VALUE`` (``>= 1``, ``== true``); ValueError when malformed."""
    m = re.fullmatch(r"\s*(>=|<=|==|!=|>|<)\s*(.+?)\s*", until)
    if not m:
        raise ValueError(f"--until {until!r}: expected an operator and a value, e.g. '>= 1' or '== true'")
    op, raw = m.groups()
    low = raw.lower()
    value: Any = True if low == "true" else False if low == "false" else float(raw)
    return Criterion(metric, op, value)


@dataclass
class Margin:
    """The result: the largest passing value found, the smallest failing one, and every run."""

    path: str
    criterion: Criterion
    passing: Any
    failing: Any
    runs: list[tuple[Any, bool]] = field(default_factory=list)


def _as_number(value: Any) -> tuple[Fraction, str | None]:
    dim = _dimension_of(value)
    return (parse_quantity(value, dim) if dim else Fraction(str(value))), dim


def _format(x: Fraction, dim: str | None) -> Any:
    if dim == "duration":
        return f"{round(x)} ns"
    return float(x)


def find_margin(
    file: str | Path,
    path: str,
    criterion: Criterion,
    lo: Any,
    hi: Any,
    tolerance: float = 0.005,
    seeds: int = 1,
    overrides: tuple[str, ...] = (),
    progress: Callable[[Any, bool], None] | None = None,
) -> Margin:
    """Bisect the value of ``path`` in [lo, hi] (lo must pass, hi fail) to a relative bracket
    width of ``tolerance``."""
    import simparc

    a, dim = _as_number(lo)
    b, dim_b = _as_number(hi)
    if dim != dim_b:
        raise ValueError("lo and hi must have the same kind of unit")
    base = simparc.load(file, overrides)
    runs: list[tuple[Any, bool]] = []

    def fails(x: Fraction) -> bool:
        value = _format(x, dim)
        bad = False
        for s in range(seeds):
            sets = [*overrides, f"{path}={value}", f"seed={base.seed + s}"]
            summary = simparc.simulate(simparc.load(file, sets)).summary
            if criterion.fails(summary):
                bad = True
                break
        runs.append((value, bad))
        if progress:
            progress(value, bad)
        return bad

    if fails(a):
        raise ValueError(f"{path} = {_format(a, dim)} already fails ({criterion}): lower --lo")
    if not fails(b):
        raise ValueError(f"{path} = {_format(b, dim)} still passes ({criterion}): raise --hi")
    while (b - a) > Fraction(tolerance) * abs(b):
        mid = (a + b) / 2
        if dim == "duration":
            mid = Fraction(round(mid))
            if mid in (a, b):
                break
        if fails(mid):
            b = mid
        else:
            a = mid
    return Margin(path, criterion, _format(a, dim), _format(b, dim), runs)
