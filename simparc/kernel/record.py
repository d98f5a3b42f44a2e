"""Compact recording of everything the kernel does: fixed-width rows of int64.

A row is packed with ``struct`` and appended to a ``bytearray`` (the hot path: two C calls, no
Python objects kept per row, 8 bytes per field); ``to_columns()`` turns a table into named numpy
columns once the run is over.
"""

from __future__ import annotations

import struct
from typing import TypeVar

import numpy as np

__all__ = ["JOB_ABORTED", "JOB_MISSED", "JOB_SPLIT", "JOB_UNFINISHED", "MSG_LOST", "MSG_OVERFLOW", "NO_DEADLINE", "Table", "finished"]

#: the absolute deadline of a job without one (sorts after every real deadline)
NO_DEADLINE = 1 << 62

JOB_MISSED = 1
JOB_ABORTED = 2
JOB_UNFINISHED = 4
#: the job was interrupted: its execution slices are in the segments table (an uninterrupted
#: job's only slice is [start, finish] and is not recorded twice)
JOB_SPLIT = 8
MSG_LOST = 1
MSG_OVERFLOW = 2

_N = TypeVar("_N", int, np.ndarray)


def finished(finish: _N, flags: _N) -> _N:
    """Whether a job row is a finished job: it has a finish time and was not aborted (the jobs
    whose response time counts). Works on one row (ints: a bool) and on columns (a mask)."""
    return (finish >= 0) & ((flags & JOB_ABORTED) == 0)  # type: ignore[return-value]


class Table:
    """Integer rows of fixed width: ``table.write(table.pack(v0, v1, ...))`` appends one row;
    ``table.add(v0, v1, ...)`` does the same, more slowly, for cold paths."""

    __slots__ = ("buf", "columns", "pack", "write")

    def __init__(self, *columns: str):
        self.columns = columns
        self.buf = bytearray()
        self.pack = struct.Struct(f"={len(columns)}q").pack
        self.write = self.buf.extend

    def add(self, *values: int) -> None:
        """Append one row."""
        self.write(self.pack(*values))

    def __len__(self) -> int:
        return len(self.buf) // (8 * len(self.columns))

    def to_columns(self, release: bool = True) -> dict[str, np.ndarray]:
        """The table as named int64 numpy columns; with ``release`` the row buffer is freed."""
        n = len(self.columns)
        data = np.frombuffer(self.buf, dtype=np.int64).reshape(-1, n)
        out = {c: data[:, i].copy() for i, c in enumerate(self.columns)}
        del data
        if release:
            self.buf.clear()
        return out
