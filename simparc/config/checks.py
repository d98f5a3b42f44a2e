"""Every rule that needs more than one field: unique names, references between sections, and the
consistency of each section with the others. All problems are reported at once, in file order
section by section.

Each section has its own function; they share a ``Context`` holding the model, the issues found
so far and name indexes built once, so validation stays linear in the size of the model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import Issue
from ..policy import BUS_KINDS, SCHEDULERS
from ..units import MAX_DURATION_NS
from ..yamlio import Lines, locate
from .code import model_loader, task_code_problem
from .framing import frames_problem
from .issues import suggest
from .plant import check_plant
from .schema import (
    BUS_OPTIONS,
    CPU_OPTIONS,
    TASK_OPTIONS,
    Architecture,
    Bus,
    Cpu,
    ExecCode,
    ExecEmpirical,
    ExecNormal,
    ExecUniform,
    Interrupt,
    Memory,
    Message,
    Task,
)

__all__ = [
    "SECTIONS",
    "Context",
    "check_buses",
    "check_chains",
    "check_cpus",
    "check_devices",
    "check_interrupts",
    "check_messages",
    "check_names",
    "check_references",
    "check_tasks",
    "check_trigger_cycles",
]

#: the sections whose items have a name, in the order they are checked
SECTIONS = ("cpus", "buses", "memory", "devices", "interrupts", "tasks", "messages", "chains")

Path_ = tuple[str | int, ...]


class Context:
    """The model being checked, the issues found so far, and indexes by name (built once)."""

    def __init__(self, m: Architecture, data: Any, lines: Lines):
        self.m = m
        self.data = data
        self.lines = lines
        self.issues: list[Issue] = []
        #: imports the model's code (its folders first)
        self.loader = model_loader(m)
        #: per section, each name's first index
        self.names: dict[str, dict[str, int]] = {}
        for section in SECTIONS:
            first: dict[str, int] = {}
            for i, item in enumerate(getattr(m, section)):
                first.setdefault(item.name, i)
            self.names[section] = first
        #: the section first declaring each interrupt, message and task name (what a trigger names)
        self.owner: dict[str, str] = {}
        for section in ("interrupts", "messages", "tasks"):
            for n in self.names[section]:
                self.owner.setdefault(n, section)
        self.cpu_by: dict[str, Cpu] = {n: m.cpus[i] for n, i in self.names["cpus"].items()}
        self.task_by: dict[str, Task] = {n: m.tasks[i] for n, i in self.names["tasks"].items()}
        self.message_by: dict[str, Message] = {n: m.messages[i] for n, i in self.names["messages"].items()}
        self.interrupt_by: dict[str, Interrupt] = {n: m.interrupts[i] for n, i in self.names["interrupts"].items()}
        # a repeated name is an error of its own (``check_names``): references resolve to the
        # first declared, the one that error points to, so they raise no errors of their own
        #: buses by name
        self.bus_by: dict[str, Bus] = {n: m.buses[i] for n, i in self.names["buses"].items()}
        #: the first memory shared by each pair of CPUs
        self.memory_of: dict[frozenset[str], Memory] = {}
        for mem in m.memory:
            for a in mem.cpus:
                for b in mem.cpus:
                    if a != b:
                        self.memory_of.setdefault(frozenset((a, b)), mem)
        self.actuators: set[str] = {d.name for d in m.devices if d.kind == "actuator"}
        #: tasks an interrupt activates
        self.activated: set[str] = {t for irq in m.interrupts for t in irq.activates if t in self.names["tasks"]}
        #: the cpu of each task name
        self.cpu_of: dict[str, str] = {n: t.cpu for n, t in self.task_by.items()}
        #: the tasks on each cpu name, with their index, in declaration order
        self.tasks_on: dict[str, list[tuple[int, Task]]] = {}
        for i, t in enumerate(m.tasks):
            self.tasks_on.setdefault(t.cpu, []).append((i, t))
        #: (sender, receiver) of every message
        self.links: set[tuple[str, str]] = {(x.from_, x.to) for x in m.messages}
        self._slots: dict[str, dict[str, int]] = {}

    def bad(self, path: Path_, msg: str) -> None:
        """Record a problem at data path ``path``."""
        self.issues.append(locate(self.lines, self.data, path, msg))

    def ref(self, path: Path_, value: str | None, section: str) -> bool:
        """Whether ``value`` (when given) names an item of ``section``; records the problem if not."""
        if value is None:
            return True
        if value not in self.names[section]:
            what = section[:-1] if section != "buses" else "bus"
            self.bad(path, f"no {what} named {value!r}" + suggest(value, self.names[section]))
            return False
        return True

    def memory_between(self, a: str, b: str) -> Memory | None:
        """The first memory declared that CPUs ``a`` and ``b`` share (``None``: none)."""
        return self.memory_of.get(frozenset((a, b)))

    def longest_slots(self, bus: Bus) -> dict[str, int]:
        """The longest slot of each cpu in ``bus``'s TDMA table."""
        out = self._slots.get(bus.name)
        if out is None:
            out = self._slots[bus.name] = {}
            for s in bus.slots:
                out[s.owner] = max(out.get(s.owner, 0), s.length)
        return out


def check_names(ctx: Context) -> None:
    """Names are unique in their section, and no interrupt, message and task share one."""
    for section in SECTIONS:
        first = ctx.names[section]
        for i, item in enumerate(getattr(ctx.m, section)):
            j = first[item.name]
            if j != i:
                line = locate(ctx.lines, ctx.data, (section, j, "name"), "").line
                where = f"{section}[{j}]" + (f", line {line}" if line is not None else "")
                ctx.bad((section, i, "name"), f"duplicate name {item.name!r} (also {where})")
    # triggers name an interrupt, a message or a task: those names must not collide
    owner: dict[str, str] = {}
    for section in ("interrupts", "messages", "tasks"):
        for n, i in ctx.names[section].items():
            if n in owner:
                ctx.bad((section, i, "name"), f"name {n!r} is used by both {owner[n]} and {section}; triggers could not tell them apart")
            owner.setdefault(n, section)


def check_memory(ctx: Context) -> None:
    """A memory's cpus exist and are distinct."""
    for i, mem in enumerate(ctx.m.memory):
        seen: set[str] = set()
        for j, c in enumerate(mem.cpus):
            ctx.ref(("memory", i, "cpus", j), c, "cpus")
            if c in seen:
                ctx.bad(("memory", i, "cpus", j), f"cpu {c!r} is listed twice")
            seen.add(c)


def check_interrupts(ctx: Context) -> None:
    """An interrupt's cpu and the tasks it activates exist."""
    for i, irq in enumerate(ctx.m.interrupts):
        ctx.ref(("interrupts", i, "cpu"), irq.cpu, "cpus")
        for j, t in enumerate(irq.activates):
            ctx.ref(("interrupts", i, "activates", j), t, "tasks")


def check_devices(ctx: Context) -> None:
    """A device's interrupt exists, and it has only the keys of its kind."""
    for i, dev in enumerate(ctx.m.devices):
        ctx.ref(("devices", i, "irq"), dev.irq, "interrupts")
        if dev.kind == "actuator" and (dev.period is not None or dev.irq is not None or dev.latency):
            key = "period" if dev.period is not None else ("irq" if dev.irq is not None else "latency")
            ctx.bad(("devices", i, key), "applies to sensors only")
        if dev.kind == "sensor" and dev.delay:
            ctx.bad(("devices", i, "delay"), "applies to actuators only (a sensor's answer time is 'latency')")
        if dev.kind == "sensor" and (dev.inputs or dev.lag or dev.saturation is not None):
            key = "inputs" if dev.inputs else "lag" if dev.lag else "saturation"
            ctx.bad(("devices", i, key), "applies to actuators only")
        if dev.kind == "actuator" and dev.sensor is not None:
            ctx.bad(("devices", i, "sensor"), "applies to sensors only")


def check_tasks(ctx: Context) -> None:
    """Each task: its cpu, activation, jitter, execution time, deadline-dependent keys, code and
    the devices and messages it reads and writes."""
    for i, t in enumerate(ctx.m.tasks):
        _check_task(ctx, ("tasks", i), t)


def _check_task(ctx: Context, p: Path_, t: Task) -> None:
    bad = ctx.bad
    ctx.ref(p + ("cpu",), t.cpu, "cpus")
    if t.period is not None and t.trigger is not None:
        bad(p + ("trigger",), "a task has either a period or a trigger, not both")
    if t.trigger is not None and t.trigger not in ctx.owner:
        bad(p + ("trigger",), f"no interrupt, message or task named {t.trigger!r}" + suggest(t.trigger, ctx.owner))
    if t.trigger == t.name:
        bad(p + ("trigger",), "a task cannot be triggered by its own completion")
    trigger_msg = ctx.message_by.get(t.trigger) if t.trigger is not None else None
    if trigger_msg is not None and trigger_msg.to != t.name:
        bad(p + ("trigger",), f"message {t.trigger!r} is addressed to {trigger_msg.to!r}: a message triggers the task it is addressed to")
    if t.period is None and t.trigger is None and t.name not in ctx.activated:
        bad(p, "task has no activation: give it a period or a trigger")
    if t.period is None and (t.offset or t.jitter or t.jitter_trace):
        bad(p + ("offset" if t.offset else "jitter" if t.jitter else "jitter_trace",), "applies to periodic tasks only")
    for j, v in enumerate(t.jitter_trace):
        if v > t.jitter:
            bad(p + ("jitter_trace", j), f"exceeds the task's jitter ({t.jitter} ns)")
            break
    _check_execution_time(ctx, p, t)
    cpu = ctx.cpu_by.get(t.cpu)
    cpu_speed = cpu.speed if cpu is not None else 1.0
    if t.wcet / cpu_speed > MAX_DURATION_NS:
        bad(p + ("wcet",), f"wcet / cpu speed ({cpu_speed:g}) is beyond the clock's range (about 146 years)")
    if t.relative_deadline is None and (t.io == "let" or t.miss_policy != "continue"):
        key = "io" if t.io == "let" else "miss_policy"
        bad(p + (key,), f"{key}={getattr(t, key)!r} needs a deadline")
    problem = task_code_problem(t, ctx.loader)
    if problem is not None:
        bad(p + (problem[0],), problem[1])
    for key, end, verb in (("reads", "to", "addressed to"), ("writes", "from_", "sent by")):
        for j, ref_name in enumerate(getattr(t, key)):
            msg = ctx.message_by.get(ref_name)
            if msg is not None:
                if getattr(msg, end) != t.name:
                    bad(p + (key, j), f"message {ref_name!r} is {verb} {getattr(msg, end)!r}, not this task")
            elif ref_name not in ctx.names["devices"]:
                bad(p + (key, j), f"no device or message named {ref_name!r}")
            elif key == "reads" and ref_name in ctx.actuators:
                bad(p + (key, j), f"{ref_name!r} is an actuator: a task writes to it, it cannot read it")


def _check_execution_time(ctx: Context, p: Path_, t: Task) -> None:
    bad = ctx.bad
    et = t.execution_time
    if isinstance(et, ExecUniform):
        if et.min > et.max:
            bad(p + ("execution_time", "min"), "min exceeds max")
        if et.max > t.wcet:
            bad(p + ("execution_time", "max"), "exceeds the task's wcet")
    elif isinstance(et, ExecNormal):
        hi = et.max if et.max is not None else t.wcet
        if hi > t.wcet:
            bad(p + ("execution_time", "max"), "exceeds the task's wcet")
        if et.min > hi:
            bad(p + ("execution_time", "min"), "min exceeds max")
    elif isinstance(et, ExecEmpirical):
        over = [j for j, s in enumerate(et.samples) if s > t.wcet] if max(et.samples) > t.wcet else []
        if over:
            more = f" (and {len(over) - 1:,} more)" if len(over) > 1 else ""
            bad(p + ("execution_time", "samples"), f"item {over[0]} exceeds the task's wcet{more}")
    elif isinstance(et, ExecCode) and t.code is None:
        bad(p + ("execution_time",), "distribution 'code' needs the task to have code")


def check_trigger_cycles(ctx: Context) -> None:
    """No task is released, through a chain of completion triggers, by its own completion.

    Triggers between tasks form a graph with at most one edge out of each name (the trigger of
    the first task of that name), walked once; a task whose own trigger differs from its name's
    (a repeated name) is walked on its own.
    """
    index = ctx.names["tasks"]
    tasks = ctx.m.tasks

    def nxt(name: str) -> str | None:
        trig = tasks[index[name]].trigger
        return trig if trig is not None and trig in index else None

    # the names on a cycle of two or more names
    on_cycle: set[str] = set()
    state: dict[str, int] = {}  # 1: on the current walk, 2: done
    for start in index:
        walk: list[str] = []
        cur: str | None = start
        while cur is not None and cur not in state:
            state[cur] = 1
            walk.append(cur)
            cur = nxt(cur)
        if cur is not None and state[cur] == 1:
            cycle = walk[walk.index(cur) :]
            if len(cycle) > 1:
                on_cycle.update(cycle)
        for n in walk:
            state[n] = 2

    for i, t in enumerate(tasks):
        if t.trigger is None or t.trigger not in index or t.trigger == t.name:
            continue
        if index[t.name] == i:
            if t.name not in on_cycle:
                continue
            seen = [t.name]
            cur: str | None = t.trigger
            while cur is not None and cur != t.name:  # on a cycle: never None
                seen.append(cur)
                cur = nxt(cur)
        else:
            seen = _trigger_walk(t, nxt)
            if seen is None:
                continue
        ctx.bad(("tasks", i, "trigger"), "completion triggers form a cycle: " + " <- ".join([*seen, t.name]))


def _trigger_walk(t: Task, nxt: Any) -> list[str] | None:
    """The names from ``t`` along completion triggers until ``t``'s name comes back, if it does."""
    seen = [t.name]
    members = {t.name}
    cur = t.trigger
    while cur is not None:
        if cur in members:
            return seen if cur == t.name else None
        seen.append(cur)
        members.add(cur)
        cur = nxt(cur)
    return None


def _owners(names: tuple[str, ...]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def check_cpus(ctx: Context) -> None:
    """A cpu's keys belong to its scheduler (``simparc.policy``), and so do its tasks'; then the
    scheduler's own checks (round_robin's quantum, priorities on every task or none, ...)."""
    interrupts: dict[str, list[tuple[int, Any]]] = {}
    for i, q in enumerate(ctx.m.interrupts):
        interrupts.setdefault(q.cpu, []).append((i, q))
    for c_i, cpu in enumerate(ctx.m.cpus):
        pol = SCHEDULERS[cpu.scheduler]
        mine = {o.name for o in pol.cpu_options}
        for key, owners in CPU_OPTIONS.items():
            if key not in mine and getattr(cpu, key) != Cpu.model_fields[key].default:
                ctx.bad(("cpus", c_i, key), f"applies to {_owners(owners)} only")
        on = ctx.tasks_on.get(cpu.name, [])
        mine = {o.name for o in pol.task_options}
        for i, t in on:
            for key, owners in TASK_OPTIONS.items():
                if key not in mine and getattr(t, key) != Task.model_fields[key].default:
                    ctx.bad(("tasks", i, key), f"applies to tasks on a cpu scheduled by {_owners(owners)} only")
        for path, message in pol.check(cpu, ("cpus", c_i), on, interrupts.get(cpu.name, [])):
            ctx.bad(path, message)


def check_buses(ctx: Context) -> None:
    """A bus's keys belong to its kind (``simparc.policy``: only shared buses choose their
    arbitration, only tdma ones have slots, ...); slot owners are cpus; then the kind's own
    checks (a tdma bus has a slot table)."""
    cpus = [c.name for c in ctx.m.cpus]
    for i, b in enumerate(ctx.m.buses):
        kind = BUS_KINDS[b.kind]
        for key, owners in BUS_OPTIONS.items():
            if key not in kind.keys and getattr(b, key) != Bus.model_fields[key].default:
                ctx.bad(("buses", i, key), f"applies to {_owners(owners)} buses only")
        for j, c in enumerate(b.cpus or ()):
            ctx.ref(("buses", i, "cpus", j), c, "cpus")
        for j, s in enumerate(b.slots):
            if ctx.ref(("buses", i, "slots", j, "owner"), s.owner, "cpus") and b.cpus is not None and s.owner not in b.cpus:
                ctx.bad(("buses", i, "slots", j, "owner"), f"cpu {s.owner!r} is not on bus {b.name!r} (its cpus: {', '.join(b.cpus)})")
        for path, message in kind.check(b, ("buses", i), cpus):
            ctx.bad(path, message)


def check_messages(ctx: Context) -> None:
    """A message's tasks, bus and interrupt exist; its interrupt is on the receiver's cpu; it can
    be sent on its bus (size, frames, CAN identifiers, TDMA slots)."""
    on_bus: dict[str, list[tuple[int, Message, str | None]]] = {}  # checked by the bus kinds
    slow_buses: set[str] = set()
    for i, msg in enumerate(ctx.m.messages):
        p = ("messages", i)
        ok_from = ctx.ref(p + ("from",), msg.from_, "tasks")
        ok_to = ctx.ref(p + ("to",), msg.to, "tasks")
        ctx.ref(p + ("bus",), msg.bus, "buses")
        if msg.irq is not None and ctx.ref(p + ("irq",), msg.irq, "interrupts") and ok_to:
            irq_cpu = ctx.interrupt_by[msg.irq].cpu
            if irq_cpu != ctx.cpu_of.get(msg.to):
                ctx.bad(p + ("irq",), f"interrupt {msg.irq!r} is on cpu {irq_cpu!r}, but the receiver runs on {ctx.cpu_of.get(msg.to)!r}")
        bus = ctx.bus_by.get(msg.bus) if msg.bus else None
        ends = [(key, ctx.cpu_of[name]) for key, name, ok in (("from", msg.from_, ok_from), ("to", msg.to, ok_to)) if ok]
        if bus is not None and bus.cpus is not None:
            for key, cpu in ends:
                if cpu not in bus.cpus:
                    ctx.bad(
                        p + (key,),
                        f"task {getattr(msg, 'from_' if key == 'from' else 'to')!r} runs on cpu {cpu!r}, which is not on bus {bus.name!r} (its cpus: {', '.join(bus.cpus)})",
                    )
        if msg.bus is None and len(ends) == 2 and ends[0][1] != ends[1][1] and ctx.memory_between(ends[0][1], ends[1][1]) is None:
            a, b = ends[0][1], ends[1][1]
            ctx.bad(
                p + ("bus",),
                f"{msg.from_!r} (cpu {a!r}) and {msg.to!r} (cpu {b!r}) are on different CPUs: give the message a bus, or declare a memory shared by {a!r} and {b!r}",
            )
        if bus is None:
            continue
        if msg.size <= 0:
            ctx.bad(p + ("size",), "a message on a bus needs a positive size")
            continue
        if (problem := frames_problem(bus, msg.size)) is not None:
            field, why = problem
            if field == "size":
                ctx.bad(p + ("size",), why)
            elif bus.name not in slow_buses:  # said once per bus, at its bandwidth
                slow_buses.add(bus.name)
                ctx.bad(("buses", ctx.names["buses"][bus.name], "bandwidth"), f"{why} (message {msg.name!r})")
            continue
        on_bus.setdefault(bus.name, []).append((i, msg, ctx.cpu_of.get(msg.from_) if ok_from else None))
    for bus in ctx.m.buses:
        for path, message in BUS_KINDS[bus.kind].check_messages(bus, on_bus.get(bus.name, [])):
            ctx.bad(path, message)


def check_chains(ctx: Context) -> None:
    """A chain's tasks exist and each is linked to the previous one by a message or a trigger."""
    index = ctx.names["tasks"]
    for i, ch in enumerate(ctx.m.chains):
        for j, t in enumerate(ch.tasks):
            ctx.ref(("chains", i, "tasks", j), t, "tasks")
        for j in range(1, len(ch.tasks)):
            a, b = ch.tasks[j - 1], ch.tasks[j]
            if a not in index or b not in index:
                continue
            linked = ctx.task_by[b].trigger == a or (a, b) in ctx.links
            if not linked:
                ctx.bad(("chains", i, "tasks", j), f"{b!r} neither receives a message from {a!r} nor is triggered by it")


def check_python_path(ctx: Context) -> None:
    """Every ``python_path`` entry is a folder."""
    for i, folder in enumerate(ctx.m.python_path):
        if Path(folder).is_file():
            ctx.bad(("python_path", i), f"{folder} is a file; python_path lists folders (name a code file in 'code: ./file.py:Name')")
        elif not Path(folder).is_dir():
            ctx.bad(("python_path", i), f"no such folder: {folder}")


def check_references(m: Architecture, data: Any, lines: Lines) -> list[Issue]:
    """Every check that needs more than one field: names, references, consistency."""
    ctx = Context(m, data, lines)
    check_names(ctx)
    check_memory(ctx)
    check_interrupts(ctx)
    check_devices(ctx)
    check_python_path(ctx)
    check_tasks(ctx)
    check_trigger_cycles(ctx)
    check_cpus(ctx)
    check_buses(ctx)
    check_messages(ctx)
    check_chains(ctx)
    ctx.issues.extend(check_plant(m, data, lines, ctx.loader))
    return ctx.issues
