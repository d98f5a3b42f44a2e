"""Chrome trace-event export (opens in Perfetto or chrome://tracing): one track per CPU for
tasks, one per CPU for its ISRs, one per bus port; instants for releases and deadline misses."""

from __future__ import annotations

from typing import Any

from ..kernel.record import JOB_MISSED
from ..result import Result

__all__ = ["MAX_EVENTS", "chrome_trace"]

#: a trace beyond this many execution slices is cut (the tables keep everything)
MAX_EVENTS = 400_000


def _us(ns: int) -> float:
    return ns / 1000.0


def chrome_trace(r: Result, max_events: int = MAX_EVENTS) -> dict[str, Any]:
    """The trace document (``{"traceEvents": [...]}``; times in microseconds)."""
    m = r.model
    tasks = r.task_names
    irqs = [q.name for q in m.interrupts]
    ev: list[dict[str, Any]] = [
        {"ph": "M", "pid": 1, "name": "process_name", "args": {"name": "CPUs"}},
        {"ph": "M", "pid": 2, "name": "process_name", "args": {"name": "Buses"}},
    ]
    for i, c in enumerate(m.cpus):
        ev.append({"ph": "M", "pid": 1, "tid": 2 * i, "name": "thread_name", "args": {"name": f"{c.name} tasks"}})
        ev.append({"ph": "M", "pid": 1, "tid": 2 * i + 1, "name": "thread_name", "args": {"name": f"{c.name} ISRs"}})
        ev.append({"ph": "M", "pid": 1, "tid": 2 * i, "name": "thread_sort_index", "args": {"sort_index": 2 * i}})
    port_tid: dict[tuple[int, int], int] = {}
    for b, ports in enumerate(r.bus_ports):
        for p, (name, _, _) in enumerate(ports):
            tid = len(port_tid)
            port_tid[(b, p)] = tid
            label = m.buses[b].name if len(ports) == 1 else f"{m.buses[b].name} {name}"
            ev.append({"ph": "M", "pid": 2, "tid": tid, "name": "thread_name", "args": {"name": label}})
    s = r.segments
    n = 0
    cut = False
    for cpu, kind, owner, idx, start, end in zip(*(s[c].tolist() for c in ("cpu", "kind", "owner", "index", "start", "end"))):
        if n >= max_events:
            cut = True
            break
        n += 1
        if kind == 0:
            ev.append(
                {"ph": "X", "pid": 1, "tid": 2 * cpu, "name": tasks[owner], "ts": _us(start), "dur": _us(end - start), "args": {"job": idx}}
            )
        else:
            ev.append(
                {
                    "ph": "X",
                    "pid": 1,
                    "tid": 2 * cpu + 1,
                    "name": irqs[owner],
                    "ts": _us(start),
                    "dur": _us(end - start),
                    "args": {"n": idx},
                }
            )
    f = r.bus_frames
    msgs = [x.name for x in m.messages]
    for b, p, msg, seq, frame, start, end in zip(*(f[c].tolist() for c in ("bus", "port", "message", "seq", "frame", "start", "end"))):
        if n >= max_events:
            cut = True
            break
        n += 1
        ev.append(
            {
                "ph": "X",
                "pid": 2,
                "tid": port_tid[(b, p)],
                "name": msgs[msg],
                "ts": _us(start),
                "dur": _us(end - start),
                "args": {"seq": seq, "frame": frame},
            }
        )
    j = r.jobs
    for t, k, cpu, fin, fl in zip(*(j[c].tolist() for c in ("task", "job", "cpu", "finish", "flags"))):
        if fl & JOB_MISSED and n < max_events:
            n += 1
            at = fin if fin >= 0 else r.end
            ev.append({"ph": "i", "pid": 1, "tid": 2 * cpu, "name": f"miss {tasks[t]}#{k}", "ts": _us(at), "s": "t"})
    return {"traceEvents": ev, "displayTimeUnit": "ns", "otherData": {"model": m.name, "seed": r.seed, "truncated": cut}}
