"""Chrome trace-event export (opens in Perfetto or chrome://tracing): one track per CPU core for
tasks (``<cpu> tasks`` on a single-core CPU, ``<cpu> core <k>`` on a multi-core one), one per
CPU for its ISRs, one per bus port; instants for releases and deadline misses."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..kernel.record import JOB_MISSED
from ..result import Result
from .columns import chunks

__all__ = ["MAX_EVENTS", "chrome_trace"]

#: a trace beyond this many execution slices is cut (the tables keep everything)
MAX_EVENTS = 400_000


def _us(ns: int) -> float:
    return ns / 1000.0


def chrome_trace(r: Result, max_events: int = MAX_EVENTS) -> dict[str, Any]:
    """The trace document (``{"traceEvents": [...]}``; times in microseconds)."""
    meta: dict[str, Any] = {}
    events = list(trace_events(r, max_events, meta))
    return {"traceEvents": events, "displayTimeUnit": "ns", "otherData": meta}


def write_chrome_trace(r: Result, path: Path, max_events: int = MAX_EVENTS) -> None:
    """Stream the trace document to ``path`` (events are never all in memory at once)."""
    meta: dict[str, Any] = {}
    with open(path, "w", encoding="utf-8") as f:
        f.write('{"traceEvents":[')
        first = True
        for ev in trace_events(r, max_events, meta):
            if not first:
                f.write(",")
            f.write(json.dumps(ev, separators=(",", ":")))
            first = False
        f.write('],"displayTimeUnit":"ns","otherData":' + json.dumps(meta) + "}")


def trace_events(r: Result, max_events: int, meta: dict[str, Any]) -> Iterator[dict[str, Any]]:
    """The trace's events in order; ``meta`` receives the document's ``otherData``."""

    m = r.model
    tasks = r.task_names
    irqs = [q.name for q in m.interrupts]
    msgs = [x.name for x in m.messages]
    meta.update({"model": m.name, "seed": r.seed, "truncated": False})
    yield {"ph": "M", "pid": 1, "name": "process_name", "args": {"name": "CPUs"}}
    yield {"ph": "M", "pid": 2, "name": "process_name", "args": {"name": "Buses"}}
    task_tid: dict[tuple[int, int], int] = {}  # (cpu, core) -> track
    isr_tid: dict[int, int] = {}
    for i, c in enumerate(m.cpus):
        cores = getattr(c, "cores", 1)
        for k in range(cores):
            task_tid[(i, k)] = tid = len(task_tid) + len(isr_tid)
            label = f"{c.name} tasks" if cores == 1 else f"{c.name} core {k}"
            yield {"ph": "M", "pid": 1, "tid": tid, "name": "thread_name", "args": {"name": label}}
        isr_tid[i] = tid = len(task_tid) + len(isr_tid)
        yield {"ph": "M", "pid": 1, "tid": tid, "name": "thread_name", "args": {"name": f"{c.name} ISRs"}}
    port_tid: dict[tuple[int, int], int] = {}
    for b, ports in enumerate(r.bus_ports):
        for p, (name, _, _) in enumerate(ports):
            port_tid[(b, p)] = tid = len(port_tid)
            label = m.buses[b].name if len(ports) == 1 else f"{m.buses[b].name} {name}"
            yield {"ph": "M", "pid": 2, "tid": tid, "name": "thread_name", "args": {"name": label}}
    n = 0
    for part in chunks(r.segments, ("cpu", "kind", "owner", "index", "start", "end", "core")):
        for cpu, kind, owner, idx, start, end, core in zip(*part):
            if n >= max_events:
                meta["truncated"] = True
                return
            n += 1
            if kind == 0:
                yield {
                    "ph": "X",
                    "pid": 1,
                    "tid": task_tid[(cpu, core)],
                    "name": tasks[owner],
                    "ts": _us(start),
                    "dur": _us(end - start),
                    "args": {"job": idx},
                }
            else:
                yield {
                    "ph": "X",
                    "pid": 1,
                    "tid": isr_tid[cpu],
                    "name": irqs[owner],
                    "ts": _us(start),
                    "dur": _us(end - start),
                    "args": {"n": idx},
                }
    for part in chunks(r.bus_frames, ("bus", "port", "message", "seq", "frame", "start", "end")):
        for b, p, msg, seq, frame, start, end in zip(*part):
            if n >= max_events:
                meta["truncated"] = True
                return
            n += 1
            yield {
                "ph": "X",
                "pid": 2,
                "tid": port_tid[(b, p)],
                "name": msgs[msg],
                "ts": _us(start),
                "dur": _us(end - start),
                "args": {"seq": seq, "frame": frame},
            }
    j = r.jobs
    missed = (j["flags"] & JOB_MISSED) != 0
    for t, k, cpu, core, fin in zip(*(j[c][missed].tolist() for c in ("task", "job", "cpu", "core", "finish"))):
        if n >= max_events:
            meta["truncated"] = True
            return
        n += 1
        tid = task_tid[(cpu, max(core, 0))]
        yield {"ph": "i", "pid": 1, "tid": tid, "name": f"miss {tasks[t]}#{k}", "ts": _us(fin if fin >= 0 else r.end), "s": "t"}
