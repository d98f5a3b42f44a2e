"""Live telemetry of a running simulation on ``simparc/<run-id>/telemetry/<topic>``.

- ``status``: ``{"state": "running" | "finished" | "incomplete", ...}`` at the start and the end;
- ``samples``: each timeseries row as it is recorded (t in ns, SI floats);
- ``jobs``: the jobs finished since the last publication, ``[[task, job, release, start,
  finish, flags], ...]`` (``flags & 1``: deadline missed, known at the end);
- ``metrics``: ``{"t", "fraction", "jobs", "exchanges", "wall"}`` once per progress step.
"""

from __future__ import annotations

import time
from typing import Any

from .protocol import encode, telemetry_key

__all__ = ["Telemetry"]


class Telemetry:
    """Publishes one run's telemetry on ``session`` (puts are fire-and-forget)."""

    def __init__(self, session: Any, run_id: str, sim: Any, links: list[Any]):
        self.session = session
        self.sim = sim
        self.links = links
        self.keys = {k: telemetry_key(run_id, k) for k in ("status", "samples", "jobs", "metrics")}
        self.names = [t.name for t in sim.model.tasks]
        self._jobs_at = 0
        self.started = time.monotonic()

    def put(self, topic: str, doc: Any, block: bool = False) -> None:
        kw = {}
        if block:  # a status must not be dropped under congestion
            import zenoh

            kw["congestion_control"] = zenoh.CongestionControl.BLOCK
        self.session.put(self.keys[topic], encode(doc), **kw)

    def status(self, state: str, **extra: Any) -> None:
        self.put("status", {"state": state, "name": self.sim.model.name, "seed": self.sim.seed, "end": self.sim.end, **extra}, block=True)

    def sample(self, row: dict[str, Any]) -> None:
        self.put("samples", row)

    def progress(self, fraction: float) -> None:
        jobs = self.sim.jobs
        new = jobs.rows_since(self._jobs_at)
        self._jobs_at = len(jobs)
        if new:
            self.put("jobs", [[self.names[r[0]], *r[1:]] for r in new])
        self.put(
            "metrics",
            {
                "t": self.sim.env.now,
                "fraction": fraction,
                "jobs": len(self.sim.jobs),
                "exchanges": sum(link.exchanges for link in self.links),
                "wall": time.monotonic() - self.started,
            },
        )
