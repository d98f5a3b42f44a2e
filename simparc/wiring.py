"""The wiring of an architecture: who activates whom, where each output goes, what each device
feeds, the priority of every task and message; derived once from an ``Architecture``.

The kernel (``kernel.sim.Simulator._build``), the ideal loop (``ideal.simulate_ideal``) and the
analysis (``analysis.holistic``) read the structure of a model from here instead of deriving it
each on its own, so they cannot disagree on it. ``wiring(model)`` builds the model's wiring; it
keeps no cache (build it once per run where it is needed). Everything is named by the names of
the file (tasks, interrupts, messages, devices) and listed in the order the kernel uses it:

- a task is released by its own period, by its ``trigger`` (an interrupt, a message delivery, a
  task's completion) and by every interrupt that lists it in ``activates`` (``sources``);
- a task's inputs are the messages addressed to it (declaration order) and the devices it reads
  (``reads`` order); its outputs are the messages it sends (declaration order) and the devices
  in its ``writes`` (actuators it commands, sensors it requests a sample from); its code returns
  a value for each message, then each actuator (``outputs``);
- an interrupt's ISR releases the tasks it ``activates``, then the tasks it triggers (task
  order); it is raised by its timer, by deliveries of messages naming it, by devices naming it;
- a message's arbitration priority is explicit, else its declaration index.

Imports only ``simparc.config``: every layer may use it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from .config import Architecture, Memory, Message

__all__ = ["DeviceWiring", "InterruptWiring", "MessageWiring", "TaskWiring", "Wiring", "message_priority", "shared_memory", "wiring"]

#: what releases a task besides its period: (kind, name), kind "interrupt", "message" or "task"
Source = tuple[str, str]


@dataclass(frozen=True)
class TaskWiring:
    """How one task is activated and where its inputs come from and its outputs go."""

    name: str
    index: int
    #: its own period (None: released only by its sources)
    period: int | None
    #: what else releases it: its ``trigger`` first, then the interrupts whose ``activates`` lists it
    sources: tuple[Source, ...]
    #: the tasks its completion releases (their ``trigger`` names it), in task order
    followers: tuple[str, ...]
    #: messages addressed to it, in declaration order
    in_messages: tuple[str, ...]
    #: devices it reads, in ``reads`` order
    in_devices: tuple[str, ...]
    #: messages it sends, in declaration order
    out_messages: tuple[str, ...]
    #: devices it writes, in ``writes`` order: actuators commanded, sensors asked for a sample
    out_devices: tuple[str, ...]
    #: the keys its code returns a value for: ``out_messages``, then its actuators
    outputs: tuple[str, ...]
    #: the plant inputs each of ``outputs`` drives (``()`` for a message or a device without any)
    output_inputs: tuple[tuple[str, ...], ...]
    #: the sensors among ``out_devices``: writing to them requests a sample
    requests: tuple[str, ...]
    #: its fixed priority: explicit, else deadline monotonic on its CPU (deadline, period, order)
    rank: int


@dataclass(frozen=True)
class InterruptWiring:
    """What raises an interrupt line and what its ISR releases."""

    name: str
    index: int
    #: its timer's period (None: raised only by messages and devices)
    period: int | None
    #: the tasks its ISR releases: its ``activates``, then the tasks whose ``trigger`` names it
    activates: tuple[str, ...]
    #: the messages whose delivery raises it, in declaration order
    messages: tuple[str, ...]
    #: the devices that raise it, in declaration order
    devices: tuple[str, ...]


@dataclass(frozen=True)
class MessageWiring:
    """The two ends of a message, its medium and its arbitration priority."""

    name: str
    index: int
    sender: str
    receiver: str
    #: the bus carrying it (None: on one CPU, or through a memory the two CPUs share)
    bus: str | None
    #: the interrupt its delivery raises at the receiver
    irq: str | None
    #: its effective priority (``message_priority``)
    priority: int
    #: the tasks its delivery releases (their ``trigger`` names it), in task order
    triggers: tuple[str, ...]
    #: the shared memory carrying a bus-less message between two CPUs (None: on one CPU or a bus)
    memory: str | None = None
    #: a bus-less message's delivery delay (ns): its memory's latency, 0 on one CPU
    latency: int = 0


@dataclass(frozen=True)
class DeviceWiring:
    """What a device feeds and who drives it."""

    name: str
    index: int
    kind: str
    #: a sensor's sampling period (None: sampled when a task writes it)
    period: int | None
    #: a sensor: the tasks reading it; an actuator: the plant inputs it drives
    feeds: tuple[str, ...]
    #: the tasks that write it (command an actuator, request a sensor's sample), in task order
    writers: tuple[str, ...]
    #: the interrupt a sensor raises when its data is ready
    irq: str | None
    #: the plant sensor it measures through (None: no plant measurement)
    plant_sensor: str | None


@dataclass(frozen=True)
class Wiring:
    """The wiring of one architecture, each part in declaration order (see the module)."""

    tasks: tuple[TaskWiring, ...]
    interrupts: tuple[InterruptWiring, ...]
    messages: tuple[MessageWiring, ...]
    devices: tuple[DeviceWiring, ...]
    #: name -> index, per kind ("task", "interrupt", "message", "device")
    index: Mapping[str, Mapping[str, int]]
    #: the sensors whose latest reading is recorded beside the plant state (device order)
    probe_sensors: tuple[str, ...]
    #: the tasks whose numeric outputs are recorded beside the plant state (task order)
    probe_tasks: tuple[str, ...]

    def task(self, name: str) -> TaskWiring:
        """The wiring of task ``name``."""
        return self.tasks[self.index["task"][name]]

    def interrupt(self, name: str) -> InterruptWiring:
        """The wiring of interrupt ``name``."""
        return self.interrupts[self.index["interrupt"][name]]

    def message(self, name: str) -> MessageWiring:
        """The wiring of message ``name``."""
        return self.messages[self.index["message"][name]]

    def device(self, name: str) -> DeviceWiring:
        """The wiring of device ``name``."""
        return self.devices[self.index["device"][name]]

    def kind_of(self, name: str) -> str:
        """What a ``trigger`` name refers to: "interrupt", "message" or "task" (names are unique
        across the three)."""
        for kind in ("interrupt", "message", "task"):
            if name in self.index[kind]:
                return kind
        raise KeyError(name)

    @property
    def ranks(self) -> dict[str, int]:
        """Each task's fixed priority by name."""
        return {t.name: t.rank for t in self.tasks}


def shared_memory(model: Architecture, message: Message, cpu_of: Mapping[str, str] | None = None) -> Memory | None:
    """The memory a bus-less message between tasks on two CPUs goes through: the first declared
    that both CPUs share (``None``: it has a bus, its tasks share a CPU, or no memory links them;
    validation refuses the last). ``cpu_of``: each task's CPU, when the caller has it."""
    if message.bus is not None or not model.memory:
        return None
    if cpu_of is None:
        cpu_of = {t.name: t.cpu for t in model.tasks}
    a, b = cpu_of.get(message.from_), cpu_of.get(message.to)
    if a is None or b is None or a == b:
        return None
    return next((m for m in model.memory if a in m.cpus and b in m.cpus), None)


def message_priority(priority: int | None, index: int) -> int:
    """A message's effective arbitration priority: explicit, else its declaration index."""
    return priority if priority is not None else index


def _ranks(model: Architecture) -> dict[str, int]:
    """Each task's fixed priority: explicit, or deadline monotonic (deadline, period, order)."""
    ranks: dict[str, int] = {}
    by_cpu: dict[str, list[Any]] = {c.name: [] for c in model.cpus}
    for t in model.tasks:
        by_cpu.setdefault(t.cpu, []).append(t)
    for on in by_cpu.values():
        if all(t.priority is not None for t in on):
            for t in on:
                ranks[t.name] = t.priority  # type: ignore[assignment]
        else:  # durations are positive: "none" sorts after every value
            keys = [(t.relative_deadline is None, t.relative_deadline or 0, t.period is None, t.period or 0, i) for i, t in enumerate(on)]
            for rank, (*_, i) in enumerate(sorted(keys)):
                ranks[on[i].name] = rank
    return ranks


def _grouped(pairs: Iterable[tuple[str | None, str]]) -> dict[str, list[str]]:
    """``key -> [values]`` in the order of ``pairs`` (``None`` keys skipped)."""
    out: dict[str, list[str]] = {}
    for key, value in pairs:
        if key is not None:
            out.setdefault(key, []).append(value)
    return out


def wiring(model: Architecture) -> Wiring:
    """The wiring of ``model`` (a validated architecture: every reference resolves). Linear in
    the model's size: every relation is grouped once by name."""
    tasks, irqs, msgs, devs = model.tasks, model.interrupts, model.messages, model.devices
    dev_by = {d.name: d for d in devs}
    irq_names = {q.name for q in irqs}
    msg_names = {x.name for x in msgs}
    ranks = _ranks(model)
    cpu_of = {t.name: t.cpu for t in tasks}
    followers = _grouped((t.trigger, t.name) for t in tasks)
    activated_by = _grouped((n, q.name) for q in irqs for n in dict.fromkeys(q.activates))
    sent_by = _grouped((x.from_, x.name) for x in msgs)
    sent_to = _grouped((x.to, x.name) for x in msgs)
    raised_by_msg = _grouped((x.irq, x.name) for x in msgs)
    raised_by_dev = _grouped((d.irq, d.name) for d in devs)
    readers = _grouped((r, t.name) for t in tasks for r in dict.fromkeys(t.reads))
    writers = _grouped((w, t.name) for t in tasks for w in dict.fromkeys(t.writes))

    def triggered_by(name: str) -> tuple[str, ...]:
        return tuple(followers.get(name, ()))

    task_w = []
    for i, t in enumerate(tasks):
        sources: list[Source] = []
        if t.trigger is not None:
            kind = "interrupt" if t.trigger in irq_names else "message" if t.trigger in msg_names else "task"
            sources.append((kind, t.trigger))
        sources += [("interrupt", q) for q in activated_by.get(t.name, ()) if q != t.trigger]
        out_msgs = tuple(sent_by.get(t.name, ()))
        out_devs = tuple(w for w in t.writes if w in dev_by)
        acts = [w for w in out_devs if dev_by[w].kind == "actuator"]
        task_w.append(
            TaskWiring(
                name=t.name,
                index=i,
                period=t.period,
                sources=tuple(sources),
                followers=triggered_by(t.name),
                in_messages=tuple(sent_to.get(t.name, ())),
                in_devices=tuple(r for r in t.reads if r in dev_by),
                out_messages=out_msgs,
                out_devices=out_devs,
                outputs=out_msgs + tuple(acts),
                output_inputs=((),) * len(out_msgs) + tuple(dev_by[w].inputs for w in acts),
                requests=tuple(w for w in out_devs if dev_by[w].kind != "actuator"),
                rank=ranks[t.name],
            )
        )
    irq_w = []
    for i, q in enumerate(irqs):
        activates = list(q.activates)
        listed = set(activates)
        activates += [n for n in triggered_by(q.name) if n not in listed]
        irq_w.append(
            InterruptWiring(
                name=q.name,
                index=i,
                period=q.period,
                activates=tuple(activates),
                messages=tuple(raised_by_msg.get(q.name, ())),
                devices=tuple(raised_by_dev.get(q.name, ())),
            )
        )
    msg_w = tuple(
        MessageWiring(
            name=x.name,
            index=i,
            sender=x.from_,
            receiver=x.to,
            bus=x.bus,
            irq=x.irq,
            priority=message_priority(x.priority, i),
            triggers=triggered_by(x.name),
            memory=mem.name if (mem := shared_memory(model, x, cpu_of)) is not None else None,
            latency=mem.latency if mem is not None else 0,
        )
        for i, x in enumerate(msgs)
    )
    dev_w = tuple(
        DeviceWiring(
            name=d.name,
            index=i,
            kind=d.kind,
            period=d.period,
            feeds=tuple(d.inputs) if d.kind == "actuator" else tuple(readers.get(d.name, ())),
            writers=tuple(writers.get(d.name, ())),
            irq=d.irq,
            plant_sensor=d.sensor,
        )
        for i, d in enumerate(devs)
    )
    index = {
        "task": MappingProxyType({t.name: i for i, t in enumerate(tasks)}),
        "interrupt": MappingProxyType({q.name: i for i, q in enumerate(irqs)}),
        "message": MappingProxyType({x.name: i for i, x in enumerate(msgs)}),
        "device": MappingProxyType({d.name: i for i, d in enumerate(devs)}),
    }
    return Wiring(
        tasks=tuple(task_w),
        interrupts=tuple(irq_w),
        messages=msg_w,
        devices=dev_w,
        index=MappingProxyType(index),
        probe_sensors=tuple(d.name for d in devs if d.kind == "sensor"),
        probe_tasks=tuple(t.name for t in tasks if t.code is not None),
    )
