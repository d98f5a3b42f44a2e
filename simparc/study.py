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
itself). The key names the grid point's *validated* values and the seed only (``1 ms`` and
``0.001`` are the same run), so a restart finds the file and keeps it only if the digest is
unchanged; a failed run is always retried. ``RestartReport`` says what was kept, redone (and
why), retried and new, and how many run files in ``runs/`` belong to no run of the grid (they
are left in place and are not in the results).

``WorkerPool`` is the local executor: worker processes that ignore SIGINT, a pool recreated when
a worker dies (the runs it had in flight are failed runs) and workers that can be stopped at
once (a second Ctrl-C).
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
import pickle
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, ValidationError

from .budget import estimate, human_bytes
from .config import load_data
from .config.issues import pydantic_issues
from .config.types import Model
from .digest import PARTS, Digester, RunDigest
from .docpath import MISSING, at_path, value_at
from .errors import ConfigError, Issue, SimparcError
from .units import DIMENSIONS, parse_quantity
from .yamlio import Lines, locate, read_yaml

__all__ = [
    "MAX_WORKERS_PER_CORE",
    "WORKER_DIED",
    "RestartReport",
    "Run",
    "Study",
    "StudyRun",
    "WorkerPool",
    "execute",
    "load_study",
    "metric_problems",
    "run_study",
    "stray_runs",
    "worker_count",
    "worker_init",
    "write_results",
]

#: a sweep starts at most this many worker processes per core
MAX_WORKERS_PER_CORE = 4
#: the error of a run whose worker process died under it
WORKER_DIED = "the worker process died (os._exit, a crash or out of memory)"


#: the most runs one study may hold (grid points x seeds)
MAX_RUNS = 1_000_000


class Range(Model):
    """``num`` values from ``from`` to ``to`` (both included), evenly or logarithmically spaced."""

    from_: Any = Field(alias="from")
    to: Any
    num: Annotated[int, Field(ge=2, le=100_000, description="how many values (2 to 100,000)")]
    scale: Literal["linear", "log"] = "linear"


class StudySpec(Model):
    """A study file."""

    architecture: str
    vary: Annotated[
        dict[
            str,
            Annotated[
                Annotated[list[Any], Tag("List")] | Annotated[Range, Tag("Range")],
                Discriminator(lambda v: "Range" if isinstance(v, (dict, Range)) else "List"),
            ],
        ],
        Field(min_length=1),
    ]
    combine: Literal["product", "zip"] = "product"
    seeds: Annotated[int, Field(ge=1, le=100_000)] = 1
    metrics: Annotated[tuple[str, ...], Field(min_length=1)]
    set: dict[str, Any] = Field(default_factory=dict, description="fixed overrides for every run (e.g. duration: 200 s)")


@dataclass(frozen=True)
class Run:
    """One run of a study: the overrides of its grid point and its seed.

    ``key`` names the run file; it depends on the point's validated values (not their spelling)
    and the seed only, so the same run keeps its file when anything else changes (the file's
    digest then tells it is stale).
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


def _run_key(values: Any, seed: int) -> str:
    """The key of a run: a hash of its point's validated values (canonical JSON) and its seed."""
    text = json.dumps([values, seed], default=str, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _at(doc: Any, dotted: str) -> Any:
    """The value at a ``--set`` path in a validated model's JSON (list items by name or index)."""
    for part in dotted.split("."):
        if isinstance(doc, dict):
            doc = doc.get(part)
        elif isinstance(doc, list):
            named = [x for x in doc if isinstance(x, dict) and x.get("name") == part]
            if named:
                doc = named[0]
            elif part.isdigit() and int(part) < len(doc):
                doc = doc[int(part)]
            else:
                return None
        else:
            return None
    return doc


def _identity(model: Any, names: Sequence[str], point: Sequence[Any]) -> list[Any]:
    """A point's validated values: for each varied key, the value at each of its paths."""
    dump = model.model_dump(mode="json", by_alias=True)
    return [[name, [_equal_numbers(_at(dump, q.strip())) for q in name.split(",")]] for name in names]


def _copier(value: Any) -> Callable[[], Any]:
    """Fresh copies of ``value`` (plain data): unpickled from one pickle, several times faster
    than ``copy.deepcopy`` on a model's data and line map; deepcopy for what does not pickle."""
    try:
        blob = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # a value of the YAML that does not pickle: copied the slow way
        return lambda: copy.deepcopy(value)
    return lambda: pickle.loads(blob)


def _equal_numbers(v: Any) -> Any:
    """``v`` with numbers that compare equal written alike (15 and 15.0, 0.0 and -0.0): two
    points that differ only so are one run, and a report would give them one label."""
    if isinstance(v, float) and math.isfinite(v) and v == int(v):
        return int(v)
    if isinstance(v, list):
        return [_equal_numbers(x) for x in v]
    if isinstance(v, dict):
        return {k: _equal_numbers(x) for k, x in v.items()}
    return v


def _locate_set_issues(exc: ConfigError, names: Sequence[str], fixed: Sequence[tuple[str, Any]], lines: Lines, data: Any) -> ConfigError:
    """The issues of a point that does not validate, located at the study file's keys."""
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
    return ConfigError(issues)


def _duplicate(
    spec: StudySpec,
    names: list[str],
    points: list[tuple[Any, ...]],
    values: dict[str, list[Any]],
    idents: list[str],
    lines: Lines,
    data: Any,
) -> Issue | None:
    """The first grid point that repeats an earlier one (by validated values), located at the
    repeated value; ``None`` when every point is distinct."""
    first: dict[str, int] = {}
    for j, ident in enumerate(idents):
        i = first.setdefault(ident, j)
        if i == j:
            continue
        if spec.combine == "zip":
            pos_i, pos_j = [i] * len(names), [j] * len(names)
        else:
            shape = [len(values[n]) for n in names]
            pos_i = list(next(itertools.islice(itertools.product(*map(range, shape)), i, None)))
            pos_j = list(next(itertools.islice(itertools.product(*map(range, shape)), j, None)))
        k = next((n for n in range(len(names)) if pos_i[n] != pos_j[n]), 0)
        name = names[k]
        where: tuple[Any, ...] = ("vary", name, pos_j[k]) if isinstance(spec.vary[name], list) else ("vary", name)
        desc = ", ".join(f"{n} = {v}" for n, v in zip(names, points[j]))
        same = f" ({points[j][k]!r} is the same value as {points[i][k]!r})" if points[i][k] != points[j][k] else ""
        hint = "" if "seed" in names else " (for more runs per point use seeds)"
        return locate(
            lines, data, where, f"duplicate grid point {desc}: points {i + 1} and {j + 1} are the same run{same}; remove one{hint}"
        )
    return None


def _check_paths(spec: StudySpec, arch: Any, lines: Lines, data: Any) -> None:
    """Each parameter path once in ``vary`` (also under another spelling of the same item: an
    index for a name), not also in ``set``, and each metric once (``ConfigError``)."""
    from .config.paths import resolve_path

    def where(path: str) -> Any:
        try:
            return resolve_path(arch, path)
        except ConfigError:  # reported with the point that uses it
            return path

    seen: dict[Any, str] = {}
    for name in spec.vary:
        for q in (q.strip() for q in name.split(",")):
            key = where(q)
            if key in seen:
                other = "" if seen[key] == q else f" (as {seen[key]!r})"
                raise ConfigError([locate(lines, data, ("vary", name), f"{q!r} is varied twice{other}: give each parameter one entry")])
            seen[key] = q
    for k in spec.set:
        if where(k) in seen:
            raise ConfigError([locate(lines, data, ("set", k), f"{k!r} is both set and varied: the varied values would win; keep one")])
    for i, m in enumerate(spec.metrics):
        if m in spec.metrics[:i]:
            raise ConfigError([locate(lines, data, ("metrics", i), f"metric {m!r} is listed twice")])


def load_study(path: str | Path, on_grid: Callable[[int], None] | None = None) -> Study:
    """Read and validate a study file; the architecture's overrides are checked on every point
    of the grid, and two points with the same validated values are an error (``ConfigError``
    located in the study file). ``on_grid(n)`` is told the number of points before they are
    checked (a few ms each)."""
    path = Path(path)
    data, lines = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError([Issue(str(path), lines.line(()), "", "expected a mapping (architecture, vary, seeds, metrics)")])
    try:
        spec = StudySpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(pydantic_issues(exc, data, lines)) from None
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
    count = math.prod(len(v) for v in values.values()) if spec.combine == "product" else max(len(v) for v in values.values())
    if count * spec.seeds > MAX_RUNS:
        raise ConfigError(
            [
                locate(
                    lines,
                    data,
                    ("vary",),
                    f"the grid has {count:,} points x {spec.seeds} seed(s) = {count * spec.seeds:,} runs; at most {MAX_RUNS:,}: narrow it",
                )
            ]
        )
    if spec.combine == "zip":
        lengths = {len(v) for v in values.values()}
        if len(lengths) != 1:
            raise ConfigError([locate(lines, data, ("combine",), "zip needs every list of values to have the same length")])
        points = list(zip(*(values[n] for n in names)))
    else:
        points = list(itertools.product(*(values[n] for n in names)))
    if on_grid is not None:
        on_grid(len(points))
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
    _check_paths(spec, arch_data, lines, data)
    idents: list[Any] = []
    fresh = _copier((arch_data, arch_lines))
    for point in points:  # every point validates; its identity is what the model holds
        overrides = _overrides([*fixed, *zip(names, point)])
        try:
            model = load_data(*fresh(), overrides)
        except ConfigError as exc:
            raise _locate_set_issues(exc, names, fixed, lines, data) from None
        idents.append(_identity(model, names, point))
    texts = [json.dumps(v, default=str, sort_keys=True) for v in idents]
    duplicate = _duplicate(spec, names, points, values, texts, lines, data)
    if duplicate is not None:
        raise ConfigError([duplicate])
    runs = []
    for i, point in enumerate(points):
        params = tuple(zip(names, point))
        varied_seed = dict(params).get("seed")
        for s in range(spec.seeds):
            seed = varied_seed if varied_seed is not None else base_seed + s
            runs.append(Run(_run_key(idents[i], seed), i, params, seed, fixed))
    return Study(path, spec, arch, runs, data, lines)


def metric_value(summary: Any, dotted: str) -> Any:
    """The summary's value at ``dotted``; a number JSON cannot hold (written as null, kept as
    text in ``nonfinite``) as the float it was, so that a loop gone to inf is judged on it."""
    v = value_at(summary, dotted)
    if v is None and isinstance(summary, dict):
        text = (summary.get("nonfinite") or {}).get(dotted)
        if text is not None:
            return float(text)
    return v


def _has(doc: Any, dotted: str) -> bool:
    return at_path(doc, dotted) is not MISSING


def _leaves(doc: Any, prefix: str = "") -> list[str]:
    out = []
    for k, v in doc.items() if isinstance(doc, dict) else ():
        name = f"{prefix}{k}"
        out.extend(_leaves(v, name + ".") if isinstance(v, dict) and v else [name])
    return out


def _is_value(v: Any) -> bool:
    """Whether a summary entry can be a metric: a number, a boolean or null."""
    return v is None or isinstance(v, (bool, int, float))


def metric_problems(summary: dict[str, Any], metrics: Sequence[str]) -> dict[str, str]:
    """For each name of ``metrics`` that does not name a number, a boolean or null in a run's
    ``summary``: what to say about it (the closest existing name for a misspelling, the values
    under it for a section)."""
    out = {}
    leaves: list[str] | None = None
    for m in metrics:
        if not _has(summary, m):
            if leaves is None:
                leaves = _leaves(summary)
            close = difflib.get_close_matches(m, leaves, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            out[m] = f"{m!r} is not in a run's summary{hint}"
            continue
        v = value_at(summary, m)
        if _is_value(v):
            continue
        if isinstance(v, dict):
            under = [q for q in _leaves(v) if _is_value(value_at(v, q))]
            best = sorted(under, key=lambda q: not q.endswith("max"))  # a worst case first
            if best:
                shown = ", ".join(under[:6]) + (f", ... {len(under)} in all" if len(under) > 6 else "")
                out[m] = f"{m!r} is a section, not a value; did you mean '{m}.{best[0]}'? (values under it: {shown})"
            else:
                out[m] = f"{m!r} is a section with no number under it; a metric must name a number, a boolean or null"
        else:
            kind = "text" if isinstance(v, str) else "a list" if isinstance(v, list) else type(v).__name__
            out[m] = f"{m!r} is {kind} ({json.dumps(v, default=str)[:40]}), not a number; a metric must name a number, a boolean or null"
    return out


def execute(
    architecture: str,
    overrides: list[str],
    metrics: Sequence[str] = (),
    expect: dict[str, Any] | None = None,
    max_bytes: int | None = None,
) -> dict[str, Any]:
    """One run (a top-level function: it is shipped to worker processes or Dask workers).

    Returns ``summary`` (the whole summary document; ``None`` if the run raised, what was
    simulated if it stopped early), ``error`` (one line, or ``None``; a run that stopped early
    is an error) and ``wall_time``; with ``metrics``, also their values. With ``expect`` (the
    plan's ``model`` digest and its code files' ``stamps``), ``moved`` lists what differs in
    what this run loaded (``model``, ``code``): the files changed since the study planned it.
    With ``max_bytes``, a run whose timeseries rows turn out wider than estimated (task code
    returning long lists or new keys) stops when its estimate at that width is more: an error
    (``MemoryBudgetError``), as in ``simparc run``.
    """
    import simparc

    t0 = time.perf_counter()
    moved: list[str] | None = None
    try:
        m = simparc.load(architecture, overrides)
        if expect is not None:
            from .digest import file_stamps, model_digest

            moved = [] if model_digest(m) == expect["model"] else ["model"]
            if file_stamps(Path(s[0]) for s in expect["stamps"]) != tuple(expect["stamps"]):
                moved.append("code")
        # a study keeps only the summary: no execution slices (the summary is the same)
        r = simparc.simulate(m, record="jobs", max_bytes=max_bytes)
        summary: dict[str, Any] | None = r.summary
        error = None
        if summary is not None and summary.get("complete") is False:  # stopped early: a failed run
            reason = (summary.get("incomplete") or {}).get("reason", "unknown reason")
            error = f"incomplete run: {reason}".splitlines()[0]
    except Exception as exc:  # a failed run is a result, not the study's end
        summary = None
        error = f"{type(exc).__name__}: {exc}".splitlines()[0]
    out: dict[str, Any] = {"summary": summary, "error": error, "wall_time": time.perf_counter() - t0}
    if moved:
        out["moved"] = moved
    if metrics:
        out["metrics"] = {k: metric_value(summary, k) for k in metrics}
    return out


def worker_init() -> None:
    """Initializer of a sweep's worker processes: they ignore SIGINT, so Ctrl-C in a terminal
    (sent to the whole process group) lets each finish its current run, which the parent writes,
    and the parent alone decides to stop; SIGTERM ends a worker at once (not the parent's
    handler, inherited by a forked worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _end_with_parent()


def _end_with_parent() -> None:
    """End this worker when the sweep that started it dies (``kill -9``: else the idle worker
    would wait for work forever): a daemon thread looks at the parent's pid once a second."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)  # reparented: the sweep is gone, nobody will ask for work or read a result

    threading.Thread(target=watch, name="simparc-parent-watch", daemon=True).start()


def worker_count(requested: int | None, runs: int, cores: int | None = None) -> int:
    """The number of worker processes for ``runs`` runs: ``requested`` (default: the core count),
    at most ``MAX_WORKERS_PER_CORE`` per core and one per run. ``ValueError`` when ``requested``
    is below 1."""
    if requested is not None and requested < 1:
        raise ValueError(f"-j/--jobs must be at least 1, not {requested}")
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(requested or cores, MAX_WORKERS_PER_CORE * cores, runs))


class WorkerPool(Executor):
    """Local worker processes for a study (a ``ProcessPoolExecutor`` started on the first
    submit, its workers set up by ``worker_init``).

    When a worker dies the pool is broken: ``renew`` starts a new one (``run_study`` does, after
    recording the runs that were in flight as failed). ``terminate`` kills the workers at once.
    """

    def __init__(self, max_workers: int) -> None:
        self.max_workers = max_workers
        self._pool: ProcessPoolExecutor | None = None

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        """Submit a call to a worker (starting the pool if needed)."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.max_workers, initializer=worker_init)
        return self._pool.submit(fn, *args, **kwargs)

    def renew(self) -> None:
        """Drop a broken pool; the next submit starts a new one."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Kill the worker processes now (their runs are lost) and drop the pool."""
        if self._pool is None:
            return
        for proc in list(getattr(self._pool, "_processes", {}).values()):
            try:
                proc.kill()
            except (OSError, ValueError, AttributeError):
                pass  # already gone
        # the pool's manager thread sees its workers die and closes its wake-up pipe; let it
        # finish first: the interpreter's exit would otherwise write to that pipe while it is
        # being closed (a "Bad file descriptor" traceback after the one-line message). Taken
        # before ``shutdown``, which forgets it
        manager = getattr(self._pool, "_executor_manager_thread", None)
        self._pool.shutdown(wait=False, cancel_futures=True)
        if manager is not None:
            manager.join(timeout=2)
        self._pool = None

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Shut the pool down (see ``Executor.shutdown``)."""
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)
            self._pool = None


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


def stray_runs(study: Study, folder: Path) -> list[Path]:
    """The run files in ``folder/runs`` that belong to no run of ``study`` (runs of an earlier
    grid: left in place, never in the results)."""
    runs_dir = folder / "runs"
    keys = {r.key for r in study.runs}
    return sorted(f for f in runs_dir.glob("*.json") if f.stem not in keys) if runs_dir.is_dir() else []


@dataclass(frozen=True)
class RestartReport:
    """What a (re)started study found on disk: runs kept, redone because an input changed (per
    part of the digest: ``model``, ``code``, ``simparc``; a run may count under several),
    retried after a failure, and new (no file yet); ``stray``: run files in ``runs/`` that belong
    to no run of the grid (left in place, not in the results)."""

    kept: int = 0
    redone: int = 0
    changed: tuple[tuple[str, int], ...] = ()
    retried: int = 0
    new: int = 0
    stray: int = 0

    @property
    def restarted(self) -> bool:
        """Whether any run file was found in the folder."""
        return bool(self.kept or self.redone or self.retried or self.stray)

    def __str__(self) -> str:
        why = ", ".join(f"{part} changed: {n}" for part, n in self.changed)
        redone = f"{self.redone} redone" + (f" ({why})" if why else "")
        text = f"{self.kept} kept, {redone}, {self.retried} retried after a failure, {self.new} new"
        if self.stray:
            files = "file is" if self.stray == 1 else "files are"
            text += f"; {self.stray} run {files} not part of this grid (left in runs/, not in results.csv)"
        return text


@dataclass
class StudyRun:
    """The outcome of ``run_study``: every record (in the study's order), what the restart found,
    whether it was interrupted (then only the finished runs are in ``records``) and, if so, by
    which signal (``signum``: the interrupt's own when it carries one, else SIGINT)."""

    records: list[dict[str, Any]]
    report: RestartReport
    interrupted: bool = False
    signum: int = int(signal.SIGINT)


def _plan(
    study: Study, folder: Path, max_bytes: int | None = None
) -> tuple[dict[str, dict[str, Any]], list[Run], dict[str, RunDigest | None], dict[str, dict[str, Any]], RestartReport]:
    """Decide, run by run, whether its file on disk can be kept; with ``max_bytes``, refuse the
    study (``SimparcError``) if a run still to do is estimated to record more (``budget``)."""
    on_disk = done_runs(study, folder)
    fresh = _copier(read_yaml(study.architecture))
    digester = Digester()
    kept: dict[str, dict[str, Any]] = {}
    todo: list[Run] = []
    digests: dict[str, RunDigest | None] = {}
    expects: dict[str, dict[str, Any]] = {}
    counts = dict.fromkeys(PARTS, 0)
    redone = retried = new = 0
    for run in study.runs:
        model = None
        try:
            model = load_data(*fresh(), run.overrides)
        except ConfigError:
            digests[run.key] = None  # this point does not validate: the run reports it as its error
        else:
            digests[run.key] = digester.run(model)
            # what a worker compares, cheaply, with what it loads (``execute``)
            expects[run.key] = {"model": digests[run.key].model, "stamps": digester.stamps(model)}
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
        if max_bytes is not None and model is not None:
            b = estimate(model, "jobs")
            if b.total > max_bytes:
                where = ", ".join(f"{k} = {v}" for k, v in run.params) or "the model"
                raise SimparcError(
                    f"the run with {where} (seed {run.seed}) would record {b.describe()}: more than the memory it may take "
                    f"({human_bytes(max_bytes)} a run: --max-memory over the workers); use a shorter duration (set: in the study), "
                    "fewer workers (-j), or --max-memory none"
                )
        todo.append(run)
    stray = len(stray_runs(study, folder))
    report = RestartReport(len(kept), redone, tuple((p, n) for p, n in counts.items() if n), retried, new, stray)
    return kept, todo, digests, expects, report


def empty_metrics(study: Study, records: Sequence[dict[str, Any]]) -> dict[str, int]:
    """Per metric, how many runs that succeeded give it no value (null in results.csv: the
    summary holds null there, e.g. a non-finite number written as null)."""
    out = {}
    for m in study.spec.metrics:
        n = sum(1 for r in records if not r.get("error") and (r.get("metrics") or {}).get(m) is None)
        if n:
            out[m] = n
    return out


def _with_metrics(study: Study, rec: dict[str, Any]) -> dict[str, Any]:
    """The record with the study's metrics taken from its summary (none for a failed run)."""
    summary = None if rec.get("error") else rec.get("summary")
    return {**rec, "metrics": {m: metric_value(summary, m) for m in study.spec.metrics}}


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
    max_bytes: int | None = None,
    stopping: Callable[[int], None] | None = None,
) -> StudyRun:
    """Run what is not done yet; every finished run is written at once.

    A run file is kept when its digest matches the run's (``simparc.digest``) and it succeeded;
    anything else is run again. At most ``window`` runs are submitted at a time (default: the
    executor's worker count). A worker process that dies fails the runs it had in flight
    (``WORKER_DIED``); a ``WorkerPool`` is then renewed and the study goes on.

    An interrupt (``KeyboardInterrupt``, or a subclass carrying ``signum``) stops submitting:
    queued runs are cancelled and the running ones are written as they finish, within one run's
    time per worker; a second interrupt meanwhile kills the workers (``terminate``, when the
    executor has it) and keeps only the runs already finished. The result then says
    ``interrupted``. The metric names are checked against the first successful run's summary
    (``ConfigError`` located at the study file's metric, after the runs in flight are written).
    With ``max_bytes``, a run still to do that is estimated to record more (``budget.estimate``)
    refuses the study before anything runs (``SimparcError``). ``stopping(n)`` is called when an
    interrupt starts the wait for the ``n`` runs still running.
    """
    runs_dir = folder / "runs"
    kept, todo_list, digests, expects, report = _plan(study, folder, max_bytes)
    by_key = {r.key: r for r in study.runs}
    records: dict[str, dict[str, Any]] = {}
    for k, rec in kept.items():  # the current spelling of the point's values
        records[k] = _with_metrics(study, {**rec, "point": by_key[k].point, "params": dict(by_key[k].params)})
    checked = False
    if kept:
        _check_metrics(study, next(iter(kept.values()))["summary"])
        checked = True
    runs_dir.mkdir(parents=True, exist_ok=True)
    todo = iter(todo_list)
    failed = 0
    pending: dict[Future, Run] = {}
    total = len(study.runs)
    # the executor's worker count (WorkerPool, ProcessPoolExecutor); other executors (Dask) are told by the caller
    limit = max(1, window or getattr(executor, "max_workers", None) or getattr(executor, "_max_workers", None) or 4)
    renew = getattr(executor, "renew", None)

    def record(run: Run, res: dict[str, Any]) -> dict[str, Any]:
        digest = digests.get(run.key)
        error = res.get("error")
        moved = res.get("moved")
        if moved and error is None:  # the files were edited after the study planned this run: not its result
            error = f"the {' and the '.join(moved)} changed while the study ran: this run is not kept; run the study again"
        rec = {
            "key": run.key,
            "point": run.point,
            "params": dict(run.params),
            "seed": run.seed,
            "digest": digest.as_dict() if digest else None,
            "summary": res.get("summary"),
            "error": error,
            "wall_time": res.get("wall_time"),
        }
        _write_atomic(runs_dir / f"{run.key}.json", json.dumps(rec, default=str))
        records[run.key] = _with_metrics(study, rec)
        return rec

    def submit_more() -> None:
        while len(pending) < limit:
            run = next(todo, None)
            if run is None:
                return
            try:
                fut = executor.submit(execute, str(study.architecture), run.overrides, (), expects.get(run.key), max_bytes)
            except BrokenProcessPool:
                if renew is None:
                    raise
                renew()
                fut = executor.submit(execute, str(study.architecture), run.overrides, (), expects.get(run.key), max_bytes)
            pending[fut] = run

    def collect(fut: Future, stopping: bool = False) -> dict[str, Any] | None:
        """The finished run's record, written (``None`` for a run lost while stopping)."""
        run = pending.pop(fut)
        if fut.cancelled():
            return None
        exc = fut.exception()  # not fut.result(): an exception from the worker is never raised here
        if exc is None:
            return record(run, fut.result())
        if stopping:  # killed with the sweep (SIGTERM to the process group): simply not run
            return None
        if isinstance(exc, BrokenProcessPool):
            error = WORKER_DIED
        else:  # the worker itself was lost (execute never raises)
            error = f"lost worker: {type(exc).__name__}: {exc}".splitlines()[0]
        return record(run, {"summary": None, "error": error, "wall_time": None})

    def stop(interrupt: bool) -> None:
        """Cancel what has not started; write the running runs as they finish. A second
        interrupt kills the workers and keeps what had finished."""
        for fut in list(pending):
            if fut.cancel():
                del pending[fut]
        if interrupt and stopping is not None and pending:
            stopping(len(pending))
        try:
            while pending:
                finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                for fut in finished:
                    collect(fut, stopping=True)
        except KeyboardInterrupt:
            for fut in [f for f in pending if f.done()]:
                collect(fut, stopping=True)
            terminate = getattr(executor, "terminate", None)
            if terminate is not None:
                terminate()
            for fut in pending:
                fut.cancel()
            pending.clear()

    interrupted = False
    signum = int(signal.SIGINT)
    try:
        submit_more()
        if progress:
            progress(len(records), failed, total)
        while pending:
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            broken = False
            for fut in finished:
                rec = collect(fut)
                if rec is None:
                    continue
                failed += 1 if rec["error"] else 0
                broken = broken or rec["error"] == WORKER_DIED
                if progress:
                    progress(len(records), failed, total)
                if not checked and rec["summary"] is not None and not rec["error"]:
                    checked = True
                    _check_metrics(study, rec["summary"])
            if broken and renew is not None:
                wait(list(pending))  # every run of the broken pool fails at once
                for fut in list(pending):
                    rec = collect(fut)
                    failed += 1 if rec and rec["error"] else 0
                renew()
            submit_more()
    except KeyboardInterrupt as exc:
        interrupted = True
        signum = int(getattr(exc, "signum", signum))
        stop(True)
    except ConfigError:
        stop(False)
        raise
    except BaseException:  # SystemExit (a signal handler) or a bug: leave no worker running
        terminate = getattr(executor, "terminate", None)
        if terminate is not None:
            terminate()
        raise
    order = [records[r.key] for r in study.runs if r.key in records]
    return StudyRun(order, report, interrupted, signum)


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
