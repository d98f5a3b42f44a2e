"""Timing metrics of a ``Result``: the ``summary.json`` document.

Times are in seconds (floats); the exact nanosecond values stay in the tables. ``p99`` is the
nearest-rank 99th percentile, so it is always an observed value. A run that kept no job rows
(``record="none"``) reports its per-task figures from the tally made during the run: the same
counts, misses, min and max, means from exact sums, and no p99 (null, with a note).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from .collector import paused
from .kernel.record import JOB_ABORTED, JOB_MISSED, JOB_UNFINISHED, MSG_IN_FLIGHT, MSG_LOST, finished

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
    #: what the run kept ("all", "jobs", "none"); with "none", the per-task figures' tally
    recorded: str
    job_tally: Any


def stats(values_ns: np.ndarray, p99: bool = True) -> dict[str, float | None]:
    """min/mean/max(/p99) in seconds of a sample of ns durations; ``None`` for an empty sample.

    No sort: min and max are reductions, p99 a partition (the same order statistic), and the
    mean is the sorted sample's mean whenever every partial sum is an exact float (below 2^53,
    so the order of the sum changes nothing); a larger sample is sorted first, as before."""
    v = np.asarray(values_ns)
    keys = ("min", "mean", "max", "p99") if p99 else ("min", "mean", "max")
    if v.size == 0:
        return {k: None for k in keys}
    lo, hi = int(v.min()), int(v.max())
    exact = max(abs(lo), abs(hi)) * v.size < 2**53
    out: dict[str, float | None] = {"min": lo / 1e9, "mean": float((v if exact else np.sort(v)).mean()) / 1e9, "max": hi / 1e9}
    if p99:
        k = max(0, math.ceil(0.99 * v.size) - 1)
        out["p99"] = int(np.partition(v, k)[k]) / 1e9
    return out


#: the summary's note on a run that kept no job rows
NONE_NOTE = (
    "record none: no job rows were kept; per-task counts, misses and response-time min and max are "
    "exact, means are the exact sums over the counts, response_time.p99 is null"
)

#: rows per slice when the job columns are read piecewise (bounded temporaries)
_SLICE = 1 << 20


def _task_figures(r: RunTables) -> list[dict[str, Any]]:
    """Per task: completed, response_time, response_jitter, start_latency, deadline_misses,
    unfinished, aborted; from the job rows a slice at a time (the only whole-size temporaries
    are one task's sorted sample), or from the run's tally when it kept no job rows."""
    tally = r.job_tally
    out: list[dict[str, Any]] = []
    if tally is not None:
        for i in range(len(r.model.tasks)):
            resp, lat = tally.response[i], tally.start_latency[i]
            out.append(
                {
                    "completed": resp.count,
                    "response_time": _tally_stats(resp, p99=True),
                    "response_jitter": (resp.max - resp.min) / 1e9 if resp.count else None,
                    "start_latency": _tally_stats(lat, p99=False),
                    "deadline_misses": tally.misses[i],
                    "unfinished": tally.unfinished[i],
                    "aborted": tally.aborted[i],
                }
            )
        return out
    jobs = r.jobs
    task, release, start, finish, flags = (jobs[c] for c in ("task", "release", "start", "finish", "flags"))
    n = task.size
    if n <= _SLICE:
        return _few_rows_task_figures(len(r.model.tasks), task, release, start, finish, flags)
    if len(r.model.tasks) * n > _GROUPED:
        return _grouped_task_figures(len(r.model.tasks), task, release, start, finish, flags)
    parts = [slice(a, min(a + _SLICE, n)) for a in range(0, n, _SLICE)]
    for i in range(len(r.model.tasks)):
        counts = {"done": 0, "started": 0, "missed": 0, "unfinished": 0, "aborted": 0}
        for s in parts:
            mine = task[s] == i
            f = flags[s][mine]
            counts["done"] += int(finished(finish[s][mine], f).sum())
            counts["started"] += int((start[s][mine] >= 0).sum())
            counts["missed"] += int(((f & JOB_MISSED) != 0).sum())
            counts["unfinished"] += int(((f & JOB_UNFINISHED) != 0).sum())
            counts["aborted"] += int(((f & JOB_ABORTED) != 0).sum())
        resp = np.empty(counts["done"], dtype=np.int64)
        at = 0
        for s in parts:
            sel = (task[s] == i) & finished(finish[s], flags[s])
            k = int(sel.sum())
            resp[at : at + k] = finish[s][sel] - release[s][sel]
            at += k
        figures: dict[str, Any] = {
            "completed": counts["done"],
            "response_time": stats(resp),
            "response_jitter": (int(resp.max() - resp.min()) / 1e9) if resp.size else None,
        }
        del resp
        lat = np.empty(counts["started"], dtype=np.int64)
        at = 0
        for s in parts:
            sel = (task[s] == i) & (start[s] >= 0)
            k = int(sel.sum())
            lat[at : at + k] = start[s][sel] - release[s][sel]
            at += k
        figures["start_latency"] = stats(lat, p99=False)
        del lat
        figures["deadline_misses"] = counts["missed"]
        figures["unfinished"] = counts["unfinished"]
        figures["aborted"] = counts["aborted"]
        out.append(figures)
    return out


def _rows_of(key: np.ndarray, groups: int) -> Any:
    """``rows(i)``: the rows of a table whose ``key`` column is ``i``, as indices in table order;
    linear in the table's size however many groups there are (one stable sort, then slices)."""
    order = np.argsort(key, kind="stable")
    bounds = np.searchsorted(key[order], np.arange(groups + 1))
    return lambda i: order[bounds[i] : bounds[i + 1]]


#: above this many (tasks x job rows), the rows are grouped by task once instead of a pass per task
_GROUPED = 50_000_000


#: up to this many tasks, ``_few_rows_task_figures`` picks each task's rows by a mask
_MASKED = 8


def _few_rows_task_figures(
    tasks: int, task: np.ndarray, release: np.ndarray, start: np.ndarray, finish: np.ndarray, flags: np.ndarray
) -> list[dict[str, Any]]:
    """``_task_figures`` for at most ``_SLICE`` rows: the response times and start latencies of
    all rows computed at once, then each task's picked by a mask (up to ``_MASKED`` tasks) or by
    one stable sort of the task column (a radix sort on 16 bits below 2^15 tasks); the flags
    counted per task over the rows that have any. The order of a task's sample changes none of
    its figures (see ``stats``)."""
    done = finished(finish, flags)
    started = start >= 0
    resp_all, lat_all = finish - release, start - release
    if tasks <= _MASKED:
        mine = [task == i for i in range(tasks)]
        responses = [resp_all[done & m] for m in mine]
        latencies = [lat_all[started & m] for m in mine]
    else:

        def by_task(values: np.ndarray, rows: np.ndarray) -> list[np.ndarray]:
            key = task[rows]
            order = np.argsort(key.astype(np.int16) if tasks < 2**15 else key, kind="stable")
            bounds = np.concatenate(([0], np.cumsum(np.bincount(key, minlength=tasks)))).tolist()
            grouped = values[rows][order]
            return [grouped[bounds[i] : bounds[i + 1]] for i in range(tasks)]

        responses, latencies = by_task(resp_all, done), by_task(lat_all, started)
    bits = JOB_MISSED | JOB_ABORTED | JOB_UNFINISHED
    flagged = np.flatnonzero(flags & bits)
    fl, ft = flags[flagged], task[flagged]
    per_flag = {b: np.bincount(ft[(fl & b) != 0], minlength=tasks).tolist() for b in (JOB_MISSED, JOB_ABORTED, JOB_UNFINISHED)}
    out: list[dict[str, Any]] = []
    for i in range(tasks):
        resp = responses[i]
        out.append(
            {
                "completed": int(resp.size),
                "response_time": stats(resp),
                "response_jitter": (int(resp.max() - resp.min()) / 1e9) if resp.size else None,
                "start_latency": stats(latencies[i], p99=False),
                "deadline_misses": per_flag[JOB_MISSED][i],
                "unfinished": per_flag[JOB_UNFINISHED][i],
                "aborted": per_flag[JOB_ABORTED][i],
            }
        )
    return out


def _grouped_task_figures(
    tasks: int, task: np.ndarray, release: np.ndarray, start: np.ndarray, finish: np.ndarray, flags: np.ndarray
) -> list[dict[str, Any]]:
    """``_task_figures`` for many tasks: the rows grouped by task with one stable sort (the
    same figures; a temporary of one index per row)."""
    order = np.argsort(task, kind="stable")
    bounds = np.searchsorted(task[order], np.arange(tasks + 1))
    out: list[dict[str, Any]] = []
    for i in range(tasks):
        idx = order[bounds[i] : bounds[i + 1]]
        rel, st, fin, fl = release[idx], start[idx], finish[idx], flags[idx]
        done = finished(fin, fl)
        resp = fin[done] - rel[done]
        lat = st[st >= 0] - rel[st >= 0]
        out.append(
            {
                "completed": int(done.sum()),
                "response_time": stats(resp),
                "response_jitter": (int(resp.max() - resp.min()) / 1e9) if resp.size else None,
                "start_latency": stats(lat, p99=False),
                "deadline_misses": int(((fl & JOB_MISSED) != 0).sum()),
                "unfinished": int(((fl & JOB_UNFINISHED) != 0).sum()),
                "aborted": int(((fl & JOB_ABORTED) != 0).sum()),
            }
        )
    return out


def _tally_stats(s: Any, p99: bool) -> dict[str, float | None]:
    """``stats`` of a tallied sample (``kernel.tally.Stat``): exact min, max and mean (the
    exact sum over the count, rounded once); no p99 (None): the values were not kept."""
    if not s.count:
        return {k: None for k in (("min", "mean", "max", "p99") if p99 else ("min", "mean", "max"))}
    out: dict[str, float | None] = {"min": s.min / 1e9, "mean": s.mean / 1e9, "max": s.max / 1e9}
    if p99:
        out["p99"] = None
    return out


def summarize(r: RunTables) -> dict[str, Any]:
    """Per task, CPU, interrupt, bus, message and chain metrics, plus the run's identity (the
    cyclic collector paused meanwhile: ``collector.paused``)."""
    with paused():
        return _summarize(r)


def _summarize(r: RunTables) -> dict[str, Any]:
    m = r.model
    end = r.end
    span = max(end, 1)  # a run stopped at t = 0 has no time to be busy in
    out: dict[str, Any] = {
        "name": m.name,
        "seed": r.seed,
        "duration": end / 1e9,
        "complete": r.extra.get("complete", True),
        **({"incomplete": r.extra["incomplete"]} if "incomplete" in r.extra else {}),
        **({"cosim": r.extra["cosim"]} if "cosim" in r.extra else {}),
        **({"recorded": r.recorded} if r.recorded != "all" else {}),
        "tasks": {},
        "cpus": {},
        "interrupts": {},
        "buses": {},
        "messages": {},
        "chains": {},
    }
    overruns: list[str] = [NONE_NOTE] if r.job_tally is not None else []  # notes on the tasks
    per_task = _task_figures(r)
    for i, t in enumerate(m.tasks):
        st = r.task_stats[i]
        out["tasks"][t.name] = {"cpu": t.cpu, "jobs": st["released"], **per_task[i], "skipped": st["skipped"]}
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
    irq_rows = _rows_of(isrs["irq"], len(m.interrupts))
    for i, q in enumerate(m.interrupts):
        rows = irq_rows(i)
        out["interrupts"][q.name] = {
            "raised": r.irq_counts[i],
            "served": int(rows.size),
            "latency": stats(isrs["start"][rows] - isrs["raised"][rows], p99=False),
            "response_time": stats(isrs["finish"][rows] - isrs["raised"][rows], p99=False),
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
    msg_rows = _rows_of(msgs["message"], len(m.messages))
    for i, x in enumerate(m.messages):
        rows = msg_rows(i)
        rows = rows[(msgs["flags"][rows] & (MSG_LOST | MSG_IN_FLIGHT)) == 0]
        st = r.message_stats[i]
        out["messages"][x.name] = {
            "sent": st["sent"],
            "delivered": int(rows.size),
            "lost": st["lost"],
            "overflows": st["overflows"],
            "in_flight": st.get("in_flight", 0),
            "latency": stats(msgs["delivered"][rows] - msgs["sent"][rows]),
        }
    ch = r.chains
    chain_rows = _rows_of(ch["chain"], len(m.chains))
    for i, c in enumerate(m.chains):
        rows = chain_rows(i)
        out["chains"][c.name] = {"samples": int(rows.size), "latency": stats(ch["end"][rows] - ch["origin"][rows])}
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
    replaced: dict[str, str] = {}
    out = finite_document(out, "", notes, replaced)
    if replaced:  # what JSON cannot hold, by path, as text: "inf", "-inf", "nan"
        out["nonfinite"] = replaced
    out["warnings"] = list(r.warnings) + overruns + notes
    return out


def finite_document(doc: Any, path: str, notes: list[str], replaced: dict[str, str] | None = None) -> Any:
    """``doc`` with every NaN or infinite float replaced by ``None`` (JSON has no NaN); a note
    per replacement, naming the key and the value, goes to ``notes``, and the value as text
    (``inf``, ``-inf``, ``nan``) to ``replaced`` by its path."""
    if isinstance(doc, dict):
        return {k: finite_document(v, f"{path}.{k}" if path else str(k), notes, replaced) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [finite_document(v, f"{path}[{i}]", notes, replaced) for i, v in enumerate(doc)]
    if isinstance(doc, (float, np.floating)) and not math.isfinite(doc):
        notes.append(f"{path} is {float(doc)!r}: written as null")
        if replaced is not None:
            replaced[path] = repr(float(doc))
        return None
    return doc
