"""What every runtime component of a run shares: ``KernelContext``, the narrow surface they are
given instead of the whole ``Simulator`` (``services.Kernel`` describes it).

It holds the clock (``env``), the end of the run, the seed, the recording tables and the
same-instant decision list: components that changed append themselves to ``dirty`` and call
``flush``, which lets them decide at once if nothing else is queued at this instant, else after
every NORMAL event of the instant (one event at SimPy priority ``clock.LATE``). This makes
results independent of the order in which simultaneous events are popped.
"""

from __future__ import annotations

from typing import Any

import simpy

from .clock import event_queue, schedule_late
from .record import Table

__all__ = ["KernelContext"]


class KernelContext:
    """The clock, end, seed, recorders and same-instant decisions of one run."""

    def __init__(self, env: simpy.Environment, end: int, seed: int, chains: bool):
        self.env = env
        #: nothing is released, raised or sampled at or after ``end``
        self.end = end
        self.seed = seed
        #: the model has end-to-end chains (jobs track the origins of their data)
        self.chains = chains
        #: components that changed at this instant and must decide (``flush``)
        self.dirty: list[Any] = []
        self._late_pending = False
        self._queue = event_queue(env)
        self.jobs = Table("task", "job", "release", "start", "finish", "flags")
        self.segments = Table("cpu", "kind", "owner", "index", "start", "end")
        self.isrs = Table("irq", "seq", "raised", "start", "finish", "split")
        self.messages = Table("message", "seq", "sent", "tx_start", "delivered", "flags")
        self.bus_frames = Table("bus", "port", "message", "seq", "frame", "start", "end")
        self.samples = Table("device", "sampled", "ready")
        self.actuations = Table("device", "commanded", "applied")
        self.chain_log = Table("chain", "job", "origin", "end")
        self.rec_bus = self.bus_frames.add
        self.rec_samples = self.samples.add
        self.rec_actuations = self.actuations.add

    def flush(self) -> None:
        """Let changed CPUs and ports decide, now if nothing else happens at this instant."""
        if not self.dirty:
            return
        queue = self._queue
        if not queue or queue[0][0] > self.env.now:
            self._dispatch_all()
        elif not self._late_pending:
            self._late_pending = True
            schedule_late(self.env, self._late)

    def _late(self, _ev: object) -> None:
        self._late_pending = False
        self._dispatch_all()

    def _dispatch_all(self) -> None:
        dirty = self.dirty
        while dirty:
            c = dirty.pop(0)
            if c.dirty:
                c.dispatch()
