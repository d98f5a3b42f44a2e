"""Timing metrics of a ``Result``: the ``summary.json`` document.

Times are in seconds (floats); the exact nanosecond values stay in the tables. ``p99`` is the
nearest-rank 99th percentile, so it is always an observed value.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from .kernel.record import JOB_ABORTED, JOB_MISSED, JOB_UNFINISHED, MSG_LOST, finished

__all__ = ["RunTables", "finite_document", "stats", "summarize"]

Columns = dict[str, np.ndarray]


class RunTables(Protocol):
    """What ``summarize`` reads of a run (``simparc.result.Result`` is one)."""

    model: Any
    seed: int
    end: int
    jobs: Columns
    isrs: Columns
    messages: Columns
    chains: Columns
    cpu_stats: list[dict[str, int]]
    task_stats: list[dict[str, int]]
    message_stats: list[dict[str, int]]
    bus_ports: list[list[tuple[str, int, int]]]
    irq_counts: list[int]
    control: dict[str, Any] | None
    warnings: list[str]
    extra: dict[str, Any]


def stats(values_ns: np.ndarray, p99: bool = True) -> dict[str, float | None]:
    """min/mean/max(/p99) in seconds of a sample of ns durations; ``None`` for an empty sample."""
    keys = ("min", "mean", "max", "p99") if p99 else ("min", "mean", "max")
    if values_ns.size == 0:
        return {k: None for k in keys}
    v = np.sort(values_ns)
    out: dict[str, float | None] = {"min": int(v[0]) / 1e9, "mean": float(v.mean()) / 1e9, "max": int(v[-1]) / 1e9}
    if p99:
        out["p99"] = int(v[max(0, math.ceil(0.99 * v.size) - 1)]) / 1e9
    return out


def summarize(r: RunTables) -> dict[str, Any]:
    """Per task, CPU, interrupt, bus, message and chain metrics, plus the run's identity."""
    m = r.model
    end = r.end
    span = max(end, 1)  # a run stopped at t = 0 has no time to be busy in
    jobs = r.jobs
    flags = jobs["flags"]
    out: dict[str, Any] = {
        "name": m.name,
        "seed": r.seed,
        "duration": end / 1e9,
        "complete": r.extra.get("complete", True),
        **({"incomplete": r.extra["incomplete"]} if "incomplete" in r.extra else {}),
        **({"cosim": r.extra["cosim"]} if "cosim" in r.extra else {}),
        "tasks": {},
        "cpus": {},
        "interrupts": {},
        "buses": {},
        "messages": {},
        "chains": {},
    }
    overruns: list[str] = []
    for i, t in enumerate(m.tasks):
        mask = jobs["task"] == i
        f = flags[mask]
        done = finished(jobs["finish"][mask], f)
        resp = (jobs["finish"][mask] - jobs["release"][mask])[done]
        started = jobs["start"][mask] >= 0
        st = r.task_stats[i]
        out["tasks"][t.name] = {
            "cpu": t.cpu,
            "jobs": st["released"],
            "completed": int(done.sum()),
            "response_time": stats(resp),
            "response_jitter": (int(resp.max() - resp.min()) / 1e9) if resp.size else None,
            "start_latency": stats((jobs["start"][mask] - jobs["release"][mask])[started], p99=False),
            "deadline_misses": int(((f & JOB_MISSED) != 0).sum()),
            "unfinished": int(((f & JOB_UNFINISHED) != 0).sum()),
            "aborted": int(((f & JOB_ABORTED) != 0).sum()),
            "skipped": st["skipped"],
        }
        if "wcet_overruns" in st:  # execution times reported by the code, capped at the wcet
            out["tasks"][t.name]["wcet_overruns"] = st["wcet_overruns"]
            if st["wcet_overruns"]:
                overruns.append(
                    f"task {t.name!r}: {st['wcet_overruns']} job(s) reported execution times above the wcet "
                    f"({t.wcet / 1e9:g} s; up to {st['worst_overrun']:g} s), simulated as the wcet"
                )
    for i, c in enumerate(m.cpus):
        s = r.cpu_stats[i]
        out["cpus"][c.name] = {
            "utilization": (s["busy_task"] + s["busy_isr"]) / span,
            "task_utilization": s["busy_task"] / span,
            "isr_utilization": s["busy_isr"] / span,
            "context_switches": s["context_switches"],
            "preemptions": s["preemptions"],
        }
        if "migrations" in s:  # globally scheduled cpus (utilisations then sum their cores)
            out["cpus"][c.name]["migrations"] = s["migrations"]
    isrs = r.isrs
    for i, q in enumerate(m.interrupts):
        mask = isrs["irq"] == i
        out["interrupts"][q.name] = {
            "raised": r.irq_counts[i],
            "served": int(mask.sum()),
            "latency": stats(isrs["start"][mask] - isrs["raised"][mask], p99=False),
            "response_time": stats(isrs["finish"][mask] - isrs["raised"][mask], p99=False),
        }
    for i, b in enumerate(m.buses):
        ports = r.bus_ports[i]
        utils = {name: busy / span for name, busy, _ in ports}
        out["buses"][b.name] = {
            "kind": b.kind,
            "utilization": max(utils.values()) if utils else 0.0,
            "frames": sum(n for _, _, n in ports),
            "ports": utils if len(ports) > 1 else {},
        }
    msgs = r.messages
    for i, x in enumerate(m.messages):
        mask = (msgs["message"] == i) & ((msgs["flags"] & MSG_LOST) == 0)
        st = r.message_stats[i]
        out["messages"][x.name] = {
            "sent": st["sent"],
            "delivered": int(mask.sum()),
            "lost": st["lost"],
            "overflows": st["overflows"],
            "latency": stats(msgs["delivered"][mask] - msgs["sent"][mask]),
        }
    ch = r.chains
    for i, c in enumerate(m.chains):
        mask = ch["chain"] == i
        out["chains"][c.name] = {"samples": int(mask.sum()), "latency": stats(ch["end"][mask] - ch["origin"][mask])}
    if r.control is not None:
        out["control"] = r.control
    if "ideal" in r.extra:
        out["ideal"] = r.extra["ideal"]
    notes: list[str] = []
    if m.plant is not None and r.timeseries is not None:
        for spec in m.plant.signal_metrics:
            lost = [s for s in (spec.signal, spec.reference) if isinstance(s, str) and s not in r.timeseries]
            if lost:
                notes.append(f"plant.metrics {spec.name or spec.signal!r}: no signal {lost[0]!r} was recorded; its metrics are null")
    out = finite_document(out, "", notes)
    out["warnings"] = list(r.warnings) + overruns + notes
    return out


def finite_document(doc: Any, path: str, notes: list[str]) -> Any:
    """``doc`` with every NaN or infinite float replaced by ``None`` (JSON has no NaN); a note
    per replacement, naming the key and the value, goes to ``notes``."""
    if isinstance(doc, dict):
        return {k: finite_document(v, f"{path}.{k}" if path else str(k), notes) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [finite_document(v, f"{path}[{i}]", notes) for i, v in enumerate(doc)]
    if isinstance(doc, (float, np.floating)) and not math.isfinite(doc):
        notes.append(f"{path} is {float(doc)!r}: written as null")
        return None
    return doc
