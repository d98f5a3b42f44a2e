"""What a run produced: tables of jobs, executions, ISRs, messages, frames, samples and chain
latencies (integer nanoseconds, numpy columns), the counters of each component, and the summary
metrics computed from them. Writers and plots read a ``Result``; nothing reads the kernel."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from .config import Architecture
from .kernel.record import JOB_ABORTED, JOB_MISSED, JOB_UNFINISHED, Table

if TYPE_CHECKING:
    from .kernel.sim import Job, Simulator

__all__ = ["Result"]

Columns = dict[str, np.ndarray]


def _columns(table: Table) -> Columns:
    return table.to_columns()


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
        jobs = _columns(sim.jobs)
        if unfinished:
            extra = {
                "task": [j.task.index for j in unfinished],
                "job": [j.index for j in unfinished],
                "cpu": [j.task.cpu.index for j in unfinished],
                "release": [j.release for j in unfinished],
                "start": [j.start for j in unfinished],
                "finish": [-1] * len(unfinished),
                "deadline": [j.deadline for j in unfinished],
                "flags": [JOB_UNFINISHED | (JOB_MISSED if j.deadline < sim.end else 0) for j in unfinished],
            }
            jobs = {c: np.concatenate([jobs[c], np.asarray(extra[c], dtype=np.int64)]) for c in jobs}
        order = np.lexsort((jobs["job"], jobs["task"], jobs["release"]))
        jobs = {c: v[order] for c, v in jobs.items()}
        return cls(
            model=sim.model,
            seed=sim.seed,
            end=sim.end,
            jobs=jobs,
            segments=_columns(sim.segments),
            isrs=_columns(sim.isrs),
            messages=_columns(sim.messages),
            bus_frames=_columns(sim.bus_frames),
            samples=_columns(sim.samples),
            actuations=_columns(sim.actuations),
            chains=_columns(sim.chain_log),
            cpu_stats=[
                {"busy_task": c.busy_task, "busy_isr": c.busy_isr, "context_switches": c.switches, "preemptions": c.preemptions}
                for c in sim.cpus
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
