"""``signals.png``: the plant's signals over the run, for any plant.

One panel per signal (``plant.plot``, default every state then every input of the model; a
model with figures of its own, the AUV's ``mission.png``, gets ``signals.png`` only with
``plant.plot``), the
run solid and the ideal run (``--ideal``) dashed, both decimated to the figure's pixels
(``plots.decimate``); the deadlines that were missed are marked as red ticks along the top of
every panel, so a reader sees where timing faults fall on the control signals.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..kernel.record import JOB_MISSED
from ..result import Result
from .plots import _PNG, _pyplot, decimate

__all__ = ["MAX_PANELS", "signal_names", "signals_figure"]

#: panels drawn at most (the others are named in the figure's title)
MAX_PANELS = 12


def signal_names(r: Result) -> list[str]:
    """The signals ``signals.png`` shows: ``plant.plot``, else the model's states and inputs
    (none for a model that draws its own figures, such as the AUV's ``mission.png``), those the
    run recorded."""
    assert r.model.plant is not None and r.timeseries is not None
    if r.model.plant.plot:
        chosen = list(r.model.plant.plot)
    elif hasattr(r.plant, "figures"):
        return []
    else:
        chosen = [*getattr(r.plant, "STATE", ()), *getattr(r.plant, "INPUTS", ())]
    return [s for s in dict.fromkeys(chosen) if s in r.timeseries]


def signals_figure(r: Result, folder: Path) -> Path | None:
    """Draw ``signals.png`` into ``folder`` (``None`` for a run without a plant)."""
    if r.model.plant is None or r.timeseries is None or not len(r.timeseries["t"]):
        return None
    names = signal_names(r)
    if not names:
        return None
    shown, hidden = names[:MAX_PANELS], names[MAX_PANELS:]
    plt = _pyplot()
    ts = decimate(r.timeseries)
    ideal = r.extra.get("ideal_timeseries")
    ideal = decimate(ideal) if ideal is not None else None
    missed = r.jobs["deadline"][(r.jobs["flags"] & JOB_MISSED) != 0] / 1e9 if len(r.jobs["flags"]) else np.zeros(0)
    fig, axes = plt.subplots(len(shown), 1, figsize=(10, 1.6 + 1.5 * len(shown)), sharex=True, squeeze=False)
    t = ts["t"] / 1e9
    for ax, name in zip(axes[:, 0], shown):
        ax.plot(t, ts[name], lw=1.0, color="C0", label="run")
        if ideal is not None and name in ideal:
            ax.plot(ideal["t"] / 1e9, ideal[name], lw=1.0, ls="--", color="C1", label="ideal")
        if missed.size:
            ax.plot(missed, np.ones_like(missed), "|", color="red", ms=8, transform=ax.get_xaxis_transform(), clip_on=False)
        ax.set_ylabel(name, rotation=0, ha="right", va="center")
        ax.grid(alpha=0.3)
    if ideal is not None:
        axes[0, 0].legend(loc="upper right", fontsize="small", ncol=2)
    axes[-1, 0].set_xlabel("t [s]")
    title = f"{r.model.name}: plant signals"
    if missed.size:
        title += f" ({missed.size} deadline miss{'es' if missed.size != 1 else ''}: red ticks)"
    if hidden:
        title += f"; not shown: {', '.join(hidden[:5])}{'...' if len(hidden) > 5 else ''} (choose with plant.plot)"
    axes[0, 0].set_title(title, loc="left", fontsize="medium")
    fig.tight_layout()
    path = folder / "signals.png"
    fig.savefig(path, dpi=100, pil_kwargs=_PNG)
    plt.close(fig)
    return path
