"""Running totals of what a run does not keep (``record="jobs"`` or ``"none"``).

``SliceTally`` folds execution slices into busy time per CPU and kind; ``JobTally`` folds job
rows into exactly the per-task figures ``summary.json`` reports: counts, misses, and the min,
max and exact sum of response times and start latencies (the sums are exact integers, so a
mean is their quotient; no percentile can be had without the values). Both read the rows in
chunks, as ``record.Table.compact`` hands them over, with numpy: nothing runs per job.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .record import JOB_ABORTED, JOB_SPLIT, NO_DEADLINE

__all__ = ["JobTally", "SliceTally", "Stat"]

_LOW = (1 << 31) - 1


class Stat:
    """Count, min, max and exact sum of a sample of non-negative integers (ns)."""

    __slots__ = ("count", "max", "min", "total")

    def __init__(self) -> None:
        self.count = 0
        self.min = 0
        self.max = 0
        self.total = 0

    def add(self, count: int, lo: int, hi: int, total: int) -> None:
        """Merge a part: its size, min, max and sum."""
        if not count:
            return
        if self.count:
            self.min = min(self.min, lo)
            self.max = max(self.max, hi)
        else:
            self.min, self.max = lo, hi
        self.count += count
        self.total += total

    def add_one(self, v: int) -> None:
        """Merge one value."""
        self.add(1, v, v, v)

    @property
    def mean(self) -> float:
        """The exact mean, rounded once (0.0 for an empty sample)."""
        return self.total / self.count if self.count else 0.0


def _merge_by_group(stats: Sequence[Stat], group: np.ndarray, v: np.ndarray) -> None:
    """Add the values ``v`` (int64, >= 0) to ``stats[group[i]]``; sums split in 31-bit halves
    so that no int64 partial sum can overflow."""
    if not v.size:
        return
    n = len(stats)
    count = np.bincount(group, minlength=n)
    lo = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
    hi = np.full(n, -1, dtype=np.int64)
    np.minimum.at(lo, group, v)
    np.maximum.at(hi, group, v)
    high = np.zeros(n, dtype=np.int64)
    low = np.zeros(n, dtype=np.int64)
    np.add.at(high, group, v >> 31)
    np.add.at(low, group, v & _LOW)
    for i in np.flatnonzero(count).tolist():
        stats[i].add(int(count[i]), int(lo[i]), int(hi[i]), (int(high[i]) << 31) + int(low[i]))


class SliceTally:
    """Busy time of the execution slices not kept, per (cpu index, kind 0 task / 1 ISR)."""

    def __init__(self) -> None:
        self.busy: dict[tuple[int, int], int] = {}

    def fold(self, rows: np.ndarray) -> None:
        """Rows of a slices table: (cpu, kind, owner, index, start, end[, core])."""
        self.add(rows[:, 0], rows[:, 1], rows[:, 4], rows[:, 5])

    def add(self, cpu: np.ndarray, kind: np.ndarray, start: np.ndarray, end: np.ndarray) -> None:
        """Slices given as columns."""
        if not cpu.size:
            return
        keys, where = np.unique(cpu * 2 + kind, return_inverse=True)
        sums = np.zeros(len(keys), dtype=np.int64)
        np.add.at(sums, where, end - start)
        for key, total in zip(keys.tolist(), sums.tolist()):
            self.busy[(key >> 1, key & 1)] = self.busy.get((key >> 1, key & 1), 0) + total


class JobTally:
    """Per-task figures of the job rows not kept (``record="none"``)."""

    def __init__(self, rel_deadlines: Sequence[int | None]):
        n = len(rel_deadlines)
        self._rd = np.asarray([-1 if d is None else d for d in rel_deadlines] or [0], dtype=np.int64)
        self.response = [Stat() for _ in range(n)]  # finished jobs: finish - release
        self.start_latency = [Stat() for _ in range(n)]  # started jobs: start - release
        self.misses = [0] * n
        self.aborted = [0] * n
        self.unfinished = [0] * n
        #: execution time of the uninterrupted jobs (an interrupted job's is in its slices)
        self.busy = [0] * n

    def fold(self, rows: np.ndarray) -> None:
        """Rows of the jobs table: (task, job, release, start, finish, flags)."""
        task, release, start, finish, flags = rows[:, 0], rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5]
        n = len(self.misses)
        aborted = (flags & JOB_ABORTED) != 0
        done = (finish >= 0) & ~aborted
        _merge_by_group(self.response, task[done], (finish - release)[done])
        started = start >= 0
        _merge_by_group(self.start_latency, task[started], (start - release)[started])
        rd = self._rd[task]
        deadline = np.where(rd >= 0, release + rd, NO_DEADLINE)
        late = ((finish >= 0) & (finish > deadline)) | aborted
        for name, mask in ((self.misses, late), (self.aborted, aborted)):
            for i, c in enumerate(np.bincount(task[mask], minlength=n).tolist()):
                name[i] += c
        whole = started & (finish >= 0) & ((flags & JOB_SPLIT) == 0) & (finish > start)
        if whole.any():
            busy = np.zeros(n, dtype=np.int64)
            np.add.at(busy, task[whole], (finish - start)[whole])
            for i, b in enumerate(busy.tolist()):
                self.busy[i] += b

    def add_unfinished(self, jobs: Sequence[Any], end: int) -> None:
        """The jobs left unfinished at ``end`` (a miss if their deadline is at or before it:
        a completion at ``end`` is processed, so one still unfinished then ends after it)."""
        for j in jobs:
            i = j.task.index
            self.unfinished[i] += 1
            if j.start >= 0:
                self.start_latency[i].add_one(j.start - j.release)
            rd = int(self._rd[i])
            if rd >= 0 and j.release + rd <= end:
                self.misses[i] += 1
