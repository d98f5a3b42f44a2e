"""Plots and the Markdown report of a study (matplotlib imported here only).

- ``<metric>__vs__<parameter>.png``: the metric's mean over seeds against each varied parameter,
  one line per combination of the other parameters, with the seeds' min-max as a band; log axes
  when the parameter's grid is logarithmic.
- ``<metric>__heatmap.png``: the mean over seeds on the grid of the first two parameters.
- ``collision_probability.png``: for boolean metrics (``control.collided``), the fraction of
  seeds for which it is true, against each parameter.
- ``report.md`` embeds them with a table of the points.

A parameter whose values are not all numbers or quantities (a task's ``params.mode: [ok, fast]``,
a ``code`` reference) is categorical: its values are placed on the axis in the grid's order,
labelled by their text, on a linear axis.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..study import Range, Study, _dimension_of
from ..units import parse_quantity

__all__ = ["study_report"]


def _num(v: Any) -> float:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)):
        return float(v)
    dim = _dimension_of(v)
    x = float(parse_quantity(v, dim))
    return x / 1e9 if dim == "duration" else x


def _categorical(values: list[Any]) -> bool:
    """Whether a parameter's values are not all numbers or quantities."""
    try:
        for v in values:
            _num(v)
    except (ValueError, TypeError, ZeroDivisionError):
        return True
    return False


def _short(param: str) -> str:
    """A legend's name of a varied key: the last segment but one of its first path (``wcet`` of
    ``tasks.c.wcet``), or the whole path when it has one segment (``seed``)."""
    parts = param.split(",")[0].strip().split(".")
    return parts[-2] if len(parts) > 1 else parts[0]


def _slug(s: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in s).strip("_")


def study_report(study: Study, records: list[dict[str, Any]], folder: Path) -> list[Path]:
    """Write the plots and ``report.md``; the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = study.parameters
    metrics = list(study.spec.metrics)
    ok = [r for r in records if not r.get("error")]
    grid: dict[str, list[Any]] = {p: [] for p in params}  # each parameter's values, in the grid's order
    for run in study.runs:
        for p, v in run.params:
            if v not in grid[p]:
                grid[p].append(v)
    # a categorical parameter's position on its axis is the index of its value
    categories = {p: [str(v) for v in grid[p]] for p in params if _categorical(grid[p])}

    def position(p: str, v: Any) -> float:
        if p in categories:
            return float(categories[p].index(str(v))) if str(v) in categories[p] else float(len(categories[p]))
        return _num(v)

    def shown(p: str, x: float) -> str:
        if p in categories:
            i = int(x)
            return categories[p][i] if 0 <= i < len(categories[p]) else "?"
        return f"{x:g}"

    def ticks(ax: Any, axis: str, p: str) -> None:
        if p in categories:
            n = len(categories[p])
            getattr(ax, f"set_{axis}ticks")(range(n), categories[p], rotation=30 if axis == "x" else 0)

    points: dict[tuple, dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
    for r in ok:
        key = tuple(position(p, r["params"][p]) for p in params)
        for m in metrics:
            if r["metrics"].get(m) is not None:
                points[key][m].append(r["metrics"][m])
    written: list[Path] = []

    def spans_decades(i: int) -> bool:
        xs = [k[i] for k in points]
        return bool(xs) and min(xs) > 0 and max(xs) / min(xs) >= 100

    logs = {
        p: p not in categories and ((isinstance(study.spec.vary[p], Range) and study.spec.vary[p].scale == "log") or spans_decades(i))
        for i, p in enumerate(params)
    }

    def first(p: str) -> Any:
        v = study.spec.vary[p]
        return v.from_ if isinstance(v, Range) else v[0]

    unit = {p: None if p in categories else _dimension_of(first(p)) for p in params}

    def label(p: str) -> str:
        paths = [q.strip() for q in p.split(",")]
        name = paths[0] + (f" (+{len(paths) - 1} more)" if len(paths) > 1 else "")
        return name + {"duration": " [s]", "rate": " [bit/s]", "size": " [B]", "length": " [m]"}.get(unit[p] or "", "")

    numeric = [
        m for m in metrics if any(isinstance(v, (int, float)) and not isinstance(v, bool) for pt in points.values() for v in pt.get(m, []))
    ]
    booleans = [m for m in metrics if any(isinstance(v, bool) for pt in points.values() for v in pt.get(m, []))]
    for m in numeric:
        for i, p in enumerate(params):
            others = [j for j in range(len(params)) if j != i]
            groups: dict[tuple, list[tuple]] = defaultdict(list)
            for key in points:
                groups[tuple(key[j] for j in others)].append(key)
            fig, ax = plt.subplots(figsize=(7, 4.2))
            for g, keys in sorted(groups.items())[:8]:
                keys = sorted(keys, key=lambda k: k[i])
                xs = [k[i] for k in keys]
                vals = [np.asarray([float(v) for v in points[k][m]], dtype=float) for k in keys]
                mean = [float(v.mean()) if v.size else math.nan for v in vals]
                lo = [float(v.min()) if v.size else math.nan for v in vals]
                hi = [float(v.max()) if v.size else math.nan for v in vals]
                name = ", ".join(f"{_short(params[j])}={shown(params[j], g[n])}" for n, j in enumerate(others)) or "mean over seeds"
                (line,) = ax.plot(xs, mean, marker="o", lw=1.2, label=name)
                ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.15)
            if logs[p]:
                ax.set_xscale("log")
            ticks(ax, "x", p)
            ys_all = np.asarray([float(v) for k in points for v in points[k][m]], dtype=float)
            ys_all = ys_all[np.isfinite(ys_all)]
            if ys_all.size and ys_all.min() > 0 and ys_all.max() / ys_all.min() > 1e3:
                ax.set_yscale("log")  # values over many decades (growth factors, errors)
            ax.set_xlabel(label(p))
            ax.set_ylabel(m)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
            ax.set_title(f"{m} against {label(p)}")
            fig.tight_layout()
            path = folder / f"{_slug(m)}__vs__{_slug(p)}.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            written.append(path)
        if len(params) >= 2:
            xs = sorted({k[0] for k in points})
            ys = sorted({k[1] for k in points})
            grid = np.full((len(ys), len(xs)), np.nan)
            acc: dict[tuple, list[float]] = defaultdict(list)
            for key, d in points.items():
                acc[(key[0], key[1])].extend(float(v) for v in d.get(m, []))
            for (x, y), v in acc.items():
                grid[ys.index(y), xs.index(x)] = np.mean(v) if v else np.nan
            fig, ax = plt.subplots(figsize=(6.5, 5))
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(xs)), [shown(params[0], x) if params[0] in categories else f"{x:.3g}" for x in xs], rotation=45)
            ax.set_yticks(range(len(ys)), [shown(params[1], y) if params[1] in categories else f"{y:.3g}" for y in ys])
            ax.set_xlabel(label(params[0]))
            ax.set_ylabel(label(params[1]))
            fig.colorbar(im, label=m)
            ax.set_title(f"{m} (mean over seeds and other parameters)")
            fig.tight_layout()
            path = folder / f"{_slug(m)}__heatmap.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            written.append(path)
    for m in booleans:
        fig, axes = plt.subplots(1, len(params), figsize=(5 * len(params), 3.8), squeeze=False)
        for i, p in enumerate(params):
            per: dict[float, list[bool]] = defaultdict(list)
            for key, d in points.items():
                per[key[i]].extend(bool(v) for v in d.get(m, []))
            xs = sorted(per)
            axes[0][i].plot(xs, [np.mean(per[x]) for x in xs], marker="o")
            axes[0][i].set_ylim(-0.05, 1.05)
            axes[0][i].set_xlabel(label(p))
            axes[0][i].set_ylabel(f"P({m})")
            axes[0][i].grid(alpha=0.3)
            if logs[p]:
                axes[0][i].set_xscale("log")
            ticks(axes[0][i], "x", p)
        fig.suptitle(f"probability of {m}")
        fig.tight_layout()
        path = folder / ("collision_probability.png" if m.endswith("collided") else f"{_slug(m)}__probability.png")
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    lines = [f"# Study {study.file.stem}", "", f"Architecture: `{study.spec.architecture}`; {len(records)} runs "
             f"({sum(1 for r in records if r.get('error'))} failed), {study.spec.seeds} seed(s) per point.", ""]  # fmt: skip
    lines += [f"![{p.stem}]({p.name})" for p in written]
    lines += ["", "| " + " | ".join([*params, *(f"{m} (mean)" for m in metrics)]) + " |", "|" + "---|" * (len(params) + len(metrics))]
    for key in sorted(points):
        cells = [shown(p, v) for p, v in zip(params, key)]
        for m in metrics:
            vals = points[key].get(m, [])
            cells.append(f"{np.mean([float(v) for v in vals]):.4g}" if vals else "-")
        lines.append("| " + " | ".join(cells) + " |")
    report = folder / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    written.append(report)
    return written
