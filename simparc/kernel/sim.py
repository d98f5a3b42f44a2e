"""The simulator: builds the runtime components of an ``Architecture`` and runs them on SimPy.

Order of events at one instant (deterministic): every state change at time t (releases,
completions, interrupts, deliveries, in the order they were scheduled) happens before any
dispatch decision at t; the CPUs and bus ports that changed then decide, in the order they
changed. Nothing is released, raised or sampled at or after ``duration``; a job that completes
exactly at ``duration`` is finished.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import simpy
from simpy.events import Event, Timeout

from ..config import Architecture, Task, resolve_code
from ..contracts import ContractError, actuator_value, call_code, route, split_timed
from ..errors import PeerError, RunError, SimparcError, TaskCodeError
from ..policy import SCHEDULERS
from ..wiring import wiring
from .bus import BusRT
from .cpu import CpuRT
from .device import ActuatorModel, ActuatorRT, FixedLatencySensor, NullActuator, SensorModel, SensorRT
from .exectime import ExecSampler, scale
from .multicore import MultiCoreRT

if TYPE_CHECKING:
    from ..plant_contracts import PlantHost
from .record import JOB_ABORTED, JOB_SPLIT, MSG_LOST, MSG_OVERFLOW, NO_DEADLINE, Table
from .streams import stream

__all__ = ["NO_DEADLINE", "SimulationError", "Simulator", "flatten", "instantiate", "priority_ranks"]

LATE = 2  # SimPy priority after NORMAL: dispatch decisions come last at an instant


class SimulationError(SimparcError):
    """The architecture cannot be simulated as given (remote code without a co-simulation,
    task code whose constructor fails); nothing has run yet."""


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


class Isr:
    """One execution of an interrupt service routine."""

    __slots__ = ("irq", "priority", "raised", "remaining", "seq", "split", "start")
    is_isr = True

    def __init__(self, irq: int, seq: int, priority: int, remaining: int, raised: int):
        self.irq = irq
        self.seq = seq
        self.priority = priority
        self.remaining = remaining
        self.raised = raised
        self.start = -1
        self.split = False


class IrqRT:
    """An interrupt line."""

    def __init__(self, sim: Simulator, index: int, name: str, cpu: CpuRT, handler: int, priority: int, period: int | None, offset: int):
        self.sim = sim
        self.index = index
        self.name = name
        self.cpu = cpu
        self.handler = handler
        self.priority = priority
        self.period = period
        self.offset = offset
        self.activates: list[TaskRT] = []
        self.count = 0

    def start(self) -> None:
        if self.period is not None and self.offset < self.sim.end:
            self.cpu.add_periodic(self, -1 - self.index, self.offset)

    def periodic(self, now: int, k: int) -> int:
        """A timer tick now; the next one, or -1."""
        self.fire(now)
        nxt = self.offset + (k + 1) * self.period
        return nxt if nxt < self.sim.end else -1

    def fire(self, now: int) -> None:
        """The line is raised now."""
        if now >= self.sim.end:
            return
        self.count += 1
        self.cpu.raise_isr(Isr(self.index, self.count - 1, self.priority, self.handler, now))


class Mailbox:
    """The receiving end of a message: the latest value, or a bounded FIFO."""

    __slots__ = ("capacity", "fifo", "item", "queue")

    def __init__(self, kind: str, capacity: int):
        self.fifo = kind == "fifo"
        self.capacity = capacity
        self.item: tuple[Any, dict | None] | None = None
        self.queue: deque = deque()

    def put(self, item: tuple[Any, dict | None]) -> bool:
        """Store an arrival; False when a full FIFO drops it."""
        if not self.fifo:
            self.item = item
            return True
        if len(self.queue) >= self.capacity:
            return False
        self.queue.append(item)
        return True

    def take(self) -> tuple[Any, dict | None] | None:
        """What a reading job gets: the latest value (kept), or the oldest queued (consumed)."""
        if not self.fifo:
            return self.item
        return self.queue.popleft() if self.queue else None


class MessageRT:
    """A message stream from one task to another."""

    def __init__(self, index: int, name: str, src: TaskRT, dst: TaskRT, bus: BusRT | None, size: int, priority: int, mailbox: Mailbox):
        self.index = index
        self.name = name
        self.src = src
        self.dst = dst
        self.src_cpu = src.cpu.name
        self.dst_cpu = dst.cpu.name
        self.bus = bus
        self.size = size
        self.priority = priority
        self.mailbox = mailbox
        self.irq: IrqRT | None = None
        self.triggers: list[TaskRT] = []
        self.loss = 0.0
        self.rng: Any = None
        self.sent = 0
        self.lost = 0
        self.overflows = 0


class Transmission:
    """One message instance in flight."""

    __slots__ = ("first_start", "frames_left", "hop", "msg", "origins", "sent", "seq", "value")

    def __init__(self, msg: MessageRT, seq: int, value: Any, origins: dict | None, sent: int):
        self.msg = msg
        self.seq = seq
        self.value = value
        self.origins = origins
        self.sent = sent
        self.first_start = -1
        self.frames_left = 0
        self.hop = 0


def priority_ranks(model: Architecture) -> dict[str, int]:
    """Each task's fixed priority: explicit, or deadline monotonic (deadline, period, order)
    (``simparc.wiring.TaskWiring.rank``)."""
    return wiring(model).ranks


class TaskRT:
    """Runtime of a task: releases jobs, feeds them their inputs, publishes their outputs."""

    def __init__(self, sim: Simulator, index: int, model: Task, cpu: CpuRT, rank: int, speed: float):
        self.sim = sim
        self.env = sim.env
        self.index = index
        self.model = model
        self.name = model.name
        self.cpu = cpu
        self.rank = rank
        self.period = model.period
        self.offset = model.offset
        self.jitter = model.jitter
        self.rel_deadline = model.relative_deadline
        rng = stream(sim.seed, "exec", model.name) if model.execution_time is not None else None
        self.sampler = ExecSampler(model.execution_time, model.wcet, speed, rng)
        self.jitter_rng = stream(sim.seed, "jitter", model.name) if model.jitter else None
        self._jbuf: list[int] = []
        self.jitter_trace = model.jitter_trace  # fixed jitters of successive releases (the last repeats)
        self._jk = 0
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
        self.allow_nonfinite = sim.model.allow_nonfinite
        self.followers: list[TaskRT] = []
        self.chain_head = False
        self.chain_ends: list[tuple[int, int]] = []  # (chain index, head task index)
        self.live: deque[Job] = deque()
        self.count = 0
        self.skipped = 0
        self.needs_read = False
        self.special = self.let or self.policy != "continue"
        self.has_outputs = False
        self.after_done = False  # completion needs more than recording (outputs, policies)
        self.read_at_start = False
        self.last_outputs: Any = None

    # -------------------------------------------------------------- activation

    def start(self) -> None:
        if self.period is not None:
            first = self.offset + self._jitter_draw()
            if first < self.sim.end:
                self.cpu.add_periodic(self, self.index, first)

    def _jitter_draw(self) -> int:
        if self.jitter_trace:
            k = self._jk
            self._jk = k + 1
            return self.jitter_trace[min(k, len(self.jitter_trace) - 1)]
        if self.jitter_rng is None:
            return 0
        if not self._jbuf:
            self._jbuf = self.jitter_rng.integers(0, self.jitter + 1, size=4096).tolist()[::-1]
        return self._jbuf.pop()

    def periodic(self, now: int, k: int) -> int:
        """Release job ``k`` of a periodic task now; the time of the next release, or -1."""
        end = self.sim.end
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
        if now >= self.sim.end:
            return
        if self.special:
            if self.policy == "skip_next" and self.live and self.live[0].deadline <= now:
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
            if self.policy == "skip_next":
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
        if self.sim.chains:
            origins = {self.index: now} if self.chain_head else {}
            up = job.origins
            if up:
                for h, t in up.items():
                    if h not in origins or t < origins[h]:
                        origins[h] = t
        for msg in self.in_msgs:
            item = msg.mailbox.take()
            if item is None:
                continue
            if inputs is not None:
                inputs[msg.name] = item[0]
            if origins is not None and item[1]:
                for h, t in item[1].items():
                    if h not in origins or t < origins[h]:
                        origins[h] = t
        job.origins = origins
        if code is None:
            return
        for dev in self.in_devs:
            inputs[dev.name] = dev.read()
        if job.trigger_data is not None:
            inputs[job.trigger_data[0]] = job.trigger_data[1]
        try:
            result = call_code(code, now / 1e9, inputs)
            if self.sampler.from_code:
                result, seconds = split_timed(result)
                job.remaining = self.sampler.from_seconds(seconds)
            job.sends = self._route(result)
        except ContractError as exc:
            raise TaskCodeError(self.name, job.index, now, str(exc)) from None
        job.outputs = result

    def _route(self, outputs: Any) -> list[Any] | None:
        """The value for each output of the task (see ``simparc.contracts``), commands checked."""
        sends = route(outputs, self.out_names)
        if sends is not None:
            for i, inputs in enumerate(self.out_inputs):
                if inputs and sends[i] is not None:
                    sends[i] = actuator_value(sends[i], self.out_names[i], inputs, self.allow_nonfinite)
        return sends

    def write(self, job: Job, now: int) -> None:
        """The job's outputs appear: messages sent, actuators commanded, followers released."""
        outputs = job.outputs
        self.last_outputs = outputs
        if self.code is None:  # timing only: messages and commands without data
            for msg in self.out_msgs:
                self.sim.send(msg, None, job.origins, now)
            for dev in self.out_devs:
                if isinstance(dev, ActuatorRT):
                    dev.command(now, None)
                else:
                    dev.request(now)
        else:
            sends = job.sends  # None: the code returned None, nothing is sent
            if sends is not None:
                for msg, value in zip(self.out_msgs, sends):
                    if value is not None:
                        self.sim.send(msg, value, job.origins, now)
            k = len(self.out_msgs)
            for dev in self.out_devs:
                if isinstance(dev, ActuatorRT):
                    if sends is not None and sends[k] is not None:
                        dev.command(now, sends[k])
                    k += 1
                else:
                    dev.request(now)
        for f in self.followers:
            f.release(now, job.origins, (self.name, outputs))
        if self.chain_ends and job.origins:
            for chain, head in self.chain_ends:
                t0 = job.origins.get(head)
                if t0 is not None:
                    self.sim.rec_chains(chain, job.index, t0, now)

    def done(self, job: Job, now: int) -> None:
        job.done = True
        if self.special:
            if self.policy == "skip_next":
                self.live.remove(job)
            if self.let and now <= job.deadline:
                return  # written at the deadline
        if self.has_outputs:
            self.write(job, now)

    def _let_write(self, ev: Timeout) -> None:
        job = ev._value
        if job.done and not job.aborted:
            self.write(job, self.env.now)
            self.sim.flush()

    def _deadline(self, ev: Timeout) -> None:
        job = ev._value
        if job.done:
            return
        now = self.env.now
        job.aborted = True
        if self.policy == "skip_next":
            self.live.remove(job)
        self.cpu.abort(job, now)
        self.sim.record_job(job, now, JOB_ABORTED)
        self.sim.flush()


class Simulator:
    """One run of an architecture: ``Simulator(model).run() -> Result``."""

    def __init__(
        self,
        model: Architecture,
        seed: int | None = None,
        sensors: Mapping[str, SensorModel] | None = None,
        actuators: Mapping[str, ActuatorModel] | None = None,
        end: int | None = None,
        plant: Callable[[Any, Architecture, int, int], PlantHost] | None = None,
        codes: Mapping[str, Callable[..., Any]] | None = None,
    ):
        """``plant`` builds the plant host (default: in-process, ``build_plant_rt``) from
        (env, model, seed, end); ``codes`` replaces tasks' code by name (remote code)."""
        self.model = model
        self._plant_factory = plant
        self._codes = dict(codes or {})
        #: (reason, virtual time, kind) when the run stopped early: a co-simulation peer failed
        #: (kind "peer"), the task code broke its contract ("task") or the plant failed ("plant")
        self.incomplete: tuple[str, int, str] | None = None
        self.seed = model.seed if seed is None else seed
        self.env = simpy.Environment()
        self.end = model.duration if end is None else end
        self.dirty: list = []
        self._late_pending = False
        self.jobs = Table("task", "job", "release", "start", "finish", "flags")
        self.segments = Table("cpu", "kind", "owner", "index", "start", "end")
        self.isrs = Table("irq", "seq", "raised", "start", "finish", "split")
        self.messages = Table("message", "seq", "sent", "tx_start", "delivered", "flags")
        self.bus_frames = Table("bus", "port", "message", "seq", "frame", "start", "end")
        self.samples = Table("device", "sampled", "ready")
        self.actuations = Table("device", "commanded", "applied")
        self.chain_log = Table("chain", "job", "origin", "end")
        self.rec_bus = self.bus_frames.add
        self.rec_samples = self.samples.add
        self.rec_actuations = self.actuations.add
        self.rec_chains = self.chain_log.add
        self._isr_rec = self.isrs.add
        self._msg_rec = self.messages.add
        self.rec_jobs = self.jobs.add
        self.chains = bool(model.chains)
        self._build(sensors or {}, actuators or {})

    # -------------------------------------------------------------- building

    def _build(self, sensors: Mapping[str, SensorModel], actuators: Mapping[str, ActuatorModel]) -> None:
        m = self.model
        w = self.wiring = wiring(m)
        self.cpus = [
            MultiCoreRT(self, i, c.name, c.scheduler, c.context_switch, c.cores, c.migration)
            if SCHEDULERS[c.scheduler].runtime == "global"
            else CpuRT(self, i, c.name, c.scheduler, c.context_switch, c.quantum, c.interrupt_nesting)
            for i, c in enumerate(m.cpus)
        ]
        cpu_by = {c.name: c for c in self.cpus}
        speed = {c.name: c.speed for c in m.cpus}
        ranks = w.ranks
        self.tasks = [TaskRT(self, i, t, cpu_by[t.cpu], ranks[t.name], speed[t.cpu]) for i, t in enumerate(m.tasks)]
        task_by = {t.name: t for t in self.tasks}
        self.irqs = [
            IrqRT(self, i, q.name, cpu_by[q.cpu], scale(q.handler, speed[q.cpu]), q.priority, q.period, q.offset)
            for i, q in enumerate(m.interrupts)
        ]
        irq_by = {q.name: q for q in self.irqs}
        cpu_names = [c.name for c in m.cpus]
        self.buses = [BusRT(self, i, b, cpu_names) for i, b in enumerate(m.buses)]
        bus_by = {b.name: b for b in self.buses}
        self.plant: PlantHost | None = None
        if m.plant is not None:
            from .plantrt import DeviceActuator, DeviceSensor, build_plant_rt

            factory = self._plant_factory or build_plant_rt
            self.plant = factory(self.env, m, self.seed, self.end)
            sensors = dict(sensors)
            actuators = dict(actuators)
            for d in m.devices:
                if d.sensor is not None and d.name not in sensors:
                    sensors[d.name] = DeviceSensor(self.plant, d.name)
                if d.inputs and d.name not in actuators:
                    actuators[d.name] = DeviceActuator(self.plant, d.name)
        self.devices: list[SensorRT | ActuatorRT] = []
        for i, d in enumerate(m.devices):
            if d.kind == "sensor":
                model = sensors.get(d.name) or FixedLatencySensor(d.latency)
                self.devices.append(SensorRT(self, i, d.name, model, d.period, d.offset, irq_by.get(d.irq) if d.irq else None))
            else:
                self.devices.append(ActuatorRT(self, i, d.name, actuators.get(d.name) or NullActuator(), d.delay, d.inputs))
        dev_by = {d.name: d for d in self.devices}
        self.msgs: list[MessageRT] = []
        for x, xw in zip(m.messages, w.messages):
            rt = MessageRT(
                xw.index,
                x.name,
                task_by[xw.sender],
                task_by[xw.receiver],
                bus_by[xw.bus] if xw.bus else None,
                x.size,
                xw.priority,
                Mailbox(x.mailbox.kind, x.mailbox.capacity),
            )
            if xw.irq:
                rt.irq = irq_by[xw.irq]
            rt.triggers = [task_by[n] for n in xw.triggers]
            if rt.bus is not None and rt.bus.model.loss:
                rt.loss = rt.bus.model.loss
                rt.rng = stream(self.seed, "loss", x.name)
            self.msgs.append(rt)
        msg_by = {x.name: x for x in self.msgs}
        for q, qw in zip(self.irqs, w.interrupts):
            q.activates.extend(task_by[n] for n in qw.activates)
        for t, tm, tw in zip(self.tasks, m.tasks, w.tasks):
            if tm.name in self._codes:
                t.code = self._codes[tm.name]
            elif tm.code is not None:
                if tm.code.startswith("zenoh://"):
                    raise SimulationError(f"task {tm.name!r}: its code is remote ({tm.code}): run with --cosim zenoh")
                try:
                    t.code = instantiate(tm.code, tm.params)
                except Exception as exc:  # the user's constructor: anything
                    raise SimulationError(f"task {tm.name!r}: {tm.code} could not be created: {type(exc).__name__}: {exc}") from None
            t.followers = [task_by[n] for n in tw.followers]
            t.in_msgs = [msg_by[n] for n in tw.in_messages]
            t.out_msgs = [msg_by[n] for n in tw.out_messages]
            t.in_devs = [dev_by[n] for n in tw.in_devices]  # type: ignore[misc]
            t.out_devs = [dev_by[n] for n in tw.out_devices]
            t.out_names = list(tw.outputs)
            t.out_inputs = list(tw.output_inputs)
        for ci, ch in enumerate(m.chains):
            head = task_by[ch.tasks[0]]
            head.chain_head = True
            task_by[ch.tasks[-1]].chain_ends.append((ci, head.index))
        if self.plant is not None:
            self._probe_sensors: list[SensorRT] = [dev_by[n] for n in w.probe_sensors]  # type: ignore[misc]
            self._probe_tasks = [task_by[n] for n in w.probe_tasks]
            self.plant.probes.append(self._probe)
        for t in self.tasks:
            t.needs_read = t.code is not None or bool(t.in_msgs) or self.chains
            t.has_outputs = bool(t.out_msgs or t.out_devs or t.followers or t.chain_ends)
            t.after_done = t.special or t.has_outputs
            t.read_at_start = t.needs_read and not t.let
            if t.policy == "abort":
                t.cpu.aborts = True

    def _probe(self) -> dict[str, Any]:
        """Signals recorded beside the plant state: sensor readings and task outputs."""
        out: dict[str, Any] = {}
        for d in self._probe_sensors:
            v = d.latest
            if v is None or isinstance(v, (int, float)):
                out[d.name] = math.nan if v is None else float(v)
        for t in self._probe_tasks:
            if t.code is not None and isinstance(t.last_outputs, dict):
                flatten(t.name, t.last_outputs, out)
        return out

    # -------------------------------------------------------------- kernel services

    def flush(self) -> None:
        """Let changed CPUs and ports decide, now if nothing else happens at this instant."""
        if not self.dirty:
            return
        env = self.env
        queue = env._queue
        if not queue or queue[0][0] > env._now:
            self._dispatch_all()
        elif not self._late_pending:
            self._late_pending = True
            ev = Event(env)
            ev._ok = True
            ev._value = None
            ev.callbacks.append(self._late)
            env.schedule(ev, LATE, 0)  # type: ignore[arg-type]

    def _late(self, _ev: object) -> None:
        self._late_pending = False
        self._dispatch_all()

    def _dispatch_all(self) -> None:
        dirty = self.dirty
        while dirty:
            c = dirty.pop(0)
            if c.dirty:
                c.dispatch()

    def record_job(self, job: Job, finish: int, flags: int) -> None:
        t = job.task
        self.rec_jobs(t.index, job.index, job.release, job.start, finish, flags | (JOB_SPLIT if job.split else 0))

    def isr_done(self, isr: Isr, now: int) -> None:
        self._isr_rec(isr.irq, isr.seq, isr.raised, isr.start, now, 1 if isr.split else 0)
        for t in self.irqs[isr.irq].activates:
            t.release(now)

    def send(self, msg: MessageRT, value: Any, origins: dict | None, now: int) -> None:
        seq = msg.sent
        msg.sent += 1
        tx = Transmission(msg, seq, value, origins, now)
        if msg.bus is None:
            tx.first_start = now
            self.deliver(tx, now)
            return
        if msg.loss and msg.rng.random() < msg.loss:
            msg.lost += 1
            self._msg_rec(msg.index, seq, now, -1, -1, MSG_LOST)
            return
        msg.bus.submit(tx)

    def arrive(self, tx: Transmission, propagation: int) -> None:
        if propagation:
            ev = Timeout(self.env, propagation, tx)
            ev.callbacks.append(self._arrived)
        else:
            self.deliver(tx, self.env.now)

    def _arrived(self, ev: Timeout) -> None:
        self.deliver(ev._value, self.env.now)
        self.flush()

    def deliver(self, tx: Transmission, now: int) -> None:
        msg = tx.msg
        ok = msg.mailbox.put((tx.value, tx.origins))
        flags = 0
        if not ok:
            msg.overflows += 1
            flags = MSG_OVERFLOW
        self._msg_rec(msg.index, tx.seq, tx.sent, tx.first_start, now, flags)
        if msg.irq is not None:
            msg.irq.fire(now)
        for t in msg.triggers:
            t.release(now, tx.origins)

    # -------------------------------------------------------------- running

    def run(self, progress: Callable[[float], None] | None = None, chunks: int = 100) -> Any:
        """Simulate ``[0, duration)``; ``progress(fraction)`` is called between chunks."""
        from ..result import Result

        for t in self.tasks:
            t.start()
        for q in self.irqs:
            q.start()
        for d in self.devices:
            if isinstance(d, SensorRT):
                d.start()
        for c in self.cpus:
            c.arm()
        if self.plant is not None:
            self.plant.start_recording()
        env = self.env
        stop = self.end + 1  # completions at exactly `end` are processed
        try:
            if progress is None:
                env.run(until=stop)
            else:
                step = max(1, stop // chunks)
                at = 0
                while at < stop:
                    at = min(stop, at + step)
                    env.run(until=at)
                    progress(at / stop)
        except (PeerError, RunError) as exc:
            # what was simulated up to the failure is kept, and marked incomplete
            self.incomplete = (str(exc), env.now, exc.kind if isinstance(exc, RunError) else "peer")
            self.end = env.now
        unfinished: list[Job] = []
        for c in self.cpus:
            unfinished.extend(c.close(self.end))
        return Result.from_simulator(self, unfinished)


def flatten(prefix: str, outputs: dict[str, Any], out: dict[str, Any]) -> None:
    """Numeric entries of a task's outputs as ``task.key`` / ``task.key[i]`` columns."""
    for k, v in outputs.items():
        if isinstance(v, bool):
            out[f"{prefix}.{k}"] = float(v)
        elif isinstance(v, (int, float)):
            out[f"{prefix}.{k}"] = float(v)
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            for i, x in enumerate(v):
                out[f"{prefix}.{k}[{i}]"] = float(x)


def instantiate(ref: str, params: Mapping[str, Any]) -> Callable[..., Any]:
    """Task code: a class (instantiated with ``params``; its ``step`` or the instance is called)
    or a function ``f(t, inputs)``."""
    obj = resolve_code(ref)
    if isinstance(obj, type):
        inst = obj(**params)
        return inst.step if hasattr(inst, "step") else inst
    if params:
        return lambda t, inputs: obj(t, inputs, **params)
    return obj
