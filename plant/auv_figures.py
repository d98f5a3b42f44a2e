"""Figures of an AUV mission, in the paper's style (matplotlib is imported here only).

``mission_figure``: the vehicle's path over the sea bottom with the y_d ± Δy_d tube and the
altimeter rays drawn every few seconds, then altitude error, task-function vector, pitch rate
and thrusts against time; an ideal run is overlaid dashed when given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["mission_figure"]


def _tube(seabed: Any, offset: float) -> np.ndarray:
    """The bottom profile shifted by ``offset`` towards the water (the ideal path)."""
    p = seabed.points
    d = np.diff(p, axis=0)
    n = np.stack([d[:, 1], -d[:, 0]], axis=1)  # the water side of a profile run in +x
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    vn = np.vstack([n[:1], n[:-1] + n[1:], n[-1:]])
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
    return p + offset * vn


def mission_figure(
    model: Any,
    ts: Mapping[str, np.ndarray],
    control: Mapping[str, Any],
    ideal: Mapping[str, np.ndarray] | None = None,
    rays: Mapping[str, Any] | None = None,
    title: str = "",
) -> Any:
    """The mission figure; ``rays`` maps sensor device names to sensor geometries."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    y_d = control.get("y_d", 0.0)
    tube = control.get("tube", 0.0)
    r_v = model.p["radius"]
    t = ts["t"] / 1e9
    fig = plt.figure(figsize=(12, 11))
    gs = fig.add_gridspec(5, 1, height_ratios=[3, 1, 1, 1, 1], hspace=0.45)
    ax = fig.add_subplot(gs[0])
    sb = model.seabed
    x0, x1 = float(np.nanmin(ts["x"])) - 20, float(np.nanmax(ts["x"])) + 60
    inside = np.nonzero((sb.points[:, 0] >= x0) & (sb.points[:, 0] <= x1))[0]
    lo, hi = (max(0, inside[0] - 1), min(len(sb.points), inside[-1] + 2)) if inside.size else (0, len(sb.points))
    pts = sb.points[lo:hi]
    ax.fill_between(pts[:, 0], pts[:, 1], pts[:, 1].max() + 50, color="#c8b48a", step=None, zorder=1)
    ax.plot(pts[:, 0], pts[:, 1], color="#6b5a34", lw=1.2, zorder=2, label="sea bottom")
    for off, style in ((y_d + r_v, "-"), (y_d + r_v - tube, ":"), (y_d + r_v + tube, ":")):
        tp = _tube(sb, off)
        keep = (tp[:, 0] >= x0 - 50) & (tp[:, 0] <= x1 + 50)
        ax.plot(tp[keep, 0], tp[keep, 1], style, color="#2b7bba", lw=0.9, zorder=3, label="y_d" if style == "-" else None)
    if ideal is not None:
        ax.plot(ideal["x"], ideal["z"], "--", color="0.4", lw=1.0, zorder=4, label="ideal")
    ax.plot(ts["x"], ts["z"], color="#d62728", lw=1.4, zorder=5, label="vehicle")
    # rays and the hull every few seconds, each kind as one collection of segments
    every = max(1, len(t) // 25)
    hulls, beams = [], []
    for i in range(0, len(t), every):
        x, z, th = ts["x"][i], ts["z"][i], ts["theta"][i]
        c, s = math.cos(th), math.sin(th)
        hulls.append([(x - 3.5 * c, z + 3.5 * s), (x + 3.5 * c, z - 3.5 * s)])
        for name, geo in (rays or {}).items():
            d = ts.get(name)
            if d is None or not np.isfinite(d[i]):
                continue
            mx, mz = geo["mount"]
            b = geo["beam"]
            px, pz = x + mx * c + mz * s, z - mx * s + mz * c
            dx, dz = math.sin(b) * c + math.cos(b) * s, -math.sin(b) * s + math.cos(b) * c
            beams.append([(px, pz), (px + d[i] * dx, pz + d[i] * dz)])
    ax.add_collection(LineCollection(hulls, colors="k", linewidths=2.5, zorder=6))
    if beams:
        ax.add_collection(LineCollection(beams, colors="#2ca02c", linewidths=0.5, alpha=0.7, zorder=5))
    ax.set_xlim(x0, x1)
    zs = np.concatenate([ts["z"], pts[:, 1]])
    ax.set_ylim(float(np.nanmax(zs)) + 10, float(np.nanmin(zs)) - 10)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("depth [m]")
    ax.set_aspect("auto")
    status = "COLLISION" if control.get("collided") else "no collision"
    ax.set_title(f"{title}  —  y_d = {y_d:g} ± {tube:g} m, {status}")
    ax.legend(loc="upper right", fontsize=8)

    def panel(k: int, ylabel: str) -> Any:
        a = fig.add_subplot(gs[k])
        a.set_ylabel(ylabel)
        a.grid(alpha=0.3)
        return a

    a = panel(1, "altitude error [m]")
    a.plot(t, ts["altitude"] - y_d, color="#d62728", lw=1)
    if ideal is not None:
        a.plot(ideal["t"] / 1e9, ideal["altitude"] - y_d, "--", color="0.4", lw=0.8)
    a.axhspan(-tube, tube, color="#2b7bba", alpha=0.12)
    a = panel(2, "task function e")
    for k in sorted(n for n in ts if n.endswith(".e[0]") or n.endswith(".e[1]")):
        a.plot(t, ts[k], lw=0.8, label=k)
    if any(n.endswith(".e[0]") for n in ts):
        a.legend(fontsize=7, loc="upper right")
    a = panel(3, "pitch rate q [deg/s]")
    a.plot(t, np.degrees(ts["q"]), color="#9467bd", lw=0.8)
    if ideal is not None:
        a.plot(ideal["t"] / 1e9, np.degrees(ideal["q"]), "--", color="0.4", lw=0.8)
    a = panel(4, "thrust [kN]")
    for n in model.INPUTS:
        if n in ts:
            a.plot(t, ts[n] / 1e3, lw=0.8, label=n)
    a.legend(fontsize=7, loc="upper right")
    a.set_xlabel("time [s]")
    return fig
