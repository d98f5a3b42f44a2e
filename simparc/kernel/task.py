"""Tasks: ``TaskRT`` releases a task's jobs (``Job``: its period from the CPU's release
calendar, an ISR, a message delivery, a predecessor's completion), feeds them their inputs and
publishes their outputs.

A job reads its inputs and runs the task's code when it starts (at its release with LET) and
publishes at completion (at its deadline with LET): messages sent, actuators commanded, sensors
asked for a sample, followers released, end-to-end chains recorded. Miss policies: ``abort`` (a
deadline event withdraws the job) and ``skip_next`` (a release is skipped while an older job of
the task is past its deadline).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from simpy.events import Timeout

from ..config import Task
from ..contracts import ATOMS, ContractError, actuator_value, call_code, private, route, split_timed
from ..errors import TaskCodeError
from .device import ActuatorRT
from .exectime import ExecSampler
from .record import JOB_ABORTED, JOB_SPLIT, NO_DEADLINE
from .streams import stream

if TYPE_CHECKING:
    from .cpu import CpuRT
    from .device import SensorRT
    from .message import MessageRT
    from .services import Kernel

__all__ = ["Job", "TaskRT"]

# the kinds of a task's outputs in ``TaskRT._outs``: a message, an actuator command, a sensor request
_MSG, _ACT, _REQ = 0, 1, 2


class Job:
    """One activation of a task."""

    __slots__ = (
        "aborted",
        "core",  # global schedulers only (set by MultiCoreRT.add): the core running it, or -1
        "deadline",
        "done",
        "index",
        "key",
        "last_core",  # global schedulers only: the core it last ran on, or -1
        "origins",
        "outputs",
        "release",
        "remaining",
        "sends",
        "split",
        "start",
        "task",
        "trigger_data",
    )
    is_isr = False

    def __init__(self, task: TaskRT, index: int, release: int, deadline: int, remaining: int, key: tuple | None):
        self.task = task
        self.index = index
        self.release = release
        self.deadline = deadline
        self.remaining = remaining
        self.start = -1
        self.key = key
        self.aborted = False
        self.done = False
        self.split = False
        self.outputs: Any = None
        self.sends: list[Any] | None = None  # per output of the task (messages, then actuators)
        self.origins: dict[int, int] | None = None
        self.trigger_data: Any = None


class TaskRT:
    """Runtime of a task: releases jobs, feeds them their inputs, publishes their outputs."""

    # its attributes in slots: 20,000 tasks as compact objects, not one 1.5 kB dict each (an
    # instance dict of more than 30 keys is not shared); ``__dict__`` keeps any other attribute
    __slots__ = (
        "__dict__",
        "_act_outs",
        "_chains",
        "_in_boxes",
        "_in_reads",
        "_jbuf",
        "_jk",
        "_jn",
        "_outs",
        "_rec_chain",
        "_rec_job",
        "_track",
        "after_done",
        "allow_nonfinite",
        "chain_ends",
        "chain_head",
        "code",
        "count",
        "cpu",
        "edf",
        "env",
        "followers",
        "has_outputs",
        "in_devs",
        "in_msgs",
        "index",
        "jitter",
        "jitter_rng",
        "jitter_trace",
        "kernel",
        "last_outputs",
        "let",
        "live",
        "model",
        "name",
        "needs_read",
        "offset",
        "out_devs",
        "out_inputs",
        "out_msgs",
        "out_names",
        "period",
        "policy",
        "rank",
        "read_at_start",
        "rel_deadline",
        "rr",
        "sampler",
        "skipped",
        "special",
    )

    def __init__(self, kernel: Kernel, index: int, model: Task, cpu: CpuRT, rank: int, speed: float, allow_nonfinite: bool = False):
        self.kernel = kernel
        self.env = kernel.env
        self.index = index
        self.model = model
        self.name = model.name
        self.cpu = cpu
        self.rank = rank
        self.period = model.period
        self.offset = model.offset
        self.jitter = model.jitter
        self.rel_deadline = model.relative_deadline
        rng = stream(kernel.seed, "exec", model.name) if model.execution_time is not None else None
        self.sampler = ExecSampler(model.execution_time, model.wcet, speed, rng)
        self.jitter_rng = stream(kernel.seed, "jitter", model.name) if model.jitter else None
        self._jbuf: list[int] = []
        self.jitter_trace = model.jitter_trace  # fixed jitters of successive releases (the last repeats)
        self._jk = 0
        self._jn = 8
        self.let = model.io == "let"
        self.policy = model.miss_policy
        self.edf = cpu.policy.key == "deadline"  # job key: (deadline, ...) or (rank, ...); None: FIFO
        self.rr = cpu.policy.key is None
        self.code: Callable[..., Any] | None = None
        self.in_msgs: list[MessageRT] = []
        self.in_devs: list[SensorRT] = []
        self.out_msgs: list[MessageRT] = []
        self.out_devs: list[Any] = []
        self.out_names: list[str] = []  # the keys its code must return: messages, then actuators
        self.out_inputs: list[tuple[str, ...]] = []  # the plant inputs each output drives (() if none)
        self.allow_nonfinite = allow_nonfinite
        self.followers: list[TaskRT] = []
        self.chain_head = False
        self.chain_ends: list[tuple[int, int]] = []  # (chain index, head task index)
        #: the released, unfinished jobs of a ``skip_next`` task (only such a task has the deque)
        self.live: deque[Job] | None = deque() if model.miss_policy == "skip_next" else None
        self.count = 0
        self.skipped = 0
        self.needs_read = False
        self.special = self.let or self.policy != "continue"
        self.has_outputs = False
        self.after_done = False  # completion needs more than recording (outputs, policies)
        self.read_at_start = False
        self.last_outputs: Any = None
        self._rec_job = kernel.jobs.add
        self._rec_chain = kernel.chain_log.add
        self._chains = kernel.chains
        # set by ``prepare`` once the simulator has wired the task: its inputs as (name,
        # mailbox) and (name, read) pairs, its outputs as (kind, object, index in ``sends``)
        self._in_boxes: list[tuple[str, Any]] = []
        self._in_reads: list[tuple[str, Callable[[], Any]]] = []
        self._outs: list[tuple[int, Any, int]] = []
        self._act_outs: list[tuple[int, tuple[str, ...]]] = []
        self._track = self._chains

    def prepare(self) -> None:
        """Derive the per-job plans of ``read`` and ``write`` from the task's wiring (called by
        the simulator once ``in_msgs``, ``in_devs``, ``out_msgs``, ``out_devs``, ``out_names``
        and ``out_inputs`` are set)."""
        self._in_boxes = [(m.name, m.mailbox) for m in self.in_msgs]
        self._in_reads = [(d.name, d.read) for d in self.in_devs]
        outs: list[tuple[int, Any, int]] = [(_MSG, m, i) for i, m in enumerate(self.out_msgs)]
        k = len(self.out_msgs)
        for dev in self.out_devs:
            if isinstance(dev, ActuatorRT):
                outs.append((_ACT, dev, k))
                k += 1
            else:
                outs.append((_REQ, dev, -1))
        self._outs = outs
        #: the outputs that command plant inputs: (index in ``sends``, the inputs)
        self._act_outs = [(i, inputs) for i, inputs in enumerate(self.out_inputs) if inputs]
        #: the chains' origins are followed only where something carries them on: a message
        #: sent, a follower released or a chain ended by this task
        self._track = self._chains and bool(self.out_msgs or self.followers or self.chain_ends)

    # -------------------------------------------------------------- activation

    def start(self) -> None:
        """Put the task's first periodic release (if any) in its CPU's release calendar."""
        if self.period is not None:
            first = self.offset + self._jitter_draw()
            if first < self.kernel.end:
                self.cpu.add_periodic(self, self.index, first)

    def _jitter_draw(self) -> int:
        if self.jitter_trace:
            k = self._jk
            self._jk = k + 1
            return self.jitter_trace[min(k, len(self.jitter_trace) - 1)]
        if self.jitter_rng is None:
            return 0
        if not self._jbuf:
            size = self._jn  # batches start small and double (the same draws whatever their sizes)
            self._jn = min(2 * size, 256)
            self._jbuf = self.jitter_rng.integers(0, self.jitter + 1, size=size).tolist()[::-1]
        return self._jbuf.pop()

    def plain_spec(self) -> tuple:
        """What a plain CPU's fused loop needs of this task at each release (``CpuRT._run_plain``):
        (index, key0, rd, fixed, draw, period, offset, jitter, task). A job's key starts with
        ``key0`` (the rank; on EDF without a deadline, ``NO_DEADLINE``) when ``rd`` is -1, else
        with its release plus ``rd``; its work is ``fixed`` when > 0, else ``draw()``; ``jitter``
        draws a release's delay (None: none)."""
        rd = self.rel_deadline
        if self.edf:
            key0, rd = (NO_DEADLINE, -1) if rd is None else (0, rd)
        else:
            key0, rd = self.rank, -1
        fixed = self.sampler.fixed
        jitter = self._jitter_draw if self.jitter_rng is not None else None
        return (self.index, key0, rd, fixed or 0, self.sampler.draw, self.period, self.offset, jitter, self)

    def job_of(self, k: int, release: int, remaining: int, start: int, split: bool) -> Job:
        """Job ``k`` of this task as a ``Job`` (a plain CPU keeps its jobs as tuples and hands
        over those left unfinished this way)."""
        rd = self.rel_deadline
        d = release + rd if rd is not None else NO_DEADLINE
        job = Job(self, k, release, d, remaining, (d if self.edf else self.rank, release, self.index, k))
        job.start = start
        job.split = split
        return job

    def periodic(self, now: int, k: int) -> int:
        """Release job ``k`` of a periodic task now; the time of the next release, or -1."""
        end = self.kernel.end
        if self.special:
            self.release(now)
        else:  # the common case, inlined
            c = self.count
            self.count = c + 1
            rd = self.rel_deadline
            d = now + rd if rd is not None else NO_DEADLINE
            fixed = self.sampler.fixed
            key = (d, now, self.index, c) if self.edf else (None if self.rr else (self.rank, now, self.index, c))
            self.cpu.add(Job(self, c, now, d, fixed if fixed is not None else (0 if self.sampler.from_code else self.sampler.draw()), key))
        nominal = self.offset + (k + 1) * self.period
        if nominal >= end:
            return -1
        nxt = nominal + self._jitter_draw() if self.jitter_rng is not None else nominal
        if nxt < now:
            nxt = now
        return nxt if nxt < end else -1

    def release(self, now: int, origins: dict | None = None, trigger_data: Any = None) -> None:
        """Release a job now (a period tick, an ISR, a message, a predecessor's completion)."""
        if now >= self.kernel.end:
            return
        if self.special:
            live = self.live
            if live and live[0].deadline <= now:
                self.skipped += 1
                return
        k = self.count
        self.count = k + 1
        rd = self.rel_deadline
        d = now + rd if rd is not None else NO_DEADLINE
        if self.edf:
            key = (d, now, self.index, k)
        elif self.rr:
            key = None
        else:
            key = (self.rank, now, self.index, k)
        sampler = self.sampler
        fixed = sampler.fixed
        job = Job(self, k, now, d, fixed if fixed is not None else (0 if sampler.from_code else sampler.draw()), key)
        if origins is not None or trigger_data is not None:
            job.origins = origins
            job.trigger_data = trigger_data
        if self.special:
            if self.live is not None:
                self.live.append(job)
            if self.let:
                self.read(job, now)
                ev = Timeout(self.env, d - now, job)
                ev.callbacks.append(self._let_write)
            if self.policy == "abort" and d != NO_DEADLINE:
                ev = Timeout(self.env, d - now, job)
                ev.callbacks.append(self._deadline)
        self.cpu.add(job)

    # -------------------------------------------------------------- I/O

    def read(self, job: Job, now: int) -> None:
        """The job reads its inputs and runs its code (zero virtual time)."""
        if not self.needs_read:
            return
        code = self.code
        inputs: dict[str, Any] | None = {} if code is not None else None
        origins: dict[int, int] | None = None
        if self._track:
            origins = {self.index: now} if self.chain_head else {}
            up = job.origins
            if up:
                for h, t in up.items():
                    if h not in origins or t < origins[h]:
                        origins[h] = t
        for name, box in self._in_boxes:
            item = box.take()
            if item is None:
                continue
            if inputs is not None:
                v = item[0]
                inputs[name] = v if type(v) in ATOMS else private(v)
            if origins is not None and item[1]:
                for h, t in item[1].items():
                    if h not in origins or t < origins[h]:
                        origins[h] = t
        job.origins = origins
        if code is None:
            return
        # the job's own copies (``contracts.private``): what its code changes stays in the job
        for name, read in self._in_reads:
            v = read()
            inputs[name] = v if type(v) in ATOMS else private(v)  # type: ignore[index]
        if job.trigger_data is not None:
            inputs[job.trigger_data[0]] = private(job.trigger_data[1])  # type: ignore[index]
        try:
            result = call_code(code, now / 1e9, inputs)  # type: ignore[arg-type]
            if self.sampler.from_code:
                result, seconds = split_timed(result)
                job.remaining = self.sampler.from_seconds(seconds)
            job.sends = self._route(result)
        except ContractError as exc:
            raise TaskCodeError(self.name, job.index, now, str(exc)) from None
        job.outputs = result

    def _route(self, outputs: Any) -> list[Any] | None:
        """The value for each output of the task (see ``simparc.contracts``), commands checked."""
        names = self.out_names
        sends = None
        if type(outputs) is dict:
            # the common case checked here, as ``route`` checks it: string keys, every output
            for k in outputs:
                if type(k) is not str:
                    break
            else:
                try:
                    sends = [outputs[n] for n in names]
                except KeyError:
                    pass
        if sends is None:
            sends = route(outputs, names)  # the general case, and the errors
            if sends is None:
                return None
        for i, inputs in self._act_outs:
            v = sends[i]
            if v is None:
                continue
            if (type(v) is tuple or type(v) is list) and len(v) == len(inputs):
                # a float per input, finite (their sum is): ``actuator_value``'s list
                for x in v:
                    if type(x) is not float:
                        break
                else:
                    total = sum(v)
                    if total - total == 0 or self.allow_nonfinite:
                        sends[i] = list(v)
                        continue
            sends[i] = actuator_value(v, names[i], inputs, self.allow_nonfinite)
        return sends

    def write(self, job: Job, now: int) -> None:
        """The job's outputs appear: messages sent, actuators commanded, followers released."""
        outputs = job.outputs
        self.last_outputs = outputs
        if self.code is None:  # timing only: messages and commands without data
            for kind, obj, _ in self._outs:
                if kind == _MSG:
                    obj.send(None, job.origins, now)
                elif kind == _ACT:
                    obj.command(now, None)
                else:
                    obj.request(now)
        else:
            sends = job.sends  # None: the code returned None, nothing is sent
            for kind, obj, i in self._outs:
                if kind == _REQ:
                    obj.request(now)
                elif sends is not None:
                    value = sends[i]
                    if value is not None:
                        if kind == _MSG:  # a copy: the sender may change its own later
                            obj.send(value if type(value) in ATOMS else private(value), job.origins, now)
                        else:
                            obj.command(now, value)
        for f in self.followers:
            f.release(now, job.origins, (self.name, private(outputs)))  # as sent now, not as later changed
        if self.chain_ends and job.origins:
            for chain, head in self.chain_ends:
                t0 = job.origins.get(head)
                if t0 is not None:
                    self._rec_chain(chain, job.index, t0, now)

    def done(self, job: Job, now: int) -> None:
        """``job`` completed at ``now`` (called by the CPU when the task has ``after_done``)."""
        job.done = True
        if self.special:
            if self.live is not None:
                self.live.remove(job)
            if self.let and now <= job.deadline:
                return  # written at the deadline
        if self.has_outputs:
            self.write(job, now)

    def _let_write(self, ev: Timeout) -> None:
        job = ev.value
        now = self.env.now
        # done, or its work ends at this very instant (its completion may come later in it):
        # it meets its deadline, so it writes now (``done`` never writes at or before it)
        if not job.aborted and (job.done or self.cpu.completes_at(job, now)):
            self.write(job, now)
            self.kernel.flush()

    def _deadline(self, ev: Timeout) -> None:
        job = ev.value
        now = self.env.now
        if job.done or self.cpu.completes_at(job, now):  # ending at its deadline meets it
            return
        job.aborted = True
        if self.live is not None:
            self.live.remove(job)
        self.cpu.abort(job, now)
        self._rec_job(self.index, job.index, job.release, job.start, now, JOB_ABORTED | (JOB_SPLIT if job.split else 0))
        self.kernel.flush()
