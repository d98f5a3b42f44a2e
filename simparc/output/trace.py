"""Chrome trace-event export (opens in Perfetto or chrome://tracing): one track per CPU core for
tasks (``<cpu> tasks`` on a single-core CPU, ``<cpu> core <k>`` on a multi-core one), one per
CPU for its ISRs, one per bus port; instants for deadline misses.

The events have a fixed shape, so they are encoded a column at a time (``columns.records``),
byte for byte as ``json.dumps(event, separators=(",", ":"))`` writes them one by one (times in
microseconds as ``repr(ns / 1000.0)``), in chunks of rows (bounded memory). The whole run is
written unless a window narrows it (the events overlapping it) or ``max_events`` cuts it.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..kernel.record import JOB_MISSED
from ..result import Result
from .columns import Field, Names, Part, int_field, name_field, records, slices, us_field, write_records

__all__ = ["TRACE_WARN_BYTES", "chrome_trace", "trace_chunks", "trace_size", "trace_size_bound", "write_chrome_trace"]

#: a trace estimated larger than this is worth a warning before it is written
TRACE_WARN_BYTES = 1_000_000_000

Window = tuple[int, int] | None


def _dumps(ev: dict[str, Any]) -> str:
    return json.dumps(ev, separators=(",", ":"))


class _Tracks:
    """The trace's tracks (thread ids) and their metadata events."""

    def __init__(self, r: Result):
        m = r.model
        self.meta: list[dict[str, Any]] = [
            {"ph": "M", "pid": 1, "name": "process_name", "args": {"name": "CPUs"}},
            {"ph": "M", "pid": 2, "name": "process_name", "args": {"name": "Buses"}},
        ]
        cores = [getattr(c, "cores", 1) for c in m.cpus]
        self.task = np.full((len(m.cpus), max(cores, default=1)), -1, dtype=np.int64)  # (cpu, core) -> tid
        self.isr = np.full(max(len(m.cpus), 1), -1, dtype=np.int64)  # cpu -> tid
        tid = 0
        for i, c in enumerate(m.cpus):
            for k in range(cores[i]):
                self.task[i, k] = tid
                label = f"{c.name} tasks" if cores[i] == 1 else f"{c.name} core {k}"
                self.meta.append({"ph": "M", "pid": 1, "tid": tid, "name": "thread_name", "args": {"name": label}})
                tid += 1
            self.isr[i] = tid
            self.meta.append({"ph": "M", "pid": 1, "tid": tid, "name": "thread_name", "args": {"name": f"{c.name} ISRs"}})
            tid += 1
        self.flat = self.task.ravel()
        self.port = np.full((max(len(r.bus_ports), 1), max((len(p) for p in r.bus_ports), default=1)), -1, dtype=np.int64)
        tid = 0
        for b, ports in enumerate(r.bus_ports):
            for p, (name, _, _) in enumerate(ports):
                self.port[b, p] = tid
                label = m.buses[b].name if len(ports) == 1 else f"{m.buses[b].name} {name}"
                self.meta.append({"ph": "M", "pid": 2, "tid": tid, "name": "thread_name", "args": {"name": label}})
                tid += 1

    def task_tid(self, cpu: np.ndarray, core: np.ndarray) -> np.ndarray:
        """The task tracks' thread ids of (cpu, core) pairs (one lookup in the flattened table)."""
        if self.flat.size == 1:  # one cpu, one core: every slice on track 0's tid
            return np.take(self.flat, np.zeros(len(cpu), dtype=np.intp))
        return np.take(self.flat, cpu * self.task.shape[1] + core)


def _json_names(names: list[str]) -> list[str]:
    """Each name as a JSON string literal (quotes included)."""
    return [json.dumps(n) for n in names]


def _selection(r: Result, window: Window, segments: bool = True) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray, np.ndarray]:
    """The rows of the trace: segments and bus frames (indices in order, ``None`` for all rows),
    missed jobs (indices) and the misses' instants (``segments`` false: no segment rows)."""
    f, j = r.bus_frames, r.jobs
    missed = np.flatnonzero((j["flags"] & JOB_MISSED) != 0)
    fin = j["finish"][missed]
    when = np.where(fin >= 0, fin, r.end)
    if window is None:
        return None, None, missed, when
    a, b = window
    s = r.segments if segments else {"start": np.zeros(0, dtype=np.int64), "end": np.zeros(0, dtype=np.int64)}
    seg = np.flatnonzero((s["end"] > a) & (s["start"] < b))
    frames = np.flatnonzero((f["end"] > a) & (f["start"] < b))
    inside = (when >= a) & (when <= b)
    return seg, frames, missed[inside], when[inside]


def _count(table: dict[str, np.ndarray], rows: np.ndarray | None) -> int:
    return len(table["start"]) if rows is None else len(rows)


def _take(table: dict[str, np.ndarray], rows: np.ndarray | None, part: slice, *names: str) -> list[np.ndarray]:
    """The named columns at ``rows[part]`` (views when ``rows`` is all of them)."""
    at: slice | np.ndarray = part if rows is None else rows[part]
    return [table[c][at] for c in names]


def _pieces(r: Result, max_events: int | None, window: Window) -> Iterator[bytes | list[Part]]:
    """The trace document's pieces: text, or the parts of a chunk of events (``records``)."""
    tracks = _Tracks(r)
    seg, frames, missed, when = _selection(r, window)
    counts = [_count(r.segments, seg), _count(r.bus_frames, frames), len(missed)]
    truncated = max_events is not None and sum(counts) > max_events
    if max_events is not None:
        left = max_events
        for i, c in enumerate(counts):
            counts[i] = min(c, left)
            left -= counts[i]
    yield ('{"traceEvents":[' + ",".join(map(_dumps, tracks.meta))).encode("ascii")

    tasks = _json_names(r.task_names)
    irqs = _json_names([q.name for q in r.model.interrupts])
    task_names, owners = Names(tasks), Names(tasks + irqs)  # encoded once for all chunks
    keys = Names([',"args":{"job":', ',"args":{"n":'])
    s = r.segments
    for part in slices(counts[0]):
        kind, owner, cpu, core, start, end, index = _take(s, seg, part, "kind", "owner", "cpu", "core", "start", "end", "index")
        isr = kind != 0
        if isr.any():
            tid = np.where(isr, tracks.isr[cpu], tracks.task_tid(cpu, np.where(isr, 0, core)))
            name = name_field(owners, owner + isr * len(tasks))
            key: bytes | Field = name_field(keys, isr)
        else:
            tid, name, key = tracks.task_tid(cpu, core), name_field(task_names, owner), b',"args":{"job":'
        yield (
            [
                b',{"ph":"X","pid":1,"tid":',
                int_field(tid),
                b',"name":',
                name,
                b',"ts":',
                us_field(start),
                b',"dur":',
                us_field(end - start),
                key,
                int_field(index),
                b"}}",
            ]
        )
    f = r.bus_frames
    msgs = Names(_json_names([x.name for x in r.model.messages]))
    for part in slices(counts[1]):
        bus, port, msg, seq, frame, start, end = _take(f, frames, part, "bus", "port", "message", "seq", "frame", "start", "end")
        yield (
            [
                b',{"ph":"X","pid":2,"tid":',
                int_field(tracks.port[bus, port]),
                b',"name":',
                name_field(msgs, msg),
                b',"ts":',
                us_field(start),
                b',"dur":',
                us_field(end - start),
                b',"args":{"seq":',
                int_field(seq),
                b',"frame":',
                int_field(frame),
                b"}}",
            ]
        )
    j = r.jobs
    bare = Names([t[1:-1] for t in tasks])  # inside the miss event's name
    for part in slices(counts[2]):
        rows = missed[part]
        yield (
            [
                b',{"ph":"i","pid":1,"tid":',
                int_field(tracks.task[j["cpu"][rows], np.maximum(j["core"][rows], 0)]),
                b',"name":"miss ',
                name_field(bare, j["task"][rows]),
                b"#",
                int_field(j["job"][rows]),
                b'","ts":',
                us_field(when[part]),
                b',"s":"t"}',
            ]
        )
    meta: dict[str, Any] = {"model": r.model.name, "seed": r.seed, "truncated": truncated}
    if window is not None:
        meta["window_ns"] = [int(window[0]), int(window[1])]
    yield ('],"displayTimeUnit":"ns","otherData":' + json.dumps(meta) + "}").encode("ascii")


def trace_chunks(r: Result, max_events: int | None = None, window: Window = None) -> Iterator[bytes]:
    """The trace document (``{"traceEvents": [...], "displayTimeUnit": "ns", "otherData": ...}``)
    in pieces of bounded size: the execution slices, then the bus frames, then the deadline
    misses, at most ``max_events`` of them (``otherData.truncated`` tells); with ``window``
    (ns) only the events overlapping it."""
    for piece in _pieces(r, max_events, window):
        yield piece if isinstance(piece, bytes) else records(piece)


def write_chrome_trace(r: Result, path: Path, max_events: int | None = None, window: Window = None) -> None:
    """Write the trace document to ``path`` (see ``trace_chunks``), a chunk of events at a time."""
    with open(path, "wb") as f:
        for piece in _pieces(r, max_events, window):
            if isinstance(piece, bytes):
                f.write(piece)
            else:
                write_records(f, piece)


def chrome_trace(r: Result, max_events: int | None = None, window: Window = None) -> dict[str, Any]:
    """The trace document as a dict (``{"traceEvents": [...]}``; times in microseconds)."""
    return json.loads(b"".join(trace_chunks(r, max_events, window)))


def _digits_upper(x: np.ndarray, unit: int = 1) -> int:
    """Digits of the largest magnitude in ``x // unit`` (1 for an empty column)."""
    return len(str(max(abs(int(x.min())), abs(int(x.max()))) // unit)) if len(x) else 1


def _name_bytes(lengths: list[int], index: np.ndarray) -> int:
    """The total length of the names ``index`` points at."""
    if len(set(lengths)) <= 1:
        return len(index) * (lengths[0] if lengths else 0)
    return int(np.dot(np.bincount(index, minlength=len(lengths)), lengths))


def _largest(*columns: np.ndarray) -> int:
    """The largest value in the columns (0 when they are all empty)."""
    return max([int(c.max()) for c in columns if len(c)] + [0])


def trace_size_bound(r: Result) -> int:
    """A bound above ``trace_size(r)`` for the whole run, from the unsorted tables (no
    ``Result.segments``): every job row, recorded slice and ISR counted as a slice, each with the
    longest name and the digits of the largest time and index."""
    j, s, i = r.jobs, r.split_segments, r.isrs
    n = len(j["start"]) + len(s["start"]) + len(i["start"])
    if not n:
        return trace_size(r)
    names = _json_names(r.task_names) + _json_names([q.name for q in r.model.interrupts])
    us = len(str(_largest(j["finish"], s["end"], i["finish"]) // 1000)) + 4  # digits, point, decimals
    tid = len(str(sum(getattr(c, "cores", 1) + 1 for c in r.model.cpus)))
    index = len(str(_largest(j["job"], s["index"], i["seq"])))
    event = (
        len(',{"ph":"X","pid":1,"tid":,"name":,"ts":,"dur":,"args":{"job":}}') + 8 + tid + max(map(len, names), default=0) + 2 * us + index
    )
    # the bus frames and the deadline misses, as trace_size counts them, without the slices
    rest = trace_size(r, rows=False)
    return rest + n * event


def trace_size(r: Result, window: Window = None, rows: bool = True) -> int:
    """An estimate of the bytes of ``trace.json`` (slightly above the real size: the numbers of
    a table are counted with the digits of its largest), without encoding it; ``rows`` false:
    without the execution slices."""
    seg, frames, missed, when = _selection(r, window, rows)
    s, f, j = r.segments if rows else None, r.bus_frames, r.jobs
    total = 200 + 80 * (len(r.task_names) + len(r.model.interrupts) + sum(len(p) for p in r.bus_ports))  # metadata
    n = _count(s, seg) if s is not None else 0
    if n:
        assert s is not None
        start, end, owner, kind, index = _take(s, seg, slice(None), "start", "end", "owner", "kind", "index")
        names = [len(x) for x in _json_names(r.task_names) + _json_names([q.name for q in r.model.interrupts])]
        total += _name_bytes(names, owner + (kind != 0) * len(r.task_names) if r.model.interrupts else owner)
        total += n * (len(',{"ph":"X","pid":1,"tid":,"name":,"ts":.,"dur":.,"args":{"job":}}') + 8)
        total += n * (_digits_upper(start, 1000) + _digits_upper(end - start, 1000) + _digits_upper(index))
    n = _count(f, frames)
    if n:
        start, end, msg, seq = _take(f, frames, slice(None), "start", "end", "message", "seq")
        total += _name_bytes([len(x) for x in _json_names([m.name for m in r.model.messages])], msg)
        total += n * (len(',{"ph":"X","pid":2,"tid":,"name":,"ts":.,"dur":.,"args":{"seq":,"frame":}}') + 9)
        total += n * (_digits_upper(start, 1000) + _digits_upper(end - start, 1000) + _digits_upper(seq))
    if len(missed):
        total += _name_bytes([len(x) for x in r.task_names], j["task"][missed])
        total += len(missed) * (len(',{"ph":"i","pid":1,"tid":,"name":"miss #","ts":.,"s":"t"}') + 5)
        total += len(missed) * (_digits_upper(j["job"][missed]) + _digits_upper(when, 1000))
    return total
