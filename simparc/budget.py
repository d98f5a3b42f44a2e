"""What a run will record, estimated before it starts, and the memory that takes.

``estimate(model, record)`` derives each source's rate from the wiring (a periodic task's
1/period from its offset on, every release counted even when the CPU cannot run them; a
triggered task, interrupt or message inherits the rate of what releases it, summed over its
sources, what a task's completions emit capped at one per best-case execution time; on a
round-robin CPU a slice per quantum of each job's worst case, on a preemptive one a slice more
per expected preemption; a chain's sample per completion of its last task; the messages a FIFO
mailbox is left holding when its reader is slower than its sender), multiplies by the duration and
by the bytes each recorded row costs while the run is held in memory (its table's int64 columns,
the result's derived columns, the timeseries rows as dicts and then columns). It is an estimate
of the order of magnitude: a run below the budget is not promised to fit, one far above it will
not. The CLI refuses a run whose estimate exceeds ``--max-memory`` (default: half the machine's
memory; a study's runs share it among its workers, a margin search checks each value before it
runs it) and names what to change.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .config import Architecture
from .config.framing import frame_bits
from .errors import SimparcError
from .policy import SCHEDULERS
from .wiring import wiring

__all__ = ["Budget", "MemoryBudgetError", "default_limit", "estimate", "human_bytes", "width_check"]

#: bytes held per recorded row, by kind, at the run's peak (tables, the result's columns)
ROW_BYTES = {
    "jobs": 110,  # 6 recorded int64 columns, then 9 result columns (113 B per job measured with its slices)
    "slices": 120,  # execution slices (record all): 115 B each measured with the sorted table of a round-robin run
    "isrs": 100,
    "messages": 100,
    "frames": 120,  # bus frames (7 columns)
    "samples": 50,
    "actuations": 50,
    "chains": 48,  # 4 int64 columns and the latency's (48 B per sample measured with 50 chains)
}
#: bytes a queued message's value holds per byte of its declared size (a list of floats: a
#: pointer and a float object per 8 bytes), and per message (its entry, origins)
QUEUED_PER_BYTE = 4
QUEUED_BYTES = 100
#: bytes per value of a timeseries row (a dict entry while the run goes on, then a float column)
ROW_VALUE_BYTES = 110

#: what to change to record less, by kind
ADVICE = {
    "jobs": "--record none (no job rows; per-task figures are tallied), or a shorter duration",
    "slices": "--record jobs or --record none (no execution slices)",
    "isrs": "fewer interrupts (longer periods) or a shorter duration",
    "messages": "fewer messages or a shorter duration",
    "frames": "--record jobs (no bus frames kept), a larger frame_payload, or a shorter duration",
    "samples": "longer sensor periods or a shorter duration",
    "actuations": "fewer actuator commands or a shorter duration",
    "chains": "fewer chains, chains that end at a slower task, or a shorter duration (chain samples are kept with every --record)",
    "queued": "a smaller FIFO mailbox capacity, a reader as fast as its sender, or a shorter duration",
    "rows": "a coarser plant.record, or a shorter duration",
}

LABELS = {
    "jobs": "jobs",
    "slices": "execution slices",
    "isrs": "ISR runs",
    "messages": "messages",
    "frames": "bus frames",
    "samples": "sensor samples",
    "actuations": "actuator commands",
    "chains": "chain samples",
    "queued": "messages left queued in FIFO mailboxes",
    "rows": "timeseries rows",
}


@dataclass(frozen=True)
class Budget:
    """The estimated rows of a run, by kind, and their bytes."""

    counts: dict[str, int]
    bytes: dict[str, int] = field(default_factory=dict)

    @property
    def total(self) -> int:
        """Estimated bytes of the whole run."""
        return sum(self.bytes.values())

    @property
    def largest(self) -> str:
        """The kind of row that costs the most."""
        return max(self.bytes, key=lambda k: self.bytes[k])

    def describe(self) -> str:
        """One line: the largest kinds and the total."""
        top = sorted((k for k in self.bytes if self.bytes[k]), key=lambda k: -self.bytes[k])[:3]
        parts = [f"{self.counts[k]:,} {LABELS[k]} ({human_bytes(self.bytes[k])})" for k in top]
        return f"about {human_bytes(self.total)}: " + ", ".join(parts) if parts else "nothing to record"


class MemoryBudgetError(SimparcError):
    """A run found, once running, to record more than its memory limit (its timeseries rows
    wider than estimated: a task's code returns long lists); nothing is kept of it."""


def width_check(m: Architecture, record: str, max_bytes: int) -> Callable[[int, int, int], None]:
    """``check(now, rows, columns)`` for the run's plant (``PlantRT.on_wider``), told when the
    table gets wider (``columns``: the signals recorded so far, ``rows`` of them): the estimate
    again, the rows still to come at that width; ``MemoryBudgetError`` above ``max_bytes``."""
    assert m.plant is not None, "only a run with a plant records timeseries rows"
    estimated = _columns(m)
    base = estimate(m, record)
    total_rows = base.counts["rows"]

    def check(now: int, rows: int, columns: int) -> None:
        if columns <= estimated:
            return
        # the rows so far at the width estimated (they hold no value of a later signal), the
        # rest at the new width; the timeseries become a table of every column at the end
        held = (min(rows, total_rows) * estimated + max(0, total_rows - rows) * columns) * ROW_VALUE_BYTES
        b = Budget(base.counts, {**base.bytes, "rows": max(held, total_rows * columns * 8)})
        if b.total > max_bytes:
            raise MemoryBudgetError(
                f"at t = {now / 1e9:g} s the timeseries rows have {columns} columns (estimated {estimated}: a task's code returns "
                f"long lists or new keys): the run would record {b.describe()}: more than its memory limit ({human_bytes(max_bytes)}); "
                f"use {ADVICE['rows']}, fewer recorded signals, or --max-memory none"
            )

    return check


def human_bytes(n: float) -> str:
    """``n`` bytes as ``12.5 GB`` (powers of 1000)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} PB"


def default_limit() -> int:
    """Half the machine's physical memory (bytes); 8 GB when it cannot be read."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 8 * 10**9


def _best_case(t: Any) -> int:
    """The shortest execution time (ns) a job of ``t`` can take (what caps its completions)."""
    x = t.execution_time
    if x is None or x.distribution == "fixed":
        return t.wcet
    if x.distribution == "empirical":
        return min(x.samples)
    return getattr(x, "min", None) or 1  # uniform, normal (their min); code: as short as 1 ns


def _rates(m: Architecture) -> tuple[dict[str, float], dict[str, float], dict[str, float], dict[str, float], dict[str, float]]:
    """Releases per second of each task, events per second of each interrupt, message and
    device, and completions per second of each task. A task's jobs are released whether or not they can run (an overloaded task records
    every release); what its completions emit (messages, commands, followers' releases) is
    capped at one per best-case execution time."""
    w = wiring(m)
    speed = {c.name: float(c.speed) for c in m.cpus}
    cap = {t.name: 1e9 / max(_best_case(t) / speed.get(t.cpu, 1.0), 1.0) for t in m.tasks}
    skips = {t.name: t.miss_policy == "skip_next" for t in m.tasks}

    def every(period: int | None, offset: int) -> float:  # over the run: nothing before the offset
        return 1e9 / period * max(0.0, 1.0 - offset / m.duration) if period else 0.0

    own = {t.name: every(t.period, t.offset) for t in m.tasks}
    task = dict(own)
    irq = {q.name: 0.0 for q in m.interrupts}
    msg = {x.name: 0.0 for x in m.messages}
    dev = {d.name: every(d.period, d.offset) for d in m.devices}

    def done(name: str) -> float:  # completions per second
        return min(task.get(name, 0.0), cap[name]) if name in cap else 0.0

    for _ in range(8):  # chains of triggers settle in as many passes as they are long
        msg = {x.name: done(x.sender) for x in w.messages}
        for d in w.devices:
            if d.kind == "sensor" and not m.devices[d.index].period:
                dev[d.name] = sum(done(t) for t in d.writers)
            elif d.kind == "actuator":
                dev[d.name] = sum(done(t) for t in d.writers)
        for q, qm in zip(w.interrupts, m.interrupts):
            irq[q.name] = every(q.period, qm.offset) + sum(dev[d] for d in q.devices) + sum(msg[x] for x in q.messages)
        new = {}
        for t in w.tasks:
            rate = own[t.name]
            for kind, src in t.sources:
                rate += irq.get(src, 0.0) if kind == "interrupt" else msg.get(src, 0.0) if kind == "message" else done(src)
            # skip_next drops a release while an older job is past its deadline: no row for it
            new[t.name] = min(rate, cap[t.name]) if skips[t.name] else rate
        if new == task:
            break
        task = new
    return task, irq, msg, dev, {name: done(name) for name in task}


def _slices(m: Architecture, task: dict[str, float], irq: dict[str, float], seconds: float) -> int:
    """Execution slices: one per job; on a round-robin CPU one per quantum of each job's worst
    case (a job shares the CPU a quantum at a time while others wait); on a preemptive CPU one
    more per preemption (on a global one, each core with its share of the load). A release of a
    task (or an interrupt) preempts when a job of lower priority is under way, taken to be the
    share of time such jobs are (their utilization, stretched by the work of higher priority:
    U_lower / (1 - U_higher_or_equal), at most 1)."""
    quantum = {c.name: getattr(c, "quantum", None) for c in m.cpus if c.scheduler == "round_robin"}
    total = 0.0
    for t in m.tasks:
        per_job = 1
        q = quantum.get(t.cpu)
        if q:
            per_job = max(1, -(-t.wcet // q))
        total += task.get(t.name, 0.0) * seconds * per_job
    ranks = wiring(m).ranks
    for c in m.cpus:
        policy = SCHEDULERS[c.scheduler]
        if not policy.preemptive or policy.runtime not in ("heap", "global"):
            continue
        # a global scheduler's cores share the load: each core taken to carry its share
        speed = float(c.speed) * (getattr(c, "cores", 1) if policy.runtime == "global" else 1)
        mine = [t for t in m.tasks if t.cpu == c.name]
        # highest priority first: fixed priorities by rank, EDF by relative deadline
        mine.sort(key=lambda t: ranks[t.name] if policy.key == "priority" else (t.relative_deadline or t.period or 2**62))
        use = [task.get(t.name, 0.0) * t.wcet / speed / 1e9 for t in mine]
        busy = sum(use)
        above = 0.0
        for t, u in zip(mine, use):
            above += u
            below = busy - above
            if below > 0:
                total += task.get(t.name, 0.0) * seconds * min(1.0, below / max(1e-9, 1.0 - above))
        isrs = sum(irq.get(q.name, 0.0) for q in m.interrupts if q.cpu == c.name)
        total += isrs * seconds * min(1.0, busy)
    return int(total)


def _queued(m: Architecture, task: dict[str, float], msg: dict[str, float], seconds: float) -> tuple[int, int]:
    """Messages left waiting in FIFO mailboxes at the end (each job of the reader takes one),
    and the bytes they hold: ``QUEUED_BYTES`` each, and the value a sender's code made, taken as
    ``QUEUED_PER_BYTE`` per declared byte (a sender without code sends no value)."""
    code = {t.name for t in m.tasks if t.code is not None}
    count = nbytes = 0.0
    for x in m.messages:
        if x.mailbox.kind == "fifo":
            left = min(float(x.mailbox.capacity), max(0.0, msg.get(x.name, 0.0) - task.get(x.to, 0.0)) * seconds)
            count += left
            nbytes += left * ((QUEUED_PER_BYTE * x.size / 8 if x.from_ in code else 0) + QUEUED_BYTES)
    return int(count), int(nbytes)


#: timeseries columns assumed for a plant whose class does not list its state and inputs, and
#: for the signals of a task's code beside the outputs it must return
_UNKNOWN_PLANT_COLUMNS = 16
_SPARE_TASK_SIGNALS = 4


def _columns(m: Architecture) -> int:
    """The timeseries columns a run of ``m`` records, estimated: the time, the plant's state and
    inputs (from its class, when it lists them) and two outputs, a column per sensor (one per
    state for a sensor of the whole state), and per
    task with code its outputs (a command per actuator input, a value per message) and a few
    signals more."""
    assert m.plant is not None
    plant = _UNKNOWN_PLANT_COLUMNS
    states = 1
    try:
        from .config import model_loader

        cls = model_loader(m).resolve(m.plant.model)
        states = max(1, len(getattr(cls, "STATE", ())))
        listed = len(getattr(cls, "STATE", ())) + len(getattr(cls, "INPUTS", ()))
        if listed:
            plant = listed + 2
    except Exception:  # an FMU, a module that does not import: the run says what is wrong
        pass
    w = wiring(m)
    # a sensor's reading is a column, or one per state when it reads the whole state (a dict)
    devices = {d.name: d for d in m.devices}
    sensors = 0
    for name in w.probe_sensors:
        spec = (m.plant.sensors or {}).get(devices[name].sensor or "", {})
        whole = isinstance(spec, dict) and spec.get("kind") == "state" and not spec.get("signal")
        sensors += states if whole else 1
    inputs = {d.name: len(d.inputs) for d in m.devices}
    tasks = 0
    for t in w.tasks:
        if t.name in w.probe_tasks:
            tasks += len(t.out_messages) + sum(max(1, inputs.get(d, 1)) for d in t.out_devices) + _SPARE_TASK_SIGNALS
    return 1 + plant + sensors + tasks


def estimate(m: Architecture, record: str = "all", columns: int | None = None) -> Budget:
    """The rows a run of ``m`` will record with ``record`` (``all``, ``jobs``, ``none``) and
    their bytes (see the module); ``columns``: the timeseries row's width, when it is known
    (the run checks it again once its rows are wider than estimated)."""
    seconds = m.duration / 1e9
    task, irq, msg, dev, done = _rates(m)
    queued, queued_bytes = _queued(m, task, msg, seconds)
    jobs = round(sum(task.values()) * seconds)
    bus_by = {b.name: b for b in m.buses}
    frames = 0.0
    for x in m.messages:
        if x.bus is not None and x.bus in bus_by and x.size > 0:
            frames += msg.get(x.name, 0.0) * len(frame_bits(bus_by[x.bus], x.size))
    sensors = {d.name for d in m.devices if d.kind == "sensor"}
    counts = {
        "jobs": jobs,
        "slices": _slices(m, task, irq, seconds) if record == "all" else 0,
        "isrs": int(sum(irq.values()) * seconds),
        "messages": int(sum(msg.values()) * seconds),
        "frames": int(frames * seconds) if record == "all" else 0,
        "samples": int(sum(v for k, v in dev.items() if k in sensors) * seconds),
        "actuations": int(sum(v for k, v in dev.items() if k not in sensors) * seconds),
        "chains": int(sum(done.get(ch.tasks[-1], 0.0) for ch in m.chains) * seconds),
        "queued": queued,
        "rows": int(m.duration // m.plant.record) + 1 if m.plant is not None else 0,
    }
    sizes = dict(ROW_BYTES)
    if record == "none":
        sizes["jobs"] = 0
    if columns is None:
        columns = _columns(m) if m.plant is not None else 0
    out = {k: counts[k] * sizes.get(k, 0) for k in counts if k not in ("rows", "queued")}
    out["queued"] = queued_bytes
    out["rows"] = counts["rows"] * columns * ROW_VALUE_BYTES
    return Budget(counts, out)
