"""The ideal run of an architecture: the same task code and plant, with no computer in between.

Every periodic task's code is called exactly at its release instants, in zero time; sensors
sample at their own period and answer at once (no sound round trip), messages arrive at once,
actuators apply at once (no delay, no lag beyond the plant's), and whatever a job triggers (a message, a completion) runs at the same instant. Sensor
ticks that raise interrupts run the tasks those interrupts activate. This is the baseline the
summary compares the real architecture to (``simparc run --ideal``): the design's performance
without latency, jitter or overload.

The structure comes from ``simparc.wiring`` (the kernel's own: who releases whom, the outputs a
task's code returns and where they go, the probed signals) and the plant host from the kernel's
``build_plant_rt`` (the same sensors, random streams and actuators), so only the timing differs.
"""

from __future__ import annotations

import heapq
from typing import Any

from .config import Architecture, model_loader
from .contracts import ContractError, actuator_value, call_code, private, route, split_timed
from .errors import RunError, TaskCodeError
from .kernel.plantrt import build_plant_rt
from .kernel.sim import Readings, SignalError, Signals, instantiate
from .result import Columns, control_metrics, rows_to_columns
from .wiring import wiring

__all__ = ["IdealRun", "simulate_ideal"]


class IdealRun:
    """Timeseries and control metrics of an ideal run."""

    def __init__(self, timeseries: Columns, control: dict[str, Any]):
        self.timeseries = timeseries
        self.control = control


def simulate_ideal(m: Architecture, seed: int | None = None) -> IdealRun:
    """Run ``m`` ideally (see the module docstring); it must have a plant."""
    if m.plant is None:
        raise ValueError("an ideal run needs a plant")
    seed = m.seed if seed is None else seed
    end = m.duration
    w = wiring(m)
    plant = build_plant_rt(None, m, seed, end)
    loader = model_loader(m)
    codes = {t.name: instantiate(t.code, t.params, loader) for t in m.tasks if t.code}
    last_out: dict[str, Any] = {}
    latest: dict[str, Any] = {}  # device readings
    mailbox: dict[str, Any] = {}
    dev = {d.name: d for d in m.devices}
    task_by = {t.name: t for t in m.tasks}
    irq_by = {q.name: q for q in m.interrupts}
    jobs = {t.name: 0 for t in m.tasks}

    def sample(name: str, now: int) -> Any:
        if name not in plant.sensors:  # no plant measurement: the sampling time
            return now / 1e9
        value, _ = plant.sample(name, now)  # answered at once: its latency is ignored
        latest[name] = value
        return value

    def run_task(name: str, now: int, trigger: tuple[str, Any] | None = None) -> None:
        t = task_by[name]
        tw = w.task(name)
        outputs: Any = None
        job = jobs[name]
        jobs[name] = job + 1
        sent: dict[str, Any] | None = None  # the value per output (the task contract); None: all
        if name in codes:
            inputs: dict[str, Any] = {}
            for x in tw.in_messages:
                if x in mailbox:
                    inputs[x] = private(mailbox[x])
            for r in tw.in_devices:
                # a free-running sensor answers with its latest sample, taken at its own
                # period with no answer delay; an on-demand one is sampled now
                inputs[r] = private(latest.get(r) if dev[r].period else sample(r, now))
            if trigger is not None:
                inputs[trigger[0]] = private(trigger[1])
            names = list(tw.outputs)
            try:
                result = call_code(codes[name], now / 1e9, inputs)
                if t.execution_time is not None and t.execution_time.distribution == "code":
                    result = split_timed(result)[0]
                values = route(result, names)
                sent = dict.fromkeys(names) if values is None else dict(zip(names, values))
                for out, drives in zip(names, tw.output_inputs):
                    if drives and sent[out] is not None:
                        sent[out] = actuator_value(sent[out], out, drives, m.allow_nonfinite)
            except ContractError as exc:
                raise TaskCodeError(name, job, now, str(exc)) from None
            outputs = result
            last_out[name] = outputs
        for x in map(w.message, tw.out_messages):
            value = None if sent is None else sent[x.name]
            if sent is not None and value is None:
                continue  # nothing sent on this message
            mailbox[x.name] = private(value)  # a copy of what was sent, as the kernel's messages
            if x.irq:
                for a in w.interrupt(x.irq).activates:
                    run_task(a, now)
            for a in x.triggers:
                run_task(a, now)
        for d in tw.out_devices:
            if d in plant.actuators:
                value = None if sent is None else sent[d]
                if value is not None:
                    plant.apply(d, now, value)
            elif d in tw.requests:
                sample(d, now)
        for f in tw.followers:
            run_task(f, now, (name, outputs))

    signals = {name: Signals(name) for name in w.probe_tasks}
    readings = Readings()

    def probe() -> dict[str, Any]:
        """The kernel's probed signals (``Wiring.probe_sensors``, ``probe_tasks``) that have a
        value yet: sensors measured so far, outputs of tasks that ran."""
        out: dict[str, Any] = {}
        for name in w.probe_sensors:
            if name in latest:
                readings.flatten(name, latest[name], out)
        for name in w.probe_tasks:
            o = last_out.get(name)
            if isinstance(o, dict):
                try:
                    signals[name].flatten(o, out)  # one per task: its columns over the run
                except SignalError as exc:
                    raise SignalError(f"task {name!r}: {exc}") from None
        return out

    plant.probes.append(probe)
    # the calendar: (time, order, kind, name, k) — sensors first, then tasks, then recording
    cal: list[tuple[int, int, str, str, int]] = []
    for i, d in enumerate(m.devices):
        if d.kind == "sensor" and d.period:
            heapq.heappush(cal, (d.offset, i, "sensor", d.name, 0))
    for i, q in enumerate(m.interrupts):
        if q.period:
            heapq.heappush(cal, (q.offset, 1000 + i, "timer", q.name, 0))
    for i, t in enumerate(m.tasks):
        if t.period:
            heapq.heappush(cal, (t.offset, 2000 + i, "task", t.name, 0))
    heapq.heappush(cal, (0, 10**9, "record", "", 0))
    while cal:
        now, order, kind, name, k = heapq.heappop(cal)
        if now > end or (now == end and kind != "record"):
            continue
        if kind == "sensor":
            d = dev[name]
            sample(name, now)
            if d.irq:
                for a in w.interrupt(d.irq).activates:
                    run_task(a, now)
            period = d.period
            base = d.offset
        elif kind == "timer":
            q = irq_by[name]
            for a in w.interrupt(name).activates:
                run_task(a, now)
            period, base = q.period, q.offset
        elif kind == "task":
            t = task_by[name]
            run_task(name, now)
            period, base = t.period, t.offset
        else:
            try:
                plant.record_row(now)
            except SignalError as exc:  # a task's signal that cannot be recorded
                raise RunError(now, str(exc)) from None
            period, base = m.plant.record, 0
        nxt = base + (k + 1) * period
        if nxt <= end:
            heapq.heappush(cal, (nxt, order, kind, name, k + 1))
    plant.advance(end)
    ts = rows_to_columns(plant.rows)
    return IdealRun(ts, control_metrics(plant.model, ts, m.plant, plant.collided_at, plant.min_clearance))
