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

``seed`` may be varied (each value is a run's seed; ``seeds`` must then be 1) or set (the first
seed of every point; the architecture's own ``seed`` otherwise).

``run_study`` executes the runs on any ``concurrent.futures.Executor`` (local processes by
default, a Dask cluster's executor for studies that outgrow one machine). Every finished run is
written to ``DIR/runs/<key>.json`` the moment it finishes, with the run's whole summary and the
digest of its inputs (``simparc.digest``: the validated model, the code it loads, simparc
itself). The key names the grid point and seed only, so a restart finds the file and keeps it
only if the digest is unchanged; a failed run is always retried. ``RestartReport`` says what
was kept, redone (and why), retried and new.
"""

from __future__ import annotations

import copy
import csv
import difflib
import hashlib
import itertools
import json
import math
import os
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError

from .config import _Model, _pydantic_issues, load_data
from .digest import PARTS, Digester, RunDigest
from .errors import ConfigError, Issue
from .units import DIMENSIONS, parse_quantity
from .yamlio import Lines, locate, read_yaml

__all__ = [
    "RestartReport",
    "Run",
    "Study",
    "StudyRun",
    "execute",
    "load_study",
    "metric_problems",
    "run_study",
    "worker_init",
    "write_results",
]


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
    """One run of a study: the overrides of its grid point and its seed.

    ``key`` names the run file; it depends on the point's values and the seed only, so the same
    run keeps its file when anything else changes (the file's digest then tells it is stale).
    """

    key: str
    point: int
    params: tuple[tuple[str, Any], ...]
    seed: int
    fixed: tuple[tuple[str, Any], ...] = ()

    @property
    def overrides(self) -> list[str]:
        """The ``--set`` strings of this run (the fixed ones, the point's, then the seed)."""
        pairs = [(k, v) for k, v in (*self.fixed, *self.params) if k != "seed"]
        return _overrides(pairs) + [f"seed={self.seed}"]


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
    data: Any = field(default=None, repr=False)
    lines: Lines | None = field(default=None, repr=False)

    @property
    def parameters(self) -> list[str]:
        """The varied keys, in the file's order."""
        return list(self.spec.vary)

    def metric_issue(self, name: str, message: str) -> Issue:
        """An ``Issue`` located at the metric ``name`` in the study file."""
        i = self.spec.metrics.index(name)
        if self.lines is None:
            return Issue(str(self.file), None, f"metrics[{i}]", message)
        return locate(self.lines, self.data, ("metrics", i), message)


def _dimension_of(value: Any) -> str | None:
    """The dimension a quantity string belongs to (None for a plain number, e.g. ``"15"``)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return None
    text = str(value).strip()
    unit = text.lstrip("0123456789.+-eE ").strip()
    if not unit and text:
        try:
            float(text)
        except ValueError:
            pass
        else:
            return None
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


def _as_seed(value: Any) -> int:
    """A seed value: an integer (a float with an integral value from a range counts)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
        raise ValueError(f"a seed must be an integer, not {value!r}")
    return int(value)


def _run_key(params: tuple[tuple[str, Any], ...], seed: int) -> str:
    text = json.dumps([[list(p) for p in params], seed], default=str, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:16]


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
    for name in values:
        paths = [q.strip() for q in name.split(",")]
        if "seed" not in paths:
            continue
        if len(paths) > 1:
            raise ConfigError([locate(lines, data, ("vary", name), "'seed' must be varied alone, not with other paths")])
        if spec.seeds != 1:
            raise ConfigError([locate(lines, data, ("seeds",), "with 'seed' in vary, each value is a run's seed: leave seeds at 1")])
        if "seed" in spec.set:
            raise ConfigError([locate(lines, data, ("set", "seed"), "'seed' is both set and varied")])
        try:
            values[name] = [_as_seed(x) for x in values[name]]
        except ValueError as exc:
            raise ConfigError([locate(lines, data, ("vary", name), str(exc))]) from None
    names = list(values)
    if spec.combine == "zip":
        lengths = {len(v) for v in values.values()}
        if len(lengths) != 1:
            raise ConfigError([locate(lines, data, ("combine",), "zip needs every list of values to have the same length")])
        points = list(zip(*(values[n] for n in names)))
    else:
        points = list(itertools.product(*(values[n] for n in names)))
    arch_data, arch_lines = read_yaml(arch)
    if "seed" in spec.set:
        try:
            base_seed = _as_seed(spec.set["seed"])
        except ValueError as exc:
            raise ConfigError([locate(lines, data, ("set", "seed"), str(exc))]) from None
    else:
        base_seed = arch_data.get("seed", 0) if isinstance(arch_data, dict) else 0
        base_seed = base_seed if isinstance(base_seed, int) and not isinstance(base_seed, bool) else 0
    fixed = tuple((k, v) for k, v in spec.set.items() if k != "seed")
    for probe in {0, len(points) - 1}:
        overrides = _overrides([*fixed, *zip(names, points[probe])])
        try:
            load_data(copy.deepcopy(arch_data), arch_lines, overrides)
        except ConfigError as exc:
            issues = []
            for issue in exc.issues:
                if issue.file == "--set":
                    name = next(
                        (n for n in names if any(issue.path == q.strip() or issue.path.startswith(q.strip()) for q in n.split(","))),
                        None,
                    )
                    if name is None:
                        set_key = next((k for k, _ in fixed if issue.path.startswith(k)), None)
                        where = ("set", set_key) if set_key else ("vary", names[0])
                        issues.append(locate(lines, data, where, f"{issue.path}: {issue.message}"))
                    else:
                        issues.append(locate(lines, data, ("vary", name), f"{issue.path}: {issue.message}"))
                else:
                    issues.append(issue)
            raise ConfigError(issues) from None
    runs = []
    for i, point in enumerate(points):
        params = tuple(zip(names, point))
        varied_seed = dict(params).get("seed")
        for s in range(spec.seeds):
            seed = varied_seed if varied_seed is not None else base_seed + s
            runs.append(Run(_run_key(params, seed), i, params, seed, fixed))
    return Study(path, spec, arch, runs, data, lines)


def _dig(doc: Any, dotted: str) -> Any:
    for k in dotted.split("."):
        if not isinstance(doc, dict) or k not in doc:
            return None
        doc = doc[k]
    return doc


def _has(doc: Any, dotted: str) -> bool:
    for k in dotted.split("."):
        if not isinstance(doc, dict) or k not in doc:
            return False
        doc = doc[k]
    return True


def _leaves(doc: Any, prefix: str = "") -> list[str]:
    out = []
    for k, v in doc.items() if isinstance(doc, dict) else ():
        name = f"{prefix}{k}"
        out.extend(_leaves(v, name + ".") if isinstance(v, dict) and v else [name])
    return out


def metric_problems(summary: dict[str, Any], metrics: Sequence[str]) -> dict[str, str]:
    """For each name of ``metrics`` that a run's ``summary`` does not have: what to say about it
    (with the closest existing name, if any)."""
    out = {}
    leaves: list[str] | None = None
    for m in metrics:
        if _has(summary, m):
            continue
        if leaves is None:
            leaves = _leaves(summary)
        close = difflib.get_close_matches(m, leaves, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        out[m] = f"{m!r} is not in a run's summary{hint}"
    return out


def execute(architecture: str, overrides: list[str], metrics: Sequence[str] = ()) -> dict[str, Any]:
    """One run (a top-level function: it is shipped to worker processes or Dask workers).

    Returns ``summary`` (the whole summary document; ``None`` if the run raised, what was
    simulated if it stopped early), ``error`` (one line, or ``None``; a run that stopped early
    is an error) and ``wall_time``; with ``metrics``, also their values.
    """
    import simparc

    t0 = time.perf_counter()
    try:
        r = simparc.simulate(simparc.load(architecture, overrides))
        summary: dict[str, Any] | None = r.summary
        error = None
        if summary is not None and summary.get("complete") is False:  # stopped early: a failed run
            reason = (summary.get("incomplete") or {}).get("reason", "unknown reason")
            error = f"incomplete run: {reason}".splitlines()[0]
    except Exception as exc:  # a failed run is a result, not the study's end
        summary = None
        error = f"{type(exc).__name__}: {exc}".splitlines()[0]
    out: dict[str, Any] = {"summary": summary, "error": error, "wall_time": time.perf_counter() - t0}
    if metrics:
        out["metrics"] = {k: _dig(summary, k) for k in metrics}
    return out


def worker_init() -> None:
    """Initializer of a sweep's worker processes: they ignore SIGINT, so Ctrl-C in a terminal
    (sent to the whole process group) lets each finish its current run, which the parent writes,
    and the parent alone decides to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def done_runs(study: Study, folder: Path) -> dict[str, dict[str, Any]]:
    """The run files on disk that belong to runs of ``study`` (kept or not: see ``run_study``)."""
    out = {}
    runs_dir = folder / "runs"
    keys = {r.key for r in study.runs}
    if runs_dir.is_dir():
        for f in runs_dir.glob("*.json"):
            if f.stem in keys:
                try:
                    rec = json.loads(f.read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    continue  # a torn file: the run is simply redone
                if isinstance(rec, dict):
                    out[f.stem] = rec
    return out


@dataclass(frozen=True)
class RestartReport:
    """What a (re)started study found on disk: runs kept, redone because an input changed (per
    part of the digest: ``model``, ``code``, ``simparc``; a run may count under several),
    retried after a failure, and new (no file yet)."""

    kept: int = 0
    redone: int = 0
    changed: tuple[tuple[str, int], ...] = ()
    retried: int = 0
    new: int = 0

    @property
    def restarted(self) -> bool:
        """Whether any run file of the study was found."""
        return bool(self.kept or self.redone or self.retried)

    def __str__(self) -> str:
        why = ", ".join(f"{part} changed: {n}" for part, n in self.changed)
        redone = f"{self.redone} redone" + (f" ({why})" if why else "")
        return f"{self.kept} kept, {redone}, {self.retried} retried after a failure, {self.new} new"


@dataclass
class StudyRun:
    """The outcome of ``run_study``: every record (in the study's order), what the restart found,
    and whether it was interrupted (then only the finished runs are in ``records``)."""

    records: list[dict[str, Any]]
    report: RestartReport
    interrupted: bool = False


def _plan(study: Study, folder: Path) -> tuple[dict[str, dict[str, Any]], list[Run], dict[str, RunDigest | None], RestartReport]:
    """Decide, run by run, whether its file on disk can be kept."""
    on_disk = done_runs(study, folder)
    arch_data, arch_lines = read_yaml(study.architecture)
    digester = Digester()
    kept: dict[str, dict[str, Any]] = {}
    todo: list[Run] = []
    digests: dict[str, RunDigest | None] = {}
    counts = dict.fromkeys(PARTS, 0)
    redone = retried = new = 0
    for run in study.runs:
        try:
            model = load_data(copy.deepcopy(arch_data), copy.deepcopy(arch_lines), run.overrides)
        except ConfigError:
            digests[run.key] = None  # this point does not validate: the run reports it as its error
        else:
            digests[run.key] = digester.run(model)
        rec = on_disk.get(run.key)
        digest = digests[run.key]
        if rec is None:
            new += 1
        elif rec.get("error") or rec.get("summary") is None:
            retried += 1
        elif digest is None or digest.changed(rec.get("digest")):
            redone += 1
            for part in digest.changed(rec.get("digest")) if digest else PARTS:
                counts[part] += 1
        else:
            kept[run.key] = rec
            continue
        todo.append(run)
    report = RestartReport(len(kept), redone, tuple((p, n) for p, n in counts.items() if n), retried, new)
    return kept, todo, digests, report


def _with_metrics(study: Study, rec: dict[str, Any]) -> dict[str, Any]:
    """The record with the study's metrics taken from its summary (none for a failed run)."""
    summary = None if rec.get("error") else rec.get("summary")
    return {**rec, "metrics": {m: _dig(summary, m) for m in study.spec.metrics}}


def _check_metrics(study: Study, summary: dict[str, Any]) -> None:
    problems = metric_problems(summary, study.spec.metrics)
    if problems:
        raise ConfigError([study.metric_issue(m, msg) for m, msg in problems.items()])


def run_study(
    study: Study,
    folder: Path,
    executor: Executor,
    progress: Callable[[int, int, int], None] | None = None,
    window: int | None = None,
) -> StudyRun:
    """Run what is not done yet; every finished run is written at once.

    A run file is kept when its digest matches the run's (``simparc.digest``) and it succeeded;
    anything else is run again. At most ``window`` runs are submitted at a time (default: the
    executor's worker count), so an interrupt (``KeyboardInterrupt``) stops at once: nothing
    more is submitted, waiting runs are cancelled, the running ones finish and are written, and
    the result says ``interrupted``. The metric names are checked against the first successful
    run's summary (``ConfigError`` located at the study file's metric, after the runs in flight
    are written).
    """
    runs_dir = folder / "runs"
    kept, todo_list, digests, report = _plan(study, folder)
    records: dict[str, dict[str, Any]] = {k: _with_metrics(study, r) for k, r in kept.items()}
    checked = False
    if kept:
        _check_metrics(study, next(iter(kept.values()))["summary"])
        checked = True
    runs_dir.mkdir(parents=True, exist_ok=True)
    todo = iter(todo_list)
    failed = 0
    pending: dict[Future, Run] = {}
    total = len(study.runs)
    # ProcessPoolExecutor's worker count; other executors (Dask) are told by the caller
    limit = max(1, window or getattr(executor, "_max_workers", None) or 4)

    def submit_more() -> None:
        while len(pending) < limit:
            run = next(todo, None)
            if run is None:
                return
            pending[executor.submit(execute, str(study.architecture), run.overrides)] = run

    def collect(fut: Future) -> dict[str, Any]:
        run = pending.pop(fut)
        lost = False
        try:
            res = fut.result()
        except Exception as exc:  # the worker itself was lost (execute never raises)
            res = {"summary": None, "error": f"lost worker: {type(exc).__name__}: {exc}", "wall_time": math.nan}
            lost = True
        digest = digests.get(run.key)
        rec = {
            "key": run.key,
            "point": run.point,
            "params": dict(run.params),
            "seed": run.seed,
            "digest": digest.as_dict() if digest else None,
            "summary": res.get("summary"),
            "error": res.get("error"),
            "wall_time": res.get("wall_time"),
        }
        if not lost:  # a lost run is not written: the next start of the study redoes it
            _write_atomic(runs_dir / f"{run.key}.json", json.dumps(rec, default=str))
        records[run.key] = _with_metrics(study, rec)
        return rec

    def stop() -> None:
        """Cancel what has not started; let the running runs finish and write them."""
        for fut in list(pending):
            if fut.cancel():
                del pending[fut]
        if pending:
            wait(list(pending))
        for fut in list(pending):
            if not fut.cancelled():
                collect(fut)
        pending.clear()

    interrupted = False
    try:
        submit_more()
        if progress:
            progress(len(records), failed, total)
        while pending:
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in finished:
                rec = collect(fut)
                failed += 1 if rec["error"] else 0
                if progress:
                    progress(len(records), failed, total)
                if not checked and rec["summary"] is not None and not rec["error"]:
                    checked = True
                    _check_metrics(study, rec["summary"])
            submit_more()
    except KeyboardInterrupt:
        interrupted = True
        stop()
    except ConfigError:
        stop()
        raise
    order = [records[r.key] for r in study.runs if r.key in records]
    return StudyRun(order, report, interrupted)


def write_results(study: Study, records: list[dict[str, Any]], folder: Path) -> list[Path]:
    """``results.csv`` (and ``results.parquet`` when pyarrow is installed): one row per run."""
    seed_col = [] if "seed" in study.parameters else ["seed"]
    cols = [*study.parameters, *seed_col, *study.spec.metrics, "wall_time", "error"]
    rows = []
    for rec in records:
        row = [rec["params"].get(p) for p in study.parameters] + ([rec["seed"]] if seed_col else [])
        metrics = rec.get("metrics") or _with_metrics(study, rec)["metrics"]
        row += [metrics.get(m) for m in study.spec.metrics] + [rec["wall_time"], rec["error"] or ""]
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
