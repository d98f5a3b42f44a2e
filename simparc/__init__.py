"""simparc: simulate multiprocessor controllers (CPUs, interrupts, buses, devices) on one
virtual clock, and see what timing does to a control loop.

    import simparc
    model = simparc.load("architecture/timing/minimal.yaml")
    result = simparc.simulate(model)
    result.summary["tasks"]["t2"]["response_time"]["max"]
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

__version__ = "0.1.0"
__all__ = ["ConfigError", "Result", "__version__", "load", "loads", "simulate"]

from .errors import ConfigError

if TYPE_CHECKING:
    from .config import Architecture
    from .cosim.protocol import CosimOptions
    from .result import Result


def load(path: str | Path, overrides: Sequence[str] = ()) -> Architecture:
    """Read and validate an architecture file (``overrides`` as ``path.to.key=value``)."""
    from .config import load as _load

    return _load(path, overrides)


def loads(text: str, name: str = "<string>", overrides: Sequence[str] = ()) -> Architecture:
    """Validate an architecture given as YAML text."""
    from .config import loads as _loads

    return _loads(text, name, overrides)


def simulate(
    model: Architecture,
    seed: int | None = None,
    progress: Callable[[float], None] | None = None,
    cosim: CosimOptions | None = None,
    record: str = "all",
    max_bytes: int | None = None,
) -> Result:
    """Run ``model`` for its duration and return the ``Result`` (``seed`` overrides the file's).

    With ``cosim``, the plant and the ``zenoh://`` tasks run on co-simulation nodes
    (``simparc.cosim``); a peer lost mid-run ends it early, ``summary["incomplete"]`` says why.

    ``record`` is what the result keeps: ``"all"`` (every table); ``"jobs"`` (no execution
    slices: no ``segments``, so no trace or Gantt chart); ``"none"`` (no job rows either: the
    summary's per-task figures are totalled during the run, without p99). ``result.recorded``
    says which. With ``max_bytes``, a run whose timeseries rows turn out wider than estimated
    (long lists returned by task code) stops with ``budget.MemoryBudgetError`` when the
    estimate with their width is more (local runs).
    """
    from .config import warnings_for

    if cosim is not None:
        from .cosim.run import simulate_cosim

        result = simulate_cosim(model, cosim, seed=seed, progress=progress, record=record)
        result.warnings = warnings_for(model)
        return result
    from .kernel.sim import Simulator

    result = Simulator(model, seed=seed, record=record, max_bytes=max_bytes).run(progress=progress)
    result.warnings = warnings_for(model)
    return result


def __getattr__(name: str) -> object:
    """``simparc.Result``, imported on first use (it pulls in numpy)."""
    if name == "Result":
        from .result import Result

        return Result
    raise AttributeError(f"module 'simparc' has no attribute {name!r}")
