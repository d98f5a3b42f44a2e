"""A processor: the dispatcher of its jobs and interrupt service routines.

The CPU reacts to events (a job released, an interrupt raised, the running item's timer); the
running item's completion is one pending timeout tagged with a token, so a preempted item's
timeout is simply ignored when it fires.

Dispatch rules (all deterministic):
- ISRs come before tasks. A raised ISR runs at once unless another ISR is running; with
  ``interrupt_nesting`` a strictly more urgent ISR (lower priority number) preempts the running
  one. Pending ISRs are served by priority, then by raise order.
- ``fixed_priority``: the ready job with the lowest (priority, release, declaration order, job
  index) runs; a job is preempted only by a strictly better key. ``fixed_priority_np``: the same
  order, but a started job runs to completion (ISRs still interrupt it). ``edf``: the key is
  (absolute deadline, release, declaration order, job index). ``round_robin``: FIFO of ready jobs,
  the running job moves to the tail when its quantum of execution is used and another job waits.
- ``context_switch`` is added to a job's remaining work whenever it is dispatched and it is not
  the last job that ran on this CPU (ISRs do not count): a preemption costs one switch to the
  preempting job and one back.
"""

from __future__ import annotations

from collections import deque
from heapq import heappop, heappush
from typing import TYPE_CHECKING

from simpy.events import NORMAL, Event, Timeout

if TYPE_CHECKING:
    from .sim import Isr, Job, Simulator

__all__ = ["CpuRT", "Wake"]


class Wake(Event):
    """A bare triggered event for the kernel's own timers.

    Created without ``__init__`` and pushed straight onto the environment's queue: the kernel's
    hot path (SimPy 4's ``Environment._queue`` entries are ``(time, priority, eid, event)``).
    """

    _ok = True


_new_wake = Event.__new__


class CpuRT:
    """Runtime state of one CPU."""

    def __init__(self, sim: Simulator, index: int, name: str, scheduler: str, context_switch: int, quantum: int | None, nesting: bool):
        self.sim = sim
        self.env = sim.env
        self.index = index
        self.name = name
        self.scheduler = scheduler
        self.preemptive = scheduler in ("fixed_priority", "edf")
        self.rr = scheduler == "round_robin"
        self.cs = context_switch
        self.quantum = quantum or 0
        self.nesting = nesting
        self.ready: list | deque = deque() if self.rr else []
        self.current: Job | None = None  # the task job holding the CPU (maybe interrupted)
        self.running: Job | Isr | None = None  # what executes right now
        self.since = 0
        self.token = 0
        self.last_job: Job | None = None
        self.q_left = 0
        self.isr_pending: list = []
        self.isr_stack: list[Isr] = []
        self.dirty = False
        # counters
        self.busy_task = 0
        self.busy_isr = 0
        self.switches = 0
        self.preemptions = 0
        self._seg_write = sim.segments.write
        self._seg_pack = sim.segments.pack

    # ------------------------------------------------------------------ inputs

    def add(self, job: Job) -> None:
        """A job is released on this CPU."""
        cur = self.current
        if self.rr:
            self.ready.append(job)
        else:
            heappush(self.ready, (job.key, job))
            # fast path: a job that cannot change what runs needs no dispatch decision
            if cur is not None and (not self.preemptive or job.key > cur.key) and not self.dirty:
                return
        if self.rr and (cur is not None or self.isr_stack):
            return
        if not self.dirty:
            self.dirty = True
            self.sim.dirty.append(self)

    def raise_isr(self, isr: Isr) -> None:
        """An interrupt line of this CPU fires."""
        heappush(self.isr_pending, (isr.priority, isr.seq, isr))
        if not self.dirty:
            self.dirty = True
            self.sim.dirty.append(self)

    def abort(self, job: Job, now: int) -> None:
        """Withdraw ``job`` (miss policy ``abort``): it executes no further."""
        if self.running is job:
            self._account(now)
            self.running = None
            self.token += 1  # its pending timeout is now stale
        if self.current is job:
            self.current = None
        elif self.rr:
            try:
                self.ready.remove(job)
            except ValueError:
                pass
        # heap entries of aborted jobs are skipped when popped
        if not self.dirty:
            self.dirty = True
            self.sim.dirty.append(self)

    # ------------------------------------------------------------------ dispatch

    def _account(self, now: int) -> None:
        run = self.running
        elapsed = now - self.since
        if elapsed:
            run.remaining -= elapsed
            if run.is_isr:
                self.busy_isr += elapsed
                self._seg_write(self._seg_pack(self.index, 1, run.irq, run.seq, self.since, now))
            else:
                self.busy_task += elapsed
                if self.rr:
                    self.q_left -= elapsed
                self._seg_write(self._seg_pack(self.index, 0, run.task.index, run.index, self.since, now))

    def dispatch(self) -> None:
        """Decide what runs now; (re)arm the timer if that changed."""
        self.dirty = False
        env = self.env
        now = env._now
        # ISRs first
        pend = self.isr_pending
        stack = self.isr_stack
        if pend and (not stack or (self.nesting and pend[0][0] < stack[-1].priority)):
            chosen = heappop(pend)[2]
            chosen.start = now
            stack.append(chosen)
        elif stack:
            chosen = stack[-1]
        elif self.rr:
            chosen = self._choose_rr()
        else:
            chosen = cur = self.current
            ready = self.ready
            while ready and ready[0][1].aborted:
                heappop(ready)
            if ready:
                if cur is None:
                    chosen = self.current = heappop(ready)[1]
                elif self.preemptive and ready[0][0] < cur.key:
                    chosen = self.current = heappop(ready)[1]
                    heappush(ready, (cur.key, cur))
                    self.preemptions += 1
        running = self.running
        if chosen is running:
            return
        if running is not None:
            self._account(now)
        self.running = chosen
        if chosen is None:
            return
        self.since = now
        self.token = token = self.token + 1
        if not chosen.is_isr:
            if chosen.start < 0:
                chosen.start = now
                task = chosen.task
                if task.needs_read and not task.let:
                    task.read(chosen, now)
            if chosen is not self.last_job:
                chosen.remaining += self.cs
                self.last_job = chosen
                self.switches += 1
            delay = chosen.remaining
            if self.rr and self.q_left < delay:
                delay = self.q_left
        else:
            delay = chosen.remaining
        ev = _new_wake(Wake)
        ev.callbacks = [self._on_timer]
        ev._value = token
        heappush(env._queue, (now + delay, NORMAL, next(env._eid), ev))

    def _choose_rr(self) -> Job | None:
        cur = self.current
        ready = self.ready
        if cur is None:
            if ready:
                cur = ready.popleft()
                self.q_left = self.quantum
        elif self.q_left <= 0:
            if ready:
                ready.append(cur)
                self.preemptions += 1
                cur = ready.popleft()
            self.q_left = self.quantum
        self.current = cur
        return cur

    def _on_timer(self, ev: Timeout) -> None:
        if ev._value != self.token:
            return  # stale: the item was preempted since this timeout was armed
        env = self.env
        now = env._now
        run = self.running
        since = self.since
        elapsed = now - since
        run.remaining -= elapsed
        self.running = None
        sim = self.sim
        if run.is_isr:
            self.busy_isr += elapsed
            self._seg_write(self._seg_pack(self.index, 1, run.irq, run.seq, since, now))
            if run.remaining <= 0:
                self.isr_stack.pop()
                sim.isr_done(run, now)
        else:
            self.busy_task += elapsed
            task = run.task
            self._seg_write(self._seg_pack(self.index, 0, task.index, run.index, since, now))
            if self.rr:
                self.q_left -= elapsed
            if run.remaining <= 0:
                self.current = None
                d = run.deadline
                sim.jobs.write(sim.jobs.pack(task.index, run.index, self.index, run.release, run.start, now, d, 1 if now > d else 0))
                if task.special or task.has_outputs:
                    task.done(run, now)
            # else: the round-robin quantum expired
        queue = env._queue
        if sim.dirty or (queue and queue[0][0] == now):
            if not self.dirty:
                self.dirty = True
                sim.dirty.append(self)
            sim.flush()
        else:
            self.dispatch()

    # ------------------------------------------------------------------ end of run

    def close(self, end: int) -> list[Job]:
        """Account the running item up to ``end``; the jobs left unfinished."""
        if self.running is not None:
            self._account(end)
            self.running = None
        left = []
        if self.current is not None:
            left.append(self.current)
        left.extend(j for j in (self.ready if self.rr else (e[1] for e in self.ready)) if not j.aborted)
        return left
