"""Writer speed: the column-wise writers of ``simparc.output`` (jobs.csv, messages.csv,
timeseries.csv, trace.json) against the per-value loops they replaced (kept here, verbatim in
behaviour, as the baseline), in the same process.

Jobs and the trace are timed on ``architecture/timing/minimal.yaml`` (600 s by default: ~136,000
jobs); messages and the timeseries on ``architecture/auv_vortex.yaml`` (60 s by default). Each
writer's output is checked byte-for-byte against its baseline's before any time is reported.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import simparc
from simparc.kernel.record import JOB_ABORTED, JOB_MISSED, JOB_UNFINISHED, MSG_LOST, MSG_OVERFLOW, NO_DEADLINE, finished
from simparc.output.columns import chunks
from simparc.output.files import JOB_COLUMNS, write_jobs_csv, write_messages_csv, write_timeseries_csv
from simparc.output.trace import write_chrome_trace
from simparc.result import Result
from simparc.units import format_ns

ROOT = Path(__file__).resolve().parent.parent


def _s(ns: int) -> str:
    return format_ns(ns) if ns >= 0 else ""


def baseline_jobs_csv(r: Result, path: Path) -> None:
    """The per-value jobs writer (one f-string and ``format_ns`` calls per row)."""
    tasks, cpus = r.task_names, r.cpu_names
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(JOB_COLUMNS) + "\n")
        for part in chunks(r.jobs, ("task", "job", "cpu", "core", "release", "start", "finish", "deadline", "flags")):
            for t, k, c, core, rel, st, fin, dl, fl in zip(*part):
                done = finished(fin, fl)
                f.write(
                    f"{tasks[t]},{k},{cpus[c]},{format_ns(rel)},{_s(st)},{format_ns(fin) if done else ''},"
                    f"{format_ns(fin - rel) if done else ''},{format_ns(dl) if dl != NO_DEADLINE else ''},"
                    f"{1 if fl & JOB_MISSED else 0},{1 if fl & JOB_UNFINISHED else 0},{1 if fl & JOB_ABORTED else 0},"
                    f"{core if core >= 0 else ''}\n"
                )


def baseline_messages_csv(r: Result, path: Path) -> None:
    """The per-value messages writer."""
    m = r.messages
    names = [x.name for x in r.model.messages]
    order = np.lexsort((m["seq"], m["message"], m["sent"]))
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write("message,seq,sent,tx_start,delivered,latency,lost,overflow\n")
        cols = [m[c][order].tolist() for c in ("message", "seq", "sent", "tx_start", "delivered", "flags")]
        for x, seq, sent, tx, dl, fl in zip(*cols):
            ok = dl >= 0
            f.write(
                f"{names[x]},{seq},{format_ns(sent)},{_s(tx)},{_s(dl)},{format_ns(dl - sent) if ok else ''},"
                f"{1 if fl & MSG_LOST else 0},{1 if fl & MSG_OVERFLOW else 0}\n"
            )


def baseline_timeseries_csv(ts: dict[str, np.ndarray], path: Path) -> None:
    """The per-value timeseries writer."""
    names = [n for n in ts if n != "t"]
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(["t", *names]) + "\n")
        cols = [ts[n].tolist() for n in names]
        for i, t in enumerate(ts["t"].tolist()):
            f.write(format_ns(t) + "," + ",".join("" if v != v else repr(v) for v in (c[i] for c in cols)) + "\n")


def baseline_trace(r: Result, path: Path) -> None:
    """The per-event trace writer (a dict and a ``json.dumps`` call per event)."""
    m = r.model
    tasks, irqs, msgs = r.task_names, [q.name for q in m.interrupts], [x.name for x in m.messages]
    events: list[dict[str, Any]] = [
        {"ph": "M", "pid": 1, "name": "process_name", "args": {"name": "CPUs"}},
        {"ph": "M", "pid": 2, "name": "process_name", "args": {"name": "Buses"}},
    ]
    task_tid: dict[tuple[int, int], int] = {}
    isr_tid: dict[int, int] = {}
    for i, c in enumerate(m.cpus):
        cores = getattr(c, "cores", 1)
        for k in range(cores):
            task_tid[(i, k)] = tid = len(task_tid) + len(isr_tid)
            label = f"{c.name} tasks" if cores == 1 else f"{c.name} core {k}"
            events.append({"ph": "M", "pid": 1, "tid": tid, "name": "thread_name", "args": {"name": label}})
        isr_tid[i] = tid = len(task_tid) + len(isr_tid)
        events.append({"ph": "M", "pid": 1, "tid": tid, "name": "thread_name", "args": {"name": f"{c.name} ISRs"}})
    port_tid: dict[tuple[int, int], int] = {}
    for b, ports in enumerate(r.bus_ports):
        for p, (name, _, _) in enumerate(ports):
            port_tid[(b, p)] = tid = len(port_tid)
            label = m.buses[b].name if len(ports) == 1 else f"{m.buses[b].name} {name}"
            events.append({"ph": "M", "pid": 2, "tid": tid, "name": "thread_name", "args": {"name": label}})
    with open(path, "w", encoding="utf-8") as f:
        f.write('{"traceEvents":[' + ",".join(json.dumps(e, separators=(",", ":")) for e in events))
        for part in chunks(r.segments, ("cpu", "kind", "owner", "index", "start", "end", "core")):
            for cpu, kind, owner, idx, start, end, core in zip(*part):
                tid, name, args = (
                    (task_tid[(cpu, core)], tasks[owner], {"job": idx}) if kind == 0 else (isr_tid[cpu], irqs[owner], {"n": idx})
                )
                ev = {"ph": "X", "pid": 1, "tid": tid, "name": name, "ts": start / 1000.0, "dur": (end - start) / 1000.0, "args": args}
                f.write("," + json.dumps(ev, separators=(",", ":")))
        for part in chunks(r.bus_frames, ("bus", "port", "message", "seq", "frame", "start", "end")):
            for b, p, msg, seq, frame, start, end in zip(*part):
                ev = {"ph": "X", "pid": 2, "tid": port_tid[(b, p)], "name": msgs[msg], "ts": start / 1000.0, "dur": (end - start) / 1000.0}
                ev["args"] = {"seq": seq, "frame": frame}
                f.write("," + json.dumps(ev, separators=(",", ":")))
        j = r.jobs
        missed = (j["flags"] & JOB_MISSED) != 0
        for t, k, cpu, core, fin in zip(*(j[c][missed].tolist() for c in ("task", "job", "cpu", "core", "finish"))):
            ev = {
                "ph": "i",
                "pid": 1,
                "tid": task_tid[(cpu, max(core, 0))],
                "name": f"miss {tasks[t]}#{k}",
                "ts": (fin if fin >= 0 else r.end) / 1000.0,
                "s": "t",
            }
            f.write("," + json.dumps(ev, separators=(",", ":")))
        meta = {"model": m.name, "seed": r.seed, "truncated": False}
        f.write('],"displayTimeUnit":"ns","otherData":' + json.dumps(meta) + "}")


def best_time(fn: Callable[[Any, Path], None], arg: Any, path: Path, repeat: int) -> float:
    """The fastest of ``repeat`` calls ``fn(arg, path)``, in seconds."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn(arg, path)
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs-duration", default="600s", help="simulated time of the jobs model (default 600s)")
    ap.add_argument("--plant-duration", default="60s", help="simulated time of the AUV model (default 60s)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="60 s of the jobs model, 10 s of the AUV, 2 rounds (for CI)")
    args = ap.parse_args()
    if args.quick:
        args.jobs_duration, args.plant_duration, args.repeat = "60s", "10s", 2
    minimal = simparc.simulate(simparc.load(ROOT / "architecture/timing/minimal.yaml", [f"duration={args.jobs_duration}"]))
    auv = simparc.simulate(simparc.load(ROOT / "architecture/auv_vortex.yaml", [f"duration={args.plant_duration}"]))
    assert auv.timeseries is not None
    cases = [
        ("jobs.csv", f"minimal {args.jobs_duration}", baseline_jobs_csv, write_jobs_csv, minimal, len(minimal.jobs["task"])),
        ("trace.json", f"minimal {args.jobs_duration}", baseline_trace, write_chrome_trace, minimal, len(minimal.segments["start"])),
        ("messages.csv", f"auv_vortex {args.plant_duration}", baseline_messages_csv, write_messages_csv, auv, len(auv.messages["seq"])),
        (
            "timeseries.csv",
            f"auv_vortex {args.plant_duration}",
            baseline_timeseries_csv,
            write_timeseries_csv,
            auv.timeseries,
            len(auv.timeseries["t"]),
        ),
    ]
    print(f"python {platform.python_version()} ({sys.executable}), numpy {np.__version__}")
    print(f"{'file':<16}{'model':<20}{'rows':>9}{'baseline s':>12}{'column s':>10}{'ratio':>8}")
    with tempfile.TemporaryDirectory() as d:
        for name, model, old, new, arg, rows in cases:
            a, b = Path(d) / f"old_{name}", Path(d) / f"new_{name}"
            t_old = best_time(old, arg, a, args.repeat)
            t_new = best_time(new, arg, b, args.repeat)
            if a.read_bytes() != b.read_bytes():
                sys.exit(f"{name}: the column-wise writer's output differs from the baseline's")
            print(f"{name:<16}{model:<20}{rows:>9,}{t_old:>12.3f}{t_new:>10.3f}{t_old / t_new:>7.1f}x")
    print("outputs byte-identical to the baseline")


if __name__ == "__main__":
    main()
