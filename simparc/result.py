"""What a run produced: tables of jobs, executions, ISRs, messages, frames, samples and chain
latencies (integer nanoseconds, numpy columns), the counters of each component, and the summary
metrics computed from them. Writers and plots read a ``Result``; nothing reads the kernel."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from .config import Architecture
from .kernel.record import JOB_ABORTED, JOB_MISSED, JOB_SPLIT, JOB_UNFINISHED, NO_DEADLINE, Table, finished
from .kernel.services import FinishedRun, JobItem
from .kernel.tally import JobTally, SliceTally
from .metrics import summarize

__all__ = ["Result"]

Columns = dict[str, np.ndarray]


def _columns(table: Table) -> Columns:
    return table.to_columns()


#: rows per slice when a derived column is computed piecewise (bounded temporaries)
_SLICE = 1 << 20


def _slices(n: int) -> list[slice]:
    return [slice(a, min(a + _SLICE, n)) for a in range(0, n, _SLICE)]


#: rows read at a time when the job rows are sorted; a carry of unplaced rows beyond
#: ``_CARRY`` rows ends the blocked pass (the rest is sorted at once)
_BLOCK = 1 << 16
_CARRY = 1 << 20


def _sort_jobs(jobs: Columns) -> None:
    """Sort the job rows by (release, task, job) in place, a block of rows at a time.

    Rows are recorded in completion order, close to release order. Each block is sorted with
    the carry of rows not yet placed; its rows released before every row of the later blocks
    are final and written out (over rows already read), the others are carried on. The carry
    stays small unless a job completes long after many later ones were released: past
    ``_CARRY`` rows, the rest is sorted at once (a permutation and one column copy at a time)."""
    names = list(jobs)
    rel = jobs["release"]
    n = rel.size
    if n < 2:
        return
    starts = np.arange(0, n, _BLOCK)
    # later[k]: the smallest release in blocks k and after
    later = np.minimum.accumulate(np.minimum.reduceat(rel, starts)[::-1])[::-1]
    carry = {c: jobs[c][:0] for c in names}
    w = 0
    for k, a in enumerate(starts.tolist()):
        b = min(n, a + _BLOCK)
        part = {c: np.concatenate((carry[c], jobs[c][a:b])) for c in names}
        _sort_part(part)
        f = b - w if k + 1 == len(starts) else int(np.searchsorted(part["release"], later[k + 1], "left"))
        for c in names:
            jobs[c][w : w + f] = part[c][:f]
        w += f
        carry = {c: v[f:] for c, v in part.items()}
        if carry["release"].size > _CARRY:
            for c in names:
                jobs[c][w:b] = carry[c]
            rest = {c: jobs[c][w:] for c in names}
            order = np.lexsort((rest["job"], rest["task"], rest["release"]))
            for c in names:
                rest[c][:] = rest[c][order]
            return


def _sort_part(part: Columns) -> None:
    """Sort a few rows by (release, task, job): a stable sort by release, then a check of the
    rows with equal releases (a full lexicographic sort if it fails)."""
    order = np.argsort(part["release"], kind="stable")
    for c in part:
        part[c] = part[c][order]
    if not _ties_sorted(part["release"], part["task"], part["job"]):
        order = np.lexsort((part["job"], part["task"], part["release"]))
        for c in part:
            part[c] = part[c][order]


def _ties_sorted(rel: np.ndarray, task: np.ndarray, job: np.ndarray) -> bool:
    """Whether rows sorted by release are in (task, job) order wherever releases are equal
    (a slice of rows at a time)."""
    n = rel.size
    for a in range(0, n - 1, _SLICE):
        b = min(a + _SLICE, n - 1)
        tie = np.flatnonzero(rel[a + 1 : b + 1] == rel[a:b]) + a
        t0, t1 = task[tie], task[tie + 1]
        if not np.all((t0 < t1) | ((t0 == t1) & (job[tie] < job[tie + 1]))):
            return False
    return True


def _job_columns(sim: FinishedRun, unfinished: list[JobItem]) -> Columns:
    """The jobs table sorted by (release, task, job) with its derived columns: cpu (tasks are
    partitioned), core, absolute deadline, and the missed flag. A column or a slice at a time:
    the peak is the table plus about two columns. A constant cpu column is ``np.zeros`` (or
    filled): untouched zero pages cost no memory."""
    jobs = _columns(sim.jobs)
    _sort_jobs(jobs)
    task, release, finish, flags = jobs["task"], jobs["release"], jobs["finish"], jobs["flags"]
    n = task.size
    task_cpu = np.asarray([t.cpu.index for t in sim.tasks] or [0], dtype=np.int64)
    rel_dl = np.asarray([t.rel_deadline if t.rel_deadline is not None else -1 for t in sim.tasks] or [0], dtype=np.int64)
    if np.all(task_cpu == task_cpu[0]):
        cpu = np.zeros(n, dtype=np.int64)
        if task_cpu[0]:
            cpu.fill(task_cpu[0])
    else:
        cpu = task_cpu[task]
    deadline = np.empty(n, dtype=np.int64)
    for s in _slices(n):
        rd = rel_dl[task[s]]
        deadline[s] = np.where(rd >= 0, release[s] + rd, NO_DEADLINE)
        fin, fl, dl = finish[s], flags[s], deadline[s]
        late = (fin >= 0) & (fin > dl)
        late |= ((fl & JOB_UNFINISHED) != 0) & (dl <= sim.end)  # unfinished at its deadline: missed
        late |= (fl & JOB_ABORTED) != 0
        fl |= np.where(late, JOB_MISSED, 0)
    core = _job_cores(sim, task, jobs["job"], unfinished)
    start = jobs["start"]
    for s in _slices(n):  # a job that never started ran on no core (only its rows are touched)
        core[s][np.flatnonzero(start[s] < 0)] = -1
    return {
        "task": task,
        "job": jobs["job"],
        "cpu": cpu,
        "core": core,
        "release": release,
        "start": jobs["start"],
        "finish": finish,
        "deadline": deadline,
        "flags": flags,
    }


def _whole_busy(jobs: Columns, tasks: int) -> list[int]:
    """Per task, the execution time of its uninterrupted jobs (a slice of rows at a time)."""
    busy = np.zeros(max(tasks, 1), dtype=np.int64)
    for s in _slices(jobs["task"].size):
        part = {c: jobs[c][s] for c in ("task", "start", "finish", "flags")}
        whole = _whole_jobs(part)
        np.add.at(busy, part["task"][whole], (part["finish"] - part["start"])[whole])
    return busy.tolist()[:tasks]


def _whole_jobs(jobs: Columns) -> np.ndarray:
    """Jobs that ran uninterrupted from start to finish (their one slice is not recorded)."""
    return (jobs["start"] >= 0) & (jobs["finish"] >= 0) & ((jobs["flags"] & JOB_SPLIT) == 0) & (jobs["finish"] > jobs["start"])


def _segments(split: Columns, jobs: Columns, isrs: Columns, irq_cpu: np.ndarray) -> Columns:
    """All execution slices: those recorded for interrupted items, plus the single slice
    [start, finish] of every job and ISR that ran uninterrupted; sorted by CPU, core and time.

    Each column is laid out in one scratch column (the parts copied, or taken, straight into
    it) and taken from there in order into its own: the fresh memory is the result and one
    scratch column, not a temporary per part and column."""
    whole = np.flatnonzero(_whole_jobs(jobs))
    iw = isrs["split"] == 0
    irq = isrs["irq"][iw]
    a = split["cpu"].size
    b = a + whole.size
    n = b + irq.size
    from_jobs = {"cpu": "cpu", "owner": "task", "index": "job", "start": "start", "end": "finish", "core": "core"}
    isr_part = {
        "cpu": irq_cpu[irq],
        "kind": 1,
        "owner": irq,
        "index": isrs["seq"][iw],
        "start": isrs["start"][iw],
        "end": isrs["finish"][iw],
        "core": 0,
    }

    def lay_out(c: str, out: np.ndarray) -> np.ndarray:
        out[:a] = split[c]
        if c == "kind":
            out[a:b] = 0
        else:
            np.take(jobs[from_jobs[c]], whole, out=out[a:b])
        out[b:] = isr_part[c]
        return out

    scratch = np.empty(n, dtype=np.int64)
    cpus = [split["cpu"], jobs["cpu"], isr_part["cpu"]]
    cores = [split["core"], jobs["core"], np.zeros(min(irq.size, 1), dtype=np.int64)]
    if _one_track(cpus, cores):  # then np.lexsort's order by (cpu, core, start) is the order by start
        order = np.argsort(lay_out("start", scratch), kind="stable")
    else:
        order = _track_order(
            lay_out("cpu", np.empty(n, dtype=np.int64)), lay_out("core", np.empty(n, dtype=np.int64)), lay_out("start", scratch)
        )
    # the columns as rows of one block: one allocation (large enough for huge pages) for all
    block = np.empty((len(split), n), dtype=np.int64)
    seg = {}
    for k, c in enumerate(split):
        seg[c] = np.take(lay_out(c, scratch), order, out=block[k], mode="clip")
    return seg


def _one_track(cpus: list[np.ndarray], cores: list[np.ndarray]) -> bool:
    """Whether every value in the ``cpus`` columns is one cpu and every value in the ``cores``
    columns one core (columns that hold the slices' values, and possibly more)."""
    for columns in (cpus, cores):
        values = {v for c in columns if c.size for v in (int(c.min()), int(c.max()))}
        if len(values) > 1:
            return False
    return True


def _track_order(cpu: np.ndarray, core: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The order of ``np.lexsort((start, core, cpu))``: a stable sort by start (the parts are
    runs of rows close to time order), then, unless every row is on one track, a stable sort by
    track (cpu, core), a radix sort on 16 bits when the tracks number fewer than 2^15."""
    if not cpu.size:
        return np.zeros(0, dtype=np.intp)
    width = int(core.max()) + 1
    if int(core.min()) < 0 or int(cpu.min()) < 0 or (int(cpu.max()) + 1) * width >= 2**15:
        return np.lexsort((start, core, cpu))
    order = np.argsort(start, kind="stable")
    track = cpu * width + core
    if int(track.min()) == int(track.max()):
        return order
    return order[np.argsort(track[order].astype(np.int16), kind="stable")]


def _split_segments(sim: FinishedRun) -> Columns:
    """The recorded slices of interrupted jobs and ISRs with their core: 0 on single-core CPUs,
    the core of each slice on globally scheduled ones (their own table)."""
    split = _columns(sim.segments)
    split["core"] = np.zeros(len(split["cpu"]), dtype=np.int64)
    for c in sim.cpus:
        table = getattr(c, "core_segments", None)
        if table is not None and len(table):
            more = _columns(table)
            split = {k: np.concatenate([v, more[k]]) for k, v in split.items()}
    return split


def _job_cores(sim: FinishedRun, task: np.ndarray, job: np.ndarray, unfinished: list[JobItem]) -> np.ndarray:
    """The core each job finished on (or was withdrawn on, or last ran on if unfinished): 0 on
    single-core CPUs; on a globally scheduled CPU from its ``cores_log``, -1 if it never ran
    there (the caller sets -1 for every job that never started)."""
    core = np.zeros(task.size, dtype=np.int64)
    logs = [_columns(c.cores_log) for c in sim.cpus if getattr(c, "cores_log", None) is not None]
    if not logs:
        return core
    multi = np.asarray([getattr(t.cpu, "cores_log", None) is not None for t in sim.tasks], dtype=bool)
    left = [j for j in unfinished if multi[j.task.index]]
    lt = np.concatenate([g["task"] for g in logs] + [np.asarray([j.task.index for j in left], dtype=np.int64)])
    lj = np.concatenate([g["job"] for g in logs] + [np.asarray([j.index for j in left], dtype=np.int64)])
    lc = np.concatenate([g["core"] for g in logs] + [np.asarray([getattr(j, "last_core", -1) for j in left], dtype=np.int64)])
    mask = multi[task]
    width = int(max(job.max(initial=0), lj.max(initial=0))) + 1
    keys = lt * width + lj
    order = np.argsort(keys, kind="stable")
    keys, lc = keys[order], lc[order]
    want = task[mask] * width + job[mask]
    pos = np.minimum(np.searchsorted(keys, want), max(keys.size - 1, 0))
    found = keys[pos] == want if keys.size else np.zeros(want.size, dtype=bool)
    core[mask] = np.where(found, lc[pos] if keys.size else -1, -1)
    return core


def rows_to_columns(rows: list[dict[str, Any]]) -> Columns:
    """Recorded rows (dicts) as columns; a signal missing from a row is NaN."""
    names: dict[str, None] = {}
    for row in rows:
        for k in row:
            names.setdefault(k, None)
    cols = {k: np.array([row.get(k, np.nan) for row in rows], dtype=float) for k in names if k != "t"}
    return {"t": np.array([row["t"] for row in rows], dtype=np.int64), **cols}


def plant_outputs(sim: Any) -> tuple[Columns | None, dict[str, Any] | None]:
    """Timeseries and control metrics of a run with a plant (None, None without)."""
    plant = sim.plant
    if plant is None:
        return None, None
    plant.advance(sim.end)
    ts = rows_to_columns(plant.rows)
    control = control_metrics(plant.model, ts, sim.model.plant, plant.collided_at, plant.min_clearance)
    return ts, control


def control_metrics(model: Any, ts: Columns, spec: Any, collided_at: int | None, min_clearance: float) -> dict[str, Any]:
    """The model's own control metrics, plus the collision facts every plant shares."""
    from .config import plant_quantity

    out: dict[str, Any] = {}
    fn = getattr(model, "control_metrics", None)
    if fn is not None and ts["t"].size:  # a run stopped at t = 0 recorded nothing to measure
        out.update(fn(ts, spec.model_metrics, plant_quantity, spec.record / 1e9))
    if spec.signal_metrics:
        from .signal_metrics import signal_metrics

        by_signal, _ = signal_metrics(ts, spec.signal_metrics)
        out.update(by_signal)
    out["collided"] = collided_at is not None
    out["collision_time"] = None if collided_at is None else collided_at / 1e9
    out["min_clearance"] = None if not np.isfinite(min_clearance) else float(min_clearance)
    return out


@dataclass
class Result:
    """The outcome of one simulation (times in integer nanoseconds)."""

    model: Architecture
    seed: int
    end: int
    jobs: Columns
    split_segments: Columns  # the slices of interrupted jobs and ISRs only: see ``segments``
    irq_cpu: list[int]
    isrs: Columns
    messages: Columns
    bus_frames: Columns
    samples: Columns
    actuations: Columns
    chains: Columns
    cpu_stats: list[dict[str, int]]
    task_stats: list[dict[str, int]]
    message_stats: list[dict[str, int]]
    bus_ports: list[list[tuple[str, int, int]]]  # per bus: (port name, busy ns, frames)
    irq_counts: list[int]
    timeseries: Columns | None = None  # plant runs: one row per record period (SI floats, t in ns)
    control: dict[str, Any] | None = None  # plant runs: the model's control metrics
    plant: Any = None  # plant runs: the model object (for plots)
    warnings: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    #: what the run kept: "all"; "jobs" (no execution slices: no ``segments``); "none" (no
    #: slices and no job rows: ``jobs`` is empty and ``job_tally`` holds the per-task figures)
    recorded: str = "all"
    job_tally: JobTally | None = None

    @classmethod
    def from_simulator(cls, sim: FinishedRun, unfinished: list[JobItem]) -> Result:
        """Assemble the tables of a finished run (derived columns computed here, off the hot
        path, a column or a slice of rows at a time to keep the peak memory low)."""
        record = sim.record
        tally = sim.job_tally
        if tally is not None:  # record "none": the job rows were folded into per-task figures
            tally.add_unfinished(unfinished, sim.end)
        else:
            for j in unfinished:
                sim.jobs.add(j.task.index, j.index, j.release, j.start, -1, JOB_UNFINISHED | (JOB_SPLIT if j.split else 0))
        jobs = _job_columns(sim, unfinished)
        # the message instances still in flight get their rows (flag ``MSG_IN_FLIGHT``), as the
        # unfinished jobs do
        in_flight = [x.close(sim.end) for x in sim.msgs]
        isrs = _columns(sim.isrs)
        split = _split_segments(sim)
        irq_cpu = [q.cpu.index for q in sim.irqs]
        task_cpu = [t.cpu.index for t in sim.tasks]
        task_busy = tally.busy if tally is not None else _whole_busy(jobs, len(task_cpu))
        # the busy time of the recorded slices, and of those folded during the run
        slices = SliceTally()
        if sim.slice_tally is not None:
            slices.busy.update(sim.slice_tally.busy)
        for s in _slices(split["cpu"].size):
            slices.add(split["cpu"][s], split["kind"][s], split["start"][s], split["end"][s])
        # busy times per CPU, each table read once (linear in tasks, ISRs and CPUs)
        task_busy_of = [0] * len(sim.cpus)
        for b, cpu in zip(task_busy, task_cpu):
            task_busy_of[cpu] += int(b)
        isr_busy_of = np.zeros(len(sim.cpus), dtype=np.int64)
        whole = isrs["split"] == 0
        if irq_cpu and whole.any():
            np.add.at(isr_busy_of, np.asarray(irq_cpu, dtype=np.int64)[isrs["irq"][whole]], isrs["finish"][whole] - isrs["start"][whole])
        cpu_stats = []
        for c in sim.cpus:
            busy_task = task_busy_of[c.index] + slices.busy.get((c.index, 0), 0)
            isr_busy = slices.busy.get((c.index, 1), 0) + int(isr_busy_of[c.index])
            stats = {"busy_task": busy_task, "busy_isr": isr_busy, "context_switches": c.switches, "preemptions": c.preemptions}
            if getattr(c, "cores_log", None) is not None:
                stats["migrations"] = c.migrations
            cpu_stats.append(stats)
        ts, control = plant_outputs(sim)
        return cls(
            timeseries=ts,
            control=control,
            plant=sim.plant.model if sim.plant is not None else None,
            model=sim.model,
            seed=sim.seed,
            end=sim.end,
            jobs=jobs,
            split_segments=split,
            irq_cpu=irq_cpu,
            isrs=isrs,
            messages=_columns(sim.messages),
            bus_frames=_columns(sim.bus_frames),
            samples=_columns(sim.samples),
            actuations=_columns(sim.actuations),
            chains=_columns(sim.chain_log),
            cpu_stats=cpu_stats,
            task_stats=[
                {"released": t.count, "skipped": t.skipped}
                | ({"wcet_overruns": t.sampler.overruns, "worst_overrun": t.sampler.worst_overrun} if t.sampler.from_code else {})
                for t in sim.tasks
            ],
            message_stats=[{"sent": x.sent, "lost": x.lost, "overflows": x.overflows, "in_flight": n} for x, n in zip(sim.msgs, in_flight)],
            bus_ports=[[(p.name, p.busy_ns, p.frames) for p in b.ports] for b in sim.buses],
            irq_counts=[q.count for q in sim.irqs],
            recorded=record,
            job_tally=tally,
            extra={}
            if sim.incomplete is None
            else {
                "complete": False,
                "incomplete": {"reason": sim.incomplete[0], "at": sim.incomplete[1] / 1e9, "kind": sim.incomplete[2]},
            },
        )

    @cached_property
    def segments(self) -> Columns:
        """Every execution slice (cpu, kind 0 task / 1 ISR, owner, index, start, end, core),
        sorted by CPU, core and time; built on first use (the trace and the Gantt chart need it).
        Only a run that recorded ``"all"`` has them (``ValueError`` otherwise)."""
        if self.recorded != "all":
            raise ValueError(f"execution slices were not recorded (record={self.recorded!r})")
        return _segments(self.split_segments, self.jobs, self.isrs, np.asarray(self.irq_cpu or [0], dtype=np.int64))

    # ------------------------------------------------------------------ views

    @property
    def task_names(self) -> list[str]:
        return [t.name for t in self.model.tasks]

    @property
    def cpu_names(self) -> list[str]:
        return [c.name for c in self.model.cpus]

    def task_jobs(self, name: str) -> Columns:
        """The jobs of one task (all columns); only a run that kept its job rows has them
        (``ValueError`` for ``recorded == "none"``)."""
        if self.recorded == "none":
            raise ValueError("job rows were not recorded (record='none')")
        idx = self.task_names.index(name)
        mask = self.jobs["task"] == idx
        return {c: v[mask] for c, v in self.jobs.items()}

    def response_times(self, name: str) -> np.ndarray:
        """Response times (ns) of the finished jobs of task ``name``."""
        j = self.task_jobs(name)
        done = finished(j["finish"], j["flags"])
        return j["finish"][done] - j["release"][done]

    def worst_response(self, name: str) -> int:
        """The largest response time (ns) of a finished job of task ``name`` (0 if none)."""
        r = self.response_times(name)
        return int(r.max()) if r.size else 0

    @cached_property
    def summary(self) -> dict[str, Any]:
        """The metrics document written as ``summary.json``."""
        return summarize(self)
