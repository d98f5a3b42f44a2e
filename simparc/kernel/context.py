"""What every runtime component of a run shares: ``KernelContext``, the narrow surface they are
given instead of the whole ``Simulator`` (``services.Kernel`` describes it).

It holds the clock (``env``), the end of the run, the seed, the recording tables and the
same-instant decision list: components that changed append themselves to ``dirty`` and call
``flush``, which lets them decide at once if nothing else is queued at this instant, else after
every NORMAL event of the instant (one event at SimPy priority ``clock.LATE``). This makes
results independent of the order in which simultaneous events are popped.

What a run keeps (``record``): ``"all"``, every table; ``"jobs"``, all but the execution slices
(folded into busy times, ``slice_tally``); ``"none"``, neither slices nor job rows (folded into
per-task figures, ``job_tally``, set by the simulator once the tasks exist). Every table is made
by ``table()``, so ``compact()`` reaches them all between the chunks of the run.
"""

from __future__ import annotations

from typing import Any

import simpy

from .clock import WakeCalendar, event_queue, schedule_late
from .record import Table
from .tally import JobTally, SliceTally

__all__ = ["RECORD", "KernelContext"]

#: the values of ``record``: what a run keeps
RECORD = ("all", "jobs", "none")


class KernelContext:
    """The clock, end, seed, recorders and same-instant decisions of one run."""

    def __init__(self, env: simpy.Environment, end: int, seed: int, chains: bool, record: str = "all"):
        if record not in RECORD:
            raise ValueError(f"record must be one of {', '.join(RECORD)}, not {record!r}")
        self.env = env
        #: nothing is released, raised or sampled at or after ``end``
        self.end = end
        self.seed = seed
        #: the model has end-to-end chains (jobs track the origins of their data)
        self.chains = chains
        #: components that changed at this instant and must decide (``flush``)
        self.dirty: list[Any] = []
        self._late_pending = False
        self._queue = event_queue(env)
        #: the CPUs' wake-ups, outside SimPy's queue (``clock.WakeCalendar``)
        self.wakes = WakeCalendar(env)
        self.record = record
        self.tables: list[Table] = []
        #: busy time of the slices not kept (record "jobs" and "none")
        self.slice_tally: SliceTally | None = None if record == "all" else SliceTally()
        #: per-task figures of the job rows not kept (record "none"; set by the simulator)
        self.job_tally: JobTally | None = None
        self.jobs = self.table("task", "job", "release", "start", "finish", "flags", kind="jobs")
        self.segments = self.table("cpu", "kind", "owner", "index", "start", "end", kind="slices")
        self.isrs = self.table("irq", "seq", "raised", "start", "finish", "split")
        self.messages = self.table("message", "seq", "sent", "tx_start", "delivered", "flags")
        self.bus_frames = self.table("bus", "port", "message", "seq", "frame", "start", "end", kind="bus_slices")
        self.samples = self.table("device", "sampled", "ready")
        self.actuations = self.table("device", "commanded", "applied")
        self.chain_log = self.table("chain", "job", "origin", "end")
        self.rec_bus = self.bus_frames.add
        self.rec_samples = self.samples.add
        self.rec_actuations = self.actuations.add

    def table(self, *columns: str, kind: str = "rows") -> Table:
        """A new recording table, compacted with the others. ``kind``: ``"slices"`` (execution
        slices, kept only with record "all"), ``"jobs"`` (job rows, not kept with record
        "none"), ``"per_job"`` (a per-job side table, such as the cores jobs ran on: dropped
        with the job rows), ``"bus_slices"`` (bus frames: kept only with record "all"; the bus
        figures come from the ports), else ``"rows"`` (always kept)."""
        fold = None
        if kind == "slices" and self.slice_tally is not None:
            fold = self.slice_tally.fold
        elif kind == "bus_slices" and self.record != "all":
            fold = _drop
        elif kind == "jobs" and self.record == "none":
            fold = self._fold_jobs
        elif kind == "per_job" and self.record == "none":
            fold = _drop
        t = Table(*columns, fold=fold)
        self.tables.append(t)
        return t

    def _fold_jobs(self, rows: Any) -> None:
        assert self.job_tally is not None, "the simulator sets job_tally before the run"
        self.job_tally.fold(rows)

    def compact(self) -> None:
        """Move every table's buffered rows out (between chunks of the run: bounded buffers)."""
        for t in self.tables:
            t.compact()

    def flush(self) -> None:
        """Let changed CPUs and ports decide, now if nothing else happens at this instant."""
        if not self.dirty:
            return
        queue = self._queue
        now = self.env.now
        if (not queue or queue[0][0] > now) and not self.wakes.due(now):
            self._dispatch_all()
        elif not self._late_pending:
            self._late_pending = True
            schedule_late(self.env, self._late)

    def _late(self, _ev: object) -> None:
        self._late_pending = False
        self._dispatch_all()

    def _dispatch_all(self) -> None:
        # in the order they became dirty, those made dirty meanwhile included (an index, not
        # pop(0): a thousand CPUs released at one instant cost a thousand steps, not a million)
        dirty = self.dirty
        i = 0
        while i < len(dirty):
            c = dirty[i]
            i += 1
            if c.dirty:
                c.dispatch()
        dirty.clear()


def _drop(_rows: Any) -> None:
    """The fold of rows nothing needs."""
