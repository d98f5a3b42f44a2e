"""What a run produced: tables of jobs, executions, ISRs, messages, frames, samples and chain
latencies (integer nanoseconds, numpy columns), the counters of each component, and the summary
metrics computed from them. Writers and plots read a ``Result``; nothing reads the kernel."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .config import Architecture
from .kernel.record import JOB_ABORTED, JOB_MISSED, JOB_SPLIT, JOB_UNFINISHED, Table
from .kernel.sim import NO_DEADLINE

if TYPE_CHECKING:
    from .kernel.sim import Job, Simulator

__all__ = ["Result"]

Columns = dict[str, np.ndarray]


def _columns(table: Table) -> Columns:
    return table.to_columns()


def _segments(split: Columns, jobs: Columns, isrs: Columns, irq_cpu: np.ndarray) -> Columns:
    """All execution slices: those recorded for interrupted items, plus the single slice
    [start, finish] of every job and ISR that ran uninterrupted; sorted by CPU and time."""
    whole = (jobs["start"] >= 0) & (jobs["finish"] >= 0) & ((jobs["flags"] & JOB_SPLIT) == 0) & (jobs["finish"] > jobs["start"])
    iw = isrs["split"] == 0
    parts = [
        split,
        {
            "cpu": jobs["cpu"][whole],
            "kind": np.zeros(int(whole.sum()), dtype=np.int64),
            "owner": jobs["task"][whole],
            "index": jobs["job"][whole],
            "start": jobs["start"][whole],
            "end": jobs["finish"][whole],
        },
        {
            "cpu": irq_cpu[isrs["irq"][iw]],
            "kind": np.ones(int(iw.sum()), dtype=np.int64),
            "owner": isrs["irq"][iw],
            "index": isrs["seq"][iw],
            "start": isrs["start"][iw],
            "end": isrs["finish"][iw],
        },
    ]
    seg = {c: np.concatenate([p[c] for p in parts]) for c in split}
    order = np.lexsort((seg["start"], seg["cpu"]))
    return {c: v[order] for c, v in seg.items()}


@dataclass
class Result:
    """The outcome of one simulation (times in integer nanoseconds)."""

    model: Architecture
    seed: int
    end: int
    jobs: Columns
    segments: Columns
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
    warnings: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_simulator(cls, sim: Simulator, unfinished: list[Job]) -> Result:
        """Assemble the tables of a finished run (derived columns computed here, off the hot path)."""
        jobs = _columns(sim.jobs)
        if unfinished:
            extra = {
                "task": [j.task.index for j in unfinished],
                "job": [j.index for j in unfinished],
                "release": [j.release for j in unfinished],
                "start": [j.start for j in unfinished],
                "finish": [-1] * len(unfinished),
                "flags": [JOB_UNFINISHED | (JOB_SPLIT if j.split else 0) for j in unfinished],
            }
            jobs = {c: np.concatenate([jobs[c], np.asarray(extra[c], dtype=np.int64)]) for c in jobs}
        order = np.lexsort((jobs["job"], jobs["task"], jobs["release"]))
        jobs = {c: v[order] for c, v in jobs.items()}
        # derived columns: cpu (tasks are partitioned), absolute deadline, missed
        task_cpu = np.asarray([t.cpu.index for t in sim.tasks] or [0], dtype=np.int64)
        rel_dl = np.asarray([t.rel_deadline if t.rel_deadline is not None else -1 for t in sim.tasks] or [0], dtype=np.int64)
        rd = rel_dl[jobs["task"]]
        deadline = np.where(rd >= 0, jobs["release"] + rd, NO_DEADLINE)
        flags = jobs["flags"]
        late = (jobs["finish"] >= 0) & (jobs["finish"] > deadline)
        cut = ((flags & JOB_UNFINISHED) != 0) & (deadline < sim.end)
        flags = flags | np.where(late | cut | ((flags & JOB_ABORTED) != 0), JOB_MISSED, 0)
        jobs = {
            "task": jobs["task"],
            "job": jobs["job"],
            "cpu": task_cpu[jobs["task"]],
            "release": jobs["release"],
            "start": jobs["start"],
            "finish": jobs["finish"],
            "deadline": deadline,
            "flags": flags,
        }
        isrs = _columns(sim.isrs)
        cpu_busy: list[tuple[int, int]] = []
        segments = _segments(_columns(sim.segments), jobs, isrs, np.asarray([q.cpu.index for q in sim.irqs] or [0], dtype=np.int64))
        for c in sim.cpus:
            on = segments["cpu"] == c.index
            busy = segments["end"][on] - segments["start"][on]
            kind = segments["kind"][on]
            cpu_busy.append((int(busy[kind == 0].sum()), int(busy[kind == 1].sum())))
        return cls(
            model=sim.model,
            seed=sim.seed,
            end=sim.end,
            jobs=jobs,
            segments=segments,
            isrs={c: v for c, v in isrs.items() if c != "split"},
            messages=_columns(sim.messages),
            bus_frames=_columns(sim.bus_frames),
            samples=_columns(sim.samples),
            actuations=_columns(sim.actuations),
            chains=_columns(sim.chain_log),
            cpu_stats=[
                {"busy_task": b[0], "busy_isr": b[1], "context_switches": c.switches, "preemptions": c.preemptions}
                for c, b in zip(sim.cpus, cpu_busy)
            ],
            task_stats=[{"released": t.count, "skipped": t.skipped} for t in sim.tasks],
            message_stats=[{"sent": x.sent, "lost": x.lost, "overflows": x.overflows} for x in sim.msgs],
            bus_ports=[[(p.name, p.busy_ns, p.frames) for p in b.ports] for b in sim.buses],
            irq_counts=[q.count for q in sim.irqs],
        )

    # ------------------------------------------------------------------ views

    @property
    def task_names(self) -> list[str]:
        return [t.name for t in self.model.tasks]

    @property
    def cpu_names(self) -> list[str]:
        return [c.name for c in self.model.cpus]

    def task_jobs(self, name: str) -> Columns:
        """The jobs of one task (all columns)."""
        idx = self.task_names.index(name)
        mask = self.jobs["task"] == idx
        return {c: v[mask] for c, v in self.jobs.items()}

    def response_times(self, name: str) -> np.ndarray:
        """Response times (ns) of the finished jobs of task ``name``."""
        j = self.task_jobs(name)
        done = (j["finish"] >= 0) & ((j["flags"] & JOB_ABORTED) == 0)
        return j["finish"][done] - j["release"][done]

    def worst_response(self, name: str) -> int:
        """The largest response time (ns) of a finished job of task ``name`` (0 if none)."""
        r = self.response_times(name)
        return int(r.max()) if r.size else 0

    @cached_property
    def summary(self) -> dict[str, Any]:
        """The metrics document written as ``summary.json``."""
        from .metrics import summarize

        return summarize(self)
