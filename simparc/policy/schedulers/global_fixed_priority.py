"""``global_fixed_priority``: fixed priorities over ``cores`` cores sharing one ready queue."""

from __future__ import annotations

from ._global import GlobalScheduler

__all__ = ["GlobalFixedPriority"]


class GlobalFixedPriority(GlobalScheduler):
    """At every decision the ``cores`` jobs with the smallest (priority, release, declaration
    order, job index) among the ready and running ones run (see ``kernel.multicore``)."""

    name = "global_fixed_priority"
    summary = "global preemptive fixed priorities on `cores` cores"
    key = "priority"
    priorities = True
