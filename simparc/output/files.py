"""The output folder of a run: ``summary.json``, ``jobs.csv``, ``messages.csv``, ``trace.json``
and plots, written into a temporary folder that replaces the target only once complete, so a
failed or interrupted write never leaves a half-written folder behind."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..kernel.record import JOB_ABORTED, JOB_MISSED, JOB_UNFINISHED, MSG_LOST, MSG_OVERFLOW, NO_DEADLINE, finished
from ..result import Result
from ..units import format_ns
from .columns import chunks
from .folder import atomic_folder
from .trace import write_chrome_trace

__all__ = ["JOB_COLUMNS", "atomic_folder", "chunks", "write_jobs_csv", "write_messages_csv", "write_run"]

JOB_COLUMNS = ("task", "job", "cpu", "release", "start", "finish", "response_time", "deadline", "missed", "unfinished", "aborted", "core")


def _s(ns: int) -> str:
    return format_ns(ns) if ns >= 0 else ""


def write_jobs_csv(r: Result, path: Path) -> None:
    """One row per job; times in exact decimal seconds; ``core``: the core the job finished on
    (or last ran on; 0 on single-core CPUs, empty if it never ran)."""
    tasks = r.task_names
    cpus = r.cpu_names
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(JOB_COLUMNS) + "\n")
        for part in chunks(r.jobs, ("task", "job", "cpu", "core", "release", "start", "finish", "deadline", "flags")):
            f.writelines(_job_rows(tasks, cpus, part))


def _job_rows(tasks: list[str], cpus: list[str], part: tuple[list[int], ...]) -> Iterator[str]:
    for t, k, c, core, rel, st, fin, dl, fl in zip(*part):
        done = finished(fin, fl)
        yield (
            f"{tasks[t]},{k},{cpus[c]},{format_ns(rel)},{_s(st)},{format_ns(fin) if done else ''},"
            f"{format_ns(fin - rel) if done else ''},{format_ns(dl) if dl != NO_DEADLINE else ''},"
            f"{1 if fl & JOB_MISSED else 0},{1 if fl & JOB_UNFINISHED else 0},{1 if fl & JOB_ABORTED else 0},{core if core >= 0 else ''}\n"
        )


def write_messages_csv(r: Result, path: Path) -> None:
    """One row per message instance sent."""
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


def write_timeseries_csv(ts: dict[str, np.ndarray], path: Path) -> None:
    """The plant's timeseries: t in exact seconds, then every recorded signal (SI units)."""
    names = [n for n in ts if n != "t"]
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(["t", *names]) + "\n")
        cols = [ts[n].tolist() for n in names]
        for i, t in enumerate(ts["t"].tolist()):
            f.write(format_ns(t) + "," + ",".join("" if v != v else repr(v) for v in (c[i] for c in cols)) + "\n")


def summary_json(r: Result) -> str:
    """The summary document as JSON text."""
    return json.dumps(r.summary, indent=2, allow_nan=False) + "\n"


def write_run(
    r: Result,
    out: Path,
    plots: bool = True,
    window: tuple[int, int] | None = None,
    extra: Callable[[Path], Any] | None = None,
    force: bool = False,
    inputs: Iterable[Path] = (),
) -> list[Path]:
    """Write every output of a run into ``out`` (replaced atomically); the files written.

    ``out`` is replaced only if simparc made it (see ``output.folder``), or with ``force``.
    """
    with atomic_folder(out, "run", force, inputs) as tmp:
        (tmp / "summary.json").write_text(summary_json(r), encoding="utf-8")
        write_jobs_csv(r, tmp / "jobs.csv")
        write_messages_csv(r, tmp / "messages.csv")
        write_chrome_trace(r, tmp / "trace.json")
        if r.timeseries is not None:
            write_timeseries_csv(r.timeseries, tmp / "timeseries.csv")
        if plots:
            from .plots import gantt, plant_figures

            gantt(r, tmp / "gantt.png", window)
            plant_figures(r, tmp)
        if extra is not None:
            extra(tmp)
        names = sorted(p.name for p in tmp.iterdir() if not p.name.startswith("."))
    return [out / n for n in names]
