"""The ideal run of an architecture: the same task code and plant, with no computer in between.

Every periodic task's code is called exactly at its release instants, in zero time; sensors
sample at their own period and answer at once (no sound round trip), messages arrive at once,
actuators apply at once (no delay, no lag beyond the plant's), and whatever a job triggers (a message, a completion) runs at the same instant. Sensor
ticks that raise interrupts run the tasks those interrupts activate. This is the baseline the
summary compares the real architecture to (``simparc run --ideal``): the design's performance
without latency, jitter or overload.
"""

from __future__ import annotations

import heapq
from typing import Any

from .config import Architecture, build_plant
from .contracts import ContractError, actuator_value, call_code, route, split_timed
from .errors import TaskCodeError
from .kernel.plantrt import PlantRT
from .kernel.sim import flatten, instantiate
from .kernel.streams import stream
from .result import Columns, control_metrics, rows_to_columns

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
    plant_model, sensor_fns = build_plant(m.plant)
    plant = PlantRT(None, m.plant, plant_model, end, m.allow_nonfinite)
    codes = {t.name: instantiate(t.code, t.params) for t in m.tasks if t.code}
    last_out: dict[str, Any] = {}
    latest: dict[str, Any] = {}  # device readings
    mailbox: dict[str, Any] = {}
    rngs = {d.name: stream(seed, "sensor", d.name) for d in m.devices}
    dev = {d.name: d for d in m.devices}
    task_by = {t.name: t for t in m.tasks}
    irq_by = {q.name: q for q in m.interrupts}
    actuators = {}
    for d in m.devices:
        if d.inputs:
            from .kernel.plantrt import PlantActuator

            actuators[d.name] = PlantActuator(plant, d.inputs, d.saturation, d.lag / 1e9)
    to_task: dict[str, list] = {t.name: [x for x in m.messages if x.to == t.name] for t in m.tasks}
    from_task: dict[str, list] = {t.name: [x for x in m.messages if x.from_ == t.name] for t in m.tasks}
    activates: dict[str, list[str]] = {q.name: list(q.activates) for q in m.interrupts}
    for t in m.tasks:
        if t.trigger in activates and t.name not in activates[t.trigger]:
            activates[t.trigger].append(t.name)
    followers = {t.name: [u.name for u in m.tasks if u.trigger == t.name] for t in m.tasks}
    by_msg = {x.name: [u.name for u in m.tasks if u.trigger == x.name] for x in m.messages}
    jobs = {t.name: 0 for t in m.tasks}

    def sample(name: str, now: int) -> Any:
        d = dev[name]
        if d.sensor is None:
            return now / 1e9
        plant.advance(now)
        value, _ = sensor_fns[d.sensor](now / 1e9, plant.s, rngs[name])
        latest[name] = value
        return value

    def run_task(name: str, now: int, trigger: tuple[str, Any] | None = None) -> None:
        t = task_by[name]
        outputs: Any = None
        job = jobs[name]
        jobs[name] = job + 1
        sent: dict[str, Any] | None = None  # the value per output (the task contract); None: all
        if name in codes:
            inputs: dict[str, Any] = {}
            for x in to_task[name]:
                if x.name in mailbox:
                    inputs[x.name] = mailbox[x.name]
            for r in t.reads:
                if r in dev:
                    # a free-running sensor answers with its latest sample, taken at its own
                    # period with no answer delay; an on-demand one is sampled now
                    inputs[r] = latest.get(r) if dev[r].period else sample(r, now)
            if trigger is not None:
                inputs[trigger[0]] = trigger[1]
            names = [x.name for x in from_task[name]] + [w for w in t.writes if w in dev and dev[w].kind == "actuator"]
            try:
                result = call_code(codes[name], now / 1e9, inputs)
                if t.execution_time is not None and t.execution_time.distribution == "code":
                    result = split_timed(result)[0]
                values = route(result, names)
                sent = dict.fromkeys(names) if values is None else dict(zip(names, values))
                for w in sent:
                    if w in actuators and sent[w] is not None:
                        sent[w] = actuator_value(sent[w], w, dev[w].inputs, m.allow_nonfinite)
            except ContractError as exc:
                raise TaskCodeError(name, job, now, str(exc)) from None
            outputs = result
            last_out[name] = outputs
        for x in from_task[name]:
            value = None if sent is None else sent[x.name]
            if sent is not None and value is None:
                continue  # nothing sent on this message
            mailbox[x.name] = value
            if x.irq:
                for a in activates.get(x.irq, []):
                    run_task(a, now)
            for a in by_msg[x.name]:
                run_task(a, now)
        for w in t.writes:
            if w in actuators:
                value = None if sent is None else sent[w]
                if value is not None:
                    actuators[w].apply(now, value)
            elif w in dev:
                sample(w, now)
        for f in followers[name]:
            run_task(f, now, (name, outputs))

    def probe() -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name, v in latest.items():
            if v is None or isinstance(v, (int, float)):
                out[name] = float("nan") if v is None else float(v)
        for name, o in last_out.items():
            if isinstance(o, dict):
                flatten(name, o, out)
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
                for a in activates.get(d.irq, []):
                    run_task(a, now)
            period = d.period
            base = d.offset
        elif kind == "timer":
            q = irq_by[name]
            for a in activates.get(name, []):
                run_task(a, now)
            period, base = q.period, q.offset
        elif kind == "task":
            t = task_by[name]
            run_task(name, now)
            period, base = t.period, t.offset
        else:
            plant.record_row(now)
            period, base = m.plant.record, 0
        nxt = base + (k + 1) * period
        if nxt <= end:
            heapq.heappush(cal, (nxt, order, kind, name, k + 1))
    plant.advance(end)
    ts = rows_to_columns(plant.rows)
    return IdealRun(ts, control_metrics(plant_model, ts, m.plant, plant.collided_at, plant.min_clearance))
