"""Terminal rendering (rich tables) of results and analyses, for the CLI."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .docpath import value_at
from .units import human_ns

__all__ = ["print_analysis", "print_summary"]


def _console() -> Console:
    con = Console()
    return con if con.is_terminal else Console(width=160)


#: rows a terminal table shows at most: a larger model's table shows its worst rows (the
#: criterion named in the caption); every row is in summary.json
TABLE_ROWS = 30


def _rows(
    items: dict[str, Any], what: str, worst: Callable[[Any], tuple], criterion: str, where: str = "summary.json"
) -> tuple[list[tuple[str, Any]], str | None]:
    """The rows of a table (all, in the model's order, up to ``TABLE_ROWS``; else the worst
    first by ``worst``, the model's order among equals) and its caption (``None``: all shown;
    ``where``: where every row is)."""
    rows = list(items.items())
    if len(rows) <= TABLE_ROWS:
        return rows, None
    rows = sorted(rows, key=lambda kv: worst(kv[1]), reverse=True)[:TABLE_ROWS]
    return rows, f"{TABLE_ROWS} of {len(items):,} {what} shown, {criterion} first; all of them in {where}"


def _table(title: str, caption: str | None = None) -> Table:
    return Table(title=title, title_justify="left", caption=caption, caption_justify="left")


def _num(x: float | None) -> float:
    return -1.0 if x is None else x


def _t(seconds: float | None) -> str:
    return "-" if seconds is None else human_ns(seconds * 1e9)


def print_summary(r: Any, folder: Path, wall: float) -> None:
    """The run's summary: tasks, CPUs, interrupts, buses, messages, chains."""
    con = _console()
    s = r.summary
    jobs = sum(t["jobs"] for t in s["tasks"].values())
    con.print(
        f"[bold]{s['name']}[/]: {s['duration']:g} s simulated in {wall:.2f} s wall ({jobs / max(wall, 1e-9):,.0f} jobs/s), seed {s['seed']}"
    )
    stop = s.get("incomplete")
    if stop is not None:  # the error itself is the last line (stderr): say so before the tables
        con.print(f"[bold red]stopped early at t = {stop['at']:.6f} s[/]: the tables cover the run until then; the error is below")
    if s["tasks"]:
        rows, caption = _rows(
            s["tasks"],
            "tasks",
            lambda v: (v["deadline_misses"] + v["unfinished"] + v["aborted"] + v["skipped"], _num(v["response_time"]["max"])),
            "the most misses, unfinished, aborted or skipped jobs, then the longest response",
        )
        t = _table("tasks", caption)
        for col in ("task", "cpu", "jobs", "R min", "R mean", "R max", "R p99", "misses", "unfinished"):
            t.add_column(col, justify="left" if col in ("task", "cpu") else "right")
        for name, v in rows:
            rt = v["response_time"]
            miss = v["deadline_misses"]
            extra = [f"{v['skipped']} skipped"] if v["skipped"] else []
            extra += [f"{v['aborted']} aborted"] if v["aborted"] else []
            t.add_row(
                name,
                v["cpu"],
                str(v["jobs"]),
                _t(rt["min"]),
                _t(rt["mean"]),
                _t(rt["max"]),
                _t(rt["p99"]),
                (f"[red]{miss}[/]" if miss else "0") + (f" ({', '.join(extra)})" if extra else ""),
                str(v["unfinished"]),
            )
        con.print(t)
    rows, caption = _rows(s["cpus"], "cpus", lambda v: (v["utilization"],), "the most utilized")
    t = _table("cpus", caption)
    for col in ("cpu", "utilization", "tasks", "ISRs", "switches", "preemptions"):
        t.add_column(col, justify="left" if col == "cpu" else "right")
    for name, v in rows:
        t.add_row(
            name,
            f"{v['utilization']:.1%}",
            f"{v['task_utilization']:.1%}",
            f"{v['isr_utilization']:.1%}",
            str(v["context_switches"]),
            str(v["preemptions"]),
        )
    con.print(t)
    if s["interrupts"]:
        rows, caption = _rows(s["interrupts"], "interrupts", lambda v: (_num(v["response_time"]["max"]),), "the longest response")
        t = _table("interrupts", caption)
        for col in ("interrupt", "raised", "latency max", "response max"):
            t.add_column(col, justify="left" if col == "interrupt" else "right")
        for name, v in rows:
            t.add_row(name, str(v["raised"]), _t(v["latency"]["max"]), _t(v["response_time"]["max"]))
        con.print(t)
    if s["buses"]:
        rows, caption = _rows(s["buses"], "buses", lambda v: (v["utilization"],), "the most utilized")
        t = _table("buses", caption)
        for col in ("bus", "kind", "utilization", "frames"):
            t.add_column(col, justify="left" if col in ("bus", "kind") else "right")
        for name, v in rows:
            t.add_row(name, v["kind"], f"{v['utilization']:.1%}", str(v["frames"]))
        con.print(t)
    if s["messages"]:
        rows, caption = _rows(
            s["messages"],
            "messages",
            lambda v: (v["lost"] + v["overflows"] + v.get("in_flight", 0), _num(v["latency"]["max"])),
            "the most lost, overflowed or in flight, then the longest latency",
        )
        t = _table("messages", caption)
        for col in ("message", "sent", "delivered", "lost", "overflows", "in flight", "latency min", "mean", "max"):
            t.add_column(col, justify="left" if col == "message" else "right")
        for name, v in rows:
            la = v["latency"]
            t.add_row(
                name,
                str(v["sent"]),
                str(v["delivered"]),
                str(v["lost"]),
                str(v["overflows"]),
                str(v.get("in_flight", 0)),
                _t(la["min"]),
                _t(la["mean"]),
                _t(la["max"]),
            )
        con.print(t)
    if s["chains"]:
        rows, caption = _rows(s["chains"], "chains", lambda v: (_num(v["latency"]["max"]),), "the oldest data")
        t = _table("chains (data age: first read to last write)", caption)
        for col in ("chain", "samples", "min", "mean", "max", "p99"):
            t.add_column(col, justify="left" if col == "chain" else "right")
        for name, v in rows:
            la = v["latency"]
            t.add_row(name, str(v["samples"]), _t(la["min"]), _t(la["mean"]), _t(la["max"]), _t(la["p99"]))
        con.print(t)
    if "control" in s:
        c = s["control"]
        ideal = s.get("ideal")
        t = Table(title="control", title_justify="left")
        t.add_column("metric")
        t.add_column("run", justify="right")
        if ideal:
            t.add_column("ideal", justify="right")
        for key, label in _control_rows(c):
            row = [label, _fmt(value_at(c, key))]
            if ideal:
                row.append(_fmt(value_at(ideal, key)))
            t.add_row(*row)
        con.print(t)
    for w in s["warnings"]:
        con.print(f"[yellow]warning:[/] {escape(w)}", soft_wrap=True)  # one line each, as written
    con.print(f"outputs in {escape(str(folder))}/", soft_wrap=True)


#: labels (with units) of the metrics the shipped AUV reports, in the order they are shown
_LABELS = {
    "collided": "collided",
    "min_altitude": "min altitude [m]",
    "altitude_error.rms": "altitude error rms [m]",
    "altitude_error_settled.max": "settled error max [m]",
    "tube_violation_time": "outside the tube [s]",
    "pitch_rate_variation": "pitch-rate variation [rad/s]",
    "effort": "effort [N s]",
}


def _leaves(d: dict[str, Any], prefix: str = "") -> list[str]:
    out: list[str] = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _leaves(v, f"{prefix}{k}.")
        elif v is None or isinstance(v, (bool, int, float)):
            out.append(f"{prefix}{k}")
    return out


def _control_rows(c: dict[str, Any]) -> list[tuple[str, str]]:
    """The rows of the control table: what the plant actually reports (the AUV's known
    metrics with their labels first, then every other scalar metric by its dotted name)."""
    leaves = _leaves(c)
    if c.get("min_clearance") is None and not c.get("collided"):  # a plant with no clearance: nothing to say of it
        leaves = [x for x in leaves if x not in ("collided", "collision_time", "min_clearance")]
    known = [(k, label) for k, label in _LABELS.items() if any(x == k or x.startswith(k + ".") for x in leaves) and k in leaves]
    shown = {k for k, _ in known}
    covered = {x for x in leaves if any(x == k or x.startswith(k.split(".")[0] + ".") for k in shown)}
    return known + [(x, x) for x in leaves if x not in shown and x not in covered]


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "[red]yes[/]" if v else "no"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def print_analysis(rep: Any, m: Any) -> None:
    """Bounds (from the actual release) beside simulated worst cases, the bounds from the nominal
    release, how the holistic iteration ended; violations in red, reasons for every item that
    could not be analysed."""
    con = _console()
    rank = {"EXCEEDED": 3, "unschedulable": 2, "ok": 0}

    def worst(b: Any) -> tuple:  # violations, misses, what could not be bounded, then the tightest
        slack = b.bound / b.deadline if b.bound is not None and b.deadline else -1.0
        return (rank.get(b.status, 1), slack)

    rows, caption = _rows(
        {str(i): b for i, b in enumerate(rep.bounds)},
        "items",
        worst,
        "simulated values above their bound, then deadline misses, items not bounded, the bounds nearest their deadline",
        "--json",
    )
    t = _table(f"{m.name}: analytic worst case vs simulation", caption)
    for col in ("kind", "name", "on", "method", "bound", "simulated", "deadline", "status", "from nominal", "note"):
        t.add_column(col, justify="right" if col in ("bound", "simulated", "deadline", "from nominal") else "left")
    for _, b in rows:
        st = b.status
        style = {"EXCEEDED": "bold red", "unschedulable": "yellow", "ok": "green"}.get(st, "dim")
        t.add_row(
            b.kind,
            b.name,
            b.resource,
            b.method,
            "-" if b.bound is None else human_ns(b.bound),
            "-" if b.simulated is None else human_ns(b.simulated),
            "-" if b.deadline is None else human_ns(b.deadline),
            f"[{style}]{st}[/]",
            "-" if b.bound_nominal is None else human_ns(b.bound_nominal),
            b.note,
        )
    con.print(t)
    con.print("bound: from the actual release (a message: from its queuing); from nominal: from the nominal release")
    resources, caption = _rows(rep.resources, "resources", lambda v: (v["utilization"],), "the most utilized", "--json")
    for name, v in resources:
        unknown = v.get("unknown_rate") or []
        tail = f" (without {', '.join(unknown)}: rate unknown)" if unknown else ""
        con.print(f"{name}: {v['scheduler']}, utilisation {v['utilization']:.3f}{tail}")
    if caption:
        con.print(caption)
    bounded = sum(b.bound is not None for b in rep.bounds)
    if rep.converged and rep.bounds and not bounded:
        con.print(
            f"[yellow]holistic iteration: nothing could be bounded (every item is not analysable; stopped after {rep.iterations} pass(es))[/]"
        )
    elif rep.converged:
        con.print(f"holistic iteration: the jitters of the {bounded} bounded item(s) converged after {rep.iterations} pass(es)")
    else:
        con.print(f"[yellow]holistic iteration: not converged after {rep.iterations} passes[/]")
    if rep.violations:
        con.print(f"[bold red]{len(rep.violations)} simulated value(s) above their bound: a bug in the simulator or the analysis[/]")
