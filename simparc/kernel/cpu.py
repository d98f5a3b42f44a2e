"""A processor: the dispatcher of its jobs and interrupt service routines.

Each CPU owns one pending wake-up at a time: the earliest of its running item's completion (or
round-robin quantum end) and the next entry of its release calendar (the periodic tasks and timer
interrupts mapped on it). Wake-ups go to the run's ``clock.WakeCalendar`` (``kernel.wakes``),
which calls ``wake`` in the order SimPy would have processed them as events. Re-arming it earlier
leaves the old entry queued, tagged with a stale token, and it is ignored when it comes
(invalidated, not waited out). Releases by other components (an ISR, a message, a predecessor's
completion) arrive through ``add``.

The scheduler is a plug-in (``simparc.policy.SCHEDULERS``); the uniprocessor ones share the keyed
ready heap below and differ by their class attributes (``key``, ``preemptive``), round robin has
its FIFO (``runtime = "fifo"``); global schedulers run on ``kernel.multicore.MultiCoreRT``.

Dispatch rules (all deterministic):
- ISRs come before tasks. A raised ISR runs at once unless another ISR is running; with
  ``interrupt_nesting`` a strictly more urgent ISR (lower priority number) preempts the running
  one. Pending ISRs are served by priority, then by raise order.
- ``fixed_priority``: the ready job with the lowest (priority, release, declaration order, job
  index) runs; a job is preempted only by a strictly better key. ``fixed_priority_np``: the same
  order, but a started job runs to completion (ISRs still interrupt it). ``edf``: the key is
  (absolute deadline, release, declaration order, job index). ``round_robin``: FIFO of ready jobs
  (simultaneous releases in declaration order), the running job moves to the tail when its
  quantum of execution is used and another job waits.
- ``context_switch`` is added to a job's remaining work whenever it is dispatched and it is not
  the last job that ran on this CPU (ISRs do not count): a preemption costs one switch to the
  preempting job and one back.
"""

from __future__ import annotations

from collections import deque
from heapq import heappop, heappush, heapreplace
from typing import TYPE_CHECKING, Any

from ..policy import SCHEDULERS
from .clock import event_queue
from .record import JOB_SPLIT

if TYPE_CHECKING:
    from .services import IrqLine, Kernel
    from .services import IsrItem as Isr
    from .services import JobItem as Job

__all__ = ["CpuRT"]


class CpuRT:
    """Runtime state of one CPU."""

    # its attributes in slots: compact objects, not one 1.5 kB dict each (an instance dict of
    # more than 30 keys is not shared); ``__dict__`` keeps any other (``MultiCoreRT``'s)
    __slots__ = (
        "__dict__",
        "_cur",
        "_job_pack",
        "_job_write",
        "_queue",
        "_rem",
        "_seg_pack",
        "_seg_write",
        "_split",
        "_start",
        "_wakes",
        "_wtimes",
        "aborts",
        "calendar",
        "cs",
        "current",
        "dirty",
        "done_at",
        "edf",
        "env",
        "fused",
        "index",
        "irq_lines",
        "isr_order",
        "isr_pending",
        "isr_stack",
        "kernel",
        "last_job",
        "name",
        "nesting",
        "plain",
        "policy",
        "preemptions",
        "preemptive",
        "q_left",
        "quantum",
        "ready",
        "rr",
        "running",
        "scheduler",
        "since",
        "switches",
        "token",
        "wake",
        "wake_at",
    )

    def __init__(self, kernel: Kernel, index: int, name: str, scheduler: str, context_switch: int, quantum: int | None, nesting: bool):
        self.kernel = kernel
        self.env = env = kernel.env
        self.index = index
        self.name = name
        self.scheduler = scheduler
        #: the scheduler's plug-in: its class attributes select the ready queue and the choice
        self.policy = policy = SCHEDULERS[scheduler]
        self.preemptive = policy.preemptive
        self.rr = policy.runtime == "fifo"
        self.edf = policy.key == "deadline"
        self.cs = context_switch
        self.quantum = quantum or 0
        self.nesting = nesting
        self.ready: list | deque = deque() if self.rr else []
        self.current: Job | None = None  # the task job holding the CPU (maybe interrupted)
        self.running: Job | Isr | None = None  # what executes right now
        self.since = 0
        self.done_at = -1  # when the running item ends (or its quantum does); -1: idle
        self.calendar: list[tuple[int, int, int, Any]] = []  # (time, order, k, source)
        self.wake_at = -1  # time of the armed wake-up; -1: none
        self.token = 0
        self.last_job: Job | None = None
        self.q_left = 0
        self.isr_pending: list = []
        self.isr_order = 0
        self.isr_stack: list[Isr] = []
        self.aborts = False  # some task here may abort jobs (set by the simulator)
        #: the interrupt lines, by index: a completed ISR is handed to its line (set by the simulator)
        self.irq_lines: list[IrqLine] = []
        self.dirty = False
        # counters (busy time is derived from the recorded executions)
        self.switches = 0
        self.preemptions = 0
        self._seg_write = kernel.segments.write
        self._seg_pack = kernel.segments.pack
        self._job_write = kernel.jobs.write
        self._job_pack = kernel.jobs.pack
        self._queue = event_queue(env)
        #: the run's calendar of CPU wake-ups (``clock.WakeCalendar``): it calls ``wake``
        self._wakes = kernel.wakes
        self._wtimes = kernel.wakes.times
        self.fused = False
        self.wake = self._wake
        #: a closed CPU (``use_plain``): its own fused loop, jobs as tuples (see ``_run_plain``)
        self.plain = False
        self._cur: tuple | None = None  # plain: the current job's entry (its fields 4-6 stale)
        self._rem = 0  # plain: the current job's remaining work, start and split (live)
        self._start = -1
        self._split = False

    # ------------------------------------------------------------------ inputs

    def add_periodic(self, source: Any, order: int, first: int) -> None:
        """Put a periodic source in the release calendar; ``source.periodic(now, k)`` is called
        at each of its instants and returns the next one (or -1). On a plain CPU the entry
        carries the task's ``plain_spec()`` instead."""
        heappush(self.calendar, (first, order, 0, source.plain_spec() if self.plain else source))

    def add(self, job: Job) -> None:
        """A job is released on this CPU."""
        cur = self.current
        if self.rr:
            self.ready.append(job)
            if cur is not None or self.isr_stack:
                return
        else:
            heappush(self.ready, (job.key, job))
            # a job that cannot change what runs needs no dispatch decision
            if cur is not None and (not self.preemptive or job.key > cur.key):
                return
        if not self.dirty:
            self.dirty = True
            self.kernel.dirty.append(self)

    def raise_isr(self, isr: Isr) -> None:
        """An interrupt line of this CPU fires."""
        self.isr_order += 1
        heappush(self.isr_pending, (isr.priority, self.isr_order, isr))
        if not self.dirty:
            self.dirty = True
            self.kernel.dirty.append(self)

    def completes_at(self, job: Job, now: int) -> bool:
        """``job`` is running and its work ends at ``now``: its completion, due at this instant,
        comes before a withdrawal at its deadline (a job that ends at its deadline meets it)."""
        return self.running is job and job.remaining - (now - self.since) <= 0

    def abort(self, job: Job, now: int) -> None:
        """Withdraw ``job`` (miss policy ``abort``): it executes no further."""
        if self.running is job:
            self._account(now)
            self.running = None
            self.done_at = -1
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
            self.kernel.dirty.append(self)

    # ------------------------------------------------------------------ dispatch

    def _account(self, now: int) -> None:
        """The running item stops executing now (preempted, aborted or cut by the end)."""
        run = self.running
        elapsed = now - self.since
        if elapsed:
            run.remaining -= elapsed
            run.split = True
            if run.is_isr:
                self._seg_write(self._seg_pack(self.index, 1, run.irq, run.seq, self.since, now))
            else:
                if self.rr:
                    self.q_left -= elapsed
                self._seg_write(self._seg_pack(self.index, 0, run.task.index, run.index, self.since, now))

    def arm(self, ahead: bool = False) -> int:
        """Arm the wake-up at the earliest of the running item's end and the next calendar
        entry (a new event only if that time changed). With ``ahead``, see ``_decide``: the
        time of a wake-up to run at once, or -1."""
        t = self.done_at
        cal = self.calendar
        if cal and (t < 0 or cal[0][0] < t):
            t = cal[0][0]
        if t == self.wake_at:
            return -1
        self.token = token = self.token + 1
        self.wake_at = t
        if t < 0:
            return -1
        if ahead:
            queue = self._queue
            wtimes = self._wtimes
            if queue and t < queue[0][0] and (not wtimes or t < wtimes[0]):
                return t
        self._wakes.push(t, self, token)
        return -1

    def dispatch(self) -> None:
        """Decide what runs now (this CPU is dirty), then re-arm the wake-up."""
        self._decide(self.env.now, False)

    def _decide(self, now: int, ahead: bool) -> int:
        """Decide what runs at ``now``, then re-arm the wake-up.

        With ``ahead`` (only from this CPU's own wake-up handler), a wake-up earlier than every
        event in SimPy's queue and every other wake-up is not queued but returned for the
        handler to process at once (``clock.WakeCalendar`` runs it ahead): nothing else can
        happen before it, so this is exactly what the next ``env.step()`` would do, without the
        round trip through a queue. Else -1.
        """
        self.dirty = False
        pend = self.isr_pending
        stack = self.isr_stack
        if pend or stack:
            if pend and (not stack or (self.nesting and pend[0][0] < stack[-1].priority)):
                chosen = heappop(pend)[2]
                chosen.start = now
                stack.append(chosen)
            else:
                chosen = stack[-1]
        elif self.rr:
            chosen = self._choose_rr()
        else:
            chosen = cur = self.current
            ready = self.ready
            if ready:
                if self.aborts:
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
        if chosen is not running:
            if running is not None:
                self._account(now)
            self.running = chosen
            if chosen is None:
                self.done_at = -1
            else:
                self.since = now
                if chosen.is_isr:
                    self.done_at = now + chosen.remaining
                else:
                    if chosen.start < 0:
                        chosen.start = now
                        task = chosen.task
                        if task.read_at_start:
                            task.read(chosen, now)
                    if chosen is not self.last_job:
                        chosen.remaining += self.cs
                        self.last_job = chosen
                        self.switches += 1
                    delay = chosen.remaining
                    if self.rr and self.q_left < delay:
                        delay = self.q_left
                    self.done_at = now + delay
        return self.arm(ahead)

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

    def _wake(self, now: int) -> int:
        """The wake-up at ``now``: completion, due releases, then the decision; the time of the
        next wake-up if it is to run at once (see ``_decide``), else -1."""
        kernel = self.kernel
        if self.done_at == now:
            run = self.running
            since = self.since
            elapsed = now - since
            run.remaining -= elapsed
            self.running = None
            self.done_at = -1
            if run.is_isr:
                if run.remaining <= 0:
                    if run.split:
                        self._seg_write(self._seg_pack(self.index, 1, run.irq, run.seq, since, now))
                    self.isr_stack.pop()
                    self.irq_lines[run.irq].done(run, now)
                else:  # pragma: no cover - ISRs have no quantum
                    self._seg_write(self._seg_pack(self.index, 1, run.irq, run.seq, since, now))
                    run.split = True
            else:
                task = run.task
                if self.rr:
                    self.q_left -= elapsed
                if run.remaining <= 0:
                    self.current = None
                    if run.split:
                        self._seg_write(self._seg_pack(self.index, 0, task.index, run.index, since, now))
                        self._job_write(self._job_pack(task.index, run.index, run.release, run.start, now, 8))
                    else:
                        self._job_write(self._job_pack(task.index, run.index, run.release, run.start, now, 0))
                    if task.after_done:
                        task.done(run, now)
                else:  # the round-robin quantum expired
                    self._seg_write(self._seg_pack(self.index, 0, task.index, run.index, since, now))
                    run.split = True
        cal = self.calendar
        if cal and cal[0][0] == now:
            # releases due now; ``dirty`` is raised meanwhile so that they do not queue this
            # CPU for a decision it is about to take anyway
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
            # more happens at this instant, or other components wait for a decision
            if not self.dirty:
                self.dirty = True
                dirty.append(self)
            kernel.flush()
            return -1
        if dirty:
            dirty.clear()
        return self._decide(now, True)

    # ------------------------------------------------------------------ plain CPUs

    def use_plain(self) -> None:
        """Run this CPU on its fused loop (``_run_plain``). Only for a CPU that nothing but its
        own calendar ever gives work: no interrupt line, a keyed heap (not round robin), and
        only periodic tasks that no other component releases, with no code, inputs, outputs,
        LET or miss policy. Called by the simulator before the tasks start."""
        self.plain = True
        self.fused = True
        self.wake = self._run_plain

    def _run_plain(self, now: int) -> int:
        """The wake-ups of a plain CPU from ``now`` on, in one loop, while each is earlier than
        every queued event and every other CPU's wake-up; the time of the last one processed.

        The same decisions as ``_wake`` and ``_decide`` (completion, the calendar's releases
        due, then the choice), fused: a job is a tuple ``(key0, release, task index, job
        index, remaining, start, split, task)`` (its first four fields are its key, unique, so
        heap comparisons never reach the rest); the running job's remaining work, start and
        split live in locals. Its decision needs no same-instant deferral: nothing else
        changes this CPU's state. Every dispatch is a context switch (no ISR ever interrupts
        a job here, so a dispatched job is never the last one that ran)."""
        cal = self.calendar
        ready = self.ready
        queue = self._queue
        wtimes = self._wtimes
        seg_write = self._seg_write
        seg_pack = self._seg_pack
        job_write = self._job_write
        job_pack = self._job_pack
        cpu = self.index
        cs = self.cs
        preemptive = self.preemptive
        end = self.kernel.end
        cur = self._cur
        rem = self._rem
        start = self._start
        split = self._split
        since = self.since
        done_at = self.done_at
        switches = self.switches
        preemptions = self.preemptions
        while True:
            if done_at == now:  # the running job completes
                if split:
                    seg_write(seg_pack(cpu, 0, cur[2], cur[3], since, now))
                    job_write(job_pack(cur[2], cur[3], cur[1], start, now, JOB_SPLIT))
                else:
                    job_write(job_pack(cur[2], cur[3], cur[1], start, now, 0))
                cur = None
                done_at = -1
            if cal and cal[0][0] == now:  # releases due now
                while True:
                    _, order, k, spec = cal[0]
                    ti, key0, rd, fixed, draw, period, offset, jitter, task = spec
                    heappush(
                        ready,
                        (key0 if rd < 0 else now + rd, now, ti, k, fixed if fixed > 0 else draw(), -1, False, task),
                    )
                    nxt = offset + (k + 1) * period
                    if nxt < end:
                        if jitter is not None:
                            nxt += jitter()
                            if nxt < now:
                                nxt = now
                    if nxt < end:
                        heapreplace(cal, (nxt, order, k + 1, spec))
                    else:
                        heappop(cal)
                    task.count = k + 1
                    if not cal or cal[0][0] != now:
                        break
            if ready and (cur is None or (preemptive and ready[0] < cur)):
                if cur is not None:  # preempted
                    elapsed = now - since
                    if elapsed:
                        rem -= elapsed
                        split = True
                        seg_write(seg_pack(cpu, 0, cur[2], cur[3], since, now))
                    heappush(ready, (cur[0], cur[1], cur[2], cur[3], rem, start, split, cur[7]))
                    preemptions += 1
                cur = heappop(ready)
                rem = cur[4] + cs
                start = cur[5]
                if start < 0:
                    start = now
                split = cur[6]
                switches += 1
                since = now
                done_at = now + rem
            t = done_at
            if cal:
                c0 = cal[0][0]
                if t < 0 or c0 < t:
                    t = c0
            if t >= 0 and queue and t < queue[0][0] and (not wtimes or t < wtimes[0]):
                now = t
                continue
            break
        self._cur = cur
        self._rem = rem
        self._start = start
        self._split = split
        self.since = since
        self.done_at = done_at
        self.switches = switches
        self.preemptions = preemptions
        self.token = token = self.token + 1
        self.wake_at = t
        if t >= 0:
            self._wakes.push(t, self, token)
        return now

    # ------------------------------------------------------------------ end of run

    def close(self, end: int) -> list[Job]:
        """Account the running item up to ``end``; the jobs left unfinished."""
        if self.plain:
            return self._close_plain(end)
        if self.running is not None:
            self._account(end)
            self.running = None
        left = []
        if self.current is not None:
            left.append(self.current)
        left.extend(j for j in (self.ready if self.rr else (e[1] for e in self.ready)) if not j.aborted)
        return left

    def _close_plain(self, end: int) -> list[Job]:
        entries = list(self.ready)
        cur = self._cur
        if cur is not None:
            rem, split = self._rem, self._split
            elapsed = end - self.since
            if elapsed:
                rem -= elapsed
                split = True
                self._seg_write(self._seg_pack(self.index, 0, cur[2], cur[3], self.since, end))
            entries.insert(0, (*cur[:4], rem, self._start, split, cur[7]))
            self._cur = None
        return [task.job_of(k, rel, rem, start, split) for _, rel, _, k, rem, start, split, task in entries]
