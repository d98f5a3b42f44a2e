"""The cyclic garbage collector around the phases that build millions of objects at once, for
the few cycles they leave: their objects are freed by reference counting, and the collector's
passes over them only cost time (the interpreter's settings are restored after each phase).

- ``paused``: reading and validating a model (YAML nodes, the plain data, the validated
  models). A model of 20,000 tasks makes some three million objects; the collections they
  trigger took 1.1 to 1.7 s of a 2.2 to 2.9 s validation. Building a simulator's components
  (``kernel.sim.Simulator``): 0.45 to 0.5 s for that model with it paused, 1.2 to 1.5 s without.
  The same for the summary of a run (``metrics.summarize``: 0.5 s for that model, 0.65 to 0.8 s
  unpaused) and for the analysis (``analysis.analyze``).
- ``quiet_run``: a simulation run, the result's assembly included.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["RUN_THRESHOLD0", "paused", "quiet_run"]

#: the collector's first threshold during a run (Python's default is 700)
RUN_THRESHOLD0 = 50_000


@contextlib.contextmanager
def paused() -> Iterator[None]:
    """The collector off for the block (left off after it if it was off before). Nested
    blocks are fine. Cyclic garbage made meanwhile (a document's error paths) waits for the
    next collection after it."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


@contextlib.contextmanager
def quiet_run() -> Iterator[None]:
    """The collector kept off the model's objects during a run: what exists when the run starts
    (the validated model, the components: millions of objects for 20,000 tasks) is frozen out
    of the collections, and the young generation is collected less often (``RUN_THRESHOLD0``).
    Jobs and events are freed by reference counting. It covers the result's assembly too: once
    unfrozen, the model's objects made the per-task and per-message rows of 20,000 tasks
    trigger some 60 collections (70-150 ms)."""
    old = gc.get_threshold()
    gc.freeze()
    gc.set_threshold(max(old[0], RUN_THRESHOLD0), old[1], old[2])
    try:
        yield
    finally:
        gc.set_threshold(*old)
        gc.unfreeze()
