"""A CPU of ``cores`` cores scheduled globally: one ready queue, ordered by the scheduler's key.

Rules (deterministic; the reference scheduler of ``tests/test_global.py`` implements the same):

- At each decision the candidates are the ready and the running jobs, taken in key order (the
  scheduler's key; EDZL re-keys a waiting job when its laxity reaches zero). A running job keeps
  its core if no better job claimed it. Any other job claims a core of its ``affinity`` not
  claimed yet: the lowest-index idle one, else the one running the worst-keyed job (which is
  then preempted: every job still running on an unclaimed core is worse than the one choosing).
  A job none of whose cores is left waits, even if other cores are idle. So the ``cores`` best
  jobs run when affinities allow, and a better ready job preempts the worst running one.
- A preempted job goes back to the ready queue with its key: it is a candidate like any other
  at the next decision, on whatever core is then free (lowest index first).
- Dispatching a job on a core adds ``context_switch`` to its remaining work if it is not the
  last job that ran on that core, and ``migration`` if it last ran on another core.
- EDZL: at a decision, every waiting job whose zero-laxity instant (``Scheduler.promotion``)
  has come is promoted and the choice is made again; the CPU's wake-up is the earliest of the
  cores' completions, the next release and the next zero-laxity instant of a waiting job.
- Interrupts are refused at validation on a globally scheduled CPU.

Records: the jobs table as a uniprocessor CPU does; the slices of interrupted jobs in this CPU's
own ``segments`` table (with a ``core`` column); the core each job finished (or was withdrawn)
on in ``cores_log``.
"""

from __future__ import annotations

from heapq import heappop, heapreplace
from operator import attrgetter
from typing import TYPE_CHECKING

from .cpu import CpuRT

if TYPE_CHECKING:
    from .services import IsrItem as Isr
    from .services import JobItem as Job
    from .services import Kernel

__all__ = ["MultiCoreRT"]

_by_key = attrgetter("key")


class MultiCoreRT(CpuRT):
    """Runtime state of a globally scheduled CPU (``cores`` >= 1)."""

    def __init__(self, kernel: Kernel, index: int, name: str, scheduler: str, context_switch: int, cores: int, migration: int):
        super().__init__(kernel, index, name, scheduler, context_switch, None, True)
        self.cores = cores
        self.migration = migration
        self.dynamic = self.policy.dynamic
        self.ready: list[Job] = []  # waiting jobs, unordered (sorted at each decision)
        self.run_on: list[Job | None] = [None] * cores
        self.since_c = [0] * cores
        self.end_c = [-1] * cores
        self.last_c: list[Job | None] = [None] * cores
        self.promote_at = -1
        self.migrations = 0
        self._all = tuple(range(cores))
        self._aff: dict[int, tuple[int, ...]] = {}
        #: slices of interrupted jobs: as the simulator's segments table, plus the core
        self.core_segments = kernel.table("cpu", "kind", "owner", "index", "start", "end", "core", kind="slices")
        #: (task, job, core) of every job that finished or was withdrawn after running
        self.cores_log = kernel.table("task", "job", "core", kind="per_job")

    # ------------------------------------------------------------------ inputs

    def add(self, job: Job) -> None:
        """A job is released on this CPU."""
        job.core = -1
        job.last_core = -1
        self.ready.append(job)
        if not self.dirty:
            self.dirty = True
            self.kernel.dirty.append(self)

    def raise_isr(self, isr: Isr) -> None:  # pragma: no cover - refused at validation
        raise AssertionError("interrupts on a globally scheduled cpu are refused at validation")

    def completes_at(self, job: Job, now: int) -> bool:
        """``job`` is on a core and its work ends at ``now`` (see ``CpuRT.completes_at``)."""
        c = job.core
        return c >= 0 and job.remaining - (now - self.since_c[c]) <= 0

    def abort(self, job: Job, now: int) -> None:
        """Withdraw ``job`` (miss policy ``abort``): it executes no further."""
        c = job.core
        if c >= 0:
            self._stop(c, now)
        else:
            try:
                self.ready.remove(job)
            except ValueError:
                pass
        if job.last_core >= 0:
            self.cores_log.add(job.task.index, job.index, job.last_core)
        if not self.dirty:
            self.dirty = True
            self.kernel.dirty.append(self)

    def affinity(self, job: Job) -> tuple[int, ...]:
        """The cores ``job``'s task may run on, in index order."""
        t = job.task
        aff = self._aff.get(t.index)
        if aff is None:
            given = getattr(t.model, "affinity", None)
            aff = self._aff[t.index] = tuple(sorted(given)) if given else self._all
        return aff

    # ------------------------------------------------------------------ dispatch

    def _stop(self, c: int, now: int) -> None:
        """The job on core ``c`` stops executing now (preempted, withdrawn or cut by the end)."""
        run = self.run_on[c]
        elapsed = now - self.since_c[c]
        if elapsed:
            run.remaining -= elapsed
            run.split = True
            self.core_segments.add(self.index, 0, run.task.index, run.index, self.since_c[c], now, c)
        run.core = -1
        self.run_on[c] = None
        self.end_c[c] = -1

    def _select(self, cands: list[Job]) -> list[Job | None]:
        """The job each core runs after this decision (see the module's rules)."""
        run_on = self.run_on
        assign: list[Job | None] = [None] * self.cores
        left = self.cores
        for j in cands:
            c = j.core
            if c >= 0 and assign[c] is None:
                assign[c] = j
            else:
                pick = -1
                worst = None
                for c in self.affinity(j):
                    if assign[c] is None:
                        r = run_on[c]
                        if r is None:
                            pick = c
                            break
                        if worst is None or r.key > worst.key:
                            worst = r
                            pick = c
                if pick < 0:
                    continue
                assign[pick] = j
            left -= 1
            if not left:
                break
        return assign

    def _promote(self, jobs: list[Job], now: int) -> bool:
        """Re-key the waiting ``jobs`` whose promotion instant has come; whether any was."""
        pol = self.policy
        any_ = False
        for j in jobs:
            c = j.core  # a job still on its core has executed since it was dispatched
            p = pol.promotion(j, j.remaining - (now - self.since_c[c]) if c >= 0 else j.remaining, now)
            if 0 <= p <= now:
                j.key = pol.promote(j.key)
                any_ = True
        return any_

    def _decide(self, now: int, ahead: bool) -> int:
        """Decide what every core runs at ``now``, then re-arm the wake-up (see ``CpuRT._decide``)."""
        self.dirty = False
        run_on = self.run_on
        ready = self.ready
        if self.dynamic:
            self._promote(ready, now)
        cands = ready + [j for j in run_on if j is not None]
        cands.sort(key=_by_key)
        assign = self._select(cands)
        if self.dynamic:
            while self._promote([j for j in cands if j not in assign], now):
                cands.sort(key=_by_key)
                assign = self._select(cands)
        for c, old in enumerate(run_on):
            if old is not None and assign[c] is not old:
                self._stop(c, now)
                self.preemptions += 1
        cs = self.cs
        for c, j in enumerate(assign):
            if j is None or run_on[c] is j:
                continue
            j.core = c
            if j.start < 0:
                j.start = now
                task = j.task
                if task.read_at_start:
                    task.read(j, now)
            if self.last_c[c] is not j:
                j.remaining += cs
                self.last_c[c] = j
                self.switches += 1
            if j.last_core >= 0 and j.last_core != c:
                j.remaining += self.migration
                self.migrations += 1
            j.last_core = c
            run_on[c] = j
            self.since_c[c] = now
            self.end_c[c] = now + j.remaining
        self.ready = waiting = [j for j in cands if j.core < 0]
        t = -1
        if self.dynamic:
            pol = self.policy
            for j in waiting:
                p = pol.promotion(j, j.remaining, now)
                if p >= 0 and (t < 0 or p < t):
                    t = p
        self.promote_at = t
        for e in self.end_c:
            if e >= 0 and (t < 0 or e < t):
                t = e
        self.done_at = t
        return self.arm(ahead)

    def _wake(self, now: int) -> int:
        """The wake-up at ``now``: completions, due releases, then the decision (see ``CpuRT._wake``)."""
        kernel = self.kernel
        run_on = self.run_on
        for c in range(self.cores):
            if self.end_c[c] == now:
                run = run_on[c]
                since = self.since_c[c]
                run.remaining -= now - since
                run.core = -1
                run_on[c] = None
                self.end_c[c] = -1
                task = run.task
                if run.split:
                    self.core_segments.add(self.index, 0, task.index, run.index, since, now, c)
                self._job_write(self._job_pack(task.index, run.index, run.release, run.start, now, 8 if run.split else 0))
                self.cores_log.add(task.index, run.index, c)
                if task.after_done:
                    task.done(run, now)
        self.done_at = -1
        cal = self.calendar
        if cal and cal[0][0] == now:
            was_dirty = self.dirty
            self.dirty = True
            while cal and cal[0][0] == now:
                _, order, k, src = cal[0]
                nxt = src.periodic(now, k)
                if nxt >= 0:
                    heapreplace(cal, (nxt, order, k + 1, src))
                else:
                    heappop(cal)
            self.dirty = was_dirty
        queue = self._queue
        wtimes = self._wtimes
        dirty = kernel.dirty
        if (queue and queue[0][0] == now) or (wtimes and wtimes[0] == now) or (dirty and not (len(dirty) == 1 and dirty[0] is self)):
            if not self.dirty:
                self.dirty = True
                dirty.append(self)
            kernel.flush()
            return -1
        if dirty:
            dirty.clear()
        return self._decide(now, True)

    # ------------------------------------------------------------------ end of run

    def close(self, end: int) -> list[Job]:
        """Account the running jobs up to ``end``; the jobs left unfinished."""
        left = []
        for c in range(self.cores):
            j = self.run_on[c]
            if j is not None:
                self._stop(c, end)
                left.append(j)
        left.extend(j for j in self.ready if not j.aborted)
        return left
