"""``edzl``: earliest deadline until zero laxity (Lee 1994; Cirinei & Baker 2007), global."""

from __future__ import annotations

from typing import Any

from ._global import GlobalScheduler

__all__ = ["Edzl"]


class Edzl(GlobalScheduler):
    """Global EDF, except that a waiting job whose laxity (deadline − now − remaining work)
    reaches zero gets the top priority: its key becomes ``(-1, deadline, release, order, index)``,
    smaller than every EDF key, zero-laxity jobs ordered among themselves by EDF. A running job's
    laxity does not change, so only waiting jobs are promoted, each at most once; the remaining
    work counts what the job still has to execute, overheads already charged included (a context
    switch or migration it will pay when dispatched is not foreseen). Jobs without a deadline are
    never promoted."""

    name = "edzl"
    summary = "global EDF until zero laxity on `cores` cores"
    key = "deadline"
    dynamic = True

    @classmethod
    def promotion(cls, job: Any, remaining: int, now: int) -> int:
        """The instant the waiting ``job``'s laxity reaches zero (now if already), or -1."""
        if job.task.rel_deadline is None or job.key[0] == -1:
            return -1
        return max(now, job.deadline - remaining)

    @classmethod
    def promote(cls, key: tuple) -> tuple:
        """Zero laxity: ahead of every EDF key."""
        return (-1, *key)
