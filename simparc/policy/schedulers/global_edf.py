"""``global_edf``: earliest deadline first over ``cores`` cores sharing one ready queue."""

from __future__ import annotations

from ._global import GlobalScheduler

__all__ = ["GlobalEdf"]


class GlobalEdf(GlobalScheduler):
    """At every decision the ``cores`` jobs with the smallest (absolute deadline, release,
    declaration order, job index) among the ready and running ones run."""

    name = "global_edf"
    summary = "global preemptive EDF on `cores` cores"
    key = "deadline"
