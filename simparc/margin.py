"""Stability-margin search: the largest value of one parameter before a loop fails a criterion.

``find_margin`` brackets the boundary between ``lo`` (the criterion does not hold: the run
passes) and ``hi`` (it fails), in either numeric order, and bisects until the bracket is
narrower than the tolerance (relative to the larger bound). The parameter is any dotted
path ``--set`` accepts (a latency, a period, an execution time, a gain); the criterion is a
summary metric compared to a threshold (``control.growth >= 1``: the loop diverges), checked
over ``seeds`` runs (it fails if it fails for any seed). The metric's name is checked against
the first run's summary (it must name a number or a boolean); a run in which the metric is null
(no value, e.g. ``control.collision_time`` when nothing collided) cannot be judged and stops the
search. The threshold may carry a unit (``> 5 ms``): durations are compared in seconds, the
summary's unit of time. The bracket is checked before bisecting.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from .budget import MemoryBudgetError, estimate, human_bytes
from .errors import ConfigError
from .study import _at, _dimension_of, metric_problems, metric_value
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
    """``metric OP threshold``: the run *fails* when it holds. ``shown`` is the threshold as
    written (``5 ms`` for a threshold of 0.005 s)."""

    metric: str
    op: str
    threshold: Any
    shown: str | None = None

    def fails(self, summary: dict[str, Any]) -> bool:
        """Whether the run of ``summary`` fails; ``ValueError`` when the metric is null (no
        value: the criterion cannot be evaluated) or not a number or a boolean."""
        v = metric_value(summary, self.metric)
        if v is None:
            raise ValueError(f"{self.metric} is null (no value) in this run: the criterion {self} cannot be evaluated")
        if not isinstance(v, (bool, int, float)):
            raise ValueError(f"{self.metric} is {type(v).__name__}, not a number: the criterion {self} cannot be evaluated")
        return bool(_OPS[self.op](v, self.threshold))

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.shown or self.threshold}"


def parse_criterion(metric: str, until: str) -> Criterion:
    """``until`` is ``OP VALUE`` (``>= 1``, ``== true``, ``> 5 ms``: a duration is compared in
    seconds, the summary's unit of time); ValueError (one line) when malformed."""
    m = re.fullmatch(r"\s*(>=|<=|==|!=|>|<)\s*(.+?)\s*", until)
    if not m:
        raise ValueError(f"--until {until!r}: expected an operator and a value, e.g. '>= 1' or '== true'")
    op, raw = m.groups()
    low = raw.lower()
    if low in ("true", "false"):
        return Criterion(metric, op, low == "true")
    try:
        value = float(raw)
    except ValueError:
        pass
    else:
        if not math.isfinite(value):
            raise ValueError(f"--until {until!r}: the value must be finite")
        return Criterion(metric, op, value)
    try:
        dim = _dimension_of(raw)
    except ValueError:
        raise ValueError(
            f"--until {until!r}: {raw!r} is not a number, true, false or a duration (e.g. '> 5 ms'; times in the summary are in seconds)"
        ) from None
    if dim != "duration":
        raise ValueError(
            f"--until {until!r}: give a {dim} as a plain number in the metric's unit (only durations are converted: to seconds)"
        )
    try:
        seconds = float(parse_quantity(raw, "duration")) / 1e9
    except ValueError as exc:
        raise ValueError(f"--until {until!r}: {exc}") from None
    return Criterion(metric, op, seconds, raw)


@dataclass
class Margin:
    """The result: the passing value found nearest the boundary, the failing one nearest it,
    every value tried (``runs``: value, fails) and the number of simulations (seeds included)."""

    path: str
    criterion: Criterion
    passing: Any
    failing: Any
    runs: list[tuple[Any, bool]] = field(default_factory=list)
    simulations: int = 0


def _as_number(value: Any) -> tuple[Fraction, str | None]:
    dim = _dimension_of(value)
    return (parse_quantity(value, dim) if dim else Fraction(str(value))), dim


def _format(x: Fraction, dim: str | None) -> Any:
    if dim == "duration":
        return f"{round(x)} ns"
    if dim == "integer":
        return round(x)
    return float(x)


def _is_duration(file: str | Path, overrides: tuple[str, ...], path: str, value: Any) -> bool:
    """Whether ``path`` holds a duration: the plain number ``value`` is read there as that many
    seconds, stored in integer ns."""
    import simparc

    try:
        m = simparc.load(file, [*overrides, f"{path}={value}"])
    except Exception:  # the first run reports the problem with the value itself
        return False
    stored = _at(m.model_dump(mode="json", by_alias=True), path)
    return isinstance(stored, int) and not isinstance(stored, bool) and Fraction(str(value)) * 10**9 == stored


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
    max_bytes: int | None = None,
) -> Margin:
    """Bisect the value of ``path`` between ``lo`` (must pass) and ``hi`` (must fail), in either
    order, to a bracket narrower than ``tolerance`` times the larger bound's magnitude.

    ``ValueError`` (a one-line message) for a bad tolerance, seed count or bracket, and for a
    metric the runs' summary does not have (with the closest name), and for a value whose run
    is estimated to record more than ``max_bytes`` (``budget.estimate``), before it runs, or
    whose timeseries rows turn out wider than estimated and so more (``simulate(max_bytes=)``)."""
    import simparc

    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"--tolerance must be a number > 0, not {tolerance!r}")
    if seeds < 1:
        raise ValueError(f"--seeds must be at least 1, not {seeds}")
    try:
        a, dim = _as_number(lo)
        b, dim_b = _as_number(hi)
    except ValueError as exc:
        raise ValueError(f"--lo/--hi: {exc}") from None
    if dim != dim_b:
        raise ValueError(f"--lo {lo!r} and --hi {hi!r} must have the same kind of unit")
    if a == b:
        raise ValueError(f"--lo and --hi are the same value ({lo!r}): nothing to bisect")
    if path == "seed" or path.startswith("seed."):
        raise ValueError("--vary seed: the seeds of each value are --seeds; vary a parameter of the model")
    base = simparc.load(file, overrides)
    for flag, raw in (("--lo", lo), ("--hi", hi)):  # each end as the file would take it (its unit, its range)
        try:
            simparc.load(file, [*overrides, f"{path}={raw}"])
        except ConfigError as exc:
            raise ValueError(f"--vary {path}: {flag} {raw}: {exc.issues[0].message}") from None
    if dim is None and _is_duration(file, overrides, path, lo if a else hi):
        a, b, dim = a * 10**9, b * 10**9, "duration"  # plain numbers of seconds: bisect in ns
    elif dim is None and a.denominator == b.denominator == 1:
        try:  # a field that takes whole numbers only (a priority, a count): bisect on integers
            simparc.load(file, [*overrides, f"{path}={float(a) + 0.5}"])
        except ConfigError:
            dim = "integer"
    runs: list[tuple[Any, bool]] = []
    count = [0]

    def fails(x: Fraction) -> bool:
        value = _format(x, dim)
        bad = False
        for s in range(seeds):
            sets = [*overrides, f"{path}={value}", f"seed={base.seed + s}"]
            model = simparc.load(file, sets)
            if max_bytes is not None and (b := estimate(model, "jobs")).total > max_bytes:
                raise ValueError(
                    f"the run with {path} = {value} would record {b.describe()}: more than --max-memory ({human_bytes(max_bytes)}); "
                    "narrow --lo/--hi, a shorter duration (--set duration=...), or --max-memory none"
                )
            try:  # the summary alone: no slices
                summary = simparc.simulate(model, record="jobs", max_bytes=max_bytes).summary
            except MemoryBudgetError as exc:  # rows wider than estimated (task code's long lists)
                raise ValueError(f"the run with {path} = {value}, seed {base.seed + s}: {exc}") from None
            count[0] += 1
            if summary.get("complete") is False:  # a fault in the code or the plant: no verdict
                why = (summary.get("incomplete") or {}).get("reason", "unknown reason")
                raise ValueError(f"the run with {path} = {value}, seed {base.seed + s} stopped early: {why}")
            if count[0] == 1:
                problem = metric_problems(summary, [criterion.metric]).get(criterion.metric)
                if problem:
                    raise ValueError(f"--metric {problem}")
            if metric_value(summary, criterion.metric) is None:
                raise ValueError(
                    f"--metric {criterion.metric} is null (no value) in the run with {path} = {value}, seed {base.seed + s}: "
                    f"the criterion {criterion} cannot be evaluated there; choose a metric that has a value in every run"
                )
            if criterion.fails(summary):
                bad = True
                break
        runs.append((value, bad))
        if progress:
            progress(value, bad)
        return bad

    if fails(a):
        raise ValueError(f"{path} = {_format(a, dim)} already fails ({criterion}): --lo must be a value that passes")
    if not fails(b):
        raise ValueError(f"{path} = {_format(b, dim)} still passes ({criterion}): --hi must be a value that fails")
    width = Fraction(tolerance) * max(abs(a), abs(b))
    while abs(b - a) > width:
        mid = (a + b) / 2
        if dim in ("duration", "integer"):
            mid = Fraction(round(mid))
            if mid in (a, b):
                break
        if fails(mid):
            b = mid
        else:
            a = mid
    return Margin(path, criterion, _format(a, dim), _format(b, dim), runs, count[0])
