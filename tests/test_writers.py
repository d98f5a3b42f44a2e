"""The column-wise writers (jobs.csv, messages.csv, timeseries.csv, trace.json) byte for byte
against plain per-row reference writers (the formatters they replaced); the trace's window,
cut and size estimate; the Gantt chart's window slicing; the decimation of plotted series."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import simparc
from simparc.kernel.record import JOB_ABORTED, JOB_MISSED, JOB_UNFINISHED, MSG_LOST, MSG_OVERFLOW, NO_DEADLINE, finished
from simparc.output import columns
from simparc.output.files import JOB_COLUMNS, write_jobs_csv, write_messages_csv, write_timeseries_csv
from simparc.output.plots import decimate, window_rows
from simparc.output.trace import chrome_trace, trace_size, write_chrome_trace
from simparc.units import format_ns

from .conftest import ROOT, simulate

# ---------------------------------------------------------------------------- reference writers


def _s(ns: int) -> str:
    return format_ns(ns) if ns >= 0 else ""


def ref_jobs_csv(r: Any) -> bytes:
    tasks, cpus, j = r.task_names, r.cpu_names, r.jobs
    lines = [",".join(JOB_COLUMNS)]
    for t, k, c, core, rel, st, fin, dl, fl in zip(
        *(j[x].tolist() for x in ("task", "job", "cpu", "core", "release", "start", "finish", "deadline", "flags"))
    ):
        done = finished(fin, fl)
        lines.append(
            f"{tasks[t]},{k},{cpus[c]},{format_ns(rel)},{_s(st)},{format_ns(fin) if done else ''},"
            f"{format_ns(fin - rel) if done else ''},{format_ns(dl) if dl != NO_DEADLINE else ''},"
            f"{1 if fl & JOB_MISSED else 0},{1 if fl & JOB_UNFINISHED else 0},{1 if fl & JOB_ABORTED else 0},"
            f"{core if core >= 0 else ''}"
        )
    return ("\n".join(lines) + "\n").encode()


def ref_messages_csv(r: Any) -> bytes:
    m = r.messages
    names = [x.name for x in r.model.messages]
    order = np.lexsort((m["seq"], m["message"], m["sent"]))
    lines = ["message,seq,sent,tx_start,delivered,latency,lost,overflow"]
    for x, seq, sent, tx, dl, fl in zip(*(m[c][order].tolist() for c in ("message", "seq", "sent", "tx_start", "delivered", "flags"))):
        lines.append(
            f"{names[x]},{seq},{format_ns(sent)},{_s(tx)},{_s(dl)},{format_ns(dl - sent) if dl >= 0 else ''},"
            f"{1 if fl & MSG_LOST else 0},{1 if fl & MSG_OVERFLOW else 0}"
        )
    return ("\n".join(lines) + "\n").encode()


def ref_timeseries_csv(ts: dict[str, np.ndarray]) -> bytes:
    names = [n for n in ts if n != "t"]
    cols = [ts[n].tolist() for n in names]
    lines = [",".join(["t", *names])]
    for i, t in enumerate(ts["t"].tolist()):
        lines.append(format_ns(t) + "," + ",".join("" if v != v else repr(v) for v in (c[i] for c in cols)))
    return ("\n".join(lines) + "\n").encode()


def ref_trace_events(r: Any) -> Iterator[dict[str, Any]]:
    """The trace's events one by one, as the per-event writer produced them."""
    m = r.model
    tasks, irqs, msgs = r.task_names, [q.name for q in m.interrupts], [x.name for x in m.messages]
    yield {"ph": "M", "pid": 1, "name": "process_name", "args": {"name": "CPUs"}}
    yield {"ph": "M", "pid": 2, "name": "process_name", "args": {"name": "Buses"}}
    task_tid: dict[tuple[int, int], int] = {}
    isr_tid: dict[int, int] = {}
    for i, c in enumerate(m.cpus):
        cores = getattr(c, "cores", 1)
        for k in range(cores):
            task_tid[(i, k)] = tid = len(task_tid) + len(isr_tid)
            yield {
                "ph": "M",
                "pid": 1,
                "tid": tid,
                "name": "thread_name",
                "args": {"name": f"{c.name} tasks" if cores == 1 else f"{c.name} core {k}"},
            }
        isr_tid[i] = tid = len(task_tid) + len(isr_tid)
        yield {"ph": "M", "pid": 1, "tid": tid, "name": "thread_name", "args": {"name": f"{c.name} ISRs"}}
    port_tid: dict[tuple[int, int], int] = {}
    for b, ports in enumerate(r.bus_ports):
        for p, (name, _, _) in enumerate(ports):
            port_tid[(b, p)] = tid = len(port_tid)
            yield {
                "ph": "M",
                "pid": 2,
                "tid": tid,
                "name": "thread_name",
                "args": {"name": m.buses[b].name if len(ports) == 1 else f"{m.buses[b].name} {name}"},
            }
    s = r.segments
    for cpu, kind, owner, idx, start, end, core in zip(*(s[c].tolist() for c in ("cpu", "kind", "owner", "index", "start", "end", "core"))):
        if kind == 0:
            yield {
                "ph": "X",
                "pid": 1,
                "tid": task_tid[(cpu, core)],
                "name": tasks[owner],
                "ts": start / 1000.0,
                "dur": (end - start) / 1000.0,
                "args": {"job": idx},
            }
        else:
            yield {
                "ph": "X",
                "pid": 1,
                "tid": isr_tid[cpu],
                "name": irqs[owner],
                "ts": start / 1000.0,
                "dur": (end - start) / 1000.0,
                "args": {"n": idx},
            }
    f = r.bus_frames
    for b, p, msg, seq, frame, start, end in zip(*(f[c].tolist() for c in ("bus", "port", "message", "seq", "frame", "start", "end"))):
        yield {
            "ph": "X",
            "pid": 2,
            "tid": port_tid[(b, p)],
            "name": msgs[msg],
            "ts": start / 1000.0,
            "dur": (end - start) / 1000.0,
            "args": {"seq": seq, "frame": frame},
        }
    j = r.jobs
    missed = (j["flags"] & JOB_MISSED) != 0
    for t, k, cpu, core, fin in zip(*(j[c][missed].tolist() for c in ("task", "job", "cpu", "core", "finish"))):
        ts = (fin if fin >= 0 else r.end) / 1000.0
        yield {"ph": "i", "pid": 1, "tid": task_tid[(cpu, max(core, 0))], "name": f"miss {tasks[t]}#{k}", "ts": ts, "s": "t"}


def ref_trace_json(r: Any) -> bytes:
    events = ",".join(json.dumps(ev, separators=(",", ":")) for ev in ref_trace_events(r))
    meta = json.dumps({"model": r.model.name, "seed": r.seed, "truncated": False})
    return ('{"traceEvents":[' + events + '],"displayTimeUnit":"ns","otherData":' + meta + "}").encode()


# ---------------------------------------------------------------------------- models

# a multi-core CPU and an overloaded one with interrupts, a switched bus with two ports per way,
# deadline misses, aborted and unfinished jobs, jobs that never started
MIX = """
name: mix
duration: 60 ms
seed: 4
cpus:
  - {name: mc, scheduler: global_edf, cores: 3, context_switch: 7 us, migration: 3 us}
  - {name: b, scheduler: fixed_priority, context_switch: 1 us}
buses: [{name: eth, kind: switched, bandwidth: 100 Mbit/s, overhead: 2 us, propagation: 500 ns, switch_delay: 3 us}]
interrupts:
  - {name: tick, cpu: b, handler: 13 us, period: 777 us}
tasks:
  - {name: p, cpu: mc, period: 10 ms, wcet: 7 ms, execution_time: {distribution: uniform, min: 1 ms, max: 7 ms}}
  - {name: p2, cpu: mc, period: 3 ms, wcet: 2 ms}
  - {name: p3_long_name, cpu: mc, period: 5 ms, wcet: 4 ms, deadline: 4500 us}
  - {name: p4, cpu: mc, period: 1 ms, wcet: 300 us}
  - {name: q, cpu: b, period: 10 ms, wcet: 1 ms, priority: 1}
  - {name: q2, cpu: b, period: 2 ms, wcet: 1500 us, priority: 2, miss_policy: abort}
  - {name: slow, cpu: b, period: 40 ms, offset: 30 ms, wcet: 35 ms, priority: 3}
  - {name: late, cpu: b, period: 100 ms, offset: 59 ms, wcet: 1 ms, priority: 4}
messages:
  - {name: m, from: p, to: q, bus: eth, size: 125 B}
  - {name: n, from: q2, to: p2, bus: eth, size: 1250 B}
"""


@pytest.fixture(scope="module")
def mix() -> Any:
    return simulate(MIX)


@pytest.fixture(scope="module")
def loop() -> Any:
    return simparc.simulate(simparc.load(ROOT / "architecture" / "timing" / "integrator_delay_bus.yaml", ["duration=3s"]))


def test_the_mix_has_every_kind_of_row(mix: Any) -> None:
    fl = mix.jobs["flags"]
    for bit in (JOB_MISSED, JOB_ABORTED, JOB_UNFINISHED):
        assert ((fl & bit) != 0).any(), bit
    assert (mix.jobs["start"] < 0).any() and (mix.jobs["core"] > 0).any()
    assert (mix.segments["kind"] == 1).any() and len(mix.bus_frames["start"]) and len(mix.messages["seq"])


@pytest.mark.parametrize("name", ["mix", "loop"])
def test_writers_match_the_per_row_reference(name: str, request: pytest.FixtureRequest, tmp_path: Path) -> None:
    r = request.getfixturevalue(name)
    write_jobs_csv(r, tmp_path / "jobs.csv")
    write_messages_csv(r, tmp_path / "messages.csv")
    write_chrome_trace(r, tmp_path / "trace.json")
    assert (tmp_path / "jobs.csv").read_bytes() == ref_jobs_csv(r)
    assert (tmp_path / "messages.csv").read_bytes() == ref_messages_csv(r)
    assert (tmp_path / "trace.json").read_bytes() == ref_trace_json(r)
    if r.timeseries is not None:
        write_timeseries_csv(r.timeseries, tmp_path / "timeseries.csv")
        assert (tmp_path / "timeseries.csv").read_bytes() == ref_timeseries_csv(r.timeseries)


def test_chunks_of_different_widths_join_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # 13 s: whole seconds of one and two digits, job numbers of one to four
    r = simulate("""
    duration: 13 s
    cpus: [{name: c, scheduler: fixed_priority}]
    tasks:
      - {name: a, cpu: c, period: 7 ms, wcet: 1 ms, priority: 1}
      - {name: bb, cpu: c, period: 12 ms, wcet: 3 ms, priority: 2}
      - {name: ccc, cpu: c, period: 20 ms, wcet: 5 ms, priority: 3}
    """)
    monkeypatch.setattr(columns, "CHUNK_ROWS", 777)
    assert len(r.jobs["task"]) > 4 * 777
    write_jobs_csv(r, tmp_path / "jobs.csv")
    write_chrome_trace(r, tmp_path / "trace.json")
    assert (tmp_path / "jobs.csv").read_bytes() == ref_jobs_csv(r)
    assert (tmp_path / "trace.json").read_bytes() == ref_trace_json(r)


def test_empty_tables_write_headers_and_a_bare_trace(tmp_path: Path) -> None:
    r = simulate("duration: 1 ms\ncpus: [{name: c, scheduler: edf}]\n")
    write_jobs_csv(r, tmp_path / "jobs.csv")
    write_messages_csv(r, tmp_path / "messages.csv")
    write_chrome_trace(r, tmp_path / "trace.json")
    assert (tmp_path / "jobs.csv").read_bytes() == ref_jobs_csv(r) == (",".join(JOB_COLUMNS) + "\n").encode()
    assert (tmp_path / "messages.csv").read_bytes() == ref_messages_csv(r)
    assert (tmp_path / "trace.json").read_bytes() == ref_trace_json(r)


# ---------------------------------------------------------------------------- the trace's window, cut, size


def test_a_window_keeps_the_events_overlapping_it(mix: Any) -> None:
    a, b = 20_000_000, 25_000_000
    doc = chrome_trace(mix, window=(a, b))
    full = chrome_trace(mix)
    inside = [e for e in full["traceEvents"] if e["ph"] == "X" and e["ts"] * 1000 < b and (e["ts"] + e["dur"]) * 1000 > a]
    got = [e for e in doc["traceEvents"] if e["ph"] == "X"]
    assert got == inside
    assert any(e["ts"] * 1000 < a for e in got)  # a slice begun before the window is kept whole
    misses = [e for e in doc["traceEvents"] if e["ph"] == "i"]
    assert all(a <= e["ts"] * 1000 <= b for e in misses)
    assert doc["otherData"]["window_ns"] == [a, b] and doc["otherData"]["truncated"] is False


def test_max_events_cuts_in_order_and_says_so(mix: Any) -> None:
    full = [e for e in chrome_trace(mix)["traceEvents"] if e["ph"] != "M"]
    doc = chrome_trace(mix, max_events=100)
    cut = [e for e in doc["traceEvents"] if e["ph"] != "M"]
    assert cut == full[:100] and doc["otherData"]["truncated"] is True
    assert chrome_trace(mix, max_events=len(full))["otherData"]["truncated"] is False


@pytest.mark.parametrize("window", [None, (20_000_000, 25_000_000)])
def test_the_size_estimate_is_close_above_the_size(mix: Any, window: tuple[int, int] | None, tmp_path: Path) -> None:
    write_chrome_trace(mix, tmp_path / "t.json", window=window)
    size = (tmp_path / "t.json").stat().st_size
    assert size <= trace_size(mix, window) <= 1.25 * size


# ---------------------------------------------------------------------------- plots


def test_window_rows_finds_the_slices_overlapping_the_window() -> None:
    # group 0: [0, 10) [10, 30) [30, 31) [50, 90); group 1: [5, 100) [100, 101)
    start = np.array([0, 10, 30, 50, 5, 100])
    end = np.array([10, 30, 31, 90, 100, 101])
    group = np.array([0, 0, 0, 0, 1, 1])
    # [20, 60): [10, 30) starts before and ends inside, [50, 90) starts inside and ends after,
    # [5, 100) covers it; [0, 10) ends before, [100, 101) starts after
    assert window_rows(start, end, group, 20, 60).tolist() == [1, 2, 3, 4]
    assert window_rows(start, end, group, 10, 11).tolist() == [1, 4]  # ends are exclusive
    assert window_rows(start, end, group, 31, 50).tolist() == [4]
    rng = np.random.default_rng(3)
    for _ in range(200):
        g = np.sort(rng.integers(0, 3, 60))
        s = rng.integers(0, 1000, 60)
        order = np.lexsort((s, g))
        g, s = g[order], s[order]
        e = s + rng.integers(0, 200, 60)
        a = int(rng.integers(-50, 1100))
        b = a + int(rng.integers(1, 300))
        assert window_rows(s, e, g, a, b).tolist() == np.flatnonzero((e > a) & (s < b)).tolist()


def test_decimate_keeps_every_peak_in_order() -> None:
    n = 100_000
    t = np.arange(n, dtype=np.int64) * 10_000_000
    x = np.sin(np.arange(n) / 500.0)
    x[12_345] = 7.0  # a one-sample spike
    y = np.full(n, np.nan)
    y[::3] = np.arange(0, n, 3, dtype=float)
    d = decimate({"t": t, "x": x, "y": y}, buckets=1000)
    assert len(d["t"]) == 2000 and np.all(np.diff(d["t"]) >= 0)
    assert d["x"].max() == 7.0 and d["x"].min() == x.min()
    assert np.nanmax(d["y"]) == np.nanmax(y)
    # each bucket's two values are its extremes, in the order they occur
    k = n // 1000
    for i in (0, 123, 999):
        run = x[i * k : (i + 1) * k]
        lo, hi = int(np.argmin(run)), int(np.argmax(run))
        assert d["x"][2 * i : 2 * i + 2].tolist() == [run[min(lo, hi)], run[max(lo, hi)]]
    short = {"t": t[:10], "x": x[:10]}
    assert decimate(short) is short


def test_a_large_trace_is_announced_before_it_is_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from click.testing import CliRunner

    import simparc.output.trace as trace
    from simparc.cli import main

    minimal = str(ROOT / "architecture" / "timing" / "minimal.yaml")
    monkeypatch.setattr(trace, "TRACE_WARN_BYTES", 20_000)  # the minimal run's trace: about 90 kB
    res = CliRunner().invoke(main, ["run", minimal, "-o", str(tmp_path / "a"), "--no-plots"])
    assert res.exit_code == 0, res.output
    warned = [line for line in res.stderr.splitlines() if "trace.json" in line]
    assert len(warned) == 1 and warned[0].startswith("warning: trace.json will take about")
    assert "--window" in warned[0] and "--record" in warned[0]
    assert (tmp_path / "a" / "trace.json").stat().st_size > 20_000  # a warning, not a refusal
    # narrowed by a window, it is small: no warning
    res = CliRunner().invoke(main, ["run", minimal, "-o", str(tmp_path / "b"), "--no-plots", "--window", "0:100ms"])
    assert res.exit_code == 0 and "trace.json" not in res.stderr
    assert (tmp_path / "b" / "trace.json").stat().st_size < 20_000


def test_a_timeseries_without_signals_has_one_field_per_row_as_its_header(tmp_path):
    """A plant with nothing to record (no state, no input, no output): the time alone."""
    import csv

    from simparc.output.files import write_timeseries_csv

    write_timeseries_csv({"t": np.array([0, 100_000_000], dtype=np.int64)}, tmp_path / "ts.csv")
    rows = list(csv.reader((tmp_path / "ts.csv").open()))
    assert rows == [["t"], ["0.000000000"], ["0.100000000"]]
