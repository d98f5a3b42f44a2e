"""Compact recording of everything the kernel does: fixed-width rows of int64.

A row is packed with ``struct`` and appended to a ``bytearray`` (the hot path: two C calls, no
Python objects kept per row, 8 bytes per field); between chunks of the run ``compact()`` moves
the buffered rows into int64 numpy columns grown in place (or folds them into running totals,
for what a run does not keep), and ``to_columns()`` hands the columns over once the run is over.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import TypeVar

import numpy as np

__all__ = [
    "JOB_ABORTED",
    "JOB_MISSED",
    "JOB_SPLIT",
    "JOB_UNFINISHED",
    "MSG_IN_FLIGHT",
    "MSG_LOST",
    "MSG_OVERFLOW",
    "NO_DEADLINE",
    "Table",
    "finished",
]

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
#: the message instance was neither delivered nor lost by the end of the run (queued, on a
#: bus, between hops or in a delay): no delivery time
MSG_IN_FLIGHT = 4

_N = TypeVar("_N", int, np.ndarray)

#: a kept table's columns grow by their size, within these bounds (rows)
_GROW_MIN = 1024
_GROW_MAX = 1 << 17


def finished(finish: _N, flags: _N) -> _N:
    """Whether a job row is a finished job: it has a finish time and was not aborted (the jobs
    whose response time counts). Works on one row (ints: a bool) and on columns (a mask)."""
    return (finish >= 0) & ((flags & JOB_ABORTED) == 0)  # type: ignore[return-value]


class Table:
    """Integer rows of fixed width: ``table.write(table.pack(v0, v1, ...))`` appends one row;
    ``table.add(v0, v1, ...)`` does the same, more slowly, for cold paths.

    Rows are appended to a small byte buffer (the hot path); ``compact()``, called between the
    chunks of a run, moves them out: into one int64 numpy column per field, grown in place
    (kept tables), or through ``fold(rows)`` (a table whose rows only feed running totals), so
    the buffer never holds more than one chunk of the run."""

    __slots__ = ("_cap", "_cols", "_fold", "_moved", "_width", "buf", "columns", "pack", "write")

    def __init__(self, *columns: str, fold: Callable[[np.ndarray], None] | None = None):
        """``fold``: rows are not kept but handed, as a ``(rows, fields)`` int64 matrix valid
        only during the call, to ``fold`` at each ``compact()``."""
        self.columns = columns
        self.buf = bytearray()
        rec = struct.Struct(f"={len(columns)}q")
        self.pack = rec.pack
        self.write = self.buf.extend
        self._width = rec.size
        self._fold = fold
        self._cols: list[np.ndarray] = [np.empty(0, dtype=np.int64) for _ in columns]
        self._cap = 0  # rows the columns can hold (they hold ``_moved``; trimmed when handed over)
        self._moved = 0  # rows moved out of the buffer (kept or folded)

    @property
    def kept(self) -> bool:
        """Whether the rows are kept (else they only feed a fold)."""
        return self._fold is None

    def add(self, *values: int) -> None:
        """Append one row."""
        self.write(self.pack(*values))

    def __len__(self) -> int:
        """Rows written so far (kept or folded)."""
        return self._moved + len(self.buf) // self._width

    def compact(self) -> None:
        """Move the buffered rows into the columns (or the fold) and empty the buffer."""
        buf = self.buf
        n = len(buf) // self._width
        if not n:
            return
        rows = np.frombuffer(buf, dtype=np.int64).reshape(n, len(self.columns))
        if self._fold is not None:
            self._fold(rows)
        else:
            at = self._moved
            need = at + n
            if need > self._cap:
                # grown in place (a large array is remapped, not copied: no transient double),
                # doubled up to 2^17 rows, then by 2^17 rows (1 MB a column), so that a run's
                # chunks cost a few reallocations, not one each; the spare rows are trimmed
                # when the columns are handed over
                cap = max(need, self._cap + min(self._cap, _GROW_MAX), _GROW_MIN)
                for col in self._cols:
                    col.resize(cap, refcheck=False)
                self._cap = cap
            for i, col in enumerate(self._cols):
                col[at:need] = rows[:, i]
        del rows
        self._moved += n
        buf.clear()

    def rows_since(self, k: int) -> list[tuple[int, ...]]:
        """The rows from the ``k``-th on, as tuples (of a folded table, only those still
        buffered: the rest are gone)."""
        out: list[tuple[int, ...]] = []
        moved = self._moved
        if k < moved and self._fold is None:
            out.extend(zip(*(c[k:moved].tolist() for c in self._cols)))
        start = max(k - moved, 0) * self._width
        if start < len(self.buf):
            out.extend(struct.iter_unpack(f"={len(self.columns)}q", bytes(self.buf[start:])))
        return out

    def to_columns(self, release: bool = True) -> dict[str, np.ndarray]:
        """The kept rows as named int64 numpy columns (none for a folded table); with
        ``release`` the table hands its columns over and forgets them (no copy), else it keeps
        them and returns copies."""
        self.compact()
        moved = self._moved if self._fold is None else 0  # a folded table kept no rows
        if release:
            if self._cap != moved:
                for col in self._cols:
                    col.resize(moved, refcheck=False)
            out = dict(zip(self.columns, self._cols))
            self._cols = [np.empty(0, dtype=np.int64) for _ in self.columns]
            self._cap = 0
            self._moved = 0
        else:
            out = {c: v[:moved].copy() for c, v in zip(self.columns, self._cols)}
        return out
