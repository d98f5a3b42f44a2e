"""The output folder of a run: ``summary.json``, ``jobs.csv``, ``messages.csv``, ``trace.json``
and plots, written into a temporary folder that replaces the target only once complete, so a
failed or interrupted write never leaves a half-written folder behind."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..kernel.record import JOB_ABORTED, JOB_MISSED, JOB_UNFINISHED, MSG_LOST, MSG_OVERFLOW, NO_DEADLINE, finished
from ..result import Result
from .columns import Names, chunks, float_field, int_field, name_field, ns_field, slices, write_records
from .folder import atomic_folder
from .trace import write_chrome_trace

__all__ = ["JOB_COLUMNS", "atomic_folder", "chunks", "csv_header", "not_recorded", "write_jobs_csv", "write_messages_csv", "write_run"]

JOB_COLUMNS = ("task", "job", "cpu", "release", "start", "finish", "response_time", "deadline", "missed", "unfinished", "aborted", "core")


def _flag_table(bits: tuple[int, ...], before: str, after: str) -> list[str]:
    """The text of every combination of the flag ``bits`` (index: ``flags & sum(bits)``), each
    written ``0`` or ``1`` in order between ``before`` and ``after``."""
    return [before + ",".join("1" if i & b else "0" for b in bits) + after for i in range(sum(bits) + 1)]


def write_jobs_csv(r: Result, path: Path) -> None:
    """One row per job; times in exact decimal seconds; ``core``: the core the job finished on
    (or last ran on; 0 on single-core CPUs, empty if it never ran). Formatted a column at a
    time (``columns``), written in blocks of rows."""
    j = r.jobs
    # the separators ride with the names, so the padding of a name and of the number after it
    # is one run of zero bytes
    tasks = Names([t + "," for t in r.task_names])
    cpus = Names(["," + c + "," for c in r.cpu_names])
    flags = Names(_flag_table((JOB_MISSED, JOB_UNFINISHED, JOB_ABORTED), ",", ","))
    mask = JOB_MISSED | JOB_UNFINISHED | JOB_ABORTED
    with open(path, "wb") as f:
        f.write((",".join(JOB_COLUMNS) + "\n").encode("utf-8"))
        for s in slices(len(j["task"])):
            rel, st, fin, dl, fl, core = (j[c][s] for c in ("release", "start", "finish", "deadline", "flags", "core"))
            undone = ~finished(fin, fl)
            write_records(
                f,
                [
                    name_field(tasks, j["task"][s]),
                    int_field(j["job"][s]),
                    name_field(cpus, j["cpu"][s]),
                    ns_field(rel),
                    b",",
                    ns_field(st, st < 0),
                    b",",
                    ns_field(fin, undone),
                    b",",
                    ns_field(fin - rel, undone),
                    b",",
                    ns_field(dl, dl == NO_DEADLINE),
                    name_field(flags, fl & mask),
                    int_field(core, core < 0),
                    b"\n",
                ],
            )


def write_messages_csv(r: Result, path: Path) -> None:
    """One row per message instance sent, ordered by send time, message, sequence number."""
    m = r.messages
    names = Names([x.name + "," for x in r.model.messages])
    flags = Names(_flag_table((MSG_LOST, MSG_OVERFLOW), ",", "\n"))
    order = np.lexsort((m["seq"], m["message"], m["sent"]))
    with open(path, "wb") as f:
        f.write(b"message,seq,sent,tx_start,delivered,latency,lost,overflow\n")
        for s in slices(len(order)):
            msg, seq, sent, tx, dl, fl = (m[c][order[s]] for c in ("message", "seq", "sent", "tx_start", "delivered", "flags"))
            lost = dl < 0
            write_records(
                f,
                [
                    name_field(names, msg),
                    int_field(seq),
                    b",",
                    ns_field(sent),
                    b",",
                    ns_field(tx, tx < 0),
                    b",",
                    ns_field(dl, lost),
                    b",",
                    ns_field(dl - sent, lost),
                    name_field(flags, fl & (MSG_LOST | MSG_OVERFLOW)),
                ],
            )


def write_timeseries_csv(ts: dict[str, np.ndarray], path: Path) -> None:
    """The plant's timeseries: t in exact seconds, then every recorded signal (SI units; a NaN
    sample is an empty field)."""
    names = [n for n in ts if n != "t"]
    with open(path, "wb") as f:
        f.write(csv_header(["t", *names]))
        for s in slices(len(ts["t"])):
            parts: list[bytes | np.ndarray] = [ns_field(ts["t"][s])]
            for n in names:
                parts += [b",", float_field(ts[n][s])]
            write_records(f, [*parts, b"\n"])  # with no signals, each row is its time, as the header is t


def csv_header(names: Iterable[str]) -> bytes:
    """A CSV header line (UTF-8): each name quoted as CSV requires (only one with a comma, a
    quote or a line break; a quote doubled), ordinary names as they are."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n", quoting=csv.QUOTE_MINIMAL).writerow(names)
    return buf.getvalue().encode("utf-8")


def summary_json(r: Result) -> str:
    """The summary document as JSON text."""
    return json.dumps(r.summary, indent=2, allow_nan=False) + "\n"


def not_recorded(r: Result) -> dict[str, str]:
    """The outputs ``write_run`` leaves out because the run did not record what they need
    (``Result.recorded``): file name -> what is missing."""
    out = {}
    if r.recorded == "none":
        out["jobs.csv"] = "no job rows"
    if r.recorded != "all":
        out["trace.json"] = out["gantt.png"] = "no execution slices"
    return out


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
    The outputs that need what the run did not record are left out (``not_recorded``).
    """
    skip = not_recorded(r)
    with atomic_folder(out, "run", force, inputs) as tmp:
        (tmp / "summary.json").write_text(summary_json(r), encoding="utf-8")
        if "jobs.csv" not in skip:
            write_jobs_csv(r, tmp / "jobs.csv")
        write_messages_csv(r, tmp / "messages.csv")
        if "trace.json" not in skip:
            write_chrome_trace(r, tmp / "trace.json", window=window)
        if r.timeseries is not None:
            write_timeseries_csv(r.timeseries, tmp / "timeseries.csv")
        if plots:
            from .plots import gantt, plant_figures

            if "gantt.png" not in skip:
                gantt(r, tmp / "gantt.png", window)
            plant_figures(r, tmp)
            from .signals import signals_figure

            signals_figure(r, tmp)
        if extra is not None:
            extra(tmp)
        names = sorted(p.name for p in tmp.iterdir() if not p.name.startswith("."))
    return [out / n for n in names]
