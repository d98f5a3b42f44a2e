"""Plots of a run (matplotlib is imported only here, and only when a plot is drawn)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..kernel.record import JOB_MISSED
from ..result import Result

__all__ = ["default_window", "gantt", "plant_figures"]


def plant_figures(r: Result, folder: Path) -> list[Path]:
    """The plant model's own figures of the run (``figures()``), with the ideal run overlaid."""
    fn = getattr(r.plant, "figures", None)
    if fn is None or r.timeseries is None:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..config import build_plant, model_loader

    _, sensors = build_plant(r.model.plant, model_loader(r.model))
    rays = {d.name: sensors[d.sensor].geometry for d in r.model.devices if d.sensor and hasattr(sensors[d.sensor], "geometry")}
    ideal = r.extra.get("ideal_timeseries")
    out = []
    for name, fig in fn(r.timeseries, r.control or {}, ideal, rays, r.model.name).items():
        fig.savefig(folder / name, dpi=100)
        plt.close(fig)
        out.append(folder / name)
    return out


def default_window(r: Result) -> tuple[int, int]:
    """A short window at the start: two of the longest periods, at least 100 ms, at most the run."""
    periods = [t.period for t in r.model.tasks if t.period] + [q.period for q in r.model.interrupts if q.period]
    span = max(100_000_000, 2 * max(periods)) if periods else 100_000_000
    return 0, min(r.end, span)


def gantt(r: Result, path: Path, window: tuple[int, int] | None = None) -> None:
    """A Gantt chart of CPUs (one row per core: tasks and ISRs, ISRs on core 0's row) and bus
    ports over ``window`` (ns)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = window or default_window(r)
    b = max(b, a + 1)  # a run stopped at t = 0 still gets an axis
    m = r.model
    rows: list[str] = []
    core_row: dict[tuple[int, int], int] = {}  # (cpu, core) -> row: one row per core
    for ci, c in enumerate(m.cpus):
        cores = getattr(c, "cores", 1)
        for k in range(cores):
            core_row[(ci, k)] = len(rows)
            rows.append(c.name if cores == 1 else f"{c.name} core {k}")
    port_row: dict[tuple[int, int], int] = {}
    for bi, ports in enumerate(r.bus_ports):
        for pi, (name, _, _) in enumerate(ports):
            port_row[(bi, pi)] = len(rows)
            rows.append(m.buses[bi].name if len(ports) == 1 else f"{m.buses[bi].name} {name}")
    unit, scale = ("ms", 1e6) if b - a >= 2_000_000 else ("us", 1e3)
    thin = (b - a) / scale / 600  # narrowest bar drawn, so short ISRs and frames stay visible
    cmap = plt.get_cmap("tab10" if len(m.tasks) <= 10 else "tab20")
    fig, ax = plt.subplots(figsize=(12, 1.0 + 0.7 * len(rows)))
    s = r.segments
    sel = (s["end"] > a) & (s["start"] < b)
    for cpu, kind, owner, start, end, core in zip(*(s[c][sel].tolist() for c in ("cpu", "kind", "owner", "start", "end", "core"))):
        x0, x1 = max(start, a), min(end, b)
        y = len(rows) - 1 - core_row[(cpu, core)]
        if kind == 0:
            ax.broken_barh(
                [(x0 / scale, max(thin, (x1 - x0) / scale))],
                (y - 0.35, 0.7),
                facecolors=cmap(owner % cmap.N),
                edgecolor="black",
                linewidth=0.3,
            )
        else:
            ax.broken_barh(
                [(x0 / scale, max(thin, (x1 - x0) / scale))],
                (y - 0.45, 0.9),
                facecolors="black",
                hatch="////",
                edgecolor="white",
                linewidth=0,
            )
    f = r.bus_frames
    sel = (f["end"] > a) & (f["start"] < b)
    for bus, port, msg, start, end in zip(*(f[c][sel].tolist() for c in ("bus", "port", "message", "start", "end"))):
        x0, x1 = max(start, a), min(end, b)
        y = len(rows) - 1 - port_row[(bus, port)]
        ax.broken_barh(
            [(x0 / scale, max(thin, (x1 - x0) / scale))],
            (y - 0.35, 0.7),
            facecolors=plt.get_cmap("Pastel1")(msg % 9),
            edgecolor="black",
            linewidth=0.3,
        )
    j = r.jobs
    sel = (j["release"] >= a) & (j["release"] < b)
    for t, cpu, core, rel in zip(*(j[c][sel].tolist() for c in ("task", "cpu", "core", "release"))):
        y = len(rows) - 1 - core_row[(cpu, max(core, 0))]
        ax.plot([rel / scale], [y + 0.42], marker="v", markersize=4, color=cmap(t % cmap.N))
    miss = sel & ((j["flags"] & JOB_MISSED) != 0)
    for cpu, core, fin in zip(j["cpu"][miss].tolist(), j["core"][miss].tolist(), j["finish"][miss].tolist()):
        if 0 <= fin <= b:
            ax.plot([fin / scale], [len(rows) - 1 - core_row[(cpu, max(core, 0))]], marker="x", color="red", markersize=8, mew=2)
    ax.set_yticks(np.arange(len(rows)), list(reversed(rows)))
    ax.set_xlim(a / scale, b / scale)
    ax.set_xlabel(f"time [{unit}]")
    handles = [plt.Rectangle((0, 0), 1, 1, color=cmap(i % cmap.N)) for i in range(len(m.tasks))]
    labels = [t.name for t in m.tasks]
    if m.interrupts:
        handles.append(plt.Rectangle((0, 0), 1, 1, facecolor="black", hatch="////", edgecolor="white"))
        labels.append("ISR")
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False)
    ax.set_title(f"{m.name}: schedule (v release, x deadline miss)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
