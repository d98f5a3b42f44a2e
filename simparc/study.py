"""Studies: many runs of one architecture over a grid of parameters and seeds.

A study file names an architecture, the dotted paths to vary (the ones ``--set`` accepts) with
their values, how to combine them, how many seeds per point and which summary metrics to keep::

    architecture: ../auv_vortex.yaml
    vary:
      buses.vme.bandwidth: [1 Mbit/s, 4 Mbit/s, 16 Mbit/s]
      devices.alt_a.period, devices.alt_b.period: [100 ms, 200 ms]   # several paths, one value
      tasks.low_level.period: {from: 10 ms, to: 200 ms, num: 12, scale: log}
    combine: product          # or zip
    seeds: 20
    metrics: [control.altitude_error.rms, control.collided, tasks.low_level.response_time.max]

``run_study`` executes the runs on any ``concurrent.futures.Executor`` (local processes by
default, a Dask cluster's executor for studies that outgrow one machine). Every finished run is
written to ``DIR/runs/<key>.json`` the moment it finishes, so an interrupted study restarted with
the same command skips what is done.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError

from .config import _Model, _pydantic_issues, load_data
from .errors import ConfigError, Issue
from .units import DIMENSIONS, parse_quantity
from .yamlio import locate, read_yaml

__all__ = ["Run", "Study", "load_study", "run_study", "write_results"]


class Range(_Model):
    """``num`` values from ``from`` to ``to`` (both included), evenly or logarithmically spaced."""

    from_: Any = Field(alias="from")
    to: Any
    num: Annotated[int, Field(ge=2)]
    scale: Literal["linear", "log"] = "linear"


class StudySpec(_Model):
    """A study file."""

    architecture: str
    vary: Annotated[dict[str, list[Any] | Range], Field(min_length=1)]
    combine: Literal["product", "zip"] = "product"
    seeds: Annotated[int, Field(ge=1)] = 1
    metrics: Annotated[tuple[str, ...], Field(min_length=1)]
    set: dict[str, Any] = Field(default_factory=dict, description="fixed overrides for every run (e.g. duration: 200 s)")


@dataclass(frozen=True)
class Run:
    """One run of a study: the overrides of its grid point and its seed."""

    key: str
    point: int
    params: tuple[tuple[str, Any], ...]
    seed: int
    fixed: tuple[tuple[str, Any], ...] = ()

    @property
    def overrides(self) -> list[str]:
        return _overrides([*self.fixed, *self.params]) + [f"seed={self.seed}"]


def _overrides(pairs: Sequence[tuple[str, Any]]) -> list[str]:
    """``--set`` strings; a key naming several paths (``a.b, c.d``) sets them all to the value."""
    out = []
    for key, v in pairs:
        text = v if isinstance(v, str) else json.dumps(v)
        out.extend(f"{p.strip()}={text}" for p in key.split(","))
    return out


@dataclass
class Study:
    """A validated study: its architecture file and its runs."""

    file: Path
    spec: StudySpec
    architecture: Path
    runs: list[Run] = field(default_factory=list)

    @property
    def parameters(self) -> list[str]:
        return list(self.spec.vary)


def _dimension_of(value: Any) -> str | None:
    """The dimension a quantity string belongs to (None for a plain number)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return None
    text = str(value).strip()
    unit = text.lstrip("0123456789.+-eE ").strip()
    for dim, units in DIMENSIONS.items():
        if unit in units:
            return dim
    raise ValueError(f"{value!r} is not a number or a quantity with a known unit")


def _expand(r: Range) -> list[Any]:
    dim = _dimension_of(r.from_)
    if _dimension_of(r.to) != dim:
        raise ValueError("'from' and 'to' must have the same kind of unit")
    lo = parse_quantity(r.from_, dim) if dim else Fraction(str(r.from_))
    hi = parse_quantity(r.to, dim) if dim else Fraction(str(r.to))
    if r.scale == "log":
        if lo <= 0 or hi <= 0:
            raise ValueError("a log scale needs positive bounds")
        vals = [float(lo) * (float(hi) / float(lo)) ** (i / (r.num - 1)) for i in range(r.num)]
    else:
        vals = [float(lo) + (float(hi) - float(lo)) * i / (r.num - 1) for i in range(r.num)]
    if dim == "duration":  # the base unit is ns: exact integers, written with their unit
        return [f"{round(v)} ns" for v in vals]
    return vals


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; the architecture's overrides are checked on the grid's
    first and last points (``ConfigError`` located in the study file)."""
    path = Path(path)
    data, lines = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError([Issue(str(path), lines.line(()), "", "expected a mapping (architecture, vary, seeds, metrics)")])
    try:
        spec = StudySpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_pydantic_issues(exc, data, lines)) from None
    arch = (path.parent / spec.architecture).resolve()
    if not arch.is_file():
        raise ConfigError([locate(lines, data, ("architecture",), f"no such file: {spec.architecture}")])
    values: dict[str, list[Any]] = {}
    for name, v in spec.vary.items():
        try:
            values[name] = _expand(v) if isinstance(v, Range) else list(v)
        except ValueError as exc:
            raise ConfigError([locate(lines, data, ("vary", name), str(exc))]) from None
        if not values[name]:
            raise ConfigError([locate(lines, data, ("vary", name), "needs at least one value")])
    names = list(values)
    if spec.combine == "zip":
        lengths = {len(v) for v in values.values()}
        if len(lengths) != 1:
            raise ConfigError([locate(lines, data, ("combine",), "zip needs every list of values to have the same length")])
        points = list(zip(*(values[n] for n in names)))
    else:
        points = list(itertools.product(*(values[n] for n in names)))
    arch_data, arch_lines = read_yaml(arch)
    base_seed = int(arch_data.get("seed", 0)) if isinstance(arch_data, dict) else 0
    for probe in {0, len(points) - 1}:
        overrides = _overrides([*spec.set.items(), *zip(names, points[probe])])
        try:
            load_data(copy.deepcopy(arch_data), arch_lines, overrides)
        except ConfigError as exc:
            issues = []
            for issue in exc.issues:
                if issue.file == "--set":
                    name = next(
                        (n for n in names if any(issue.path == q.strip() or issue.path.startswith(q.strip()) for q in n.split(","))),
                        names[0],
                    )
                    issues.append(locate(lines, data, ("vary", name), f"{issue.path}: {issue.message}"))
                else:
                    issues.append(issue)
            raise ConfigError(issues) from None
    runs = []
    for i, point in enumerate(points):
        params = tuple(zip(names, point))
        for s in range(spec.seeds):
            seed = base_seed + s
            digest = hashlib.sha1(json.dumps([params, seed, sorted(spec.set.items())], default=str).encode()).hexdigest()[:10]
            runs.append(Run(f"{i:05d}-{s:03d}-{digest}", i, params, seed, tuple(spec.set.items())))
    return Study(path, spec, arch, runs)


def _dig(doc: Any, dotted: str) -> Any:
    for k in dotted.split("."):
        if not isinstance(doc, dict) or k not in doc:
            return None
        doc = doc[k]
    return doc


def execute(architecture: str, overrides: list[str], metrics: Sequence[str]) -> dict[str, Any]:
    """One run (a top-level function: it is shipped to worker processes or Dask workers)."""
    import simparc

    t0 = time.perf_counter()
    try:
        r = simparc.simulate(simparc.load(architecture, overrides))
        summary = r.summary
        values = {k: _dig(summary, k) for k in metrics}
        error = None
    except Exception as exc:  # a failed run is a result, not the study's end
        values = dict.fromkeys(metrics)
        error = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return {"metrics": values, "error": error, "wall_time": time.perf_counter() - t0}


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def done_runs(study: Study, folder: Path) -> dict[str, dict[str, Any]]:
    """The runs already on disk (a restarted study skips them)."""
    out = {}
    runs_dir = folder / "runs"
    keys = {r.key for r in study.runs}
    if runs_dir.is_dir():
        for f in runs_dir.glob("*.json"):
            if f.stem in keys:
                try:
                    out[f.stem] = json.loads(f.read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    continue  # a torn file: the run is simply redone
    return out


def run_study(
    study: Study,
    folder: Path,
    executor: Executor,
    progress: Callable[[int, int, int], None] | None = None,
    max_pending: int = 64,
) -> list[dict[str, Any]]:
    """Run what is not done yet; every finished run is written at once. Returns all records."""
    runs_dir = folder / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    records = done_runs(study, folder)
    todo: Iterator[Run] = iter([r for r in study.runs if r.key not in records])
    failed = sum(1 for r in records.values() if r.get("error"))
    pending: dict[Future, Run] = {}
    total = len(study.runs)

    def submit_more() -> None:
        for run in todo:
            pending[executor.submit(execute, str(study.architecture), run.overrides, list(study.spec.metrics))] = run
            if len(pending) >= max_pending:
                break

    submit_more()
    if progress:
        progress(len(records), failed, total)
    while pending:
        finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for fut in finished:
            run = pending.pop(fut)
            lost = False
            try:
                res = fut.result()
            except Exception as exc:  # the worker itself was lost (execute never raises)
                res = {
                    "metrics": dict.fromkeys(study.spec.metrics),
                    "error": f"lost worker: {type(exc).__name__}: {exc}",
                    "wall_time": math.nan,
                }
                lost = True
            rec = {"key": run.key, "point": run.point, "params": dict(run.params), "seed": run.seed, **res}
            if not lost:  # a lost run is not written: the next start of the study redoes it
                _write_atomic(runs_dir / f"{run.key}.json", json.dumps(rec, default=str))
            records[run.key] = rec
            failed += 1 if rec["error"] else 0
            if progress:
                progress(len(records), failed, total)
        submit_more()
    return [records[r.key] for r in study.runs if r.key in records]


def write_results(study: Study, records: list[dict[str, Any]], folder: Path) -> list[Path]:
    """``results.csv`` (and ``results.parquet`` when pyarrow is installed): one row per run."""
    cols = [*study.parameters, "seed", *study.spec.metrics, "wall_time", "error"]
    rows = []
    for rec in records:
        row = [rec["params"].get(p) for p in study.parameters] + [rec["seed"]]
        row += [rec["metrics"].get(m) for m in study.spec.metrics] + [rec["wall_time"], rec["error"] or ""]
        rows.append(row)
    out = [folder / "results.csv"]
    tmp = folder / ".results.csv.tmp"
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(rows)
    os.replace(tmp, out[0])
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return out

    def column(i: int) -> list[Any]:
        vals = [r[i] if not isinstance(r[i], (dict, list)) else json.dumps(r[i]) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if len(kinds) > 1 and not kinds <= {int, float}:
            vals = [None if v is None else str(v) for v in vals]  # a column of mixed types: text
        return vals

    table = pa.table({c: column(i) for i, c in enumerate(cols)})
    pq.write_table(table, folder / "results.parquet")
    out.append(folder / "results.parquet")
    return out
