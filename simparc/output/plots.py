"""Plots of a run (matplotlib is imported only here, once, with the Agg backend, and only when a
plot is drawn).

Each plot costs what its pixels need, not what the run recorded: the Gantt chart reads only the
rows of its window (found by binary search in the time-sorted tables) and draws one collection
of bars per row and style; the plant's figures get the timeseries decimated to a few samples
per pixel column, the smallest and the largest of each bucket kept in their order, so peaks stay.
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from ..kernel.record import JOB_MISSED
from ..result import Result

__all__ = ["decimate", "default_window", "gantt", "plant_figures", "window_rows"]

#: buckets of a decimated timeseries: above the pixel columns of a wide figure (12 in at 100 dpi)
DECIMATE_BUCKETS = 2000
#: PNG compression: level 1 encodes several times faster than the default 6, the files are
#: somewhat larger
_PNG = {"compress_level": 1}


def _pyplot() -> Any:
    """``matplotlib.pyplot`` with the Agg backend (the interpreter imports it once)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def decimate(ts: dict[str, np.ndarray], buckets: int = DECIMATE_BUCKETS) -> dict[str, np.ndarray]:
    """``ts`` (columns of equal length, ``t`` among them) with at most ``2 * buckets`` rows: the
    rows are cut into ``buckets`` runs of equal length and each run becomes two rows, the run's
    first and last ``t`` and, for every other column, the run's smallest and largest value in the
    order they occur (NaN where the run has no number). A shorter ``ts`` is returned as it is."""
    n = len(ts["t"])
    if n <= 2 * buckets:
        return ts
    k = -(-n // buckets)  # rows per run
    runs = -(-n // k)
    idx = np.minimum(np.arange(runs * k), n - 1).reshape(runs, k)  # the last run repeats its last row
    first, last = idx[:, 0], idx[:, -1]
    out: dict[str, np.ndarray] = {}
    for name, col in ts.items():
        col = np.asarray(col)
        if name == "t":
            out[name] = np.stack([col[first], col[last]], axis=1).reshape(-1)
            continue
        v = col[idx]
        if v.dtype.kind == "f":
            nan = np.isnan(v)
            lo = np.argmin(np.where(nan, np.inf, v), axis=1)
            hi = np.argmax(np.where(nan, -np.inf, v), axis=1)
        else:
            lo, hi = np.argmin(v, axis=1), np.argmax(v, axis=1)
        a, b = np.minimum(lo, hi), np.maximum(lo, hi)
        rows = np.arange(runs)
        out[name] = np.stack([v[rows, a], v[rows, b]], axis=1).reshape(-1)
    return out


def plant_figures(r: Result, folder: Path) -> list[Path]:
    """The plant model's own figures of the run (``figures()``), with the ideal run overlaid,
    from the timeseries decimated to the figure's pixels (``decimate``)."""
    fn = getattr(r.plant, "figures", None)
    if fn is None or r.timeseries is None:
        return []
    plt = _pyplot()

    from ..config import build_plant, model_loader

    _, sensors = build_plant(r.model.plant, model_loader(r.model))
    rays = {d.name: sensors[d.sensor].geometry for d in r.model.devices if d.sensor and hasattr(sensors[d.sensor], "geometry")}
    ideal = r.extra.get("ideal_timeseries")
    out = []
    figs = fn(decimate(r.timeseries), r.control or {}, None if ideal is None else decimate(ideal), rays, r.model.name)
    for name, fig in figs.items():
        fig.savefig(folder / name, dpi=100, pil_kwargs=_PNG)
        plt.close(fig)
        out.append(folder / name)
    return out


def default_window(r: Result) -> tuple[int, int]:
    """A short window at the start: two of the longest periods, at least 100 ms, at most the run."""
    periods = [t.period for t in r.model.tasks if t.period] + [q.period for q in r.model.interrupts if q.period]
    span = max(100_000_000, 2 * max(periods)) if periods else 100_000_000
    return 0, min(r.end, span)


def window_rows(start: np.ndarray, end: np.ndarray, group: np.ndarray, a: int, b: int) -> np.ndarray:
    """The rows ``i`` with ``end[i] > a`` and ``start[i] < b`` (the slices overlapping [a, b)),
    in order, from a table sorted by ``group`` and then ``start``: in each group a binary search
    for the rows starting in [a - longest, b), ``longest`` the longest slice of the table (none
    starting earlier can reach a), and a test of only those rows' ends."""
    n = len(start)
    if n == 0:
        return np.zeros(0, dtype=np.intp)
    longest = int((end - start).max())
    cuts = np.flatnonzero(group[1:] != group[:-1]) + 1
    bounds = [0, *cuts.tolist(), n]
    picked = []
    for g0, g1 in pairwise(bounds):
        lo, hi = np.searchsorted(start[g0:g1], [a - longest, b], "left").tolist()
        rows = np.arange(g0 + lo, g0 + hi)
        picked.append(rows[end[rows] > a])
    return np.concatenate(picked)


def _sorted_rows(start: np.ndarray, end: np.ndarray, a: int, b: int) -> np.ndarray:
    """``window_rows`` for a table sorted by ``start`` alone, or a mask over it if it is not."""
    if len(start) > 1 and bool((start[1:] < start[:-1]).any()):
        return np.flatnonzero((end > a) & (start < b))
    return window_rows(start, end, np.zeros(len(start), dtype=np.int8), a, b)


#: rows (cores and bus ports) a Gantt chart draws at most, and tasks its legend lists at most
GANTT_ROWS = 48
GANTT_LEGEND = 40
#: bars per row above which they are drawn without outline and the releases are not marked
#: (the figure is 1,200 pixels wide)
GANTT_DENSE = 600


def gantt(r: Result, path: Path, window: tuple[int, int] | None = None) -> None:
    """A Gantt chart of CPUs (one row per core: tasks and ISRs, ISRs on core 0's row) and bus
    ports over ``window`` (ns)."""
    plt = _pyplot()
    a, b = window or default_window(r)
    b = max(b, a + 1)  # a run stopped at t = 0 still gets an axis
    m = r.model
    rows: list[str] = []
    core_row = np.zeros((max(len(m.cpus), 1), max((getattr(c, "cores", 1) for c in m.cpus), default=1)), dtype=np.int64)
    for ci, c in enumerate(m.cpus):
        cores = getattr(c, "cores", 1)
        for k in range(cores):
            core_row[ci, k] = len(rows)
            rows.append(c.name if cores == 1 else f"{c.name} core {k}")
    port_row = np.zeros((max(len(r.bus_ports), 1), max((len(p) for p in r.bus_ports), default=1)), dtype=np.int64)
    for bi, ports in enumerate(r.bus_ports):
        for pi, (name, _, _) in enumerate(ports):
            port_row[bi, pi] = len(rows)
            rows.append(m.buses[bi].name if len(ports) == 1 else f"{m.buses[bi].name} {name}")
    shown = min(len(rows), GANTT_ROWS)  # the first rows only: a figure stays readable
    top = shown - 1
    unit, scale = ("ms", 1e6) if b - a >= 2_000_000 else ("us", 1e3)
    thin = (b - a) / scale / 600  # narrowest bar drawn, so short ISRs and frames stay visible
    cmap = plt.get_cmap("tab10" if len(m.tasks) <= 10 else "tab20")
    fig, ax = plt.subplots(figsize=(12, 1.0 + 0.7 * shown))

    def bars(y: np.ndarray, start: np.ndarray, end: np.ndarray, colors: Any, height: float, **style: Any) -> None:
        """One collection of bars per row: [max(start, a), min(end, b)] at least ``thin`` wide."""
        x0 = np.maximum(start, a) / scale
        w = np.maximum(thin, (np.minimum(end, b) - np.maximum(start, a)) / scale)
        for row in np.unique(y).tolist():
            on = y == row
            c = colors if isinstance(colors, str) else colors[on]
            ax.broken_barh(np.stack([x0[on], w[on]], axis=1), (row - height / 2, height), facecolors=c, **style)

    s = r.segments
    sel = window_rows(s["start"], s["end"], s["cpu"] * core_row.shape[1] + s["core"], a, b)
    sel = sel[core_row[s["cpu"][sel], s["core"][sel]] < shown]
    kind, owner = s["kind"][sel], s["owner"][sel]
    y = top - core_row[s["cpu"][sel], s["core"][sel]]
    task = kind == 0
    f = r.bus_frames
    fsel = _sorted_rows(f["start"], f["end"], a, b)
    fsel = fsel[port_row[f["bus"][fsel], f["port"][fsel]] < shown]
    fy = top - port_row[f["bus"][fsel], f["port"][fsel]]
    # a row of more bars than about one per two pixels: outlines and release marks would merge
    # into solid black, so the bars are drawn without outline and the releases not marked
    dense = max((int(np.bincount(v).max()) for v in (y, fy) if len(v)), default=0) > GANTT_DENSE
    edge = {"linewidth": 0} if dense else {"edgecolor": "black", "linewidth": 0.3}
    if task.any():
        bars(y[task], s["start"][sel][task], s["end"][sel][task], cmap(owner[task] % cmap.N), 0.7, **edge)
    if (~task).any():
        bars(y[~task], s["start"][sel][~task], s["end"][sel][~task], "black", 0.9, hatch="////", edgecolor="white", linewidth=0)
    if len(fsel):
        pastel = plt.get_cmap("Pastel1")
        bars(fy, f["start"][fsel], f["end"][fsel], pastel(f["message"][fsel] % 9), 0.7, **edge)
    j = r.jobs
    lo, hi = np.searchsorted(j["release"], [a, b], "left").tolist()  # jobs are sorted by release
    row = core_row[j["cpu"][lo:hi], np.maximum(j["core"][lo:hi], 0)]
    on_rows = row < shown
    rel = j["release"][lo:hi][on_rows]
    t = j["task"][lo:hi][on_rows]
    y = top - row[on_rows]
    for i in [] if dense else np.unique(t).tolist():
        on = t == i
        ax.plot(rel[on] / scale, y[on] + 0.42, linestyle="none", marker="v", markersize=4, color=cmap(i % cmap.N))
    fin = j["finish"][lo:hi][on_rows]
    miss = ((j["flags"][lo:hi][on_rows] & JOB_MISSED) != 0) & (fin >= 0) & (fin <= b)
    if miss.any():
        ax.plot(fin[miss] / scale, y[miss], linestyle="none", marker="x", color="red", markersize=8, mew=2)
    ax.set_yticks(np.arange(shown), list(reversed(rows[:shown])))
    ax.set_ylim(-0.7, top + 0.7)
    ax.set_xlim(a / scale, b / scale)
    ax.set_xlabel(f"time [{unit}]")
    listed = min(len(m.tasks), GANTT_LEGEND)
    handles = [plt.Rectangle((0, 0), 1, 1, color=cmap(i % cmap.N)) for i in range(listed)]
    labels = [t.name for t in m.tasks[:listed]]
    if listed < len(m.tasks):
        handles.append(plt.Rectangle((0, 0), 1, 1, color="white"))
        labels.append(f"... {len(m.tasks) - listed} more tasks")
    if m.interrupts:
        handles.append(plt.Rectangle((0, 0), 1, 1, facecolor="black", hatch="////", edgecolor="white"))
        labels.append("ISR")
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False)
    more = f"; the first {shown} of {len(rows)} rows (trace.json has all)" if shown < len(rows) else ""
    marks = "x deadline miss; too many bars for release marks: narrow --window" if dense else "v release, x deadline miss"
    ax.set_title(f"{m.name}: schedule ({marks}{more})")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, pil_kwargs=_PNG)
    plt.close(fig)
